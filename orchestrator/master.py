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
  seeing the outputs that components before it already produced for t_k+1.
- A component with step multiple m steps every m base steps over m H, from t_k with
  k a multiple of m; its inputs are set only at its own communication points (held in
  between) and its outputs change only when it steps.
- Every FMI call is checked (:mod:`orchestrator.slave`): a warning is logged;
  discard, error and fatal stop the run with the component, the call, the time and
  the FMU's own messages, and the rows recorded so far are kept. An FMU that asks to
  terminate (discard with fmi2Terminated, no error logged) ends the run cleanly at
  the last communication point: RunResult.terminated says who, when and why.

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


class MasterError(RuntimeError):
    """A run the master itself had to stop (not an FMU's failure)."""


@dataclass
class RunResult:
    rows: object              # structured numpy array, "time" and "component.variable"
    error: Exception | None   # why the run stopped early, or None
    order: tuple              # the stepping and exchange order used
    wall_time: float
    terminated: str | None = None   # an FMU asked to end the run early: who, when, why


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
    ``outputs`` ({component: [outputs to read]}) defaults to the connected ones.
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
    nodes = [("get", n, v) for n in names for v in outputs[n]]
    nodes += [("set", c.target, c.target_variable) for c in system.connections]
    edges = {node: [] for node in nodes}
    indegree = dict.fromkeys(nodes, 0)
    for c in system.connections:
        src, dst = ("get", c.source, c.source_variable), ("set", c.target,
                                                          c.target_variable)
        edges[src].append(dst)
        indegree[dst] += 1
    for n in names:
        for out in outputs[n]:
            for c in system.connections:
                if c.target == n and c.target_variable in deps[n].get(out, ()):
                    edges[("set", n, c.target_variable)].append(("get", n, out))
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


