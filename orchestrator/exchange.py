"""The values the master moves, and the prepared FMI calls that move them.

This is the seam between an algorithm (:mod:`orchestrator.algorithm`) and the FMUs:
an algorithm decides which operations run in which order; the operations here know
how. Every read output has a slot in a typed bus (one array per FMI type) that
fmi2Get* writes into; a set gathers its inputs from the slots (or passes them
directly when the sources are contiguous), with SSP's linear transformation; a step
advances one component over its step multiple; an input table loads its
precomputed values into its slots. Each operation has ``run(k)`` (base step k, the
Python loop) and ``c_op(keep)``: the same call for the compiled loop
(csrc/stepper.c), or None where that loop cannot take it (Boolean and String
values, transformed or mixed-type Integer sets). Nothing here is looked up or
allocated per step.
"""

import ctypes
from ctypes import POINTER, c_double, c_int, c_size_t, c_uint, c_void_p, cast

import numpy as np

from . import stepper
from .fmitypes import BINARY


# -- the values the master moves --------------------------------------------------

#: the buses of FMI 3.0's other scalar types, each named after its type
_FMI3_ONLY = {"Float32": (np.float32, ctypes.c_float), "Int8": (np.int8, ctypes.c_int8),
              "UInt8": (np.uint8, ctypes.c_uint8), "Int16": (np.int16, ctypes.c_int16),
              "UInt16": (np.uint16, ctypes.c_uint16),
              "UInt32": (np.uint32, ctypes.c_uint32), "Int64": (np.int64, ctypes.c_int64),
              "UInt64": (np.uint64, ctypes.c_uint64)}
#: per FMI version, FMI type -> the typed bus its values live on (an FMI 2.0
#: Enumeration is an fmi2Integer, an FMI 3.0 one an fmi3Int64; FMI 3.0's Boolean is
#: a C bool, a bus of its own; Float64 and Int32 share FMI 2.0's Real and Integer)
_BUS_OF = {2: {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
               "Boolean": "Boolean", "String": "String"},
           3: {"Float64": "Real", "Int32": "Integer", "Boolean": "Bool8",
               "String": "String", "Enumeration": "Int64", "Binary": "Binary",
               **{kind: kind for kind in _FMI3_ONLY}}}
_BUS_TYPE = {"Real": (np.float64, c_double), "Integer": (np.int32, c_int),
             "Boolean": (np.int32, c_int), "Bool8": (np.bool_, ctypes.c_bool),
             **_FMI3_ONLY}
#: the buses that are Python lists: str and bytes (only the Python loop moves them)
LIST_BUSES = ("String", "Binary")
#: every bus
BUSES = tuple(_BUS_TYPE) + LIST_BUSES
#: the type of a recorded column of each bus (FMPy's: int32 for Integer and
#: Enumeration, bool for Boolean; FMI 3.0's types their own)
COLUMN_TYPE = {"Real": np.float64, "Integer": np.int32, "Boolean": np.bool_,
               "Bool8": np.bool_, "String": object, "Binary": BINARY,
               **{kind: t for kind, (t, _) in _FMI3_ONLY.items()}}


class _Bus:
    """Every output the master reads, one typed array per FMI type. An FMU's
    fmi2Get* writes straight into its slots, inputs are gathered from them, and a
    recorded row is a copy of some of them: nothing is allocated per step (but for
    String values, a list of Python str)."""

    def __init__(self, sizes):
        self.arrays = {kind: np.zeros(max(n, 1), _BUS_TYPE[kind][0])
                       for kind, n in sizes.items() if kind not in LIST_BUSES}
        self.arrays["String"] = [""] * sizes.get("String", 0)
        self.arrays["Binary"] = [b""] * sizes.get("Binary", 0)

    def pointer(self, kind, offset):
        array = self.arrays[kind]
        return cast(array.ctypes.data + offset * array.itemsize,
                    POINTER(_BUS_TYPE[kind][1]))


