"""The Master: loads, plans, initializes and runs a system with an algorithm.

Fixed-step co-simulation of a :class:`~orchestrator.system.System` on FMPy's
FMU2Slave (through :class:`~orchestrator.slave.Slave`).

- Time is an integer count of base steps in integer nanoseconds: t_k = start + k H is
  the double nearest the true time, the last point is the stop time, nothing drifts;
  a step goes to the FMU as t_(k+1) - t_k, as FMPy and libcosim pass it.
- The exchange at a communication point walks the ports in dependency order
  (:mod:`orchestrator.dependencies`): an input is set before any output that depends
  on it within the instant is read; a real algebraic loop is refused, naming its
  ports. Initialization repeats the walk in initialization mode until no input
  changes.
- With ``feedthrough = false`` the exchange after a step reads every output, then sets
  every input (as libcosim and FMPy's SSP runner do): an output that depends on an
  input then reflects the previous point's input. Initialization always resolves.
- The algorithm that advances time is a module of :mod:`orchestrator.algorithm`
  (:mod:`~orchestrator.algorithm.fixed_step`: Jacobi, Gauss-Seidel, step multiples,
  the compiled loop); the values move through the prepared calls of
  :mod:`orchestrator.exchange`.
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
  Boolean; String, in Python), and of every FMI 3.0 scalar type (Float64 on Real,
  Int32 on Integer, each other type on a bus of its own C type; String and Binary
  in Python lists; connection rules in :mod:`orchestrator.fmitypes`); the C loop
  (csrc/stepper.c) moves Real/Float64 and Integer/Int32 values and input tables, and
  a system with ports of any other type (Boolean, String, Float32, the 8-, 16- and
  64-bit and unsigned integers, Binary, FMI 3.0 Enumerations) runs the Python loop
  (``Master.loop_used``).
- An input table (``System.inputs``) is a source with no read: its values at every
  grid point are computed once (FMPy's interpolation), loaded after each base step's
  steps and set with the exchange of its component's points.
- Nothing is looked up or allocated per step (:mod:`orchestrator.exchange`).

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

import signal
import time as wallclock
import weakref
from dataclasses import dataclass

import numpy as np

from . import model_exchange, pool
from .algorithm.fixed_step import FixedStep
from .algorithm.real_time import RealTime
from .algorithm.step_control import StepControl
from .dependencies import (AlgebraicLoopError, _output_dependencies,  # noqa: F401
                           algebraic_loops, exchange_order, exchange_plan)
from .errors import MasterError
from .exchange import (BUSES, COLUMN_TYPE, TABLES, _BUS_OF, _Bus,  # noqa: F401
                       _Get, _GetBinary, _GetString, _Set, _SetBinary, _SetString,
                       _Step, _Step3, _Table,
                       _unchecked, table_values)
from .loops import (LOOPS, LoopSolver, derivative_propagation, provides_derivatives,
                    refuse_unsolvable)
from .recording import OutputError, Recorder
from .scenario import fmi_value, recorded
from .slave import FMUError, claim_logger, model_description, slave as load_slave
from .system import Connection, System, component_kind
from .timegrid import StepGrid

#: re-exported from here, where the tests and the front ends import them
__all__ = ["AlgebraicLoopError", "Master", "MasterError", "RunResult", "exchange_order",
           "exchange_plan", "stop_on_signals"]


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
    #: paced in real time: the pacer's report (overruns, worst, when), else None
    real_time: dict | None = None
    #: with step control: accepted and rejected steps, their sizes, else None
    step_control: dict | None = None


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


def _step_class(slave):
    """The step operation of a component, by its kind and FMI version."""
    if isinstance(slave, model_exchange.ModelExchange):
        return model_exchange.StepME
    return _Step3 if slave.fmi_version == 3 else _Step


class Master(FixedStep, StepControl):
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
                 keep_bytes=None, reuse=True, real_time=None):
        self.system = system
        #: a real-time factor: every point paced to the wall clock (None: as fast
        #: as it goes)
        self.real_time = real_time
        self.pacer = None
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
        self.loops, self.torn, self.loop_ops = [], frozenset(), []
        self.step_report = None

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
            if self.real_time is not None:
                self.pacer = RealTime(self.real_time, self.time)
            if self.system.experiment.step_control is not None:
                self._loop_controlled()
            else:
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
        paced = None if self.pacer is None else self.pacer.report()
        if self.recorder is None:
            return RunResult(None, error, order, wallclock.perf_counter() - started,
                             terminated, 0, paced, self.step_report)
        try:            # the rows of the last chunk, however the run ended
            self.recorder.flush()
        except OutputError as e:
            error = error or e
        return RunResult(self.recorder.result(), error, order,
                         wallclock.perf_counter() - started, terminated,
                         self.recorder.count, paced, self.step_report)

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
        try:
            self.exchange, derived = exchange_plan(self.system, descriptions)
        except AlgebraicLoopError:
            if self.system.experiment.algebraic_loops != "solve":
                raise
            # cut every loop at its tears: the plan sets them from the solver's slots
            self.loops = algebraic_loops(self.system, descriptions)
            refuse_unsolvable(self.system, self.loops, self.slaves)
            self.torn = frozenset(t for loop in self.loops for t in loop.tears)
            self.exchange, derived = exchange_plan(self.system, descriptions,
                                                   torn=self.torn)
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
        table_connections = [Connection(TABLES, f"{t.component}.{v}", t.component, v)
                             for t in sys_.inputs for v in t.variables]
        torn = [c for c in sys_.connections if (c.target, c.target_variable) in self.torn]
        loop_connections = [Connection(LOOPS, f"{c.target}.{c.target_variable}",
                                       c.target, c.target_variable) for c in torn]
        connections = ([c for c in sys_.connections if c not in torn]
                       + table_connections + loop_connections)
        layout, unplanned, table_slots = self._plan_slots(
            names, record_index, table_connections + loop_connections)
        self._plan_tables(table_connections, table_slots)
        into = {n: [c for c in connections if c.target == n] for n in names}
        self._plan_operations(names, into, layout, unplanned)
        self.loop_ops = self._loop_solvers(torn)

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

    def _plan_slots(self, names, record_index, pseudo_connections):
        """Lay out the bus: a component's blocks one after another, each kind on its
        own bus, so that every block, and a component's whole range, is contiguous;
        the input tables' columns after them, then the loop solver's tears.
        Returns (layout: {component: [block of variables]}, unplanned: {component:
        [recorded outputs the exchange does not read]}, table slots: {kind:
        [connection]})."""
        planned_gets = {n: [] for n in names}                 # blocks in plan order
        for kind, name, variables in self.exchange:
            if kind == "get":
                planned_gets[name].append(list(variables))
        read = {n: [v for block in planned_gets[n] for v in block] for n in names}
        unplanned = {n: [] for n in names}
        for comp, var in record_index:
            if var not in read[comp] and var not in unplanned[comp]:
                unplanned[comp].append(var)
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
        for c in pseudo_connections:
            kind, _ = self._kind(c.target, c.target_variable)
            self.slot[(c.source, c.source_variable)] = (kind, sizes[kind])
            sizes[kind] += 1
            if c.source == TABLES:
                table_slots.setdefault(kind, []).append(c)
        self.bus = _Bus(sizes)
        self.slot_names = [key for key, (kind, _) in sorted(
            self.slot.items(), key=lambda item: item[1]) if kind == "Real"]
        return layout, unplanned, table_slots

    def _plan_tables(self, table_connections, table_slots):
        """The input tables' values at every grid point, one _Table per bus."""
        self.table_ops = []
        if table_connections:
            times = [self.grid.time(k) for k in range(self.grid.n_steps + 1)]
            columns = {}
            for t in self.system.inputs:
                values = table_values(t, self.slaves[t.component].variables, times)
                for v, column in values.items():
                    columns[f"{t.component}.{v}"] = column
            for kind, conns in table_slots.items():
                self.table_ops.append(_Table(
                    self.bus, kind, self.slot[(TABLES, conns[0].source_variable)][1],
                    [columns[c.source_variable][0] for c in conns],
                    [columns[c.source_variable][1] for c in conns]))
        self.table_feeds = {(c.target, c.target_variable) for c in table_connections}

    def _get_ops(self, name, variables):
        """[(ports, get)] reading ``variables`` of ``name``: one get per bus."""
        ops = []
        for kind in BUSES:
            mine = [v for v in variables if self.slot[(name, v)][0] == kind]
            if mine:
                slave = self.slaves[name]
                refs = [slave.variables[v].valueReference for v in mine]
                offset = self.slot[(name, mine[0])][1]
                op = (_GetString(slave, refs, self.bus, offset) if kind == "String"
                      else _GetBinary(slave, refs, self.bus, offset) if kind == "Binary"
                      else _Get(slave, kind, self.calls[(name, mine[0])], refs,
                                self.bus, offset))
                ops.append((frozenset((name, v) for v in mine), op))
        return ops

    def _set_ops(self, name, conns):
        """[(ports, set)] setting the targets of ``conns`` in ``name``: one set per
        bus, sorted by source slot."""
        ops = []
        slave = self.slaves[name]
        for kind in BUSES:
            mine = sorted((c for c in conns
                           if self._kind(name, c.target_variable)[0] == kind),
                          key=lambda c: self.slot[(c.source, c.source_variable)])
            if mine:
                cls = {"String": _SetString, "Binary": _SetBinary}.get(kind, _Set)
                op = cls(slave, kind, self._kind(name, mine[0].target_variable)[1],
                         [slave.variables[c.target_variable].valueReference
                          for c in mine], self.bus,
                         [self.slot[(c.source, c.source_variable)] for c in mine],
                         [c.factor for c in mine], [c.offset for c in mine])
                ops.append((frozenset((name, c.target_variable) for c in mine), op))
        return ops

    def _plan_operations(self, names, into, layout, unplanned):
        """The prepared calls: the exchange's, every component's whole output range
        and inputs (for Gauss-Seidel), and its step."""
        sys_ = self.system
        self.exchange_ops = []          # ("get" | "set", component, [(ports, op)])
        for kind, name, variables in self.exchange:
            if kind == "get":
                self.exchange_ops.append(("get", name, self._get_ops(name, variables)))
            else:
                self.exchange_ops.append(("set", name, self._set_ops(
                    name, [c for c in into[name] if c.target_variable in variables])))
        self.unplanned_ops = [("get", n, self._get_ops(n, unplanned[n]))
                              for n in names if unplanned[n]]
        # a component's whole range is contiguous: one get per kind reads it
        self.all_output_ops = {n: self._get_ops(n, [v for b in layout[n] for v in b])
                               for n in names}
        # (an input from a table is set with the exchange of its component's points,
        # never before a Gauss-Seidel step: it holds the value of its point)
        self.all_input_ops = {n: self._set_ops(n, [c for c in into[n]
                                                   if c.source != TABLES])
                              for n in names}
        self.set_before_step = {port for blocks in self.all_input_ops.values()
                                for ports, _ in blocks for port in ports}
        self.step_ops = {n: _step_class(self.slaves[n])(
            self.slaves[n], c.step_multiple, self.grid)
            for n, c in sys_.components.items()}
        self.multiple = {n: c.step_multiple for n, c in sys_.components.items()}

    def _loop_solvers(self, torn):
        """A LoopSolver per algebraic loop, its tears' slots holding their inputs'
        given or start values (0 where none)."""
        if not self.loops:
            return []
        real, exp = self.bus.arrays["Real"], self.system.experiment
        sources = {(c.target, c.target_variable): ((c.source, c.source_variable),
                                                   c.factor)
                   for c in self.system.connections}
        by_target = {(c.target, c.target_variable): c for c in torn}
        solvers = []
        for loop in self.loops:
            tears = []
            for target in loop.tears:
                c = by_target[target]
                slot = self.slot[(LOOPS, f"{c.target}.{c.target_variable}")][1]
                start = self.slaves[c.target].variables[c.target_variable].start
                start = self.system.components[c.target].values.get(
                    c.target_variable, 0.0 if start is None else start)
                real[slot] = float(start)     # Newton's first guess
                tears.append((slot, self.slot[(c.source, c.source_variable)][1],
                              c.factor, c.offset))
            propagate = (derivative_propagation(loop, self.exchange, sources,
                                                self.slaves, list(loop.tears))
                         if provides_derivatives(self.slaves, loop) else None)
            solvers.append(LoopSolver(loop, real, tears, self._walk, self.system.source,
                                      self._clock, exp.loop_tolerance,
                                      exp.loop_iterations, propagate))
        return solvers

    def _walk(self):
        """The whole exchange, every get and set (a loop solver's evaluation)."""
        for _, _, blocks in self.exchange_ops + self.unplanned_ops:
            for _, op in blocks:
                op.run(None)

    def _clock(self, k):
        """The time of the point after base step k (None: the current time)."""
        return self.time if k is None else self.grid.time(k + 1)

    def _solve_loops(self):
        for solver in self.loop_ops:
            solver.solve()

    # -- initialization ----------------------------------------------------------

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
        self._solve_loops()
        for slave in self.slaves.values():
            slave.exit_initialization()
        self._initial_exchange()
        self._solve_loops()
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
            self._solve_loops()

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

