"""One FMU instance: load, access variables by name, and make every failed call say
which component, which call, at what time, and what the FMU itself logged.

pythonfmu FMUs report a Python exception only through the logger callback (and only
with logging on), so a Slave always instantiates with logging on and keeps the
messages; an FMI error then carries them instead of a bare status code.

FMI's logger is variadic, so FMPy formats messages in a native proxy that keeps ONE
Python callback for the whole process, the last one registered. Every Slave therefore
registers the same module-level callback, which hands each message to the Slave whose
``componentEnvironment`` (a number unique to the instance) came with it, or else to
the Slave of that instance name: several FMUs in one process each get their own
messages. :func:`claim_logger` re-registers it, for when other code in the process
(``fmpy.simulate_fmu``, say) has registered its own since.

The master's per-step calls go straight to the FMU's C functions (its own ctypes
functions on the FMU's library) and hand the status to :meth:`Slave.check` or
:meth:`Slave.step_status`, which is what every call here does too.

Every FMI 2.0 type is addressed by name: Real, Integer, Enumeration (through
fmi2Get/SetInteger, as the standard maps it), Boolean and String (Python str, UTF-8
in the FMU). :class:`Slave3` is the same interface on an FMI 3.0 co-simulation FMU
(FMPy's FMU3Slave): variables of every FMI 3.0 scalar type, without event mode,
early return or clocks (:func:`slave` picks the class by the FMU's FMI version).
"""

import atexit
import ctypes
import itertools
import logging
import os
import sys
import tempfile
import weakref
from pathlib import Path
from ctypes import byref

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackLoggerTYPE,
                       fmi2LastSuccessfulTime, fmi2Terminated)
from fmpy import calloc, free
from fmpy.logging import addLoggerProxy

from .archive import PrivateFolder, safe_extract
from .binary import check_library
from .fmitypes import FMI3_TYPES
from .leftovers import folder_prefix

STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
log = logging.getLogger("orchestrator")

_by_environment = weakref.WeakValueDictionary()    # componentEnvironment -> Slave
_by_name = weakref.WeakValueDictionary()           # instance name -> latest Slave
_environments = itertools.count(1)


def _dispatch(environment, instance, status, category, message):
    """The process-wide FMI logger: the message goes to the Slave it came from."""
    slave = _by_environment.get(environment or 0)
    if slave is None and instance:
        slave = _by_name.get(instance.decode("utf-8", "replace"))
    text = message.decode("utf-8", "replace") if message else ""
    if slave is None:
        log.warning("an FMU instance we do not know (%r) logged: %s", instance, text)
        return
    slave.messages.append((status, text))


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)

# -- extraction: once per FMU file and process, in a private folder ----------------

_extractions = {}           # (path, inode, size, mtime) -> folder
_extraction_root = []       # the process's private folder, made on first use
_descriptions = {}          # (path, inode, size, mtime) -> FMPy's ModelDescription


def _file_key(path):
    """What identifies one version of one FMU file: a changed file is read again."""
    st = os.stat(path)
    return os.path.realpath(path), st.st_ino, st.st_size, st.st_mtime_ns


def model_description(path):
    """FMPy's ModelDescription of the FMU at ``path``, parsed once per file version
    and process (a campaign's worker loads the same FMUs run after run: parsing them
    cost about 5 ms each time). Shared between callers: read it, never change it."""
    key = _file_key(path)
    md = _descriptions.get(key)
    if md is None:
        md = read_model_description(str(path))
        if md.fmiVersion.startswith("3"):
            _unsigned_bounds(path, md)
        if len(_descriptions) > 256:        # FMUs rebuilt over and over: stay bounded
            _descriptions.clear()
        _descriptions[key] = md
    return md


def _unsigned_bounds(path, md):
    """The min and max of FMI 3.0's UInt8 ... UInt64 variables, which FMPy 0.3.32
    does not read (it reads them for Float*, Int* and Enumeration only), from the
    modelDescription.xml (parsed without DTDs, entities or network)."""
    from lxml import etree
    import zipfile
    with zipfile.ZipFile(path) as z:
        data = z.read("modelDescription.xml")
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False)
    root = etree.fromstring(data, parser)
    variables = {v.name: v for v in md.modelVariables}
    for element in root.iterfind("ModelVariables/*"):
        v = variables.get(element.get("name"))
        if v is not None and element.tag in ("UInt8", "UInt16", "UInt32", "UInt64"):
            v.min, v.max = element.get("min"), element.get("max")


