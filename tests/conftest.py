"""Shared fixtures: the FMUs are built once per test run into a temporary folder that
every process of the run shares (pytest-xdist's workers), so the tests exercise the
build itself and never a stale build/fmus/."""

import os
import subprocess
import sys

# drone-models and drone-controllers refuse to import once scipy was imported without
# it, and every pythonfmu FMU of the process shares this interpreter: set before any
# import that may load scipy (the workers and the processes the tests start inherit it)
os.environ.setdefault("SCIPY_ARRAY_API", "1")
from pathlib import Path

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
_wanted = set()          # the jobs the collected tests need
#: whether a collected test needs the FMI 3.0 builds (fmi3_fmu_dir): they cost about
#: 1 s of CPU per model, so a run that does not need them does not build them
_fmi3_wanted = [False]
_started = {}            # name -> Popen of the jobs this process started
#: The environment variable naming the folder shared by every process of one test
#: run (pytest-xdist's workers and the controller that starts them).
_RUN_DIR = "ASTFTSMC_TEST_RUN_DIR"
#: The checkout under test.
_ROOT = Path(__file__).resolve().parent.parent
_owns_run_dir = False

#: Runs a job's script with the result path as argv[1]; marks a failure for the
#: processes waiting on it, and leaves without the interpreter's teardown once the
#: result is in (pythonfmu, see pytest_sessionfinish).
_JOB_RUNNER = """
import os, sys
script, out = sys.argv[1], sys.argv[2]
sys.argv = sys.argv[1:]
try:
    exec(compile(script, "<test job>", "exec"), {"__name__": "__main__"})
except BaseException:
    open(out + ".failed", "w").close()
    raise
sys.stdout.flush()
os._exit(0)
"""


def pytest_configure(config):
    """The first process of a run (the only one, or pytest-xdist's controller) makes
    the run's shared folder; the workers it starts inherit its name. Every process
    the run starts imports this checkout's packages first: pytest imports them from
    here, but a Python subprocess (the command line, a job) would import whatever is
    installed, which may be another checkout."""
    global _owns_run_dir
    import os
    import tempfile
    path = os.environ.get("PYTHONPATH", "")
    if path.split(os.pathsep)[0] != str(_ROOT):
        os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(_ROOT), path) if p)
    if _RUN_DIR not in os.environ:
        os.environ[_RUN_DIR] = tempfile.mkdtemp(prefix="astftsmc-tests-")
        _owns_run_dir = True
        _compile_project()


def _compile_project():
    """The project's bytecode, written once per run. Where PYTHONDONTWRITEBYTECODE
    is set (this machine sets it) every Python process of the suite, about 150
    command-line runs and jobs, would compile the project's 30 modules again (70 ms
    each run); Python still reads bytecode it may not write, and checks it against
    the source. Elsewhere the first process writes it anyway."""
    import compileall
    for package in ("astftsmc", "fmus", "orchestrator", "studies"):
        compileall.compile_dir(_ROOT / package, quiet=1)


def _run_dir():
    import os
    return Path(os.environ[_RUN_DIR])


class _locked:
    """An exclusive lock on a file of the run folder, held across processes."""

    def __init__(self, name):
        self.path = _run_dir() / f"{name}.lock"

    def __enter__(self):
        import fcntl
        self.file = open(self.path, "w")
        fcntl.flock(self.file, fcntl.LOCK_EX)

    def __exit__(self, *exc):
        self.file.close()


def _result_path(name):
    return _run_dir() / f"{name}.npy"


