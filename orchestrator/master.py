"""The master algorithm: how time advances.

Fixed-step co-simulation of a :class:`~orchestrator.system.System` on FMPy's
FMU2Slave (through :class:`~orchestrator.slave.Slave`).

- Time is an integer count of base steps: t_k = start + k H, so the last point is the
  stop time exactly and nothing drifts.
- Jacobi steps every due component from the values of t_k; Gauss-Seidel steps them
  one after another, each seeing the outputs that components earlier in the order
  already produced for t_k+1. The order puts a component after every component that
  feeds an input its outputs depend on within the instant (declared
  ModelStructure/Outputs dependencies; none declared means all inputs); a cycle of
  such dependencies is a real algebraic loop and is refused, naming its ports.
- The exchange at a communication point walks the same order: set a component's
  inputs, then read its outputs, so direct feedthrough is consistent at that point.
  Initialization repeats this walk in initialization mode until no input changes.
- A component with step multiple m steps every m base steps over m H, from t_k with
  k a multiple of m; its inputs are set only at its own communication points (held in
  between) and its outputs change only when it steps.
- Every FMI call is checked (:mod:`orchestrator.slave`): a warning is logged;
  discard, error and fatal stop the run with the component, the call, the time and
  the FMU's own messages, and the rows recorded so far are kept.

Recording (:mod:`orchestrator.recording`) sees one row at the start, after
initialization and the exchange, and one per communication point, after the
exchange of that point: outputs are read after every input of that point is set.
"""

import time as wallclock
from dataclasses import dataclass

from astftsmc.integrate import StepGrid

from .recording import Recorder
from .slave import FMUError, Slave
from .system import System


class AlgebraicLoopError(ValueError):
    """Outputs that depend on themselves within one instant through the connections."""


@dataclass
class RunResult:
    rows: object              # structured numpy array, "time" and "component.variable"
    error: Exception | None   # why the run stopped early, or None
    order: tuple              # the stepping and exchange order used
    wall_time: float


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


def exchange_order(system: System, descriptions: dict):
    """Components in an order where every feedthrough input is set before its outputs
    are read; raises AlgebraicLoopError naming a loop of ports if there is none."""
    deps = {n: _output_dependencies(md) for n, md in descriptions.items()}
    feedthrough = {n: set().union(*d.values()) if d else set() for n, d in deps.items()}
    after = {n: set() for n in system.components}      # n must come after these
    for c in system.connections:
        if c.target_variable in feedthrough[c.target] and c.source != c.target:
            after[c.target].add(c.source)
    order, placed = [], set()
    names = list(system.components)
    while len(order) < len(names):
        ready = [n for n in names if n not in placed and after[n] <= placed]
        if not ready:
            raise AlgebraicLoopError(f"{system.source}: algebraic loop: "
                                     + _describe_loop(system, deps))
        order.append(ready[0])
        placed.add(ready[0])
    return tuple(order)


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
    return "the components depend on each other (no port-level cycle found)"