def _unchecked(slave, name):
    """The FMU's C function ``name`` as a ctypes function of its own without
    argument types: called with ready ctypes arguments it skips their conversion,
    about half the cost of a get or set (FMPy's bound functions stay as they are).

    A pythonfmu FMU's functions start by taking the GIL: called through ``PyDLL``
    the GIL is simply kept, instead of released by ctypes and taken back at once.
    Other FMUs' functions release it, so Python threads (Dask's) run meanwhile."""
    dll = slave._fmu.dll
    if (slave.model_description.generationTool or "").startswith("PythonFMU"):
        dll = ctypes.PyDLL(dll._name, handle=dll._handle)
    function = dll[name]
    function.restype = c_int
    return function


def _n_values(slave, n):
    """FMI 3.0's get and set functions take the number of values after them."""
    return (c_size_t(n),) if slave.fmi_version == 3 else ()


class _Get:
    """fmi2Get<kind> (fmi3Get<kind>) of a contiguous block of one component's bus
    slots."""

    def __init__(self, slave, kind, call, refs, bus, offset):
        self.slave = slave
        self.call = f"{slave.PREFIX}Get{call}"
        self.function = _unchecked(slave, self.call)
        self.args = (c_void_p(slave.component), (c_uint * len(refs))(*refs),
                     c_size_t(len(refs)), bus.pointer(kind, offset)) + \
            _n_values(slave, len(refs))

    def run(self, k):
        slave = self.slave
        status = self.function(*self.args)
        if status or slave.messages:
            slave.check(status, self.call)

    def c_op(self, keep):
        """This call for the compiled step loop (None: it cannot take it)."""
        kind = {"fmi2GetReal": stepper.GET_REAL, "fmi2GetInteger": stepper.GET_INT,
                "fmi3GetFloat64": stepper.GET_REAL3, "fmi3GetInt32": stepper.GET_INT3}
        if self.call not in kind:           # Booleans: the Python loop
            return None
        component, refs, n, target = self.args[:4]
        return stepper.Op(kind=kind[self.call], function=_address(self.function),
                          component=component, refs=refs, n=n,
                          values=ctypes.cast(target, c_void_p))


class _GetString:
    """fmi2GetString (fmi3GetString) of a contiguous block of String slots, decoded
    into the bus's list of str (the Python loop only)."""

    def __init__(self, slave, refs, bus, offset):
        self.slave, self.n, self.offset = slave, len(refs), offset
        self.call = f"{slave.PREFIX}GetString"
        self.function = _unchecked(slave, self.call)
        self.strings = bus.arrays["String"]
        self.values = (ctypes.c_char_p * self.n)()
        self.args = (c_void_p(slave.component), (c_uint * self.n)(*refs),
                     c_size_t(self.n), self.values) + _n_values(slave, self.n)

    def run(self, k):
        slave = self.slave
        status = self.function(*self.args)
        if status or slave.messages:
            slave.check(status, self.call)
        self.strings[self.offset:self.offset + self.n] = [
            "" if v is None else v.decode("utf-8", "replace") for v in self.values]

    def c_op(self, keep):
        return None


def _address(function):
    return ctypes.cast(function, c_void_p).value


def _c_longs(values, keep):
    array = np.ascontiguousarray(values, dtype=_C_LONG)
    keep.append(array)
    return array.ctypes.data_as(POINTER(ctypes.c_long))


def _c_doubles(values, keep):
    array = np.ascontiguousarray(values, dtype=np.float64)
    keep.append(array)
    return array.ctypes.data_as(POINTER(c_double))


_C_LONG = np.dtype(f"i{ctypes.sizeof(ctypes.c_long)}")