def extracted(path):
    """The folder where the FMU at ``path`` is unpacked for this process.

    Each FMU file is unpacked once per process, into a private folder (mode 0700,
    made by mkdtemp) removed by :func:`remove_extractions` at exit, and reused while
    the file is unchanged: every run in a process (a study's worker, a test session)
    then loads the same shared libraries once, instead of mapping a fresh copy per
    run, and nothing is left in $TMPDIR."""
    key = _file_key(path)
    folder = _extractions.get(key)
    if folder is None:
        if not _extraction_root:
            _extraction_root.append(PrivateFolder(folder_prefix("fmus")))
        folder = tempfile.mkdtemp(prefix=Path(path).stem + "-",
                                  dir=_extraction_root[0].path)
        safe_extract(path, folder)        # members checked: no links, no '..', caps
        _extractions[key] = folder
    return folder


# -- FMPy's function table: once per library file and process ------------------------

_function_tables = {}       # (FMPy class, library path, inode, size, mtime) -> table
_bound_classes = {}         # FMPy class -> its subclass below


def _bound_once(fmu_class):
    """``fmu_class`` (FMPy's FMU2Slave or FMU3Slave) binding the C functions of each
    library file once per process. FMPy reads the Python signature of every FMI
    function with ``inspect`` each time an FMU is opened (5 ms for FMI 2.0's 34,
    a quarter of a short campaign run); the table it makes depends only on the class
    and the library, and the library stays loaded (no Slave unloads one)."""
    if fmu_class not in _bound_classes:
        def _loadFunctions(self):
            key = (fmu_class,) + _file_key(self.dll._name)
            table = _function_tables.get(key)
            if table is None:
                fmu_class._loadFunctions(self)
                table = _function_tables[key] = dict(self._functions)
            else:
                self._functions.update(table)
        _bound_classes[fmu_class] = type(fmu_class.__name__, (fmu_class,),
                                         {"_loadFunctions": _loadFunctions})
    return _bound_classes[fmu_class]


def remove_extractions():
    """Remove the process's unpacked FMUs (their libraries may stay mapped: Linux
    keeps a removed file's pages until it is unmapped)."""
    _extractions.clear()
    while _extraction_root:
        _extraction_root.pop().cleanup()


atexit.register(remove_extractions)


def exit_without_teardown(code):
    """End this process with ``code`` once its results are written: the unpacked
    FMUs removed, stdout and stderr flushed, and no interpreter teardown, since
    pythonfmu 0.7.0 binaries tear down their embedded-interpreter state when the
    process unloads them, and that has been seen to corrupt the heap ("corrupted
    double-linked list") after every result was written."""
    remove_extractions()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _drop_repeated_paths():
    """pythonfmu puts an FMU's resources folder at the front of sys.path at every
    instantiation; with FMUs unpacked once per process the same folders come again
    and again. Keep the first of each, so that sys.path (and every import's search)
    does not grow run after run."""
    seen = set()
    sys.path[:] = [p for p in sys.path if not (p in seen or seen.add(p))]
_claim = fmi2CallbackFunctions()


def claim_logger():
    """Make FMPy's native logger proxy call :func:`_dispatch` again."""
    _claim.logger = _LOGGER
    addLoggerProxy(byref(_claim))


class FMUError(RuntimeError):
    """A failed FMI call: component, call, time and the FMU's own messages.

    For a request to terminate (``terminate_request``), ``reached`` is the time the
    FMU says it reached (fmi2LastSuccessfulTime; None if it does not say) and
    ``completed`` whether that is the end of the step it was asked to take: the
    values of that communication point are then valid and the row is kept."""

    def __init__(self, component, call, time, status, messages):
        self.component, self.call, self.time = component, call, time
        self.status, self.messages = status, list(messages)
        self.terminate_request = False
        self.reached = None
        self.completed = False
        at = "" if time is None else f" at t={time:.9g} s"
        detail = "; ".join(" ".join(m.split()) for _, m in self.messages) \
            or "the FMU logged no message"
        label = STATUS[status] if 0 <= status < len(STATUS) else f"status {status}"
        super().__init__(f"{component}: {call}{at} returned {label}: {detail}")


