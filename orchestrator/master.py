"""The master algorithm: how time advances.

Fixed-step co-simulation of a :class:`~orchestrator.system.System` on FMPy's
FMU2Slave (through :class:`~orchestrator.slave.Slave`).

- Time is an integer count of base steps in integer nanoseconds: t_k = start + k H is
  the double nearest the true time, the last point is the stop time, nothing drifts;
  a step goes to the FMU as t_(k+1) - t_k, as FMPy and libcosim pass it.
- The exchange at a communication point walks the ports in dependency order: an
  input is set before any output that depends on it within the instant is read
  (declared ModelStructure/Outputs dependencies; none declared means all inputs),
  so direct feedthrough is consistent at that point. A cycle of such dependencies
  through the connections is a real algebraic loop and is refused, naming its ports;
  a loop through a state output is none. Initialization repeats the walk in
  initialization mode until no input changes.
- With ``feedthrough = false`` the exchange after a step reads every output, then sets
  every input (as libcosim and FMPy's SSP runner do): an output that depends on an
  input then reflects the previous point's input. Initialization always resolves.
- Jacobi steps every due component from the values of t_k; Gauss-Seidel steps them
  one after another in the order of the walk's first reads (or the user's), each
  seeing the outputs that components before it already produced for t_k+1. As it
  sets all of a component's inputs (but those of input tables) before its step, an
  input that no output reads within the instant is set there, with the others in
  one call, rather than at the exchange (``Master.defer_sets``): the values at each
  doStep are the same.
- A component with step multiple m steps every m base steps over m H, from t_k with
  k a multiple of m; its inputs are set only at its own communication points (held in
  between) and its outputs change only when it steps.
- Every FMI call is checked (:mod:`orchestrator.slave`): a warning is logged;
  discard, error and fatal stop the run with the component, the call, the time and
  the FMU's own messages, and the rows recorded so far are kept. An FMU that asks to
  terminate (discard with fmi2Terminated, no error logged; FMI 3.0's
  terminateSimulation) ends the run cleanly: if it completed its step
  (fmi2LastSuccessfulTime is the step's end) the other components finish that base
  step (no call into the FMU that asked, but reads), the exchange of the point is
  made and its row recorded; else the run ends at the last point. RunResult.terminated
  says who, at what time the FMU reached, and why.
- Values of every FMI 2.0 type move on typed buses (Real; Integer with Enumeration;
  Boolean; String, in Python), FMI 3.0's Float64, Int32, Boolean and String too; the
  C loop (csrc/stepper.c) moves Real and Integer values (FMI 2.0 and 3.0) and input
  tables, and a system with Boolean or String ports runs the Python loop
  (``Master.loop_used``).
- An input table (``System.inputs``) is a source with no read: its values at every
  grid point are computed once (FMPy's interpolation), loaded after each base step's
  steps and set with the exchange of its component's points.

- Nothing is looked up or allocated per step: every read output has a slot in a
  typed bus (one array per FMI type) that fmi2Get* writes into, sets gather from it
  (or pass it directly when the sources are contiguous), and each base step runs a
  list of prepared calls compiled once per pattern of due components, without the
  gets and sets that would move the very same values again.

Recording (:mod:`orchestrator.recording`) sees one row at the start, after
initialization and the exchange, and one per communication point, after the
exchange of that point: outputs are read after every input of that point is set
(with ``feedthrough = false``: every output, the recorded ones too, before any input
is set, as libcosim's observer sees them). With ``record_interval`` n only every
n-th point is recorded, and the last (the stop time, or the point reached by an FMU
that completed its step and asked to terminate; a run stopped by an error ends at
its last n-th point: the values of the points after it are gone). The rows fill a bounded buffer that goes to the
Master's ``sinks`` whenever it is full and at the end of the run, however it ended;
the compiled loop is never handed more steps than the buffer has room for rows.
"""

import ctypes
import math
import signal
import time as wallclock
import weakref
from ctypes import POINTER, c_double, c_int, c_size_t, c_uint, c_void_p, cast
from dataclasses import dataclass

import numpy as np

from . import model_exchange, pool, stepper
from .recording import OutputError, Recorder
from .scenario import fmi_value, recorded
from .slave import FMUError, claim_logger, model_description, slave as load_slave
from .system import Connection, System, component_kind
from .timegrid import StepGrid


class AlgebraicLoopError(ValueError):
    """Outputs that depend on themselves within one instant through the connections."""


class MasterError(RuntimeError):
    """A run the master itself had to stop (not an FMU's failure)."""


