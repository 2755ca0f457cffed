"""Put pythonfmu 0.7.0's teardown at process exit in the right order (Linux only).

pythonfmu's export library (``binaries/linux64/<model>.so``) keeps its interpreter
state in a static ``std::shared_ptr<PyState>`` and also resets that pointer from an
``__attribute__((destructor))`` (``finalizePythonInterpreter``). The library defines
STB_GNU_UNIQUE symbols, so glibc never unloads it: the host's dlclose after
fmi2FreeInstance (FMPy's freeLibrary) does nothing, and both run at exit(), in the
wrong order: the C++ exit handlers destroy the shared_ptr first (freeing its control
block without emptying the pointer), then _dl_fini runs the destructor, which
decrements the use count inside the freed block (valgrind: "Invalid read of size 4 ...
8 bytes inside a block of size 128 free'd"). When glibc has put that block in a bin
whose chunks are doubly linked, the decrement corrupts the link and a later malloc
aborts: "corrupted double-linked list", exit 134, after the host wrote its result.

The cure is to reset the pointer ourselves from an atexit handler of the interpreter
the FMUs run in: the handler runs before the library's destructor in either host.
In a Python host the interpreter finalizes before any C exit handler: the reset frees
the state the right way and both later resets find the pointer empty. In a host with
no interpreter of its own, pythonfmu's PyState thread started one and finalizes it
from inside the C++ exit handler's release of the state; the handler's reset then
meets a use count already at zero (it only decrements it further) and empties the
pointer, so the destructor at _dl_fini finds it empty too (valgrind: a C host then
shows no use after free, instead of the one above).
"""

import atexit
import ctypes
import os
import sys
from pathlib import Path

_GUARDED = {}   # export library path -> its ctypes handle (or None: nothing to do)


def guard(resources, model_identifier):
    """Register, once per export library, the reset of pythonfmu's state at the exit
    of the interpreter the FMU runs in, for the FMU whose ``resources`` folder and
    model identifier are given. Does nothing outside Linux or when the FMU's library
    is not loaded in this process (the slave made by the build)."""
    if not (sys.platform.startswith("linux") and resources):
        return
    path = str(Path(resources).parent / "binaries" / "linux64"
               / f"{model_identifier}.so")
    if path in _GUARDED:
        return
    _GUARDED[path] = None
    try:
        # RTLD_NOLOAD: the copy the host loaded, never a second one; the handle keeps
        # the library mapped until the reset has run.
        library = ctypes.CDLL(path, mode=os.RTLD_NOLOAD)
        reset = library.finalizePythonInterpreter
    except (OSError, AttributeError):
        return
    reset.restype, reset.argtypes = None, ()
    _GUARDED[path] = library
    atexit.register(reset)
