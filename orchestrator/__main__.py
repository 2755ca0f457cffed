import os
import sys

from .cli import main
from .slave import remove_extractions

code = main()
remove_extractions()
sys.stdout.flush()
sys.stderr.flush()
# Leave without the interpreter's teardown: pythonfmu 0.7.0 binaries tear down their
# embedded-interpreter state when the process unloads them, and that has been seen to
# corrupt the heap ("corrupted double-linked list") after every result was written.
os._exit(code)
