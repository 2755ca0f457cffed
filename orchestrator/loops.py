"""Algebraic loops solved at an instant (``[experiment] algebraic_loops = "solve"``).

A loop (:func:`orchestrator.dependencies.algebraic_loops`) is cut at its tear
inputs: the exchange sets each of them from a slot of its own on the Real bus (the
pseudo component ``[loops]``) instead of from its connection's source. With x those
values and g(x) what the connections would set them to (factor * source + offset,
the source read after the walk of the exchange with x in place), the loop is solved
when the residual r(x) = g(x) - x is zero:

- Newton's method, x <- x - J^-1 r with J = dg/dx - I; dg/dx by forward propagation
  of fmi2GetDirectionalDerivative through the loop's ports where every component of
  the loop declares ``providesDirectionalDerivative``, else by forward finite
  differences (step sqrt(eps) max(1, |x_j|)); the step halved (up to 8 times) until
  the residual's norm decreases;
- where Newton fails (a singular J, no decrease, the iteration cap), damped
  fixed-point iteration x <- x + r / 2 from the best point Newton reached, then
  Newton again from where that got;
- converged when every |r_i| <= loop_tolerance max(1, |x_i|); at most
  loop_iterations of each. A loop that does not converge stops the run
  (:class:`~orchestrator.errors.MasterError`) naming its ports, the time and the
  residual; the rows so far are kept.

The last evaluation is at the solution: every FMU of the system then holds the
inputs of the solved instant and its outputs are read from them. What is refused,
by name: loops through Integer, Boolean or String ports (no derivative), any
component at a step multiple other than 1 (its inputs would be set between its
points), and ``feedthrough = false`` (which resolves no instant).
"""

import numpy as np

from .dependencies import AlgebraicLoopError
from .errors import MasterError

#: the pseudo component whose "outputs" are the tear inputs' values
LOOPS = "[loops]"
_REAL = ("Real", "Float64")


def refuse_unsolvable(system, loops, slaves):
    """Raise AlgebraicLoopError for a loop this solver does not take, naming why."""
    src, exp = system.source, system.experiment
    if not exp.feedthrough:
        raise AlgebraicLoopError(f"{src}: algebraic loop {loops[0].text}: "
                                 "algebraic_loops = \"solve\" needs feedthrough = true")
    for name, component in system.components.items():
        if component.step_multiple != 1:
            raise AlgebraicLoopError(
                f"{src}: algebraic loop {loops[0].text}: algebraic_loops = \"solve\" "
                f"needs every component at step_multiple 1; {name} has "
                f"{component.step_multiple}")
    for loop in loops:
        for comp, var in sorted(loop.ports):
            kind = slaves[comp].variables[var].type
            if kind not in _REAL:
                raise AlgebraicLoopError(
                    f"{src}: algebraic loop {loop.text}: {comp}.{var} is {kind}; only "
                    "loops of Real ports are solved (an Integer or Boolean loop has "
                    "no derivative)")


def provides_derivatives(slaves, loop):
    """Whether every component of ``loop`` is an FMI 2.0 FMU that declares
    fmi2GetDirectionalDerivative."""
    return all(slaves[c].fmi_version == 2 and getattr(
        slaves[c].model_description.coSimulation, "providesDirectionalDerivative", False)
        for c in {comp for comp, _ in loop.ports})