def _text(value):
    """A String value as Python text (FMPy gives bytes, or str for FMI 3.0)."""
    if value is None:
        return ""
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else value


class Slave:
    """An instantiated FMI 2.0 co-simulation FMU addressed by variable name."""

    fmi_version = 2
    PREFIX = "fmi2"
    #: FMI type -> the get/set function suffix (Enumeration is an fmi2Integer)
    CALLS = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
             "Boolean": "Boolean", "String": "String"}
    CASTS = {"Real": float, "Integer": int, "Boolean": bool, "String": str}

    #: FMPy's class of the instance, and the model description's interface element
    FMU_CLASS, INTERFACE = FMU2Slave, "coSimulation"

    def __init__(self, path, instance_name=None, unzip_dir=None):
        self._open(self.FMU_CLASS, path, instance_name, unzip_dir)
        self._environment = next(_environments)
        _by_environment[self._environment] = self
        _by_name[self.name] = self
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _LOGGER
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks.componentEnvironment = self._environment
        # FMI's logger is variadic: FMPy's native proxy formats the message first.
        addLoggerProxy(byref(self._callbacks))
        self.time = None
        self._fatal = False
        try:
            self._call("instantiate", self._fmu.instantiate, callbacks=self._callbacks,
                       loggingOn=True)
        except FMUError:
            raise
        except Exception:
            # FMPy raises a bare Exception when fmi2Instantiate returns no instance;
            # what the FMU logged says why (a package it needs is missing, say)
            messages, self.messages = self.messages, []
            raise FMUError(self.name, "fmi2Instantiate", None, ERROR, messages) from None
        _drop_repeated_paths()
        #: the FMU's C functions by FMI name (argument types bound), and its instance
        self.raw = self._fmu._functions
        self.component = self._fmu.component

    def _open(self, fmu_class, path, instance_name, unzip_dir):
        """Read the model description, unpack the FMU and make FMPy's ``fmu_class``
        (FMU2Slave or FMU3Slave) of it; nothing instantiated yet."""
        self.path = str(path)
        self.model_description = md = model_description(self.path)
        interface = getattr(md, self.INTERFACE)
        if interface is None:
            kind = "co-simulation" if self.INTERFACE == "coSimulation" else "model-exchange"
            raise ValueError(f"{self.path}: not a {kind} FMU")
        self.name = instance_name or md.modelName
        self.variables = {v.name: v for v in md.modelVariables}
        self.unzip_dir = (extract(self.path, unzipdir=unzip_dir) if unzip_dir
                          else extracted(self.path))
        check_library(self.unzip_dir, md, self.path, self.name,   # before FMPy loads it
                      interface.modelIdentifier, fmu_class)
        self.messages = []          # (status, text) logged since the last check
        self._fmu = _bound_once(fmu_class)(
            guid=md.guid, unzipDirectory=self.unzip_dir,
            modelIdentifier=interface.modelIdentifier, instanceName=self.name)

    def check(self, status, call):
        """Act on the status of ``call``: return it if ok or warning (a warning, and
        any message, is logged), else raise FMUError with what the FMU logged."""
        messages, self.messages = self.messages, []
        if status <= WARNING:
            at = "" if self.time is None else f" at t={self.time:.9g} s"
            if status == WARNING:
                log.warning("%s: %s%s returned warning: %s", self.name, call, at,
                            "; ".join(m for _, m in messages) or "no message")
            else:
                for level, text in messages:
                    log.log(logging.WARNING if level >= WARNING else logging.INFO,
                            "%s%s: %s", self.name, at, text)
            return status
        if status >= FATAL:
            self._fatal = True
        raise FMUError(self.name, call, self.time, status, messages)

    def _call(self, call, function, *args, **kwargs):
        """Call one of FMPy's FMU2Slave methods (which raise for a status above
        warning) and return its result."""
        try:
            result = function(*args, **kwargs)
        except FMICallException as e:
            self.check(e.status, call)
        if type(result) is int and result == WARNING:
            self.check(WARNING, call)
        elif self.messages:
            self.check(OK, call)
        return result

    def set(self, values: dict):
        """Set variables by name, each cast to its FMI type."""
        self.accessor(list(values))[1](list(values.values()))

    def get(self, names):
        """Values of variables by name, of any FMI type."""
        return self.accessor(names)[0]()

    def accessor(self, names):
        """(get, set) functions for a fixed list of variables of one or more types,
        resolved once: the master's per-step exchange goes through these."""
        groups = {}
        for i, name in enumerate(names):
            v = self.variables.get(name)
            if v is None:
                raise KeyError(f"{self.name}: no variable named {name!r}")
            kind = self.CALLS.get(v.type)
            if kind is None:
                raise KeyError(f"{self.name}: {name} is a {v.type} variable, which "
                               "this master does not support")
            groups.setdefault(kind, []).append((i, v.valueReference))
        plan = [(kind, [i for i, _ in members], [r for _, r in members],
                 getattr(self._fmu, f"get{kind}"), getattr(self._fmu, f"set{kind}"),
                 self.CASTS[kind]) for kind, members in groups.items()]
        prefix = self.PREFIX

        def get():
            values = [None] * len(names)
            for kind, index, refs, getter, _, _ in plan:
                got = self._call(f"{prefix}Get{kind}", getter, refs)
                if kind == "String":
                    got = [_text(b) for b in got]
                for i, value in zip(index, got):
                    values[i] = value
            return values

        def set_(values):
            for kind, index, refs, _, setter, cast in plan:
                self._call(f"{prefix}Set{kind}", setter, refs,
                           [cast(values[i]) for i in index])
        return get, set_

    def setup(self, start_time=0.0, stop_time=None):
        self.time = start_time
        self._call("fmi2SetupExperiment", self._fmu.setupExperiment, startTime=start_time,
                   stopTime=stop_time)

    def enter_initialization(self):
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)

    def exit_initialization(self):
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)

    def initialize(self, start_time=0.0, stop_time=None, values=None):
        """setupExperiment, parameters and start values, enter and exit initialization."""
        self.setup(start_time, stop_time)
        if values:
            self.set(values)
        self.enter_initialization()
        self.exit_initialization()

    def do_step(self, time, step):
        """One step; a refused step raises FMUError, with ``terminate_request`` set
        when the FMU asked to end the simulation (see :meth:`step_status`)."""
        self.time = time
        status = self.raw["fmi2DoStep"](self.component, time, step, 1)
        if status or self.messages:
            self.step_status(status, time + step)
        self.time = time + step

    def step_status(self, status, end=None):
        """Check a doStep status. A discard with fmi2Terminated true and no error
        logged is the FMU asking to end the simulation, its normal way to finish:
        the FMUError then has ``terminate_request`` set, ``reached`` the time the FMU
        reached (fmi2LastSuccessfulTime) and ``completed`` whether that is ``end``,
        the end of the step (the step's values are then valid)."""
        try:
            return self.check(status, "fmi2DoStep")
        except FMUError as e:
            if e.status == DISCARD:
                try:
                    terminated = bool(self._fmu.getBooleanStatus(fmi2Terminated))
                except FMICallException:
                    terminated = False
                e.terminate_request = terminated and all(
                    level < ERROR for level, _ in e.messages)
                if e.terminate_request:
                    try:
                        e.reached = float(self._fmu.getRealStatus(fmi2LastSuccessfulTime))
                    except FMICallException:
                        e.reached = None
                    e.completed = _reached_end(e.reached, e.time, end)
            raise

    def free(self):
        """Terminate (if possible) and free the instance; safe to call twice.

        After fmi2Fatal the FMI standard allows no further call, not even
        fmi2FreeInstance; pythonfmu 0.7.0 has by then released the Python objects
        once, and freeing them again corrupts the interpreter."""
        if self._fmu is None:
            return
        if self._fatal:
            self._fmu = None
            return
        try:
            self._fmu.terminate()
        except FMICallException:
            pass
        # fmi2FreeInstance without FMPy's freeLibrary: unloading a pythonfmu binary
        # while the shared interpreter still holds objects it made (an exception's
        # traceback, say) crashes the process at the next garbage collection.
        getattr(self._fmu, f"{self.PREFIX}FreeInstance")(self._fmu.component)
        self._fmu = None
        self.raw = self.component = None

    # -- reuse between runs (orchestrator.pool) --------------------------------------

    def reset(self):
        """Terminate and reset (fmi2Reset, fmi3Reset) the instance for another run:
        True if both returned ok, the instance back in its instantiated state. Else
        the instance is freed (after fatal: dropped, no further call) and False
        returned, the FMU's messages logged."""
        if self._fmu is None or self._fatal:
            self.free()
            return False
        status = self.raw[f"{self.PREFIX}Terminate"](self.component)
        call = f"{self.PREFIX}Terminate"
        if status <= WARNING:
            call = f"{self.PREFIX}Reset"
            status = self.raw[call](self.component)
        messages, self.messages = self.messages, []
        if status != OK or messages:
            label = STATUS[status] if 0 <= status < len(STATUS) else f"status {status}"
            log.info("%s: %s returned %s%s", self.name, call, label,
                     "".join(f"; {m}" for _, m in messages))
        if status == OK:
            self.time = None
            return True
        self._fatal = status >= FATAL
        self.free()
        return False

    def reclaim(self):
        """A reset instance taken for a new run: its messages come to it again when
        the FMU names its instance rather than its componentEnvironment."""
        _by_name[self.name] = self


