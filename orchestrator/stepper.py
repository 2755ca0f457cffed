"""The compiled twin of the master's step loop (``csrc/stepper.c``): build, load, and
hand it the schedules of :class:`orchestrator.master.Master`.

The library is compiled on first use with the system C compiler (``$CC`` or ``cc``,
C99, ``-O2``) into a cache folder (``$ASTFTSMC_CACHE``, else
``$XDG_CACHE_HOME/astftsmc-fmi``, else ``~/.cache/astftsmc-fmi``), named by a hash of
its source so an edited source is compiled again, and written atomically so that
concurrent processes never load half a file. Without a compiler, or with
``ASTFTSMC_STEPPER=python``, :func:`library` returns None and the master runs its
Python loop, which gives the same results (tests/test_stepper.py holds them
together).
"""

import ctypes
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from ctypes import POINTER, Structure, c_bool, c_double, c_int, c_long, c_longlong, \
    c_size_t, c_uint, c_void_p
from pathlib import Path

log = logging.getLogger("orchestrator")
SOURCE = Path(__file__).resolve().parent / "csrc" / "stepper.c"
ABI_VERSION = 4
(STEP, GET_REAL, GET_INT, SET_REAL, SET_INT, LOAD_REAL, LOAD_INT, STEP3, GET_REAL3,
 GET_INT3, SET_REAL3, SET_INT3) = range(12)
NON_FINITE = -1
STEP_FLAGGED = -2           # an fmi3DoStep returned fmi3OK with a flag set


class Op(Structure):
    _fields_ = [("kind", c_int), ("function", c_void_p), ("component", c_void_p),
                ("refs", POINTER(c_uint)), ("n", c_size_t), ("values", c_void_p),
                ("gather", POINTER(c_long)), ("factor", POINTER(c_double)),
                ("offset", POINTER(c_double)), ("multiple", c_long),
                ("table", c_void_p)]


class Step3Out(Structure):
    """fmi3DoStep's out-arguments (csrc/stepper.c's step3_out)."""
    _fields_ = [("event_handling_needed", c_bool), ("terminate_simulation", c_bool),
                ("early_return", c_bool), ("last_successful_time", c_double)]


class Schedule(Structure):
    _fields_ = [("ops", POINTER(Op)), ("n_ops", c_int), ("next", c_int)]


class Run(Structure):
    _fields_ = [("start_ticks", c_longlong), ("step_ticks", c_longlong),
                ("real_bus", POINTER(c_double)), ("n_real", c_long),
                ("int_bus", POINTER(c_int)),
                ("rows", POINTER(c_double)), ("n_columns", c_long),
                ("record_real", POINTER(c_long)), ("record_real_column", POINTER(c_long)),
                ("n_record_real", c_long),
                ("record_int", POINTER(c_long)), ("record_int_column", POINTER(c_long)),
                ("n_record_int", c_long), ("record_every", c_long), ("n_steps", c_long)]


_loaded = []            # [library or None], once per process


def _cache_folder():
    if os.environ.get("ASTFTSMC_CACHE"):
        return Path(os.environ["ASTFTSMC_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "astftsmc-fmi"


def _compile(target):
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc or not shutil.which(cc):
        raise OSError(f"no C compiler ({cc or 'cc'} not found)")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=".stepper-", suffix=".so")
    os.close(fd)
    try:
        subprocess.run([cc, "-std=c99", "-O2", "-fPIC", "-shared", "-o", tmp,
                        str(SOURCE), "-lm"], check=True, capture_output=True, text=True)
        os.replace(tmp, target)
    except subprocess.CalledProcessError as e:
        raise OSError(f"{cc} failed: {' '.join(e.stderr.split())[:300]}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def library():
    """The loaded step loop, or None (the reason logged once) to use Python's."""
    if _loaded:
        return _loaded[0]
    lib = None
    if os.environ.get("ASTFTSMC_STEPPER", "").lower() != "python":
        try:
            digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:12]
            target = _cache_folder() / f"stepper_{digest}.so"
            if not target.is_file():
                _compile(target)
            lib = ctypes.CDLL(str(target))
            if lib.stepper_abi_version() != ABI_VERSION:
                raise OSError("ABI version differs")
            lib.stepper_run_steps.restype = c_int
            lib.stepper_run_steps.argtypes = (POINTER(Run), POINTER(Schedule),
                                              POINTER(c_int), POINTER(c_long), c_long,
                                              POINTER(c_int), POINTER(c_long))
        except OSError as e:
            log.info("the compiled step loop is not available (%s): the master runs "
                     "its Python loop", e)
            lib = None
    _loaded.append(lib)
    return lib
