"""Where pythonfmu 0.7.0's export library keeps its interpreter state: the static
``std::shared_ptr<PyState>`` ``(anonymous namespace)::pyState`` (a pointer, then its
control block's), at an offset read from the library's ELF symbol table. Used by the
probes of tests/test_fmpy_exit.py; imports nothing of the project."""

import os
import struct

import pythonfmu

#: the library every pythonfmu 0.7.0 FMU carries, renamed, as binaries/linux64/<model>.so
EXPORT = os.path.join(os.path.dirname(pythonfmu.__file__), "resources", "binaries",
                      "linux64", "libpythonfmu-export.so")
SYMBOL = b"_ZN12_GLOBAL__N_17pyStateE"


def symbol_offset(path, symbol):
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