@dataclass
class RunResult:
    rows: object              # structured numpy array, "time" and "component.variable"
    error: Exception | None   # why the run stopped early, or None
    order: tuple              # the stepping and exchange order used
    wall_time: float
    terminated: str | None = None   # an FMU asked to end the run early: who, when, why
    #: the rows recorded in all (``rows`` holds the first of them when the Master
    #: keeps only ``keep_bytes`` of rows; every one went to its sinks)
    n_rows: int | None = None


def _output_dependencies(md):
    """{output: set of inputs it depends on within the instant}."""
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    deps = {}
    for unknown in md.outputs:
        if unknown.dependencies is None:        # FMI: not declared = all inputs
            deps[unknown.variable.name] = set(inputs)
        else:
            deps[unknown.variable.name] = {d.name for d in unknown.dependencies
                                           if d.name in inputs}
    for v in md.modelVariables:
        if v.causality == "output" and v.name not in deps:
            deps[v.name] = set(inputs)
    return deps


def exchange_plan(system: System, descriptions: dict, outputs=None):
    """How to exchange values at an instant, and the Gauss-Seidel stepping order.

    Ports are ordered so that every input is set before the outputs that depend on it
    are read (declared dependencies; undeclared means all inputs), which works at
    port level: a loop between components through a state output is no loop. Returns
    (plan, order): plan is a list of ("set" | "get", component, [variables]), order the
    components by their first read. Raises AlgebraicLoopError naming a loop of ports.
    ``outputs`` ({component: [outputs to read]}) defaults to the connected ones. An
    input driven by an input table (``system.inputs``) is set with no read before it.
    """
    import heapq

    names = list(system.components)
    rank = {n: i for i, n in enumerate(names)}
    deps = {n: _output_dependencies(md) for n, md in descriptions.items()}
    if outputs is None:
        outputs = {n: [] for n in names}
        for c in system.connections:
            if c.source_variable not in outputs[c.source]:
                outputs[c.source].append(c.source_variable)
    targets = [(c.target, c.target_variable) for c in system.connections]
    targets += [(t.component, v) for t in system.inputs for v in t.variables]
    nodes = [("get", n, v) for n in names for v in outputs[n]]
    nodes += [("set", comp, var) for comp, var in targets]
    edges = {node: [] for node in nodes}
    indegree = dict.fromkeys(nodes, 0)
    for c in system.connections:
        src, dst = ("get", c.source, c.source_variable), ("set", c.target,
                                                          c.target_variable)
        edges[src].append(dst)
        indegree[dst] += 1
    for n in names:
        for out in outputs[n]:
            for comp, var in targets:
                if comp == n and var in deps[n].get(out, ()):
                    edges[("set", n, var)].append(("get", n, out))
                    indegree[("get", n, out)] += 1

    def key(node):
        kind, comp, _ = node
        return (rank[comp], kind == "get", nodes.index(node))

    ready = [key(n) + (n,) for n in nodes if indegree[n] == 0]
    heapq.heapify(ready)
    sequence = []
    while ready:
        node = heapq.heappop(ready)[-1]
        sequence.append(node)
        for nxt in edges[node]:
            indegree[nxt] -= 1
            if indegree[nxt] == 0:
                heapq.heappush(ready, key(nxt) + (nxt,))
    if len(sequence) < len(nodes):
        raise AlgebraicLoopError(f"{system.source}: algebraic loop: "
                                 + _describe_loop(system, deps))
    plan = []
    for kind, comp, var in sequence:
        if plan and plan[-1][0] == kind and plan[-1][1] == comp:
            plan[-1][2].append(var)
        else:
            plan.append((kind, comp, [var]))
    order = []
    for kind, comp, _ in plan:
        if kind == "get" and comp not in order:
            order.append(comp)
    order += [n for n in names if n not in order]      # components nobody reads
    return plan, tuple(order)


def exchange_order(system: System, descriptions: dict):
    """The Gauss-Seidel stepping order derived from dependencies and connections."""
    return exchange_plan(system, descriptions)[1]


def _describe_loop(system, deps):
    """One cycle of the port graph (output -> input by connection, input -> output by
    dependency), as text."""
    edges = {}
    for c in system.connections:
        edges.setdefault((c.source, c.source_variable), []).append(
            (c.target, c.target_variable))
    for comp, d in deps.items():
        for out, ins in d.items():
            for i in ins:
                edges.setdefault((comp, i), []).append((comp, out))
    state, stack = {}, []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in edges.get(node, ()):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        state[node] = 2
        stack.pop()
        return None

    for node in list(edges):
        if node not in state:
            loop = visit(node)
            if loop:
                return " -> ".join(f"{c}.{v}" for c, v in loop)
    return "no cycle of ports found"