def _start(name, *args):
    """Start job ``name`` unless another process of the run already has."""
    import os
    try:
        os.close(os.open(_run_dir() / f"{name}.started", os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        return
    partial = _run_dir() / f"{name}.part.npy"
    script = _JOBS[name][0] + (f"\nimport os; os.replace(sys.argv[1], {str(_result_path(name))!r})\n")
    _started[name] = subprocess.Popen([sys.executable, "-c", _JOB_RUNNER, script,
                                       str(partial), *map(str, args)], cwd=_ROOT)


def pytest_collection_finish(session):
    """Note the background jobs the collected tests need; start those that need no
    FMUs (the others start once the FMUs are built)."""
    for item in session.items:
        _wanted.update(n for n in getattr(item, "fixturenames", ()) if n in _JOBS)
        _fmi3_wanted[0] |= "fmi3_fmu_dir" in getattr(item, "fixturenames", ())
    for name in _wanted:
        if not _JOBS[name][1]:
            _start(name)


@pytest.hookimpl(tryfirst=True)     # before xdist's own, which reads the groups
def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``--dist loadgroup``), the tests of a module that use one of
    its module-scoped fixtures run on one worker, and so does every test of a module
    with a memoized reference, or each worker would compute them again (reproduce:
    35 s of CPU); the other tests go wherever a worker is free."""
    memoizing = {}
    for item in items:
        module = item.module
        if module not in memoizing:
            memoizing[module] = "@memoized" in Path(module.__file__).read_text()
        info = getattr(item, "_fixtureinfo", None)
        module_scoped = info is not None and any(
            defs and defs[-1].scope == "module"
            for defs in info.name2fixturedefs.values())
        if memoizing[module] or module_scoped:
            item.add_marker(pytest.mark.xdist_group(Path(module.__file__).stem))


def _result(name):
    import time
    path = _result_path(name)
    failed = _run_dir() / f"{name}.part.npy.failed"
    deadline = time.monotonic() + 900      # a job killed leaves no marker
    while not path.exists():
        assert not failed.exists(), f"the background job {name} failed"
        assert time.monotonic() < deadline, f"the background job {name} never ended"
        process = _started.get(name)
        assert process is None or process.poll() in (None, 0), \
            f"the background job {name} failed"
        time.sleep(0.05)
    return np.load(path)


@pytest.fixture(scope="session")
def case2_reference():
    """Case 2, monolithic pure-Python RK4 at 1e-4, rows every 1 ms (20 s)."""
    return _result("case2_reference")


@pytest.fixture(scope="session")
def case2_python_kernels(fmu_dir):
    """The rows of Case 2 (scenarios/case2.toml) with every FMU on its Python kernel."""
    return _result("case2_python_kernels")


def _built_once(name, build):
    """The folder ``name`` of the run folder, filled by ``build(folder)`` in the first
    process that asks; the others wait for it and share it."""
    out = _run_dir() / name
    with _locked(name):
        if not (out / ".built").exists():
            out.mkdir(exist_ok=True)
            build(out)
            (out / ".built").touch()
    return out


def _build_fmus(out):
    """Every FMU (the third-party ones too where the vehicle extra imports), and with
    a C compiler their native twins (in the same pass: the pythonfmu build is what
    they are generated from) into ``out/native``, and if a collected test needs
    them their FMI 3.0 builds into ``out/fmi3``."""
    import shutil
    from fmus.build import models_to_build
    native_dir = out / "native" if shutil.which("cc") or shutil.which("gcc") else None
    fmi3_dir = out / "fmi3" if native_dir is not None and _fmi3_wanted[0] else None
    # every FMU build_fmus.py builds: ours, and the third-party ones where the vehicle
    # extra imports
    build_all(out, models=models_to_build([])[0], native_dir=native_dir,
              fmi3_dir=fmi3_dir)


@pytest.fixture(scope="session")
def fmu_dir():
    """The FMUs, built once per test run (shared by pytest-xdist's workers)."""
    out = _built_once("fmus", _build_fmus)
    for name in _wanted:
        if _JOBS[name][1]:
            _start(name, out)
    return out


@pytest.fixture(scope="session")
def native_fmu_dir(fmu_dir):
    """The native FMUs (fmus/native.py), built with the others; needs a C compiler
    (skips without, fails under CI=true)."""
    import needs
    needs.program("cc", "gcc")
    return fmu_dir / "native"


@pytest.fixture(scope="session")
def fmi3_fmu_dir(fmu_dir):
    """The FMI 3.0 FMUs (native: fmus/native/fmi3_model.c; the models without a native
    build: pythonfmu3), built with the others when a collected test asks for them;
    needs a C compiler (skips without, fails under CI=true)."""
    import needs
    needs.program("cc", "gcc")
    return fmu_dir / "fmi3"


@pytest.fixture(scope="session")
def fmu_paths(fmu_dir):
    """model name -> path of the built .fmu"""
    return {m: fmu_dir / f"{m}.fmu" for m in FMUS}


@pytest.fixture(scope="session")
def probe_fmu():
    """tests/fmus/astftsmc_test_probe.py built like our FMUs."""
    from fmus.build import build_fmu
    script = Path(__file__).parent / "fmus" / "astftsmc_test_probe.py"
    out = _built_once("probe", lambda out: build_fmu("Probe", out, script=script))
    return out / "Probe.fmu"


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
    if _owns_run_dir:
        # a run stopped early (-x, ^C): only without workers may this process stop
        # its jobs, as pytest-xdist ends a worker while others may still wait on them
        for process in _started.values():
            if process.poll() is None:
                process.kill()
        import shutil
        shutil.rmtree(_run_dir(), ignore_errors=True)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(exitstatus))
