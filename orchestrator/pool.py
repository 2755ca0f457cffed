"""FMU instances reused between the runs of one process (a campaign's worker, a
study, a test session).

A run that finishes without error gives its instances back (:func:`give`): each is
terminated and reset (fmi2Reset, fmi3Reset) and kept, by FMU file version (path,
inode, size, mtime) and instance name. The next run of the same FMU file under the
same name takes it (:func:`take`) and sets it up as a fresh one (setupExperiment,
its parameters, initialization mode: :class:`~orchestrator.master.Master` does the
same calls either way). An instance is never kept after a run that ended with an
error (its FMU's, or any other), or was stopped, or asked to terminate, nor when
its FMU refuses the reset (status other than ok); after fmi2Fatal no call at all
is made into it. Such a run's next one instantiates afresh.

Why: pythonfmu 0.7.0's binary runs an FMU's script again at every instantiation and
keeps each class that run defines alive (its findClass leaks a list of the class's
MRO), about 20 kB per instantiation of one of our FMUs: 82 kB a Case 2 run, which
a 100 000-run campaign worker would keep. Its fmi2Reset makes a new instance of the
same class without running the script. A reused instance also skips instantiation
(the script, the kernel library's binding): a short run is faster.

Which FMUs (``policy``): "known" (default) reuses the FMUs whose reset is known to
give the state a fresh instance has: made by PythonFMU (fmi2Reset makes a new
instance of the model class as fmi2Instantiate does) or by our native wrapper
(fmus/native: fmi2Reset clears the instance and sets the start values, as
fmi2Instantiate does). "all" reuses any FMU that accepts the reset: an FMU whose
fmi2Reset forgets part of its state (the test suite's foreign C Counter keeps its
count) then gives other results than a fresh instance. "none" instantiates every
run afresh.
"""

import atexit
import threading
import weakref

from .slave import _file_key, model_description, slave as new_slave

POLICIES = ("known", "all", "none")
policy = "known"

#: generationTool prefixes of the FMUs "known" reuses
KNOWN_TOOLS = ("PythonFMU", "astftsmc-fmi native")
#: idle instances kept per (FMU file version, instance name), and in all
PER_KEY, TOTAL = 2, 64

_idle = {}                  # (file key, instance name) -> [Slave], oldest first
_keys = weakref.WeakKeyDictionary()     # Slave from take() -> its key
_lock = threading.Lock()


def reusable(model_description):
    """Whether ``policy`` reuses instances of the FMU of ``model_description``."""
    if policy not in POLICIES:
        raise ValueError(f"orchestrator.pool.policy {policy!r} is not one of "
                         f"{', '.join(POLICIES)}")
    if policy == "none":
        return False
    tool = model_description.generationTool or ""
    return policy == "all" or tool.startswith(KNOWN_TOOLS)


def take(path, instance_name):
    """An instance of the FMU at ``path`` named ``instance_name``: a reset one kept
    from an earlier run of the same file version, else a fresh one."""
    key = (_file_key(path), instance_name)
    if not reusable(model_description(path)):
        return new_slave(path, instance_name)
    stale = []
    with _lock:
        # an FMU file rebuilt in place: the instances of its old version go
        for other in [k for k in _idle if k[0][0] == key[0][0] and k[0] != key[0]]:
            stale += _idle.pop(other)
        kept = _idle.get(key)
        found = kept.pop() if kept else None
        if kept == []:
            del _idle[key]
    for old in stale:
        old.free()
    if found is not None:
        found.reclaim()
    else:
        found = new_slave(path, instance_name)
        _keys[found] = key          # the file version it was made of, not a later one
    return found


def give(slave, clean):
    """Hand an instance back after its run: kept (reset) if it came from
    :func:`take`, the run was ``clean`` (no error, not stopped, no request to
    terminate) and ``policy`` reuses its FMU; else freed (after fatal: dropped)."""
    key = _keys.get(slave)
    if key is None or not clean or not reusable(slave.model_description) \
            or not slave.reset():
        _keys.pop(slave, None)
        slave.free()
        return
    evicted = []
    with _lock:
        kept = _idle.setdefault(key, [])
        kept.append(slave)
        if len(kept) > PER_KEY:
            evicted.append(kept.pop(0))
        while sum(map(len, _idle.values())) > TOTAL:
            oldest = next(iter(_idle))
            evicted.append(_idle[oldest].pop(0))
            if not _idle[oldest]:
                del _idle[oldest]
    for old in evicted:
        _keys.pop(old, None)
        old.free()


def idle():
    """How many instances are kept (for tests and benchmarks)."""
    with _lock:
        return sum(map(len, _idle.values()))


def clear():
    """Free every kept instance (at exit, or to compare with fresh instances)."""
    with _lock:
        kept = [s for group in _idle.values() for s in group]
        _idle.clear()
    for slave in kept:
        _keys.pop(slave, None)
        slave.free()


atexit.register(clear)
