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

import pythonfmu

#: the library every pythonfmu 0.7.0 FMU carries, renamed, as binaries/linux64/<model>.so
EXPORT = os.path.join(os.path.dirname(pythonfmu.__file__), "resources", "binaries",
                      "linux64", "libpythonfmu-export.so")
SYMBOL = b"_ZN12_GLOBAL__N_17pyStateE"


def _symbol_offset(path, symbol):
    """st_value of ``symbol`` in the ELF64 .symtab of ``path``, or None."""
    with open(path, "rb") as f:
        data = f.read()
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize)
                for i in range(shnum)]
    for _, kind, _, _, offset, size, link, _, _, entsize in sections:
        if kind != 2:                       # SHT_SYMTAB
            continue
        names = sections[link][4]
        for k in range(size // entsize):
            name, = struct.unpack_from("<I", data, offset + k * entsize)
            value, = struct.unpack_from("<Q", data, offset + k * entsize + 8)
            start = names + name
            if data[start:data.index(b"\0", start)] == symbol:
                return value
    return None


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
    offset = _symbol_offset(EXPORT, SYMBOL)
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