class _Set:
    """fmi2Set<kind> of some of one component's inputs from their sources' slots:
    target = factor * source + offset (SSP's linear transformation)."""

    def __init__(self, slave, kind, call, refs, bus, sources, factors, offsets):
        self.spec = (slave, kind, call, refs, bus, sources, factors, offsets)
        self.slave, self.n = slave, len(refs)
        self.call = f"{slave.PREFIX}Set{call}"
        self.function = _unchecked(slave, self.call)
        self.kind = kind
        self.source_kinds = source_kinds = sorted({k for k, _ in sources})
        self.buses = [bus.arrays[k] for k in source_kinds]
        self.source_index = np.array([i for _, i in sources], dtype=np.intp)
        self.factors, self.offsets = np.array(factors), np.array(offsets)
        self.identity = identity = (not (self.factors != 1.0).any()
                                    and not (self.offsets != 0.0).any())
        first = int(self.source_index[0])
        contiguous = (len(source_kinds) == 1 and
                      (self.source_index == np.arange(first, first + self.n)).all())
        self.masks = [np.array([k == sk for sk, _ in sources]) for k in source_kinds]
        dtype, ctype = _BUS_TYPE[kind]
        self.values = np.zeros(self.n, dtype)
        self.last = None             # the values last set, compared in initialization
        if identity and contiguous and source_kinds == [kind]:
            # the sources' slots are the value array: no copy at all
            self.direct = bus.arrays[kind][first:first + self.n]
            self.pointer = bus.pointer(kind, first)
        else:
            self.direct = None
            self.pointer = self.values.ctypes.data_as(POINTER(ctype))
        self.gather = None if self.direct is not None else self._gather_for(
            identity and source_kinds == [kind])
        self.args = (c_void_p(slave.component), (c_uint * len(refs))(*refs),
                     c_size_t(len(refs)), self.pointer) + _n_values(slave, len(refs))

    @classmethod
    def merged(cls, sets):
        """One set of all the inputs of ``sets`` (one component and kind), sorted by
        source slot so that contiguous sources are passed directly."""
        slave, kind, call, _, bus = sets[0].spec[:5]
        rows = sorted((s for op in sets for s in zip(*op.spec[3:4] + op.spec[5:])),
                      key=lambda row: row[1])
        refs, sources, factors, offsets = (list(column) for column in zip(*rows))
        return cls(slave, kind, call, refs, bus, sources, factors, offsets)

    def _gather_for(self, plain):
        values, index = self.values, self.source_index
        if plain:
            bus = self.buses[0]
            def gather():
                values[:] = bus[index]
            return gather

        if self.identity and self.kind not in ("Boolean", "Bool8"):
            def gather():           # sources of other (narrower) types, cast exactly
                for kind_bus, mask in zip(self.buses, self.masks):
                    values[mask] = kind_bus[index[mask]]
            return gather

        def gather():               # a transformation, or Booleans from numbers
            source = np.empty(self.n)
            for kind_bus, mask in zip(self.buses, self.masks):
                source[mask] = kind_bus[index[mask]]
            value = self.factors * source + self.offsets
            if self.kind in ("Real", "Float32"):
                values[:] = value
            elif self.kind in ("Boolean", "Bool8"):
                values[:] = value != 0.0
            else:
                values[:] = np.trunc(value)
        return gather

    def current(self):
        """The values this set would write now."""
        if self.direct is not None:
            return self.direct.copy()
        self.gather()
        return self.values.copy()

    def run(self, k):
        if self.gather is not None:
            self.gather()
        slave = self.slave
        status = self.function(*self.args)
        if status or slave.messages:
            slave.check(status, self.call)

    def c_op(self, keep):
        """This call for the compiled step loop (None: it cannot take it)."""
        fmi3 = self.slave.fmi_version == 3
        if self.kind == "Real" and self.source_kinds == ["Real"]:
            code = stepper.SET_REAL3 if fmi3 else stepper.SET_REAL
        elif self.kind == "Integer" and self.source_kinds == ["Integer"] and self.identity:
            code = stepper.SET_INT3 if fmi3 else stepper.SET_INT
        else:
            return None
        component, refs, n, pointer = self.args[:4]
        op = stepper.Op(kind=code, function=_address(self.function),
                        component=component, refs=refs, n=n,
                        values=ctypes.cast(pointer, c_void_p))
        if self.direct is None:
            op.gather = _c_longs(self.source_index, keep)
            if not self.identity:
                op.factor = _c_doubles(self.factors, keep)
                op.offset = _c_doubles(self.offsets, keep)
        return op

    def run_if_changed(self):
        """Set only if a value differs from the last set (initialization's test of
        having settled); True if it did."""
        now = self.current()
        if self.last is not None and np.array_equal(now, self.last):
            return False
        self.run(None)
        self.last = now
        return True


