"""Monolithic reference simulation of the whole closed loop.

Plant (eqs. 1-5), observer (eq. 6) and controller (eqs. 7-11), driven by the analytic
reference and the disturbance signals, integrated as one ODE of 27 states with
fixed-step RK4. It calls exactly the functions the FMUs call, and it is the oracle the
FMUs and the co-simulation are tested against.

Time is an integer step count: t_k = t0 + k h, so the last point is the stop time.
"""

import numpy as np

from .control import AXES, STATE_NAMES, astftsmc_law, initial_state, super_twisting_gain
from .dynamics import body_rates, plant_rates
from .integrate import StepGrid, rk4_step
from .paper import ClosedLoopCase
from .signals import disturbance, harmonic

PLANT_STATES = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")

#: Recorded columns, named as the FMU ports so results compare column by column.
COLUMNS = (("time",) + PLANT_STATES + ("p", "q", "r")
           + tuple(f"{n}_{ax}" for n in ("u", "s", "K2", "d1_hat", "d2_hat", "d1",
                                         "d2") for ax in AXES)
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


def _row(t, x, u, s, ref, d1, d2, case):
    rho1, eps = case.gains.rho1, case.gains.eps
    K1 = (x[12], x[19], x[26])
    return ((t,) + tuple(x[0:6]) + body_rates(x[0], x[1], x[3], x[4], x[5])
            + tuple(u) + tuple(s)
            + tuple(super_twisting_gain(k, rho1, eps) for k in K1)
            + (x[7], x[14], x[21]) + (x[10], x[17], x[24])
            + tuple(d1) + tuple(d2) + tuple(ref) + tuple(x[6:27]))


def simulate(case: ClosedLoopCase, step=1e-4, output_interval=1e-3, stop_time=None,
             start_time=0.0):
    """Integrate the closed loop with RK4 and return a structured numpy array.

    Rows at start_time and every ``output_interval`` (a whole multiple of ``step``),
    columns :data:`COLUMNS`. Raises ValueError on a step that does not fit, and
    FloatingPointError naming the time if the state stops being finite.
    """
    stop = case.stop_time if stop_time is None else stop_time
    grid = StepGrid.of(start_time, stop, step)
    every = round(output_interval / step)
    if every < 1 or abs(every * step - output_interval) > 1e-9 * output_interval:
        raise ValueError(f"output_interval {output_interval!r} is not a whole multiple "
                         f"of step {step!r}")
    loop = ClosedLoop(case)
    rows = []
    h = step
    x = loop.x0
    for k in range(grid.n_steps + 1):
        t = grid.time(k)
        k1, u, s, ref, d1, d2 = loop.evaluate(t, x)
        if k % every == 0 or k == grid.n_steps:
            rows.append(_row(t, x, u, s, ref, d1, d2, case))
        if k == grid.n_steps:
            break
        if not all(v == v and abs(v) != float("inf") for v in x[0:6]):
            raise FloatingPointError(f"closed loop state not finite at t={t:g} s")
        x = rk4_step(loop.derivative, t, x, h, k1)
    return np.array(rows, dtype=[(name, np.float64) for name in COLUMNS])
