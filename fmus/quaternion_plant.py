"""QuaternionAttitude: a second, independently formulated attitude plant (rigid body
with body rates and a unit quaternion, astftsmc.rigid_body), keeping the plant port
contract so it replaces QuadrotorAttitude with nothing else changed. RK4 at
``internal_step`` with inputs held, the quaternion renormalized after each step; its
outputs are converted to Z-Y-X Euler angles (continuous: unwrapped across +-pi) and
Euler-angle rates. No gimbal lock in the state; the rate outputs are singular at
|theta| = pi/2 like any Euler-angle output.
"""

from math import pi

from astftsmc.fmu_support import DeclaredSlave
from astftsmc.integrate import rk4_step, substeps
from astftsmc.paper import CASE2
from astftsmc.rigid_body import (_euler_map, euler_from_quaternion, euler_rates,
                                 normalized, quaternion_from_euler, rigid_body_rates)
from pythonfmu.default_experiment import DefaultExperiment

AXES = ("phi", "theta", "psi")
STATES = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")


class QuaternionAttitude(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Rigid-body attitude plant in body rates and a unit quaternion, "
                   "outputs as Z-Y-X Euler angles (an independent formulation)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in zip(("Jxx", "Jyy", "Jzz"), CASE2.J_plant):
            self.parameter(name, value, f"principal moment of inertia {name}", "kg.m2")
        for name, value in zip(STATES, tuple(CASE2.x1_0) + tuple(CASE2.x2_0)):
            self.parameter(f"{name}0", value, f"start value of {name}",
                           "rad" if name in AXES else "rad/s")
        self.parameter("internal_step", 1e-4, "longest RK4 step inside a communication "
                       "step", "s")
        for ax in AXES:
            self.declare(f"u_{ax}", "input", f"control torque about the {ax} body axis",
                         "N.m", start=0.0)
        for ax in AXES:
            self.declare(f"d1_{ax}", "input", f"mismatched disturbance on {ax}'", "rad/s",
                         start=0.0)
        for ax in AXES:
            self.declare(f"d2_{ax}", "input", f"matched disturbance on d{ax}'", "rad/s2",
                         start=0.0)
        for i, name in enumerate(STATES):
            self.declare(name, "output", f"Euler angle {name}" if i < 3 else
                         f"Euler angle rate {name}", "rad" if i < 3 else "rad/s",
                         getter=lambda i=i: self._outputs()[i])
        for i, name in enumerate(("p", "q", "r")):
            self.declare(name, "output", f"body rate {name}", "rad/s",
                         getter=lambda i=i: self._state_or_start()[4 + i])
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
        u = (self.u_phi, self.u_theta, self.u_psi)
        d1 = (self.d1_phi, self.d1_theta, self.d1_psi)
        d2 = (self.d2_phi, self.d2_theta, self.d2_psi)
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