class Master:
    """Runs one System. A :class:`~orchestrator.recording.Recorder` keeps the rows;
    ``progress(k, n)`` is called after each base step."""

    def __init__(self, system: System, progress=None):
        self.system = system
        self.progress = progress
        self.slaves = {}
        self.recorder = None
        self.time = None

    def run(self) -> RunResult:
        """Load, initialize and step to the stop time. An FMU failure (or Ctrl-C)
        ends the run early: RunResult.error says why, and the rows are kept."""
        started = wallclock.perf_counter()
        error = None
        order = ()
        try:
            self._load()
            order = self.order = self._order()
            self._plan()
            self._initialize()
            self._loop()
        except FMUError as e:
            error = e
        except KeyboardInterrupt:
            error = FMUError("master", "run", self.time, -1,
                             [(0, "interrupted by the user")])
        finally:
            for slave in self.slaves.values():
                slave.free()
        rows = self.recorder.result() if self.recorder else None
        return RunResult(rows, error, order, wallclock.perf_counter() - started)

    # -- setup -------------------------------------------------------------------

    def _load(self):
        for name, comp in self.system.components.items():
            self.slaves[name] = Slave(comp.fmu, name)
        self.grid = StepGrid.of(self.system.experiment.start_time,
                                self.system.experiment.stop_time,
                                self.system.experiment.step)

    def _order(self):
        descriptions = {n: s.model_description for n, s in self.slaves.items()}
        derived = exchange_order(self.system, descriptions)
        return tuple(self.system.experiment.order or derived)

    def _plan(self):
        """Resolve every port to value references once."""
        sys_ = self.system
        self.multiple = {n: c.step_multiple for n, c in sys_.components.items()}
        self.inputs_of = {n: [] for n in sys_.components}     # connections into n
        for c in sys_.connections:
            self.inputs_of[c.target].append(c)
        outputs = {n: [v.name for v in s.model_description.modelVariables
                       if v.causality == "output"] for n, s in self.slaves.items()}
        record = sys_.record or tuple(f"{n}.{v}" for n in sys_.components
                                      for v in outputs[n])
        self.recorder = Recorder(("time",) + tuple(record))
        read = {n: list(outputs[n]) for n in sys_.components}
        for item in record:
            comp, _, var = item.partition(".")
            if var not in read[comp]:
                read[comp].append(var)
        self.read_names = read
        self.readers = {n: self.slaves[n].accessor(read[n])[0] for n in sys_.components}
        self.writers = {n: self.slaves[n].accessor(
            [c.target_variable for c in self.inputs_of[n]])[1]
            for n in sys_.components if self.inputs_of[n]}
        self.values = {n: {} for n in sys_.components}        # last read, per component
        self.last_set = {n: None for n in sys_.components}
        self.record_index = [(item.partition(".")[0], item.partition(".")[2])
                             for item in record]

    # -- exchange ----------------------------------------------------------------

    def _set_inputs(self, name):
        """Set ``name``'s connected inputs from the outputs last read; True if any
        value changed."""
        conns = self.inputs_of[name]
        if not conns:
            return False
        values = [c.factor * self.values[c.source][c.source_variable] + c.offset
                  for c in conns]
        if values == self.last_set[name]:
            return False
        self.writers[name](values)
        self.last_set[name] = values
        return True

    def _read_outputs(self, name):
        self.values[name] = dict(zip(self.read_names[name], self.readers[name]()))

    def _exchange(self, accepting):
        """Walk the order: inputs of accepting components, then outputs. True if an
        input changed."""
        changed = False
        for name in self.order:
            if name in accepting:
                changed |= self._set_inputs(name)
            self._read_outputs(name)
        return changed

    # -- initialization and steps -------------------------------------------------

    def _initialize(self):
        exp = self.system.experiment
        self.time = exp.start_time
        for name, slave in self.slaves.items():
            slave.setup(exp.start_time, exp.stop_time)
            if self.system.components[name].values:
                slave.set(self.system.components[name].values)
        for slave in self.slaves.values():
            slave.enter_initialization()
        everyone = set(self.slaves)
        for name in self.order:
            self._read_outputs(name)
        for _ in range(len(self.slaves) + 2):
            if not self._exchange(everyone):
                break
        else:
            raise FMUError("master", "initialization", exp.start_time, -1,
                           [(0, "connected values did not settle")])
        for slave in self.slaves.values():
            slave.exit_initialization()
        self._exchange(everyone)
        self._record()

    def _record(self):
        self.recorder.row([self.time] + [self.values[c][v] for c, v in self.record_index])

    def _loop(self):
        grid, exp = self.grid, self.system.experiment
        gauss_seidel = exp.algorithm == "gauss-seidel"
        sequence = self.order if gauss_seidel else tuple(self.system.components)
        for k in range(grid.n_steps):
            for name in sequence:
                m = self.multiple[name]
                if (k + 1) % m:
                    continue
                if gauss_seidel:
                    self._set_inputs(name)
                start = k + 1 - m
                self.time = grid.time(start)
                self.slaves[name].do_step(grid.time(start), m * grid.step)
                if gauss_seidel:
                    self._read_outputs(name)
            self.time = grid.time(k + 1)
            self._exchange({n for n, m in self.multiple.items() if (k + 1) % m == 0})
            self._record()
            if self.progress:
                self.progress(k + 1, grid.n_steps)
