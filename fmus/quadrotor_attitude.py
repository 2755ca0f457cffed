"""QuadrotorAttitude: the attitude plant of the paper (eqs. 1-5) as an FMI 2.0 CS FMU.

Integrates x1' = x2 + d1, x2' = f(x) + g(x) U + d2 between communication points with
fixed-step RK4 at ``internal_step`` (the step is split into equal substeps no longer
than it), inputs held over the step: astftsmc.step_kernels.plant_step, compiled or
Python (parameter ``kernel``). Outputs are states: they depend on no input within an
instant, so the plant breaks every algebraic loop it is part of.
"""

from math import cos

from astftsmc.fmu_support import (PLANT_STATES as STATES, DeclaredSlave,
                                  declare_plant_contract, plant_inputs)
from astftsmc.paper import CASE2
from astftsmc.step_kernels import PYTHON
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status


class QuadrotorAttitude(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Quadrotor attitude dynamics in Z-Y-X Euler angles with matched (d2) "
                   "and mismatched (d1) disturbances; paper eqs. 1-5, fixed-step RK4")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        declare_plant_contract(self, CASE2.J_plant, tuple(CASE2.x1_0) + tuple(CASE2.x2_0))
        self.parameter("cos_theta_min", 0.05, "the plant stops (gimbal lock) when "
                       "|cos(theta)| falls below this")
        self._state = None      # None until initialization ends: outputs follow *0
        self._outputs = None    # output_vector() of the state, once computed
        self._stopped = None    # the reason, once gimbal lock stopped the plant
        self._J = None

    def _x(self):
        if self._state is None:
            return tuple(getattr(self, f"{n}0") for n in STATES)
        return self._state

    def output_vector(self):
        """phi .. dpsi, p, q, r (step_kernels.plant_outputs), once per state."""
        if self._state is None:
            return PYTHON.plant_outputs(self._x())
        if self._outputs is None:
            self._outputs = self.kernels.plant_outputs(self._state)
        return self._outputs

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
        problems += self.kernel_problems()
        if problems:
            self.refuse(problems)
        self._state = self._x()
        self._outputs = None
        self._J = (self.Jxx, self.Jyy, self.Jzz)
        self.choose_kernels()

    def do_step(self, current_time, step_size):
        if self._stopped:
            self.log(self._stopped, Fmi2Status.error)
            return False
        u, d1, d2 = plant_inputs(self)
        x, lock = self.kernels.plant_step(self._state, u, d1, d2, self._J, current_time,
                                          step_size, self.internal_step,
                                          self.cos_theta_min)
        if lock:
            # Discard the step: the outputs stay those of current_time, the last
            # time the host was told of, and every later step is refused.
            self._stopped = self._gimbal_lock(*lock)
            self.log(self._stopped, Fmi2Status.error)
            return False
        self._state = x
        self._outputs = None
        return True
