"""Put on PYTHONPATH by tests/test_fmpy_exit.py, so that a host (``python -m fmpy
simulate``) imports it at startup: its atexit handler, registered before any FMU
registers one, runs after all of them, as the host interpreter's very last Python
code, and checks that every pythonfmu 0.7.0 export library loaded in the process has
emptied its static ``std::shared_ptr<PyState>`` (``(anonymous namespace)::pyState``).
One that still holds it is freed by the C++ exit handlers and then used after free by
the library's destructor at _dl_fini (astftsmc/pythonfmu_exit.py), whether or not the
heap is laid out for that to abort: the probe leaves with status 98 and says so.
It prints which libraries it checked (none checked is reported by the test)."""

import atexit
import ctypes
import os
import struct
import sys

from pythonfmu_state import EXPORT, SYMBOL, symbol_offset


def _export_libraries():
    """(path, load address) of each loaded library exporting pythonfmu's reset."""
    found = []
    with open("/proc/self/maps") as maps:
        for line in maps:
            fields = line.split(maxsplit=5)
            if len(fields) < 6 or fields[2] != "00000000":
                continue
            path = fields[5].strip().removesuffix(" (deleted)")
            if "/binaries/linux64/" not in path or not path.endswith(".so"):
                continue
            try:
                ctypes.CDLL(path, mode=os.RTLD_NOLOAD).finalizePythonInterpreter
            except (OSError, AttributeError):
                continue
            found.append((path, int(fields[0].split("-")[0], 16)))
    return found


def _check():
    offset = symbol_offset(EXPORT, SYMBOL)
    if offset is None:
        sys.stderr.write(f"exit probe: {EXPORT} has no symbol {SYMBOL.decode()}\n")
        sys.stderr.flush()
        os._exit(97)
    libraries = _export_libraries()
    for path, base in libraries:
        _, control = struct.unpack("<QQ", ctypes.string_at(base + offset, 16))
        if control:
            sys.stderr.write(f"exit probe: {path} still holds its PyState when the "
                             "interpreter has finished exiting\n")
            sys.stderr.flush()
            os._exit(98)
    sys.stderr.write(f"exit probe: checked {len(libraries)} pythonfmu libraries\n")
    sys.stderr.flush()


atexit.register(_check)
