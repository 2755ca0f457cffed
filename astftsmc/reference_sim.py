"""Monolithic reference simulation of the whole closed loop.

Plant (eqs. 1-5), observer (eq. 6) and controller (eqs. 7-11), driven by the analytic
reference and the disturbance signals, integrated as one ODE of 27 states with
fixed-step RK4. It calls exactly the functions the FMUs call, and it is the oracle the
FMUs and the co-simulation are tested against.

Time is an integer step count: t_k = t0 + k h, so the last point is the stop time.

With a ``sample_time`` it is the sampled-data loop a co-simulation runs: the torque
is computed at each sampling instant and held until the next, while the controller
(observer and law) runs on continuously inside, on the exact plant state and
reference; ``observer_torque`` then chooses what channel 2 of the observer is told
(astftsmc.control.held_torque_rates). A co-simulation at communication step
``sample_time`` differs from this only by its input interpolation: its controller
sees the measurement and the reference, and its plant the disturbances, held (or
ramped) over each step.
"""

import numpy as np

from orchestrator.timegrid import StepGrid

from .control import (AXES, OBSERVER_TORQUES, STATE_NAMES, astftsmc_law,
                      held_torque_rates, initial_state, super_twisting_gain)
from .dynamics import body_rates, plant_rates
from .integrate import rk4_step
from .paper import ClosedLoopCase
from .signals import disturbance, harmonic

PLANT_STATES = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")

#: Recorded columns, named as the FMU ports so results compare column by column.
#: d2_hold: the held torque's acceleration error, mean over the last sampling period
#: (0 when continuous); d2_lumped = d2 + d2_hold, what d2_hat estimates.
COLUMNS = (("time",) + PLANT_STATES + ("p", "q", "r")
           + tuple(f"{n}_{ax}" for n in ("u", "s", "K2", "d1_hat", "d2_hat", "d1",
                                         "d2", "d2_hold", "d2_lumped") for ax in AXES)
           + tuple(f"{ax}_ref" for ax in AXES) + tuple(f"d{ax}_ref" for ax in AXES)
           + tuple(f"dd{ax}_ref" for ax in AXES)
           + STATE_NAMES)


def reference_signals(t, references):
    """(phi_ref, theta_ref, psi_ref, their first, then second derivatives)."""
    r0, r1, r2 = (harmonic(t, h) for h in references)
    return (r0[0], r1[0], r2[0], r0[1], r1[1], r2[1], r0[2], r1[2], r2[2])


def disturbance_signals(t, profiles):
    return tuple(disturbance(t, p) for p in profiles)


class ClosedLoop:
    """The closed loop of one case as an ODE x' = F(t, x) on 27 states."""

    def __init__(self, case: ClosedLoopCase):
        self.case = case
        self.x0 = tuple(case.x1_0) + tuple(case.x2_0) + initial_state(
            *case.x1_0, *case.x2_0, *case.K1_0)

    def evaluate(self, t, x):
        """(derivative, torques, sliding variables, ref, d1, d2) at (t, x)."""
        c = self.case
        ref = reference_signals(t, c.references)
        d1 = disturbance_signals(t, c.d1)
        d2 = disturbance_signals(t, c.d2)
        u, s, ctrl_rates = astftsmc_law(*x[0:6], ref, x[6:27], c.gains,
                                        *c.J_controller, c.observer_feedback)
        plant = plant_rates(*x[0:6], *u, *d1, *d2, *c.J_plant)
        return plant + ctrl_rates, u, s, ref, d1, d2

    def derivative(self, t, x):
        return self.evaluate(t, x)[0]

    def held_derivative(self, t, x, u_held, applied):
        """The derivative of the 27 states and of the d2_hold quadrature (30 values)
        with the torque ``u_held`` held: the plant driven by it, the controller by
        astftsmc.control.held_torque_rates."""
        c = self.case
        ref = reference_signals(t, c.references)
        d1 = disturbance_signals(t, c.d1)
        d2 = disturbance_signals(t, c.d2)
        ctrl = held_torque_rates(*x[0:6], ref, x[6:27], c.gains, *c.J_controller,
                                 c.observer_feedback, applied, u_held)
        return plant_rates(*x[0:6], *u_held, *d1, *d2, *c.J_plant) + ctrl


