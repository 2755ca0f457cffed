"""An FMU's shared library checked before it is loaded, so that a wrong one is named.

Loading a library that does not fit this process fails badly: a truncated ELF file
is mapped past its end and the process dies of SIGBUS with no message; one built for
another machine gives glibc's "No such file or directory"; an FMI 2.0 library under
an FMI 3.0 modelDescription.xml (or the reverse) loads, and FMPy then fails on the
first function it looks for (AttributeError). :func:`check_library` reads the file
first (ELF header, class, byte order, machine, type, the end of its program and
section headers, and the FMI functions its dynamic symbol table exports) and raises
:class:`BinaryError` with one line saying what is wrong. It reads, never loads.

The check is for Linux hosts (ELF: a PE or Mach-O file is named as such); elsewhere
it does nothing. It reads the FMU's own library, not the libraries that one needs. A
file without section headers (``sstrip``) skips the symbol check: FMPy's own then
applies.
"""

import os
import platform
import struct
import sys

import fmpy

from .errors import ScenarioError


class BinaryError(ScenarioError):
    """An FMU's library that cannot run here: one line naming the FMU and the file."""


#: e_machine -> the name ``uname -m`` gives such a machine
MACHINES = {3: "i386", 8: "mips", 20: "ppc", 21: "ppc64", 22: "s390x", 40: "arm",
            43: "sparc64", 50: "ia64", 62: "x86_64", 183: "aarch64", 243: "riscv64",
            258: "loongarch64"}
#: ``uname -m`` of this host -> its e_machine
_HOST = {"x86_64": 62, "amd64": 62, "i386": 3, "i686": 3, "aarch64": 183,
         "arm64": 183, "armv7l": 40, "armv6l": 40, "ppc64le": 21, "ppc64": 21,
         "s390x": 22, "riscv64": 243, "mips": 8, "loongarch64": 258}
_ELF_TYPES = {0: "of no type", 1: "a relocatable object (.o)", 2: "an executable",
              4: "a core dump"}
_MACH_O = {b"\xfe\xed\xfa\xce", b"\xfe\xed\xfa\xcf", b"\xce\xfa\xed\xfe",
           b"\xcf\xfa\xed\xfe", b"\xca\xfe\xba\xbe"}
_checked = set()            # (library path, inode, size, mtime) found good


def _size(n):
    return f"{n} bytes" if n < 1000 else f"{n / 1000:.0f} kB"


def _foreign_format(head):
    """'a Windows PE (DLL)' or 'a macOS Mach-O' file by its first bytes, or None."""
    if head[:2] == b"MZ":
        return "a Windows PE (DLL)"
    if head[:4] in _MACH_O:
        return "a macOS Mach-O"
    return None


def library_path(md):
    """Where FMPy loads the library of an unpacked FMU from, relative to its folder
    (FMI 2.0: binaries/linux64, FMI 3.0: binaries/x86_64-linux, on x86_64 Linux)."""
    fmi3 = (md.fmiVersion or "").startswith("3.")
    return (f"binaries/{fmpy.platform_tuple if fmi3 else fmpy.platform}/"
            f"{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}")


def check_library(unzip_dir, md, fmu, component):
    """Raise BinaryError unless the library FMPy will load for the unpacked FMU in
    ``unzip_dir`` (``md`` its ModelDescription, ``fmu`` its file, ``component``
    the instance's name) fits this process and exports the FMI functions of
    ``md``'s version; a file checked good is not read again."""
    relative = library_path(md)
    path = os.path.join(unzip_dir, relative)
    try:
        st = os.stat(path)
    except OSError:
        return                      # FMPy says it is missing, naming it
    key = (os.path.realpath(path), st.st_ino, st.st_size, st.st_mtime_ns)
    if key in _checked:
        return
    if not sys.platform.startswith("linux"):
        return
    where = f"{component}: {fmu}: {relative}"
    with open(path, "rb") as f:
        data = f.read()
    elf = _elf(data, where)
    version = "3.0" if (md.fmiVersion or "").startswith("3.") else "2.0"
    exported = _exported(data, elf)
    if exported is not None:
        _check_functions(exported, version, where)
    _checked.add(key)