class LoopSolver:
    """Solves one loop; an operation of the schedule (after the exchange)."""

    def __init__(self, loop, bus, tears, walk, where, clock, tolerance, iterations,
                 propagate=None):
        """``tears``: [(tear slot, source slot, factor, offset)] on the Real bus, one
        per tear input; ``walk()`` runs the whole exchange (every get and set);
        ``clock(k)`` the time of the point after base step k (None: now);
        ``propagate(seeds)``, where given, dg/dx (one column per seed) from
        directional derivatives, the FMUs at the current x."""
        self.loop, self.bus, self.walk = loop, bus, walk
        self.tear_slots = np.array([t[0] for t in tears], dtype=np.intp)
        self.source_slots = np.array([t[1] for t in tears], dtype=np.intp)
        self.factors = np.array([t[2] for t in tears], dtype=np.float64)
        self.offsets = np.array([t[3] for t in tears], dtype=np.float64)
        self.where, self.clock = where, clock
        self.tolerance, self.iterations = tolerance, iterations
        self.propagate = propagate
        self.jacobian_kind = ("directional derivatives" if propagate is not None
                              else "finite differences")
        #: counts over the run: instants solved, residual evaluations, Newton
        #: iterations, fixed-point iterations
        self.stats = dict.fromkeys(("solves", "evaluations", "newton", "fixed_point"), 0)
        self.best = None        # (max |r|, x, r) of the smallest residual this instant

    def residual(self, x):
        """r(x) = g(x) - x, the FMUs left at x; the smallest finite one of this
        instant is kept (``best``)."""
        self.bus[self.tear_slots] = x
        self.walk()
        self.stats["evaluations"] += 1
        r = self.factors * self.bus[self.source_slots] + self.offsets - x
        norm = float(np.max(np.abs(r))) if len(r) else 0.0
        if np.isfinite(norm) and (self.best is None or norm < self.best[0]):
            self.best = (norm, x.copy(), r.copy())
        return r

    def converged(self, r, x):
        return bool(np.all(np.abs(r) <= self.tolerance * np.maximum(1.0, np.abs(x))))

    def jacobian(self, x, r):
        """dr/dx at x (the FMUs at x, r = r(x)); finite differences leave the FMUs
        at a perturbed point (the next evaluation moves them on)."""
        n = len(x)
        if self.propagate is not None:
            dg = self.propagate(np.eye(n)) * self.factors[:, None]
            return dg - np.eye(n)
        J = np.empty((n, n))
        for j in range(n):
            h = np.sqrt(np.finfo(float).eps) * max(1.0, abs(x[j]))
            e = x.copy()
            e[j] += h
            J[:, j] = (self.residual(e) - r) / h
        return J

    def run(self, k):
        self.solve(k)

    def c_op(self, keep):           # the compiled loop does not take it
        return None

    def solve(self, k=None):
        self.stats["solves"] += 1
        self.best = None
        x = self.bus[self.tear_slots].copy()
        r = self.residual(x)
        x, r, done = self._newton(x, r)
        if not done:            # damped fixed point towards the root, then Newton again
            x, r, done = self._fixed_point(*self.best[1:] if self.best else (x, r))
            if not done and self.best is not None:
                x, r = self.best[1], self.residual(self.best[1])
                x, r, done = self._newton(x, r)
        if not done:
            smallest = "nan" if self.best is None else f"{self.best[0]:.3g}"
            raise MasterError(
                f"{self.where}: algebraic loop {self.loop.text} not solved at "
                f"t={self.clock(k):.9g} s: smallest residual {smallest} (Newton, "
                f"damped fixed point, Newton again, at most {self.iterations} "
                f"iterations each; loop_tolerance {self.tolerance:g})")

    def _newton(self, x, r):
        """(x, r, converged) after Newton from x; the FMUs at the x returned."""
        for _ in range(self.iterations):
            if self.converged(r, x):
                return x, r, True
            self.stats["newton"] += 1
            try:
                step = np.linalg.solve(self.jacobian(x, r), -r)
            except np.linalg.LinAlgError:
                break
            if not np.all(np.isfinite(step)):
                break
            norm, scale = np.linalg.norm(r), 1.0
            for _ in range(9):
                trial = x + scale * step
                r_trial = self.residual(trial)
                if np.linalg.norm(r_trial) < norm or self.converged(r_trial, trial):
                    break
                scale /= 2
            else:
                r = self.residual(x)        # no decrease: back at the best point
                break
            x, r = trial, r_trial
        return x, r, self.converged(r, x)

    def _fixed_point(self, x, r):
        """(x, r, converged) after damped fixed-point iteration from x."""
        for _ in range(self.iterations):
            if self.converged(r, x):
                return x, r, True
            self.stats["fixed_point"] += 1
            x = x + 0.5 * r
            r = self.residual(x)
            if not np.all(np.isfinite(r)):      # diverged: nothing more to learn
                break
        return x, r, self.converged(r, x)


def derivative_propagation(loop, plan, sources, slaves, tear_ports):
    """propagate(seeds) for :class:`LoopSolver`: d(source of each tear) / d(seeds),
    by walking the loop's ports in plan order. A set takes factor * d(its source);
    a get asks its FMU for fmi2GetDirectionalDerivative of the outputs with respect
    to the component's loop inputs. ``sources``: {(component, input): ((source
    component, output), factor)} of every input of the loop, torn or not;
    ``tear_ports``: the tears' (component, input) in solver order."""
    steps = []
    for kind, comp, variables in plan:
        mine = [v for v in variables if (comp, v) in loop.ports]
        if mine:
            steps.append((kind, comp, mine))
    inputs = {port for port in loop.ports if port in sources}
    outputs_read = [sources[t][0] for t in tear_ports]

    def propagate(seeds):
        columns = []
        for seed in np.asarray(seeds, dtype=np.float64).T:
            d = dict(zip(tear_ports, seed))
            for kind, comp, mine in steps:
                if kind == "set":
                    for v in mine:
                        if (comp, v) not in d:
                            src, factor = sources[(comp, v)]
                            d[(comp, v)] = factor * d.get(src, 0.0)
                    continue
                slave = slaves[comp]
                known = sorted(v for c, v in inputs if c == comp and d.get((c, v)))
                if not known:
                    d.update({(comp, v): 0.0 for v in mine})
                    continue
                values = slave._call(
                    "fmi2GetDirectionalDerivative", slave._fmu.getDirectionalDerivative,
                    [slave.variables[v].valueReference for v in mine],
                    [slave.variables[v].valueReference for v in known],
                    [d[(comp, v)] for v in known])
                d.update(zip(((comp, v) for v in mine), values))
            columns.append([d.get(src, 0.0) for src in outputs_read])
        return np.array(columns).T
    return propagate