class _SetString(_Set):
    """fmi2SetString (fmi3SetString) of some of one component's String inputs from
    their sources' slots (no transformation: the loaders refuse one on a String)."""

    def __init__(self, slave, kind, call, refs, bus, sources, factors, offsets):
        self.spec = (slave, kind, call, refs, bus, sources, factors, offsets)
        self.slave, self.n, self.kind = slave, len(refs), "String"
        self.call = f"{slave.PREFIX}SetString"
        self.function = _unchecked(slave, self.call)
        self.strings = bus.arrays["String"]
        self.source_index = [i for _, i in sources]
        self.values = (ctypes.c_char_p * self.n)()
        self.last = None
        self.args = (c_void_p(slave.component), (c_uint * self.n)(*refs),
                     c_size_t(self.n), self.values) + _n_values(slave, self.n)

    def current(self):
        return [self.strings[i] for i in self.source_index]

    def run(self, k):
        for j, i in enumerate(self.source_index):
            self.values[j] = self.strings[i].encode("utf-8")
        slave = self.slave
        status = self.function(*self.args)
        if status or slave.messages:
            slave.check(status, self.call)

    def run_if_changed(self):
        now = self.current()
        if self.last is not None and now == self.last:
            return False
        self.run(None)
        self.last = now
        return True

    def c_op(self, keep):
        return None


class _GetBinary:
    """fmi3GetBinary of a block of Binary slots, copied as bytes into the bus's list
    (FMPy's getBinary; the Python loop only: Binary values are rare and short)."""

    def __init__(self, slave, refs, bus, offset):
        self.slave, self.refs, self.offset = slave, list(refs), offset
        self.values = bus.arrays["Binary"]

    def run(self, k):
        got = self.slave._call("fmi3GetBinary", self.slave._fmu.getBinary, self.refs)
        self.values[self.offset:self.offset + len(self.refs)] = [bytes(b) for b in got]

    def c_op(self, keep):
        return None


class _SetBinary(_SetString):
    """fmi3SetBinary of some of one component's Binary inputs from their sources'
    slots (FMPy's setBinary; no transformation: the loaders refuse one)."""

    def __init__(self, slave, kind, call, refs, bus, sources, factors, offsets):
        self.spec = (slave, kind, call, refs, bus, sources, factors, offsets)
        self.slave, self.n, self.kind = slave, len(refs), "Binary"
        self.refs = list(refs)
        self.strings = bus.arrays["Binary"]
        self.source_index = [i for _, i in sources]
        self.last = None

    def run(self, k):
        self.slave._call("fmi3SetBinary", self.slave._fmu.setBinary, self.refs,
                         self.current())


def _merge_adjacent_sets(ops):
    """The operations with each run of sets into one component and kind made one
    call (the plan may set a component's inputs in several blocks in a row)."""
    merged = []
    for op in ops:
        last = merged[-1] if merged else None
        if isinstance(op, _Set) and isinstance(last, list) and \
                last[0].slave is op.slave and last[0].kind == op.kind:
            last.append(op)
        else:
            merged.append([op] if isinstance(op, _Set) else op)
    return tuple((type(op[0]).merged(op) if len(op) > 1 else op[0])
                 if isinstance(op, list) else op for op in merged)


class _Step:
    """fmi2DoStep of one component from t_(k+1-m) over m base steps."""

    def __init__(self, slave, multiple, grid):
        self.slave, self.m, self.grid = slave, multiple, grid
        self.function = _unchecked(slave, "fmi2DoStep")
        self.function.argtypes = (c_void_p, c_double, c_double, c_int)
        self.component = c_void_p(slave.component)

    def run(self, k):
        slave, grid = self.slave, self.grid
        start = k + 1 - self.m
        t = grid.time(start)
        end = grid.time(k + 1)
        h = end - t                          # t_(k+m) - t_k, as hosts pass it
        slave.time = t
        status = self.function(self.component, t, h, 1)
        if status or slave.messages:
            slave.step_status(status, end)
        slave.time = t + h

    def c_op(self, keep):
        return stepper.Op(kind=stepper.STEP, function=_address(self.function),
                          component=self.component, multiple=self.m)


