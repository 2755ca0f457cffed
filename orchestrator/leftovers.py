"""What runs killed mid-way left behind, found and removed at the start of a run.

A run removes its own temporary files and folders on every path it lives through,
but a process killed outright (SIGKILL, the OOM killer, a power cut) leaves the
hidden ``.NAME.csv.TAG.XXXXXXXX.tmp`` (or ``.probe``) it was writing beside a result
and its ``$TMPDIR/astftsmc-fmus-TAG-XXXXXXXX`` or ``astftsmc-ssp-TAG-XXXXXXXX``
folder of unpacked FMUs. Each name carries the owner's TAG, ``PID-START``: its
process id and its start time (clock ticks after boot, field 22 of
``/proc/PID/stat``), which a later process that gets the same pid does not share.

:func:`clean` (the command line's ``run``, a campaign's start, ``api.run``) removes,
once per process and folder, the entries that are all of:

- named by one of those patterns (nothing else is looked at),
- owned by this user, and a regular file (``.tmp``/``.probe``) or a real folder
  (not a symbolic link),
- left by a process that is gone: no ``/proc/PID``, or one that started at another
  time (the pid was reused),
- last changed before this process started;

and says so on one line on stderr. A live process's files are never touched. Where
there is no ``/proc`` (not Linux) nothing is removed: the dead cannot be told from
the living. A process of another pid namespace sharing the same $TMPDIR (a
container) would look dead: give such processes a $TMPDIR of their own.
"""

import os
import re
import shutil
import stat
import sys
import tempfile
from pathlib import Path

#: a temporary file of recording.write / check_output: .NAME.TAG.XXXXXXXX.tmp
TEMPORARY_FILE = re.compile(r"^\..+\.(?P<pid>\d+)-(?P<start>\d+)\.[a-z0-9_]{8}"
                            r"\.(tmp|probe)$")
#: a private folder of unpacked FMUs or SSPs: astftsmc-fmus-TAG-XXXXXXXX
FOLDER = re.compile(r"^astftsmc-(fmus|ssp)-(?P<pid>\d+)-(?P<start>\d+)-[a-z0-9_]{8}$")

_tags = {}                  # pid -> its tag (a forked child has a pid of its own)
_swept = set()              # (pid, folder) swept already


def _start_ticks(pid):
    """Process ``pid``'s start time in clock ticks after boot, or None if there is
    no such process (or no /proc to ask)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            text = f.read()
    except OSError:
        return None
    fields = text[text.rfind(b")") + 2:].split()    # the name may hold ') '
    try:
        return int(fields[19])                      # field 22: starttime
    except (IndexError, ValueError):
        return None


def tag():
    """``PID-START`` of this process, for the names of its temporary files and
    folders (START 0 where there is no /proc)."""
    pid = os.getpid()
    if pid not in _tags:
        _tags[pid] = f"{pid}-{_start_ticks(pid) or 0}"
    return _tags[pid]


def folder_prefix(kind):
    """The mkdtemp prefix of a private folder of ``kind`` ('fmus' or 'ssp')."""
    return f"astftsmc-{kind}-{tag()}-"


def _started_at():
    """This process's start as a wall-clock time (boot time + its start ticks)."""
    ticks = _start_ticks(os.getpid())
    try:
        with open("/proc/stat") as f:
            boot = next(int(line.split()[1]) for line in f if line.startswith("btime"))
        return boot + ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, StopIteration, ValueError, TypeError):
        return None


def _dead_leftover(path, match, want_folder, started):
    """Whether ``path`` (its name matched as ``match``) is ours, of a process that is
    gone, and older than this process."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    kind_ok = stat.S_ISDIR(st.st_mode) if want_folder else stat.S_ISREG(st.st_mode)
    if not kind_ok or st.st_uid != os.getuid() or st.st_mtime >= started:
        return False
    pid, start = int(match["pid"]), int(match["start"])
    return start != 0 and _start_ticks(pid) != start


def _remove(path, folder):
    if folder:
        shutil.rmtree(path, ignore_errors=True)    # never follows a link inside
    else:
        try:
            os.unlink(path)
        except OSError:
            pass
    return not os.path.lexists(path)


def sweep(folders=(), tmpdir=True):
    """Remove the leftovers of dead runs in $TMPDIR (folders; with ``tmpdir``) and in
    ``folders`` (temporary files); returns their paths. None where there is no /proc."""
    started = _started_at()
    if started is None:
        return []
    places = [(Path(tempfile.gettempdir()), FOLDER, True)] if tmpdir else []
    places += [(Path(f), TEMPORARY_FILE, False) for f in folders]
    removed = []
    for place, pattern, want_folder in places:
        try:
            names = sorted(os.listdir(place))
        except OSError:
            continue
        for name in names:
            match = pattern.match(name)
            path = place / name
            if match and _dead_leftover(path, match, want_folder, started) and \
                    _remove(path, want_folder):
                removed.append(path)
    return removed


def clean(folders=()):
    """:func:`sweep` $TMPDIR and ``folders``, each once per process, and say on one
    line on stderr what was removed; returns their paths."""
    pid = os.getpid()
    fresh = lambda place: (pid, os.path.abspath(place)) not in _swept  # noqa: E731
    tmpdir = fresh(tempfile.gettempdir())
    todo = [str(f) for f in folders if fresh(f)]
    _swept.update((pid, os.path.abspath(p)) for p in [tempfile.gettempdir(), *todo])
    removed = sweep(todo, tmpdir) if tmpdir or todo else []
    if removed:
        shown = ", ".join(map(str, removed[:3]))
        more = f" and {len(removed) - 3} more" if len(removed) > 3 else ""
        print(f"removed {len(removed)} leftover{'s' * (len(removed) != 1)} of dead "
              f"runs: {shown}{more}", file=sys.stderr, flush=True)
    return removed