# -- the values the master moves --------------------------------------------------

#: per FMI version, FMI type -> the typed bus its values live on (Enumeration is an
#: fmi2Integer; FMI 3.0's Boolean is a C bool, a bus of its own)
_BUS_OF = {2: {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
               "Boolean": "Boolean", "String": "String"},
           3: {"Float64": "Real", "Int32": "Integer", "Boolean": "Bool8",
               "String": "String"}}
_BUS_TYPE = {"Real": (np.float64, c_double), "Integer": (np.int32, c_int),
             "Boolean": (np.int32, c_int), "Bool8": (np.bool_, ctypes.c_bool)}
#: every bus; "String" is a Python list of str (only the Python loop moves strings)
BUSES = tuple(_BUS_TYPE) + ("String",)
#: the type of a recorded column of each bus (FMPy's: int32 for Integer and
#: Enumeration, bool for Boolean)
COLUMN_TYPE = {"Real": np.float64, "Integer": np.int32, "Boolean": np.bool_,
               "Bool8": np.bool_, "String": object}


class _Bus:
    """Every output the master reads, one typed array per FMI type. An FMU's
    fmi2Get* writes straight into its slots, inputs are gathered from them, and a
    recorded row is a copy of some of them: nothing is allocated per step (but for
    String values, a list of Python str)."""

    def __init__(self, sizes):
        self.arrays = {kind: np.zeros(max(n, 1), _BUS_TYPE[kind][0])
                       for kind, n in sizes.items() if kind != "String"}
        self.arrays["String"] = [""] * sizes.get("String", 0)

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

        def gather():               # a transformation, or sources of other types
            source = np.empty(self.n)
            for kind_bus, mask in zip(self.buses, self.masks):
                source[mask] = kind_bus[index[mask]]
            value = self.factors * source + self.offsets
            if self.kind == "Real":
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


class _StepME(_Step):
    """do_step of a model-exchange component (orchestrator.model_exchange), whose
    integration runs in Python: a system with one runs the Python loop."""

    def __init__(self, slave, multiple, grid):
        self.slave, self.m, self.grid = slave, multiple, grid

    def run(self, k):
        t = self.grid.time(k + 1 - self.m)
        self.slave.do_step(t, self.grid.time(k + 1) - t)

    def c_op(self, keep):
        return None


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


def _step_class(slave):
    """The step operation of a component, by its kind and FMI version."""
    if isinstance(slave, model_exchange.ModelExchange):
        return _StepME
    return _Step3 if slave.fmi_version == 3 else _Step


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


_running = weakref.WeakSet()         # the Masters in a run, for stop_on_signals


class stop_on_signals:
    """Within ``with stop_on_signals() as stop:``, SIGINT and SIGTERM ask every
    running Master to stop at its next communication point (its RunResult then has
    the rows so far and an error "interrupted by SIGTERM at t = ..."), instead of
    raising in the middle of an FMI call. ``stop.received`` is the first signal's
    number (None if none came) and ``stop.exit_status`` 128 + it, as shells report
    it. Later signals, while the result is written, are only counted: the file is
    finished first. Only the main thread can install signal handlers."""

    def __init__(self, signals=(signal.SIGINT, signal.SIGTERM)):
        self.signals, self.received, self.previous = signals, None, {}

    @property
    def exit_status(self):
        return None if self.received is None else 128 + self.received

    def _handle(self, number, frame):
        if self.received is None:
            self.received = number
        for master in list(_running):
            master.stop_requested = f"interrupted by {signal.Signals(number).name}"

    def __enter__(self):
        for number in self.signals:
            self.previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc):
        for number, handler in self.previous.items():
            signal.signal(number, handler)
        return False


