"""QuadrotorAttitude: the attitude plant of the paper (eqs. 1-5) as an FMI 2.0 CS FMU.

Integrates x1' = x2 + d1, x2' = f(x) + g(x) U + d2 between communication points with
fixed-step RK4 at ``internal_step`` (the step is split into equal substeps no longer
than it), inputs held over the step. Outputs are states: they depend on no input
within an instant, so the plant breaks every algebraic loop it is part of.
"""

from math import cos

from astftsmc.dynamics import body_rates, plant_rates
from astftsmc.fmu_support import (PLANT_STATES as STATES, DeclaredSlave,
                                  declare_plant_contract, plant_inputs)
from astftsmc.integrate import rk4_step, substeps
from astftsmc.paper import CASE2
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status


class QuadrotorAttitude(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Quadrotor attitude dynamics in Z-Y-X Euler angles with matched (d2) "
                   "and mismatched (d1) disturbances; paper eqs. 1-5, fixed-step RK4")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        declare_plant_contract(self, CASE2.J_plant, tuple(CASE2.x1_0) + tuple(CASE2.x2_0),
                               self._x, self._body_rates)
        self.parameter("cos_theta_min", 0.05, "the plant stops (gimbal lock) when "
                       "|cos(theta)| falls below this")
        self._state = None      # None until initialization ends: outputs follow *0
        self._stopped = None    # the reason, once gimbal lock stopped the plant

    def _x(self):
        if self._state is None:
            return tuple(getattr(self, f"{n}0") for n in STATES)
        return self._state

    def _body_rates(self):
        phi, theta, _, dphi, dtheta, dpsi = self._x()
        return body_rates(phi, theta, dphi, dtheta, dpsi)

    def _gimbal_lock(self, t, theta):
        if abs(cos(theta)) < self.cos_theta_min:
            return (f"{self.instance_name}: gimbal lock at t={t:.9g} s: theta={theta:.9g} "
                    f"rad, |cos(theta)|={abs(cos(theta)):.6g} < cos_theta_min="
                    f"{self.cos_theta_min:.6g}; the Euler-angle model is singular there")
        return None

    def exit_initialization_mode(self):
        problems = [f"{n}={getattr(self, n)!r} must be a positive inertia"
                    for n in ("Jxx", "Jyy", "Jzz") if not getattr(self, n) > 0.0]
        if not self.internal_step > 0.0:
            problems.append(f"internal_step={self.internal_step!r} must be positive")
        if not 0.0 <= self.cos_theta_min < 1.0:
            problems.append(f"cos_theta_min={self.cos_theta_min!r} must be in [0, 1)")
        lock = self._gimbal_lock(0.0, self.theta0)
        if lock:
            problems.append(lock)
        if problems:
            self.refuse(problems)
        self._state = self._x()

    def do_step(self, current_time, step_size):
        if self._stopped:
            self.log(self._stopped, Fmi2Status.error)
            return False
        n = substeps(step_size, self.internal_step)
        h = step_size / n
        u, d1, d2 = plant_inputs(self)
        args = u + d1 + d2 + (self.Jxx, self.Jyy, self.Jzz)

        def rates(t, x):
            return plant_rates(*x, *args)

        x = self._state
        for k in range(n):
            x = rk4_step(rates, 0.0, x, h)
            lock = self._gimbal_lock(current_time + (k + 1) * h, x[1])
            if lock:
                # Discard the step: the outputs stay those of current_time, the last
                # time the host was told of, and every later step is refused.
                self._stopped = lock
                self.log(lock, Fmi2Status.error)
                return False
        self._state = x
        return True
