"""Shared fixtures: the FMUs are built once per test session into a temporary folder,
so the tests exercise the build itself and never a stale build/fmus/."""

import subprocess
import sys

import numpy as np
import pytest

from fmus.build import FMUS, build_all

#: The monolithic Case 2 reference (pure Python, RK4 at 1e-4 s, rows every 1 ms, 20 s)
#: that several test files compare against. It takes about 40 s of one core, so it is
#: computed once, in a process of its own started when the session starts, on the
#: core the rest of the suite leaves idle.
_CASE2_REFERENCE = """
import sys, numpy as np
from astftsmc.paper import CASE2
from astftsmc.reference_sim import simulate
np.save(sys.argv[1], simulate(CASE2, step=1e-4, output_interval=1e-3))
"""
_background = {}


def pytest_collection_finish(session):
    """Start the background reference if any collected test needs it."""
    import tempfile
    from pathlib import Path
    if not any("case2_reference" in getattr(item, "fixturenames", ())
               for item in session.items):
        return
    folder = Path(tempfile.mkdtemp(prefix="astftsmc-case2-reference-"))
    path = folder / "case2.npy"
    _background["case2"] = (subprocess.Popen([sys.executable, "-c", _CASE2_REFERENCE,
                                              str(path)]), path)


@pytest.fixture(scope="session")
def case2_reference():
    """Case 2, monolithic pure-Python RK4 at 1e-4, rows every 1 ms (20 s)."""
    process, path = _background["case2"]
    assert process.wait() == 0, "the background Case 2 reference failed"
    result = np.load(path)
    path.unlink()
    path.parent.rmdir()
    return result


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out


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
