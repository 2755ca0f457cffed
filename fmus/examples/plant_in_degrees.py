"""PlantInDegrees: an example of a plant exported by another tool with other port
names and units (degrees, degrees per second, milli-newton-metres) and no
disturbance inputs. Its physics is our attitude model, so a scenario that maps its
ports with factors (scenarios/examples/plant_in_degrees.toml) must reproduce our
plant's run exactly: the example shows the mapping, and the test checks it.
"""

from math import pi

from astftsmc.dynamics import plant_rates
from astftsmc.fmu_support import DeclaredSlave
from astftsmc.integrate import rk4_step, substeps
from astftsmc.paper import CASE2

DEG = 180.0 / pi
AXES = (("roll", "phi"), ("pitch", "theta"), ("yaw", "psi"))


class PlantInDegrees(DeclaredSlave):
    author = "astftsmc-fmi examples"
    description = "Attitude plant with ports in degrees and mN.m (an example)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in zip(("Ixx", "Iyy", "Izz"), CASE2.J_plant):
            self.parameter(name, value, f"moment of inertia {name}", "kg.m2")
        for (ours, _), value in zip(AXES, CASE2.x1_0):
            self.parameter(f"{ours}_start_deg", value * DEG, f"initial {ours}", "deg")
        for i, (ours, _) in enumerate(AXES):
            self.declare(f"tau_{'xyz'[i]}_mNm", "input", f"torque about body {'xyz'[i]}",
                         "mN.m", start=0.0)
        for i, (ours, _) in enumerate(AXES):
            self.declare(f"{ours}_deg", "output", f"{ours} angle", "deg",
                         getter=lambda i=i: self._x()[i] * DEG)
        for i, (ours, _) in enumerate(AXES):
            self.declare(f"{ours}_rate_deg_s", "output", f"{ours} angle rate", "deg/s",
                         getter=lambda i=i: self._x()[3 + i] * DEG)
        self._state = None

    def _x(self):
        if self._state is None:
            return tuple(getattr(self, f"{a}_start_deg") / DEG for a, _ in AXES) \
                + (0.0, 0.0, 0.0)
        return self._state

    def exit_initialization_mode(self):
        self._state = self._x()

    def do_step(self, current_time, step_size):
        n = substeps(step_size, 1e-4)
        u = tuple(getattr(self, f"tau_{c}_mNm") / 1000.0 for c in "xyz")
        args = u + (0.0,) * 6 + (self.Ixx, self.Iyy, self.Izz)
        x = self._state
        for _ in range(n):
            x = rk4_step(lambda t, y: plant_rates(*y, *args), 0.0, x, step_size / n)
        self._state = x
        return True