def _elf(data, where):
    """The ELF header's fields this check needs, after checking magic, class, byte
    order, machine, type and that the file holds every header it announces."""
    if data[:4] != b"\x7fELF":
        kind = _foreign_format(data[:4])
        if kind:
            raise BinaryError(f"{where}: is {kind} binary, not a Linux ELF shared "
                              "library")
        raise BinaryError(f"{where}: is not an ELF shared library (it starts with "
                          f"{data[:8]!r})")
    host_bits = 64 if sys.maxsize > 2 ** 32 else 32
    host = platform.machine() or "this machine"
    if len(data) < 20 or data[4] not in (1, 2) or data[5] not in (1, 2):
        raise BinaryError(f"{where}: truncated or damaged: {_size(len(data))}, not "
                          "even a whole ELF header")
    bits, order = 32 * data[4], "<" if data[5] == 1 else ">"
    machine = struct.unpack_from(order + "H", data, 18)[0]
    if machine != _HOST.get(host, machine):
        raise BinaryError(f"{where}: built for "
                          f"{MACHINES.get(machine, f'e_machine {machine}')}, this is "
                          f"{host}")
    if bits != host_bits:
        raise BinaryError(f"{where}: a {bits}-bit ELF, this is a {host_bits}-bit "
                          f"{host} process")
    header = struct.Struct(order + ("HHIQQQIHHHHHH" if bits == 64 else "HHIIIIIHHHHHH"))
    if len(data) < 16 + header.size:
        raise BinaryError(f"{where}: truncated: {_size(len(data))}, not even a whole "
                          "ELF header")
    (e_type, _, _, _, phoff, shoff, _, _, phentsize, phnum, shentsize, shnum,
     shstrndx) = header.unpack_from(data, 16)
    if e_type != 3:
        raise BinaryError(f"{where}: is {_ELF_TYPES.get(e_type, f'of type {e_type}')}, "
                          "not an ELF shared library")
    need = max(phoff + phentsize * phnum, shoff + shentsize * shnum)
    if need <= len(data):
        segment = struct.Struct(order + ("IIQQQQQQ" if bits == 64 else "IIIIIIII"))
        for i in range(phnum if phentsize >= segment.size else 0):
            fields = segment.unpack_from(data, phoff + i * phentsize)
            offset, filesz = (fields[2], fields[5]) if bits == 64 else fields[1:5:3]
            need = max(need, offset + filesz)
    if need > len(data):
        raise BinaryError(f"{where}: truncated: {_size(len(data))} of a {_size(need)} "
                          f"ELF ({len(data)} of {need} bytes)")
    return dict(bits=bits, order=order, shoff=shoff, shentsize=shentsize,
                shnum=shnum)


def _exported(data, elf):
    """The names of the functions and objects the library's dynamic symbol table
    defines, or None when it has no section headers to find the table by."""
    bits, order = elf["bits"], elf["order"]
    section = struct.Struct(order + ("IIQQQQIIQQ" if bits == 64 else "IIIIIIIIII"))
    if elf["shnum"] == 0 or elf["shentsize"] < section.size:
        return None
    sections = [section.unpack_from(data, elf["shoff"] + i * elf["shentsize"])
                for i in range(elf["shnum"])]
    symbol = struct.Struct(order + ("IBBHQQ" if bits == 64 else "IIIBBH"))
    names = set()
    for _, sh_type, _, _, offset, size, link, _, _, entsize in sections:
        if sh_type != 11 or link >= len(sections) or entsize < symbol.size:
            continue                                  # 11: SHT_DYNSYM
        strings_at, strings_size = sections[link][4], sections[link][5]
        strings = data[strings_at:strings_at + strings_size]
        end_of_table = min(offset + size, len(data))
        for at in range(offset + entsize, end_of_table - symbol.size + 1, entsize):
            fields = symbol.unpack_from(data, at)
            name, info, shndx = ((fields[0], fields[1], fields[3]) if bits == 64
                                 else (fields[0], fields[3], fields[5]))
            if shndx == 0 or (info >> 4) not in (1, 2, 10):
                continue            # undefined, or local: not exported
            end = strings.find(b"\0", name)
            names.add(strings[name:end if end >= 0 else None].decode("ascii", "replace"))
    return names


def _needed(version):
    """The functions FMPy binds for an FMU of FMI ``version``: it looks up every
    fmi2*/fmi3* method of its FMU2Slave/FMU3Slave in the library."""
    if version == "3.0":
        from fmpy.fmi3 import FMU3Slave as cls
    else:
        from fmpy.fmi2 import FMU2Slave as cls
    prefix = "fmi3" if version == "3.0" else "fmi2"
    return sorted(n for n in dir(cls) if n.startswith(prefix))


def _check_functions(exported, version, where):
    """BinaryError naming what is missing for FMI ``version``: the other version's
    binary, or the functions FMPy will not find."""
    prefix, other = ("fmi3", "fmi2") if version == "3.0" else ("fmi2", "fmi3")
    missing = [n for n in _needed(version) if n not in exported]
    if not missing:
        return
    first = ("fmi3InstantiateCoSimulation" if version == "3.0" else "fmi2Instantiate")
    first = first if first in missing else missing[0]
    more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
    theirs = [n for n in exported if n.startswith(other)]
    if theirs and not any(n.startswith(prefix) for n in exported):
        raise BinaryError(
            f"{where}: an FMI {'2.0' if version == '3.0' else '3.0'} binary under an "
            f"FMI {version} modelDescription.xml: it exports {len(theirs)} {other}* "
            f"functions and no {prefix} one ({first}{more} missing)")
    raise BinaryError(f"{where}: does not export {first}{more}, which FMPy needs for "
                      f"an FMI {version} FMU")
