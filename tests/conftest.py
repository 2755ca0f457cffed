"""Shared fixtures: the FMUs are built once per test session into a temporary folder,
so the tests exercise the build itself and never a stale build/fmus/."""

import subprocess
import sys

import numpy as np
import pytest

from fmus.build import FMUS, build_all

#: Long computations several tests compare against, each run once per session in a
#: process of its own, on the core the rest of the suite leaves idle. name -> (script
#: writing its result to argv[1], whether it needs the session's FMUs as argv[2]).
_JOBS = {
    # the monolithic Case 2 reference: pure Python, RK4 at 1e-4 s, rows every 1 ms,
    # 20 s (about 40 s of one core)
    "case2_reference": ("""
import sys, numpy as np
from astftsmc.paper import CASE2
from astftsmc.reference_sim import simulate
np.save(sys.argv[1], simulate(CASE2, step=1e-4, output_interval=1e-3))
""", False),
    # Case 2 co-simulated with every FMU on its Python kernel (about 35 s)
    "case2_python_kernels": ("""
import sys, numpy as np
from orchestrator.api import run
r = run("scenarios/case2.toml", fmu_dir=sys.argv[2], values={f"{c}.kernel": "python"
        for c in ("controller", "plant", "reference", "disturbance")})
assert r.error is None, r.error
np.save(sys.argv[1], r.rows)
""", True),
}
_wanted = set()
_background = {}


def _start(name, *args):
    import tempfile
    from pathlib import Path
    path = Path(tempfile.mkdtemp(prefix=f"astftsmc-{name}-")) / "result.npy"
    root = Path(__file__).resolve().parent.parent
    _background[name] = (subprocess.Popen([sys.executable, "-c", _JOBS[name][0],
                                           str(path), *map(str, args)], cwd=root), path)


def pytest_collection_finish(session):
    """Note the background jobs the collected tests need; start those that need no
    FMUs (the others start once the FMUs are built)."""
    for item in session.items:
        _wanted.update(n for n in getattr(item, "fixturenames", ()) if n in _JOBS)
    for name in _wanted:
        if not _JOBS[name][1]:
            _start(name)


def _result(name):
    process, path = _background[name]
    assert process.wait() == 0, f"the background job {name} failed"
    result = np.load(path)
    path.unlink()
    path.parent.rmdir()
    return result


@pytest.fixture(scope="session")
def case2_reference():
    """Case 2, monolithic pure-Python RK4 at 1e-4, rows every 1 ms (20 s)."""
    return _result("case2_reference")


@pytest.fixture(scope="session")
def case2_python_kernels(fmu_dir):
    """The rows of Case 2 (scenarios/case2.toml) with every FMU on its Python kernel."""
    return _result("case2_python_kernels")


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    for name in _wanted:
        if _JOBS[name][1]:
            _start(name, out)
    return out


@pytest.fixture(scope="session")
def native_fmu_dir(tmp_path_factory):
    """The native FMUs (fmus/native.py), built once per session (with their pythonfmu
    twins, in a folder of their own); needs a C compiler (skips without, fails under
    CI=true)."""
    import needs
    from fmus.native import NATIVE_MODELS
    needs.program("cc", "gcc")
    out = tmp_path_factory.mktemp("fmus-native")
    build_all(out / "twins", models=tuple(NATIVE_MODELS), native_dir=out / "native")
    return out / "native"


@pytest.fixture(scope="session")
def fmu_paths(fmu_dir):
    """model name -> path of the built .fmu"""
    return {m: fmu_dir / f"{m}.fmu" for m in FMUS}


@pytest.fixture(scope="session")
def probe_fmu(tmp_path_factory):
    """tests/fmus/astftsmc_test_probe.py built like our FMUs."""
    from pathlib import Path

    from fmus.build import build_fmu
    script = Path(__file__).parent / "fmus" / "astftsmc_test_probe.py"
    return build_fmu("Probe", tmp_path_factory.mktemp("probe"), script=script)


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_sessionfinish(session, exitstatus):
    """After the summary is printed, leave with pytest's status and without the
    interpreter's teardown, in which pythonfmu 0.7.0 binaries free their embedded
    interpreter state: that has been seen to corrupt the heap at exit after every
    result was in (see orchestrator/__main__.py)."""
    yield
    import os
    import sys

    from orchestrator.slave import remove_extractions
    remove_extractions()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(exitstatus))
