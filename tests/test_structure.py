"""The co-simulation engine knows nothing about quadrotors: importing every engine
module in a fresh interpreter loads neither the study front ends (``studies``) nor
the mathematics package (``astftsmc``)."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ENGINE = ("system", "scenario", "ssp", "master", "slave", "recording", "stepper",
          "archive", "container", "api", "timegrid", "cli")


def test_engine_imports_no_study_code():
    script = ("import json, sys\n"
              + "".join(f"import orchestrator.{m}\n" for m in ENGINE)
              + "print(json.dumps(sorted(sys.modules)))\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout)
    assert "orchestrator.master" in loaded          # the check sees what it imports
    leaked = [m for m in loaded if m.split(".")[0] in ("studies", "astftsmc")]
    assert leaked == []


def test_command_line_still_has_the_study_commands():
    """``python -m orchestrator`` adds the study's sub-commands through its front
    ends: they are in its parser (built here) though no engine module imports them."""
    from orchestrator.cli import build_parser
    parser = build_parser("prog")
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"run", "describe", "reference", "compare", "reproduce"} <= set(sub.choices)