def _reached_end(reached, start, end):
    """Whether the time an FMU reached is the end of its step (to a millionth of the
    step: the FMU may sum start + step in its own way)."""
    if reached is None or end is None or start is None:
        return False
    return reached >= end - 1e-6 * abs(end - start)


# -- FMI 3.0 -------------------------------------------------------------------------

class Slave3(Slave):
    """An instantiated FMI 3.0 co-simulation FMU, as :class:`Slave`: variables of
    every FMI 3.0 scalar type (:data:`~orchestrator.fmitypes.FMI3_TYPES`) by name, every call checked, the FMU's messages
    kept. It runs without event mode and without early return (instantiated with
    eventModeUsed and earlyReturnAllowed false), so clocks are not supported (the
    loaders refuse them by name, see :mod:`orchestrator.scenario`).

    FMI 3.0's logger is not variadic: each instance has a callback of its own. A
    terminate request (doStep's terminateSimulation) ends the run as an FMI 2.0
    FMU's does: ``raise FMUError`` with ``terminate_request`` set (status ok)."""

    fmi_version = 3
    PREFIX = "fmi3"
    #: FMI type -> the fmi3Get/fmi3Set suffix (an Enumeration is an fmi3Int64)
    CALLS = {**{kind: kind for kind in FMI3_TYPES}, "Enumeration": "Int64"}
    CASTS = {**dict.fromkeys(("Float32", "Float64"), float), "Boolean": bool,
             "String": str, "Binary": bytes,
             **dict.fromkeys(("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                              "Int64", "UInt64"), int)}

    #: FMPy's class of the instance (in fmpy.fmi3, imported when first used) and the
    #: function that instantiates it
    FMU3_CLASS, INSTANTIATE = "FMU3Slave", "fmi3InstantiateCoSimulation"

    def __init__(self, path, instance_name=None, unzip_dir=None):
        from fmpy import fmi3
        self._open(getattr(fmi3, self.FMU3_CLASS), path, instance_name, unzip_dir)
        me = weakref.ref(self)

        def log_message(environment, status, category, message):
            slave = me()
            if slave is not None:
                slave.messages.append((status, _text(message)))
        self.time = None
        self.start_time = 0.0
        self.stop_time = None
        self._fatal = False
        self._call(self.INSTANTIATE, self._fmu.instantiate, loggingOn=True,
                   logMessage=log_message)
        self.raw = self._fmu._functions
        self.component = self._fmu.component
        from .stepper import Step3Out
        #: fmi3DoStep's out-arguments, shared with the compiled step loop
        self.step_out = Step3Out()

    def _call(self, call, function, *args, **kwargs):
        try:
            result = function(*args, **kwargs)
        except FMICallException as e:
            self.check(e.status, call)
        except Exception as e:          # FMPy raises a bare Exception on instantiation
            if call == self.INSTANTIATE:
                raise FMUError(self.name, call, None, ERROR, self.messages + [
                    (ERROR, str(e))]) from None
            raise
        if type(result) is int and result == WARNING:
            self.check(WARNING, call)
        elif self.messages:
            self.check(OK, call)
        return result

    def setup(self, start_time=0.0, stop_time=None):
        """FMI 3.0 has no setupExperiment: the times go to enterInitializationMode."""
        self.time = self.start_time = start_time
        self.stop_time = stop_time

    def enter_initialization(self):
        self._call("fmi3EnterInitializationMode", self._fmu.enterInitializationMode,
                   startTime=self.start_time, stopTime=self.stop_time)

    def exit_initialization(self):
        self._call("fmi3ExitInitializationMode", self._fmu.exitInitializationMode)

    def step_function(self):
        """fmi3DoStep as a ctypes function of its own (no argument conversion)."""
        function = self._fmu.dll["fmi3DoStep"]
        function.restype = ctypes.c_int
        function.argtypes = (ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                             ctypes.c_bool, ctypes.POINTER(ctypes.c_bool),
                             ctypes.POINTER(ctypes.c_bool), ctypes.POINTER(ctypes.c_bool),
                             ctypes.POINTER(ctypes.c_double))
        return function

    def step_arguments(self):
        """The out-arguments of fmi3DoStep the master passes (read after the call)."""
        out, cls = self.step_out, type(self.step_out)
        address = ctypes.addressof(out)
        return tuple(ctypes.cast(address + getattr(cls, f).offset, ctypes.POINTER(t))
                     for f, t in (("event_handling_needed", ctypes.c_bool),
                                  ("terminate_simulation", ctypes.c_bool),
                                  ("early_return", ctypes.c_bool),
                                  ("last_successful_time", ctypes.c_double)))

    def do_step(self, time, step):
        self.time = time
        status = self.raw["fmi3DoStep"](self.component, time, step, True,
                                        *self.step_arguments())
        if status or self.messages or self.flagged():
            self.step_status(status, time + step)
        self.time = time + step

    def flagged(self):
        """Whether the last fmi3DoStep set terminateSimulation, eventHandlingNeeded or
        earlyReturn (which :meth:`step_status` acts on)."""
        out = self.step_out
        return out.terminate_simulation or out.event_handling_needed or out.early_return

    def step_status(self, status, end=None):
        """Check a doStep status and its flags: a request to end the simulation
        (terminateSimulation) raises FMUError with ``terminate_request`` set,
        ``reached`` the time reached (the step's end) and ``completed`` true; an FMU
        asking for event handling (eventHandlingNeeded) or returning early, neither
        of which this master allows, raises FMUError (error) saying so."""
        start, out = self.time, self.step_out
        if status <= WARNING and (out.event_handling_needed or out.early_return):
            what = ("asked for event handling (eventHandlingNeeded), but this master "
                    "does not use FMI 3.0's event mode" if out.event_handling_needed
                    else f"returned early (at t={out.last_successful_time:.9g} s), "
                    "which this master does not allow")
            out.event_handling_needed = out.early_return = False
            messages, self.messages = self.messages, []
            raise FMUError(self.name, "fmi3DoStep", start, ERROR,
                           messages + [(ERROR, f"the FMU {what}")])
        if out.terminate_simulation and status <= WARNING:
            out.terminate_simulation = False
            if status == WARNING:
                self.check(WARNING, "fmi3DoStep")
            messages, self.messages = self.messages, []
            e = FMUError(self.name, "fmi3DoStep", start, OK, messages)
            e.terminate_request = True
            e.reached = end
            e.completed = _reached_end(e.reached, start, end)
            raise e
        return self.check(status, "fmi3DoStep")


def slave(path, instance_name=None, unzip_dir=None):
    """A :class:`Slave` or :class:`Slave3`, by the FMU's FMI version."""
    md = model_description(path)
    cls = Slave3 if (md.fmiVersion or "").startswith("3.") else Slave
    return cls(path, instance_name, unzip_dir)
