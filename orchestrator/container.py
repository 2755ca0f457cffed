"""The whole system as one container FMU, with fmu-manipulation-toolbox.

The container runs its FMUs in the toolbox's "parallel" mode: every FMU steps, then
every link is transferred, which is our Jacobi with ``feedthrough = false``. Its step
is the scenario's; step multiples and transformations do not carry over (refused
here), and parameter and start values go in as the container's start values.
"""

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from .errors import ScenarioError
from .system import System


def description(system: System, outputs):
    """The toolbox's JSON container description; ``outputs`` are "comp.var" exposed
    under that name."""
    bad = [c for c in system.connections if c.transform]
    bad += [n for n, c in system.components.items() if c.step_multiple != 1]
    bad += [f"the input table of {t.component}" for t in system.inputs]
    if bad:
        raise ScenarioError(f"{system.source}: a container cannot carry "
                            + ", ".join(map(str, bad)))
    fmu = {n: c.fmu.name for n, c in system.components.items()}
    return {
        "name": f"{system.name}.fmu", "step_size": system.experiment.step, "mt": False,
        "auto_link": False, "auto_input": False, "auto_output": False,
        "auto_parameter": False, "fmu": list(dict.fromkeys(fmu.values())),
        "link": [[fmu[c.source], c.source_variable, fmu[c.target], c.target_variable]
                 for c in system.connections],
        "output": [[fmu[item.split(".", 1)[0]], item.split(".", 1)[1], item]
                   for item in outputs],
        "start": [[fmu[n], k, v] for n, c in system.components.items()
                  for k, v in c.values.items()],
    }


def build(system: System, path, outputs):
    """Write the container FMU at ``path``; returns it."""
    path = Path(path)
    with tempfile.TemporaryDirectory(prefix="container_") as tmp:
        work = Path(tmp)
        for comp in system.components.values():
            shutil.copy2(comp.fmu, work / comp.fmu.name)
        (work / "container.json").write_text(json.dumps(description(system, outputs)))
        p = subprocess.run([sys.executable, "-c", "from fmu_manipulation_toolbox.cli."
                            "fmucontainer import fmucontainer; fmucontainer()",
                            "-container", "container.json", "-fmu-directory", str(work)],
                           capture_output=True, text=True, cwd=work)
        built = work / f"{system.name}.fmu"
        if p.returncode != 0 or not built.is_file():
            raise ScenarioError(f"{system.source}: fmucontainer failed: "
                                + (p.stderr or p.stdout).strip().splitlines()[-1])
        path.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(built, path)
    return path