class Master:
    """Runs one System. A :class:`~orchestrator.recording.Recorder` keeps the rows;
    ``progress(k, n)`` is called after each base step."""

    def __init__(self, system: System, progress=None):
        self.system = system
        self.progress = progress
        self.slaves = {}
        self.recorder = None
        self.time = None
        self.initializing = False

    def run(self) -> RunResult:
        """Load, initialize and step to the stop time. An FMU failure (or Ctrl-C)
        ends the run early: RunResult.error says why, and the rows are kept."""
        started = wallclock.perf_counter()
        error = terminated = None
        order = ()
        try:
            self._load()
            order = self.order = self._order()
            self._plan()
            self._initialize()
            self._loop()
        except FMUError as e:
            if e.terminate_request:
                detail = "; ".join(m for _, m in e.messages)
                terminated = (f"{e.component} asked to terminate at t={e.time:.9g} s"
                              + (f": {detail}" if detail else ""))
            else:
                error = e
        except MasterError as e:
            error = e
        except KeyboardInterrupt:
            at = "" if self.time is None else f" at t={self.time:.9g} s"
            error = MasterError(f"interrupted by the user{at}")
        finally:
            for slave in self.slaves.values():
                slave.free()
        rows = self.recorder.result() if self.recorder else None
        return RunResult(rows, error, order, wallclock.perf_counter() - started,
                         terminated)

    # -- setup -------------------------------------------------------------------

    def _load(self):
        for name, comp in self.system.components.items():
            self.slaves[name] = Slave(comp.fmu, name)
        self.grid = StepGrid.of(self.system.experiment.start_time,
                                self.system.experiment.stop_time,
                                self.system.experiment.step)

    def _order(self):
        descriptions = {n: s.model_description for n, s in self.slaves.items()}
        self.exchange, derived = exchange_plan(self.system, descriptions)
        return tuple(self.system.experiment.order or derived)

    def _plan(self):
        """Resolve every port to value references once."""
        sys_ = self.system
        self.multiple = {n: c.step_multiple for n, c in sys_.components.items()}
        into = {n: [] for n in sys_.components}                # connections into n
        for c in sys_.connections:
            into[c.target].append(c)
        outputs = {n: [v.name for v in s.model_description.modelVariables
                       if v.causality == "output"] for n, s in self.slaves.items()}
        record = sys_.record or tuple(f"{n}.{v}" for n in sys_.components
                                      for v in outputs[n])
        self.recorder = Recorder(("time",) + tuple(record))
        self.record_index = [tuple(item.split(".", 1)) for item in record]
        read = {n: list(outputs[n]) for n in sys_.components}
        for comp, var in self.record_index:
            if var not in read[comp]:
                read[comp].append(var)

        def reader(name, variables):
            return name, variables, self.slaves[name].accessor(variables)[0]

        def writer(name, conns):
            return name, conns, self.slaves[name].accessor(
                [c.target_variable for c in conns])[1]

        self.steps = []            # the exchange plan with its accessors
        planned = {n: set() for n in sys_.components}
        for kind, name, variables in self.exchange:
            if kind == "set":
                self.steps.append(("set", writer(name, [c for c in into[name]
                                                        if c.target_variable in variables])))
            else:
                self.steps.append(("get", reader(name, variables)))
                planned[name].update(variables)
        self.unplanned = [reader(n, [v for v in read[n] if v not in planned[n]])
                          for n in sys_.components
                          if any(v not in planned[n] for v in read[n])]
        self.all_inputs = {n: writer(n, into[n]) for n in sys_.components if into[n]}
        self.all_outputs = {n: reader(n, read[n]) for n in sys_.components}
        self.values = {n: {} for n in sys_.components}         # outputs last read
        self.current = {}          # (component, input) -> the value last set

    # -- exchange ----------------------------------------------------------------

    def _set(self, block):
        """Set a block of inputs from the outputs last read; True if a value changed."""
        name, conns, write = block
        values = [c.factor * self.values[c.source][c.source_variable] + c.offset
                  for c in conns]
        if all(self.current.get((name, c.target_variable)) == v
               for c, v in zip(conns, values)):
            return False
        write(values)
        for c, v in zip(conns, values):
            self.current[(name, c.target_variable)] = v
        return True

    def _get(self, block):
        name, variables, read = block
        self.values[name].update(zip(variables, read()))

    def _exchange(self, accepting):
        """Walk the exchange plan: set the inputs of the components that accept
        inputs at this point, read each output once the inputs it depends on are set;
        then read what is recorded but not connected. True if an input changed."""
        changed = False
        if self.system.experiment.feedthrough or self.initializing:
            for kind, block in self.steps:
                if kind == "get":
                    self._get(block)
                elif block[0] in accepting:
                    changed |= self._set(block)
        else:               # every output first, then every input: no feedthrough
            for kind, block in self.steps:
                if kind == "get":
                    self._get(block)
            for kind, block in self.steps:
                if kind == "set" and block[0] in accepting:
                    changed |= self._set(block)
        for block in self.unplanned:
            self._get(block)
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
        self.initializing = True
        for _ in range(len(self.slaves) + 2):
            if not self._exchange(everyone):
                break
        else:
            raise MasterError(f"{self.system.source}: initialization: the connected "
                              f"values did not settle in {len(self.slaves) + 2} exchanges")
        for slave in self.slaves.values():
            slave.exit_initialization()
        self._exchange(everyone)
        self.initializing = False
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
                if gauss_seidel and name in self.all_inputs:
                    self._set(self.all_inputs[name])
                start = k + 1 - m
                self.time = grid.time(start)
                self.slaves[name].do_step(grid.time(start), grid.span(start, m))
                if gauss_seidel:
                    self._get(self.all_outputs[name])
            self.time = grid.time(k + 1)
            self._exchange({n for n, m in self.multiple.items() if (k + 1) % m == 0})
            self._record()
            if self.progress:
                self.progress(k + 1, grid.n_steps)
