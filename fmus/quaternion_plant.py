"""QuaternionAttitude: a second, independently formulated attitude plant (rigid body
with body rates and a unit quaternion, astftsmc.rigid_body), keeping the plant port
contract so it replaces QuadrotorAttitude with nothing else changed. RK4 at
``internal_step`` with inputs held, the quaternion renormalized after each step; its
outputs are converted to Z-Y-X Euler angles (continuous: unwrapped across +-pi) and
Euler-angle rates. No gimbal lock in the state; the rate outputs are singular at
|theta| = pi/2 like any Euler-angle output.
"""

from math import pi

from astftsmc.fmu_support import DeclaredSlave, declare_plant_contract, plant_inputs
from astftsmc.integrate import rk4_step, substeps
from astftsmc.paper import CASE2
from astftsmc.rigid_body import (_euler_map, euler_from_quaternion, euler_rates,
                                 normalized, quaternion_from_euler, rigid_body_rates)
from pythonfmu.default_experiment import DefaultExperiment


class QuaternionAttitude(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Rigid-body attitude plant in body rates and a unit quaternion, "
                   "outputs as Z-Y-X Euler angles (an independent formulation)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        declare_plant_contract(self, CASE2.J_plant, tuple(CASE2.x1_0) + tuple(CASE2.x2_0),
                               self._outputs, lambda: self._state_or_start()[4:])
        self._state = None        # (q0, q1, q2, q3, p, q, r)
        self._angles = None       # unwrapped Euler angles of the state

    def _state_or_start(self):
        if self._state is not None:
            return self._state
        x1 = (self.phi0, self.theta0, self.psi0)
        w = _euler_map(self.phi0, self.theta0, self.dphi0, self.dtheta0, self.dpsi0)
        return quaternion_from_euler(*x1) + w

    def _outputs(self):
        x = self._state_or_start()
        angles = self._angles or (self.phi0, self.theta0, self.psi0)
        return angles + euler_rates(angles[0], angles[1], *x[4:])

    def _unwrapped(self, x, previous):
        out = []
        for a, prev in zip(euler_from_quaternion(*x[:4]), previous):
            a += 2.0 * pi * round((prev - a) / (2.0 * pi))
            out.append(a)
        return tuple(out)

    def exit_initialization_mode(self):
        problems = [f"{n}={getattr(self, n)!r} must be a positive inertia"
                    for n in ("Jxx", "Jyy", "Jzz") if not getattr(self, n) > 0.0]
        if not self.internal_step > 0.0:
            problems.append(f"internal_step={self.internal_step!r} must be positive")
        if problems:
            self.refuse(problems)
        self._state = self._state_or_start()
        self._angles = (self.phi0, self.theta0, self.psi0)

    def do_step(self, current_time, step_size):
        n = substeps(step_size, self.internal_step)
        h = step_size / n
        u, d1, d2 = plant_inputs(self)
        J = (self.Jxx, self.Jyy, self.Jzz)

        def rates(t, x):
            return rigid_body_rates(*x, *u, d1, d2, *J)

        x = self._state
        for _ in range(n):
            x = rk4_step(rates, 0.0, x, h)
            x = normalized(*x[:4]) + x[4:]
        self._state = x
        self._angles = self._unwrapped(x, self._angles)
        return True