def _row(t, x, u, s, ref, d1, d2, case, d2_hold=(0.0, 0.0, 0.0)):
    rho1, eps = case.gains.rho1, case.gains.eps
    K1 = (x[12], x[19], x[26])
    return ((t,) + tuple(x[0:6]) + body_rates(x[0], x[1], x[3], x[4], x[5])
            + tuple(u) + tuple(s)
            + tuple(super_twisting_gain(k, rho1, eps) for k in K1)
            + (x[7], x[14], x[21]) + (x[10], x[17], x[24])
            + tuple(d1) + tuple(d2) + tuple(d2_hold)
            + tuple(a + b for a, b in zip(d2, d2_hold))
            + tuple(ref) + tuple(x[6:27]))


def _whole_multiple(interval, step, name):
    every = round(interval / step)
    if every < 1 or abs(every * step - interval) > 1e-9 * interval:
        raise ValueError(f"{name} {interval!r} is not a whole multiple of step {step!r}")
    return every


#: the loops below call ``progress(k, n)`` every this many steps (as the master does)
PROGRESS_EVERY = 100


def simulate(case: ClosedLoopCase, step=1e-4, output_interval=1e-3, stop_time=None,
             start_time=0.0, sample_time=None, observer_torque="commanded",
             progress=None):
    """Integrate the closed loop with RK4 and return a structured numpy array.

    Rows at start_time and every ``output_interval`` (a whole multiple of ``step``),
    columns :data:`COLUMNS`. ``sample_time`` (a whole multiple of ``step``): the
    sampled-data loop of the module docstring, torque held over each period, with
    ``observer_torque`` "commanded" or "applied"; its rows' u is the torque held, and
    d2_hold the mean over the last completed period, as a controller FMU outputs them.
    Raises ValueError on a step that does not fit, and FloatingPointError naming the
    time if the state stops being finite. ``progress(k, n)``, if given, is called
    every :data:`PROGRESS_EVERY` steps and at the last (k steps of n done).
    """
    stop = case.stop_time if stop_time is None else stop_time
    grid = StepGrid.of(start_time, stop, step)
    every = _whole_multiple(output_interval, step, "output_interval")
    if observer_torque not in OBSERVER_TORQUES:
        raise ValueError(f"observer_torque {observer_torque!r} must be one of "
                         f"{', '.join(OBSERVER_TORQUES)}")
    if sample_time is not None:
        per_sample = _whole_multiple(sample_time, step, "sample_time")
        return _simulate_sampled(case, grid, every, per_sample,
                                 observer_torque == OBSERVER_TORQUES[1], progress)
    loop = ClosedLoop(case)
    rows = []
    h = step
    x = loop.x0
    for k in range(grid.n_steps + 1):
        t = grid.time(k)
        k1, u, s, ref, d1, d2 = loop.evaluate(t, x)
        if k % every == 0 or k == grid.n_steps:
            rows.append(_row(t, x, u, s, ref, d1, d2, case))
        _report(progress, k, grid.n_steps)
        if k == grid.n_steps:
            break
        _check_finite(t, x)
        x = rk4_step(loop.derivative, t, x, h, k1)
    return np.array(rows, dtype=[(name, np.float64) for name in COLUMNS])


def _check_finite(t, x):
    if not all(v == v and abs(v) != float("inf") for v in x[0:6]):
        raise FloatingPointError(f"closed loop state not finite at t={t:g} s")


def _report(progress, k, n):
    if progress is not None and k and (k % PROGRESS_EVERY == 0 or k == n):
        progress(k, n)


def _simulate_sampled(case, grid, every, per_sample, applied, progress=None):
    """simulate() with the torque held over each ``per_sample`` steps: x carries the
    27 states and the d2_hold quadrature of the current period (restarted at each
    sampling instant, as controller_step restarts it)."""
    loop = ClosedLoop(case)
    rows = []
    h = grid.step
    x = loop.x0 + (0.0, 0.0, 0.0)
    u_held, d2_hold = None, (0.0, 0.0, 0.0)
    for k in range(grid.n_steps + 1):
        t = grid.time(k)
        if k % per_sample == 0:
            if k:
                d2_hold = tuple(v / grid.span(k - per_sample, per_sample)
                                for v in x[27:30])
            x = x[:27] + (0.0, 0.0, 0.0)
        _, u, s, ref, d1, d2 = loop.evaluate(t, x[:27])
        if k % per_sample == 0:
            u_held = u
        if k % every == 0 or k == grid.n_steps:
            rows.append(_row(t, x, u_held, s, ref, d1, d2, case, d2_hold))
        _report(progress, k, grid.n_steps)
        if k == grid.n_steps:
            break
        _check_finite(t, x)
        x = rk4_step(lambda t, x: loop.held_derivative(t, x, u_held, applied), t, x, h)
    return np.array(rows, dtype=[(name, np.float64) for name in COLUMNS])
