"""Shared fixtures: the FMUs are built once per test session into a temporary folder,
so the tests exercise the build itself and never a stale build/fmus/."""

import pytest

from fmus.build import FMUS, build_all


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
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(exitstatus))
