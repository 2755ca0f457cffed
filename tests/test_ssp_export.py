"""SSP export of any scenario, for any importer: every scenario of the repository
(one component too) validates and re-imports; every component's parameter values are
in one parameter set of one name, so that ecos, which applies SSP parameter values
only as a named set (``init(parameter_set=...)``), applies the whole system's; the
exported Case 2 and robustness SSPs then run under ecospy's Python API as our Jacobi
with feedthrough = false does."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from orchestrator import ssp
from orchestrator.api import run
from orchestrator.scenario import load
from orchestrator.system import Component, Experiment, System

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
AXES = ("phi", "theta", "psi")


def _root(path):
    with zipfile.ZipFile(path) as z:
        return etree.fromstring(z.read("SystemStructure.ssd"))


@pytest.mark.parametrize("scenario", ["case1.toml", "case2.toml", "robustness.toml",
                                      "examples/plant_in_degrees.toml"])
def test_every_scenario_exports_with_one_parameter_set(scenario, fmu_dir, tmp_path):
    system = load(SCENARIOS / scenario, fmu_dir)
    path = ssp.export(system, tmp_path / "s.ssp")
    root = _root(path)
    ssp.validate(root)
    sets = root.findall(".//ssv:ParameterSet", ssp.NS)
    assert sets and {s.get("name") for s in sets} == {ssp.PARAMETER_SET}
    with ssp.load(path) as back:
        assert {n: c.values for n, c in back.components.items()} == \
            {n: c.values for n, c in system.components.items()}


def test_a_one_component_scenario_without_values_exports(fmu_paths, tmp_path):
    system = System("alone", {"ref": Component("ref", fmu_paths["AttitudeReference"])},
                    [], Experiment(stop_time=0.01, step=1e-3), source="<test>")
    path = ssp.export(system, tmp_path / "alone.ssp")
    ssp.validate(_root(path))
    with ssp.load(path) as back:
        a, b = run(system).rows, run(back).rows
        assert a.dtype == b.dtype and all(np.array_equal(a[n], b[n]) for n in a.dtype.names)


def _ecos_library_folder(tmp_path):
    """A folder with libtbb.so.12 only (ecospy's C library needs it, from the pip
    package tbb), for LD_LIBRARY_PATH; skips (fails under CI) without."""
    import importlib.util
    import shutil

    import needs
    if importlib.util.find_spec("ecospy") is None:
        needs._missing("ecospy is not installed (pip install ecospy tbb)")
    tbb = [p for p in (Path(sys.prefix) / "lib" / "libtbb.so.12",
                       Path(sys.base_prefix) / "lib" / "libtbb.so.12") if p.is_file()]
    if not tbb:
        needs._missing("libtbb.so.12 (pip install tbb) is not in the interpreter's lib")
    folder = tmp_path / "lib"
    folder.mkdir(parents=True)
    shutil.copy(tbb[0], folder / "libtbb.so.12")
    return folder


ECOS = """
import json, sys
from ecospy import EcosSimulation
names = [f"plant::{a}" for a in ("phi", "theta", "psi")]
rows = []
with EcosSimulation(ssp_path=sys.argv[1], step_size=1e-3) as sim:
    sim.init(parameter_set=sys.argv[3] or None)
    rows.append([sim.get_real(v) for v in names])
    for _ in range(int(sys.argv[4])):
        sim.step()
        rows.append([sim.get_real(v) for v in names])
json.dump(rows, open(sys.argv[2], "w"))
"""


def _ecos_angles(ssp_path, parameter_set, steps, tmp_path):
    folder = _ecos_library_folder(tmp_path)
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME")}
    env["LD_LIBRARY_PATH"] = str(folder)
    out = tmp_path / "ecos.json"
    p = subprocess.run([sys.executable, "-c", ECOS, str(ssp_path), str(out),
                        parameter_set or "", str(steps)],
                       capture_output=True, text=True, env=env)
    assert p.returncode == 0, (p.returncode, p.stderr[-1000:])
    return np.array(json.loads(out.read_text()))


@pytest.mark.parametrize("scenario, stop_time", [("case2.toml", 1.0),
                                                 ("robustness.toml", 1.0)])
def test_ecos_applies_the_parameter_set_and_agrees_with_our_jacobi(
        scenario, stop_time, native_fmu_dir, tmp_path):
    """ecospy (its C library, in a subprocess; native FMUs, no Python in them) with
    init(parameter_set="parameters") runs our exported SSP with every bound value:
    its angles stay within 1e-8 rad of our Jacobi with feedthrough = false over 1 s
    (measured 5.2e-9 for Case 2: ecos sums time as a float, so the controller's
    input ramp sees slightly other times); without the set it runs the FMUs'
    defaults, which for the robustness test start the plant at theta0 = 0.1, not
    the bound 0.5."""
    system = load(SCENARIOS / scenario, native_fmu_dir)
    path = ssp.export(system, tmp_path / "s.ssp")
    steps = int(round(stop_time / 1e-3))
    ours = run(system, stop_time=stop_time, algorithm="jacobi", feedthrough=False).rows
    mine = np.column_stack([ours[f"plant.{a}"] for a in AXES])
    theirs = _ecos_angles(path, ssp.PARAMETER_SET, steps, tmp_path)
    assert theirs.shape == mine.shape
    assert np.max(np.abs(theirs - mine)) <= 1e-8
    defaults = _ecos_angles(path, None, 0, tmp_path / "defaults")
    if scenario == "robustness.toml":
        assert defaults[0][1] == pytest.approx(0.1) and mine[0][1] == 0.5


def test_libcosim_agrees_with_every_recorded_column_of_case2(fmu_dir, tmp_path):
    """Every output of every component of Case 2 (the controller's s_*, direct
    feedthrough outputs connected to nothing, too), 0.5 s: libcosim's observer and
    our Jacobi with feedthrough = false hold the same doubles."""
    from independent import libcosim_record
    system = load(SCENARIOS / "case2.toml", fmu_dir)
    path = ssp.export(system, tmp_path / "case2.ssp")
    ours = run(system, stop_time=0.5, algorithm="jacobi", feedthrough=False).rows
    columns = [c for c in ours.dtype.names if c != "time"]
    assert len(columns) > 40 and "controller.s_phi" in columns
    theirs = libcosim_record(path, [tuple(c.split(".", 1)) for c in columns], 500)
    mine = np.column_stack([ours[c] for c in columns])[1:]
    differ = [c for j, c in enumerate(columns) if not np.array_equal(theirs[:, j], mine[:, j])]
    assert differ == []