class _Step3(_Step):
    """fmi3DoStep of one FMI 3.0 component; its terminateSimulation flag is a
    request to end the run, its eventHandlingNeeded and earlyReturn an error."""

    def __init__(self, slave, multiple, grid):
        self.slave, self.m, self.grid = slave, multiple, grid
        self.function = slave.step_function()
        self.component = c_void_p(slave.component)
        self.out = slave.step_arguments()
        self.flagged = slave.flagged

    def run(self, k):
        slave, grid = self.slave, self.grid
        t = grid.time(k + 1 - self.m)
        end = grid.time(k + 1)
        h = end - t
        slave.time = t
        status = self.function(self.component, t, h, True, *self.out)
        if status or slave.messages or self.flagged():
            slave.step_status(status, end)
        slave.time = t + h

    def c_op(self, keep):
        return stepper.Op(kind=stepper.STEP3, function=_address(self.function),
                          component=self.component, multiple=self.m,
                          values=ctypes.addressof(self.slave.step_out))


#: the pseudo component whose "outputs" are the input tables' columns
TABLES = "[inputs]"


def table_values(table, variables, times):
    """{variable: (value at the start before an event there, [value at each of
    ``times`` after an event there])} of an InputTable, as FMPy's Input applies
    it: a continuous Real input interpolated linearly, every other input held, the
    table's values cast to the input's type first (Integer and Boolean truncated)."""
    from fmpy.simulation import Input
    signals = table.signals
    t = np.asarray(signals[signals.dtype.names[0]], dtype=np.float64)
    groups = {}
    for var in table.variables:
        v = variables[var]
        real = v.type in ("Real", "Float64")
        continuous = real and v.variability not in ("discrete", "tunable")
        groups.setdefault((continuous, real), []).append(var)
    out = {}
    for (continuous, real), names in groups.items():
        data = np.stack([np.asarray(signals[n], dtype=np.float64 if real else np.int32)
                         for n in names])
        def at(x, after_event):       # (FMPy gives a one-row table back as it is)
            return np.asarray(Input.interpolate(
                time=x, t=t, table=data, discrete=not continuous,
                after_event=after_event)[0]).reshape(len(names))
        before = at(times[0], False)
        after = np.array([at(x, True) for x in times])
        for j, n in enumerate(names):
            out[n] = (before[j], after[:, j])
    return out


class _Table:
    """The values of input-table columns of one bus at each grid point, loaded into
    their (contiguous) bus slots: at a point, the table's value at that time."""

    def __init__(self, bus, kind, offset, initial, values):
        self.kind, self.n = kind, len(initial)
        dtype = _BUS_TYPE[kind][0]
        self.slots = bus.arrays[kind][offset:offset + self.n]
        self.initial = np.array(initial).astype(dtype)
        self.values = np.ascontiguousarray(np.column_stack(values).astype(dtype)
                                           if kind not in ("Boolean", "Bool8") else
                                           (np.column_stack(values) != 0).astype(dtype))
        if kind in ("Boolean", "Bool8"):
            self.initial = (np.array(initial) != 0).astype(dtype)
        self.target = bus.pointer(kind, offset)

    def load_initial(self):
        self.slots[:] = self.initial

    def load(self, k):
        self.slots[:] = self.values[k]

    def run(self, k):                 # after base step k: the point k + 1
        self.slots[:] = self.values[k + 1]

    def c_op(self, keep):
        code = {"Real": stepper.LOAD_REAL, "Integer": stepper.LOAD_INT}.get(self.kind)
        if code is None:
            return None
        return stepper.Op(kind=code, n=self.n, values=ctypes.cast(self.target, c_void_p),
                          table=self.values.ctypes.data)

