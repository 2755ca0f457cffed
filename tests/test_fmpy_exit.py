"""`python -m fmpy simulate` of one of our pythonfmu FMUs exits 0, every time.

pythonfmu 0.7.0's export library is never unloaded, and at exit() its static
shared_ptr<PyState> is freed by the C++ exit handlers and then used after free by its
destructor (astftsmc/pythonfmu_exit.py). Without the reset our FMUs make at the host's
Python exit, the plant's run aborted ("corrupted double-linked list", exit 134) after
writing its result in 23 of 72 runs from a shell (pyenv's `python`, in the
repository, `build/fmus/QuadrotorAttitude.fmu`), but in none of 84 runs from this
module: whether the freed block sits where the decrement corrupts glibc's lists
depends on the heap at exit, which the environment's and command line's contents
shift (none of 60 aborted with PYTHONHASHSEED set). So each run here also carries
tests/exit_probe/sitecustomize.py, which checks the cause itself, after every other
Python exit handler of the host: every loaded pythonfmu library has emptied that
pointer. Without the reset the probe failed (exit 98) 36 of 36 runs of each FMU from a
shell and the first run of each case here, as it does for a 12-line pythonfmu FMU with
no code of ours (README): one run per FMU fails the old code; the second run is there
for the abort itself, rare here.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy.util import read_csv

PROBE = Path(__file__).resolve().parent / "exit_probe"
RUNS = 2


@pytest.mark.skipif(not sys.platform.startswith("linux"),
                    reason="the defect and the probe are Linux (ELF exit order) ones")
@pytest.mark.parametrize("model, rows", [("QuadrotorAttitude", 1001), ("ASTFTSMC", 1001)])
def test_fmpy_simulate_exits_cleanly_with_pythonfmu_state_reset(model, rows, fmu_paths,
                                                                tmp_path):
    """The README's command from a folder of its own, RUNS times: exit 0, the probe's
    check of the one pythonfmu library, and the whole result each time."""
    fmu = tmp_path / "build" / "fmus" / f"{model}.fmu"
    fmu.parent.mkdir(parents=True)
    shutil.copy(fmu_paths[model], fmu)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(PROBE), env.get("PYTHONPATH"))
                                        if p)
    for run in range(RUNS):
        out = tmp_path / "out.csv"
        out.unlink(missing_ok=True)
        proc = subprocess.run([sys.executable, "-m", "fmpy", "simulate",
                               f"build/fmus/{model}.fmu", "--stop-time", "1",
                               "--output-file", "out.csv"],
                              cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 0, (run, proc.returncode, proc.stderr[-400:])
        assert "exit probe: checked 1 pythonfmu libraries" in proc.stderr, proc.stderr
        result = read_csv(str(out))
        assert len(result) == rows and result["time"][-1] == 1.0, run
