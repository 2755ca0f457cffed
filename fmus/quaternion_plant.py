"""QuaternionAttitude: a second, independently formulated attitude plant (rigid body
with body rates and a unit quaternion, astftsmc.rigid_body), keeping the plant port
contract so it replaces QuadrotorAttitude with nothing else changed. RK4 at
``internal_step`` with inputs held, the quaternion renormalized after each step; its
outputs are converted to Z-Y-X Euler angles (continuous: unwrapped across +-pi) and
Euler-angle rates. No gimbal lock in the state; the rate outputs are singular at
|theta| = pi/2 like any Euler-angle output. The step is
astftsmc.step_kernels.quaternion_step, compiled or Python (parameter ``kernel``).
"""

from astftsmc.fmu_support import DeclaredSlave, declare_plant_contract, plant_inputs
from astftsmc.paper import CASE2
from astftsmc.rigid_body import _euler_map, quaternion_from_euler
from astftsmc.step_kernels import PYTHON
from pythonfmu.default_experiment import DefaultExperiment


class QuaternionAttitude(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Rigid-body attitude plant in body rates and a unit quaternion, "
                   "outputs as Z-Y-X Euler angles (an independent formulation)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        declare_plant_contract(self, CASE2.J_plant, tuple(CASE2.x1_0) + tuple(CASE2.x2_0))
        self._state = None        # (q0, q1, q2, q3, p, q, r)
        self._angles = None       # unwrapped Euler angles of the state
        self._outputs = None      # output_vector() of the state, once computed
        self._J = None

    def _state_or_start(self):
        if self._state is not None:
            return self._state
        x1 = (self.phi0, self.theta0, self.psi0)
        w = _euler_map(self.phi0, self.theta0, self.dphi0, self.dtheta0, self.dpsi0)
        return quaternion_from_euler(*x1) + w

    def output_vector(self):
        """phi .. dpsi, p, q, r (step_kernels.quaternion_outputs), once per state."""
        if self._state is None:
            return PYTHON.quaternion_outputs(self._state_or_start(),
                                             (self.phi0, self.theta0, self.psi0))
        if self._outputs is None:
            self._outputs = self.kernels.quaternion_outputs(self._state, self._angles)
        return self._outputs

    def exit_initialization_mode(self):
        problems = [f"{n}={getattr(self, n)!r} must be a positive inertia"
                    for n in ("Jxx", "Jyy", "Jzz") if not getattr(self, n) > 0.0]
        if not self.internal_step > 0.0:
            problems.append(f"internal_step={self.internal_step!r} must be positive")
        problems += self.kernel_problems()
        if problems:
            self.refuse(problems)
        self._state = self._state_or_start()
        self._angles = (self.phi0, self.theta0, self.psi0)
        self._outputs = None
        self._J = (self.Jxx, self.Jyy, self.Jzz)
        self.choose_kernels()

    def do_step(self, current_time, step_size):
        u, d1, d2 = plant_inputs(self)
        self._state, self._angles = self.kernels.quaternion_step(
            self._state, self._angles, u, d1, d2, self._J, step_size, self.internal_step)
        self._outputs = None
        return True