class Master:
    """Runs one System. A :class:`~orchestrator.recording.Recorder` passes the rows
    to ``sinks`` (e.g. a :class:`~orchestrator.recording.ResultFile`) a chunk at a
    time and keeps the first ``keep_bytes`` of them (None: every row) for
    ``RunResult.rows``; ``progress(k, n)`` is called every ``progress_every`` base
    steps and at the end.

    Each base step runs a precompiled list of operations (set, step, get), derived
    once per pattern of due components from the exchange plan by following which
    bus values and inputs a step makes stale: a get whose slots are all current and
    a set whose inputs already hold their sources' values are left out, because the
    FMU would return (or be given) the very same values. ``stop_requested`` may be
    set (to a reason) from outside, e.g. by a signal handler: the run then ends at
    the next communication point with the rows so far."""

    progress_every = 100

    #: Gauss-Seidel: an input no output reads within the instant is set in its
    #: component's set before its next step, not at the exchange (False: at once)
    defer_sets = True

    def __init__(self, system: System, progress=None, compiled_loop=True, sinks=(),
                 keep_bytes=None, reuse=True):
        self.system = system
        #: take instances from, and give them back to, orchestrator.pool (as
        #: ``pool.policy`` says); False: fresh instances, freed after the run
        self.reuse = reuse
        self.compiled_loop = compiled_loop   # False: the Python loop, the reference
        self.loop_used = None
        self.progress = progress
        self.sinks = tuple(sinks)            # where the rows go as the run goes
        self.keep_bytes = keep_bytes         # of them kept for RunResult.rows (None: all)
        self.slaves = {}
        self.recorder = None
        self.time = None
        self.stop_requested = None

    def run(self) -> RunResult:
        """Load, initialize and step to the stop time. An FMU failure (or Ctrl-C)
        ends the run early: RunResult.error says why, and the rows are kept."""
        started = wallclock.perf_counter()
        error = terminated = None
        order = ()
        clean = False           # whether the instances may serve another run
        _running.add(self)
        try:
            self._load()
            order = self.order = self._order()
            self._plan()
            self._initialize()
            self._loop()
            clean = self.stop_requested is None
        except FMUError as e:
            if e.terminate_request:
                detail = "; ".join(m for _, m in e.messages)
                reached = e.time if e.reached is None else e.reached
                terminated = (f"{e.component} asked to terminate at t={reached:.9g} s"
                              + (f": {detail}" if detail else ""))
            else:
                error = e
        except (MasterError, OutputError) as e:
            error = e
        except KeyboardInterrupt:
            at = "" if self.time is None else f" at t={self.time:.9g} s"
            error = MasterError(f"interrupted by the user{at}")
        finally:
            _running.discard(self)
            for slave in self.slaves.values():
                if not self.reuse:
                    slave.free()
                else:
                    pool.give(slave, clean)
        if self.recorder is None:
            return RunResult(None, error, order, wallclock.perf_counter() - started,
                             terminated, 0)
        try:            # the rows of the last chunk, however the run ended
            self.recorder.flush()
        except OutputError as e:
            error = error or e
        return RunResult(self.recorder.result(), error, order,
                         wallclock.perf_counter() - started, terminated,
                         self.recorder.count)

    # -- setup -------------------------------------------------------------------

    def _load(self):
        claim_logger()
        self.grid = StepGrid.of(self.system.experiment.start_time,
                                self.system.experiment.stop_time,
                                self.system.experiment.step)
        for name, comp in self.system.components.items():
            if component_kind(comp, model_description(comp.fmu)) == "me":
                self.slaves[name] = model_exchange.component(comp)   # never pooled
            else:
                self.slaves[name] = (load_slave(comp.fmu, name) if not self.reuse
                                     else pool.take(comp.fmu, name))

    def _order(self):
        descriptions = {n: s.model_description for n, s in self.slaves.items()}
        self.exchange, derived = exchange_plan(self.system, descriptions)
        self.dependencies = {n: _output_dependencies(md)
                             for n, md in descriptions.items()}
        return tuple(self.system.experiment.order or derived)

    def _kind(self, name, var):
        """(the bus of ``name.var``, its get/set function suffix)."""
        slave = self.slaves[name]
        v = slave.variables[var]
        bus = _BUS_OF[slave.fmi_version].get(v.type)
        if bus is None:
            known = ", ".join(_BUS_OF[slave.fmi_version])
            raise MasterError(f"{self.system.source}: {name}.{var} is a {v.type}; the "
                              f"master connects and records {known} variables of an "
                              f"FMI {slave.fmi_version}.0 FMU")
        return bus, slave.CALLS[v.type]

    def _plan(self):
        """Lay out the bus and resolve every port to value references once."""
        sys_ = self.system
        names = list(sys_.components)
        record = recorded(sys_, {n: s.model_description for n, s in self.slaves.items()})
        record_index = [tuple(item.split(".", 1)) for item in record]
        planned_gets = {n: [] for n in names}                 # blocks in plan order
        for kind, name, variables in self.exchange:
            if kind == "get":
                planned_gets[name].append(list(variables))
        read = {n: [v for block in planned_gets[n] for v in block] for n in names}
        table_connections = [Connection(TABLES, f"{t.component}.{v}", t.component, v)
                             for t in sys_.inputs for v in t.variables]
        connections = list(sys_.connections) + table_connections
        unplanned = {n: [] for n in names}
        for comp, var in record_index:
            if var not in read[comp] and var not in unplanned[comp]:
                unplanned[comp].append(var)

        # Slots: a component's blocks one after another, each kind on its own bus,
        # so that every block, and a component's whole range, is contiguous.
        sizes = dict.fromkeys(BUSES, 0)
        self.slot = {}                                  # (comp, var) -> (bus kind, i)
        self.calls = {}                                 # (comp, var) -> Get/Set suffix
        layout = {n: [] for n in names}                 # [(block vars), ...]
        for n in names:
            for block in planned_gets[n] + ([unplanned[n]] if unplanned[n] else []):
                layout[n].append(block)
                for var in block:
                    kind, call = self._kind(n, var)
                    self.slot[(n, var)] = (kind, sizes[kind])
                    self.calls[(n, var)] = call
                    sizes[kind] += 1
        table_slots = {}                                # kind -> [(connection)]
        for c in table_connections:
            kind, _ = self._kind(c.target, c.target_variable)
            self.slot[(TABLES, c.source_variable)] = (kind, sizes[kind])
            sizes[kind] += 1
            table_slots.setdefault(kind, []).append(c)
        self.bus = _Bus(sizes)
        self.table_ops = []
        if table_connections:
            times = [self.grid.time(k) for k in range(self.grid.n_steps + 1)]
            columns = {}
            for t in sys_.inputs:
                values = table_values(t, self.slaves[t.component].variables, times)
                for v, column in values.items():
                    columns[f"{t.component}.{v}"] = column
            for kind, conns in table_slots.items():
                self.table_ops.append(_Table(
                    self.bus, kind, self.slot[(TABLES, conns[0].source_variable)][1],
                    [columns[c.source_variable][0] for c in conns],
                    [columns[c.source_variable][1] for c in conns]))
        self.table_feeds = {(c.target, c.target_variable) for c in table_connections}
        self.slot_names = [key for key, (kind, _) in sorted(
            self.slot.items(), key=lambda item: item[1]) if kind == "Real"]

        def get_ops(name, variables):
            ops = []
            for kind in BUSES:
                mine = [v for v in variables if self.slot[(name, v)][0] == kind]
                if mine:
                    slave = self.slaves[name]
                    refs = [slave.variables[v].valueReference for v in mine]
                    offset = self.slot[(name, mine[0])][1]
                    op = (_GetString(slave, refs, self.bus, offset) if kind == "String"
                          else _Get(slave, kind, self.calls[(name, mine[0])], refs,
                                    self.bus, offset))
                    ops.append((frozenset((name, v) for v in mine), op))
            return ops

        def set_ops(name, conns):
            ops = []
            slave = self.slaves[name]
            for kind in BUSES:
                mine = sorted((c for c in conns
                               if self._kind(name, c.target_variable)[0] == kind),
                              key=lambda c: self.slot[(c.source, c.source_variable)])
                if mine:
                    cls = _SetString if kind == "String" else _Set
                    op = cls(slave, kind, self._kind(name, mine[0].target_variable)[1],
                             [slave.variables[c.target_variable].valueReference
                              for c in mine], self.bus,
                             [self.slot[(c.source, c.source_variable)] for c in mine],
                             [c.factor for c in mine], [c.offset for c in mine])
                    ops.append((frozenset((name, c.target_variable) for c in mine), op))
            return ops

        into = {n: [c for c in connections if c.target == n] for n in names}
        self.exchange_ops = []          # ("get" | "set", component, [(ports, op)])
        for kind, name, variables in self.exchange:
            if kind == "get":
                self.exchange_ops.append(("get", name, get_ops(name, variables)))
            else:
                self.exchange_ops.append(("set", name, set_ops(
                    name, [c for c in into[name] if c.target_variable in variables])))
        self.unplanned_ops = [("get", n, get_ops(n, unplanned[n]))
                              for n in names if unplanned[n]]
        # a component's whole range is contiguous: one get per kind reads it
        self.all_output_ops = {n: get_ops(n, [v for b in layout[n] for v in b])
                               for n in names}
        # (an input from a table is set with the exchange of its component's points,
        # never before a Gauss-Seidel step: it holds the value of its point)
        self.all_input_ops = {n: set_ops(n, [c for c in into[n] if c.source != TABLES])
                              for n in names}
        self.set_before_step = {port for blocks in self.all_input_ops.values()
                                for ports, _ in blocks for port in ports}
        self.step_ops = {n: _step_class(self.slaves[n])(
            self.slaves[n], c.step_multiple, self.grid)
            for n, c in sys_.components.items()}
        self.multiple = {n: c.step_multiple for n, c in sys_.components.items()}

        # which inputs a read refreshes, and which read outputs a set makes stale
        self.feeds = {}
        for c in connections:
            self.feeds.setdefault((c.source, c.source_variable), set()).add(
                (c.target, c.target_variable))
        self.affects = {}
        for n in names:
            readable = [v for b in layout[n] for v in b]
            for c in into[n]:
                self.affects[(n, c.target_variable)] = {
                    (n, out) for out in readable
                    if c.target_variable in self.dependencies[n].get(out, ())}
        self.reads_of = {n: {(n, v) for b in layout[n] for v in b} for n in names}

        self.record_slots = [self.slot[key] for key in record_index]
        self.recorder = Recorder(("time",) + tuple(record),
                                 types=[np.float64] + [COLUMN_TYPE[kind] for kind, _
                                                       in self.record_slots],
                                 sinks=self.sinks, keep_bytes=self.keep_bytes)
        self.recorder.bind(self.record_slots, self.bus.arrays)

    # -- the schedule of one base step ---------------------------------------------

    def _schedule(self, due, stale, unsynced):
        """(operations, stale, unsynced) of a base step in which the components in
        ``due`` step, from the symbolic state at its start: the bus slots that may
        no longer hold their output's value, and the inputs that may no longer hold
        their source's slot."""
        stale, unsynced, ops = set(stale), set(unsynced), []
        exp = self.system.experiment

        def get(blocks):
            for ports, op in blocks:
                if ports & stale:
                    ops.append(op)
                    stale.difference_update(ports)
                    for port in ports:
                        unsynced.update(self.feeds.get(port, ()))

        def set_(blocks, now=True):
            for ports, op in blocks:
                if ports & unsynced and (now or not ports <= self.set_before_step
                                         or any(self.affects[p] for p in ports)):
                    ops.append(op)
                    unsynced.difference_update(ports)
                    for port in ports:
                        stale.update(self.affects[port])

        def step(name):
            ops.append(self.step_ops[name])
            stale.update(self.reads_of[name])

        if exp.algorithm == "gauss-seidel":
            for name in self.order:
                if name in due:
                    set_(self.all_input_ops[name])
                    step(name)
                    get(self.all_output_ops[name])
        else:
            for name in self.system.components:
                if name in due:
                    step(name)
        if self.table_ops:              # the tables' values of the point reached
            ops.extend(self.table_ops)
            unsynced.update(self.table_feeds)
        if exp.feedthrough:
            # Gauss-Seidel sets a component's inputs (but those of tables) before it
            # steps: an input that no output reads within the instant (the plant's
            # torque) can wait for that set, and moves there in one call with the rest
            lazy = self.defer_sets and exp.algorithm == "gauss-seidel"
            for kind, name, blocks in self.exchange_ops:
                if kind == "get":
                    get(blocks)
                elif name in due:
                    set_(blocks, now=not lazy)
            for _, _, blocks in self.unplanned_ops:
                get(blocks)
        else:
            # every output first (the recorded ones too: what libcosim's observer
            # sees), then every input: no feedthrough
            for kind, name, blocks in self.exchange_ops:
                if kind == "get":
                    get(blocks)
            for _, _, blocks in self.unplanned_ops:
                get(blocks)
            for kind, name, blocks in self.exchange_ops:
                if kind == "set" and name in due:
                    set_(blocks)
        return _merge_adjacent_sets(ops), frozenset(stale), frozenset(unsynced)

    # -- initialization and steps -------------------------------------------------

    def _initialize(self):
        exp = self.system.experiment
        self.time = exp.start_time
        for name, slave in self.slaves.items():
            slave.setup(exp.start_time, exp.stop_time)
            values = self.system.components[name].values
            if values:
                slave.set({var: fmi_value(slave.variables[var], value)
                           for var, value in values.items()})
        for op in self.table_ops:
            op.load_initial()
        for slave in self.slaves.values():
            slave.enter_initialization()
        for _ in range(len(self.slaves) + 2):
            if not self._initial_exchange():
                break
        else:
            raise MasterError(f"{self.system.source}: initialization: the connected "
                              f"values did not settle in {len(self.slaves) + 2} exchanges")
        for slave in self.slaves.values():
            slave.exit_initialization()
        self._initial_exchange()
        self._refuse_non_finite()
        self.recorder.sample(self.time)
        self._table_events_at_start()

    def _table_events_at_start(self):
        """An input table with an event at the start time: the first row has the
        values before it (as FMPy's initialization applies them), the first step
        the values after it (as FMPy's first step does)."""
        if not self.table_ops:
            return
        for op in self.table_ops:
            op.load(0)
        changed = False
        for kind, _, blocks in self.exchange_ops:
            for ports, op in blocks:
                if kind == "set" and ports & self.table_feeds:
                    changed |= op.run_if_changed()
        if changed:                   # outputs fed through: read them all again
            for ops in self.all_output_ops.values():
                for _, op in ops:
                    op.run(None)

    def _refuse_non_finite(self):
        """Stop at the first output that is NaN or infinite, naming it and the time;
        the rows before it are kept."""
        array = self.bus.arrays["Real"]
        bad = np.flatnonzero(~np.isfinite(array))
        if len(bad):
            comp, var = self.slot_names[bad[0]]
            value = float(array[bad[0]])
            raise MasterError(f"{comp}.{var} = {value!r} at t={self.time:.9g} s: an "
                              "output that is not a finite number; the run stops there")

    def _initial_exchange(self):
        """Walk the whole plan, every component accepting: every output read, each
        input set once its source is read; True if an input changed."""
        changed = False
        for kind, _, blocks in self.exchange_ops + self.unplanned_ops:
            for _, op in blocks:
                if kind == "get":
                    op.run(None)
                else:
                    changed |= op.run_if_changed()
        return changed

    def _schedules(self):
        """(the first base step's schedule, advance): a schedule is [operations, key
        of the next, the next schedule once known]; advance(schedule) gives the next,
        compiling it the first time."""
        period = math.lcm(*self.multiple.values())
        due_at = [frozenset(n for n, m in self.multiple.items() if (r + 1) % m == 0)
                  for r in range(period)]
        schedules = {}          # (k mod period, state) -> [ops, key, next schedule]

        def schedule(residue, stale, unsynced):
            key = (residue, stale, unsynced)
            if key not in schedules:
                ops, *after = self._schedule(due_at[residue], stale, unsynced)
                schedules[key] = [ops, ((residue + 1) % period, *after), None]
            return schedules[key]

        def advance(entry):
            if entry[2] is None:
                entry[2] = schedule(*entry[1])
            return entry[2]

        # after initialization every slot and input is current
        return schedule(0, frozenset(), frozenset()), advance

    def _loop(self):
        first, advance = self._schedules()
        library = stepper.library() if self.compiled_loop else None
        chain = self._compiled_chain(first, advance) if library else None
        if chain is None:
            self.loop_used = "python"
            self._loop_python(first, advance)
        else:
            self.loop_used = "compiled"
            self._loop_compiled(library, *chain)

    def _loop_python(self, current, advance):
        """The readable reference of the step loop (csrc/stepper.c is its twin)."""
        grid = self.grid
        sample, progress, every = self.recorder.sample, self.progress, self.progress_every
        record_every, last = self.system.record_interval, grid.n_steps
        real = memoryview(self.bus.arrays["Real"])      # sum() of it: the fastest test
        for k in range(grid.n_steps):
            if self.stop_requested:
                raise MasterError(f"{self.stop_requested} at t={grid.time(k):.9g} s")
            ops = current[0]
            try:
                for op in ops:
                    op.run(k)
            except FMUError as e:
                if e.terminate_request and e.completed:
                    self._finish_terminated_step(k, ops[ops.index(op) + 1:], e)
                raise
            self.time = grid.time(k + 1)
            total = sum(real)
            if total - total != 0.0:            # a NaN or an inf somewhere (or overflow)
                self._refuse_non_finite()
            if (k + 1) % record_every == 0 or k + 1 == last:
                sample(self.time)
            if progress and ((k + 1) % every == 0 or k + 1 == grid.n_steps):
                progress(k + 1, grid.n_steps)
            current = advance(current)

    def _finish_terminated_step(self, k, rest, request):
        """Base step k after ``request``, a component's request to terminate once it
        completed its step: the rest of the step's calls run (none into a component
        that asked to terminate, which FMI allows only to be read), the row of the
        point is recorded, and the run ends with the request, at that point."""
        stopped = {request.component}
        for op in rest:
            if isinstance(op, (_Set, _Step)) and op.slave.name in stopped:
                continue
            try:
                op.run(k)
            except FMUError as e:
                if not (e.terminate_request and e.completed):
                    raise
                stopped.add(e.component)
        self.time = self.grid.time(k + 1)
        self._refuse_non_finite()
        self.recorder.sample(self.time)
        request.reached = self.time         # the point, as the grid counts it
        raise request

    # -- the compiled step loop -----------------------------------------------------

    def _compiled_chain(self, first, advance, limit=4096):
        """The schedules from ``first`` on, until they repeat, as the C loop's
        arrays: (entries, C schedules, what they point to); None if an operation is
        one the C loop does not take (Boolean or String ports, transformed or
        mixed-type Integer sets) or the schedules do not repeat within ``limit``."""
        if any(kind in ("Boolean", "Bool8", "String") for kind, _ in self.slot.values()):
            return None
        entries, index = [], {}
        entry = first
        while id(entry) not in index:
            if len(entries) == limit:
                return None
            index[id(entry)] = len(entries)
            entries.append(entry)
            entry = advance(entry)
        keep = []
        schedules = (stepper.Schedule * len(entries))()
        for i, e in enumerate(entries):
            ops = [op.c_op(keep) for op in e[0]]
            if any(op is None for op in ops):
                return None
            array = (stepper.Op * max(len(ops), 1))(*ops)
            keep.append(array)
            schedules[i].ops = array
            schedules[i].n_ops = len(ops)
            schedules[i].next = index[id(e[2])]
        return entries, schedules, keep

    def _loop_compiled(self, library, entries, schedules, keep):
        """The step loop in C, a chunk of ``progress_every`` steps per call; back in
        Python between chunks (signals, progress) and at any status but fmi2OK."""
        grid, rec = self.grid, self.recorder
        real, integer = self.bus.arrays["Real"], self.bus.arrays["Integer"]
        columns = {"Real": ([], []), "Integer": ([], [])}
        for column, (kind, i) in enumerate(self.record_slots, start=1):
            columns[kind][0].append(i)
            columns[kind][1].append(column)
        run = stepper.Run(
            start_ticks=grid.start_ticks, step_ticks=grid.step_ticks,
            real_bus=real.ctypes.data_as(POINTER(c_double)), n_real=len(real),
            int_bus=integer.ctypes.data_as(POINTER(c_int)),
            rows=rec.buffer.ctypes.data_as(POINTER(c_double)),
            n_columns=rec.buffer.shape[1],
            record_real=_c_longs(columns["Real"][0], keep),
            record_real_column=_c_longs(columns["Real"][1], keep),
            n_record_real=len(columns["Real"][0]),
            record_int=_c_longs(columns["Integer"][0], keep),
            record_int_column=_c_longs(columns["Integer"][1], keep),
            n_record_int=len(columns["Integer"][0]),
            record_every=self.system.record_interval, n_steps=grid.n_steps)
        current, k, op = c_int(0), ctypes.c_long(0), c_int(0)
        row = ctypes.c_long(rec.held)
        refs = [ctypes.byref(x) for x in (run, current, k, op, row)]
        n, every = grid.n_steps, self.progress_every
        while k.value < n:
            if self.stop_requested:
                raise MasterError(f"{self.stop_requested} at t={grid.time(k.value):.9g} s")
            status = library.stepper_run_steps(refs[0], schedules, refs[1], refs[2],
                                               self._chunk_end(k.value), refs[3], refs[4])
            self.time = grid.time(k.value)
            rec.added(row.value - rec.held)    # a full buffer goes to the sinks
            row.value = rec.held
            if status == stepper.NON_FINITE:      # C found one with isfinite()
                self.time = grid.time(k.value + 1)
                self._refuse_non_finite()
                raise MasterError(f"a non-finite output at t={self.time:.9g} s")
            if status:
                ops = entries[current.value][0]
                try:
                    self._compiled_status(status, ops[op.value], k.value)
                except FMUError as e:
                    if e.terminate_request and e.completed:
                        self._finish_terminated_step(k.value, ops[op.value + 1:], e)
                    raise
                op.value += 1          # a warning, logged: the call ran, go on
                continue
            for slave in self.slaves.values():
                slave.time = self.time
                if slave.messages:
                    slave.check(0, "an FMI call")
            if self.progress:
                self.progress(k.value, n)

    def _chunk_end(self, k):
        """Where the C loop's call from base step ``k`` ends: at the next progress
        point, or the last, or before it records more rows than the buffer has
        room for (the room-th next multiple of the recording interval)."""
        every, n = self.system.record_interval, self.grid.n_steps
        return min(n, (k // self.progress_every + 1) * self.progress_every,
                   (k // every + self.recorder.room) * every)

    def _compiled_status(self, status, op, k):
        """Report the FMI status the C loop stopped at, as the Python loop would:
        raises, or returns for a warning (logged)."""
        if isinstance(op, _Step):
            op.slave.time = self.grid.time(k + 1 - op.m)
            op.slave.step_status(max(status, 0), self.grid.time(k + 1))
        else:
            op.slave.check(status, op.call)
