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
import sysconfig
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.util import read_csv

import needs

PROBE = Path(__file__).resolve().parent / "exit_probe"
RUNS = 2


@pytest.mark.skipif(not sys.platform.startswith("linux"),
                    reason="the defect and the probe are Linux (ELF exit order) ones")
@pytest.mark.parametrize("model", ["QuadrotorAttitude", "ASTFTSMC"])
def test_fmpy_simulate_exits_cleanly_with_pythonfmu_state_reset(model, fmu_paths,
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
        assert len(result) == 1001 and result["time"][-1] == 1.0, run   # 1 ms steps


@pytest.mark.skipif(not sys.platform.startswith("linux"),
                    reason="the defect and the probe are Linux (ELF exit order) ones")
def test_a_c_host_without_an_interpreter_finds_pythonfmus_state_reset(fmu_paths,
                                                                     tmp_path):
    """tests/exit_probe/host.c: a C host that loads libpython and the plant, in which
    pythonfmu starts the interpreter and finalizes it from its C++ exit handler: the
    FMU's reset, run from there, leaves the state empty for the destructor at
    _dl_fini (without the reset: exit 98 in 6 runs of 6; valgrind showed the use
    after free). One run: the check is deterministic."""
    sys.path.insert(0, str(PROBE))
    try:
        from pythonfmu_state import EXPORT, SYMBOL, symbol_offset
    finally:
        sys.path.remove(str(PROBE))
    cc = needs.program("cc", "gcc")
    libpython = needs.file(os.path.join(sysconfig.get_config_var("LIBDIR") or "",
                                        sysconfig.get_config_var("LDLIBRARY") or ""),
                           "a shared libpython")
    offset = symbol_offset(EXPORT, SYMBOL)
    assert offset is not None, f"{EXPORT} has no symbol {SYMBOL.decode()}"
    host = tmp_path / "host"
    subprocess.run([cc, "-std=c99", "-O1", str(PROBE / "host.c"), "-o", str(host),
                    "-ldl"], check=True, capture_output=True, timeout=120)
    fmu = tmp_path / "plant"
    with zipfile.ZipFile(fmu_paths["QuadrotorAttitude"]) as z:
        z.extractall(fmu)
    assert (fmu / "binaries" / "linux64" / "QuadrotorAttitude.so").read_bytes() \
        == Path(EXPORT).read_bytes()              # the offset is the FMU's too
    guid = read_model_description(str(fmu_paths["QuadrotorAttitude"])).guid
    proc = subprocess.run([str(host), libpython,
                           str(fmu / "binaries" / "linux64" / "QuadrotorAttitude.so"),
                           guid, (fmu / "resources").as_uri(), hex(offset)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, (proc.returncode, proc.stdout[-400:], proc.stderr)
    assert "status 0" in proc.stdout
    assert "host probe: pythonfmu's PyState is empty" in proc.stderr
