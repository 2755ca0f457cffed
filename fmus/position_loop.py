"""PositionLoop: PD with feedforward on position, giving the collective thrust and
the attitude references (Z-Y-X) with their first and second derivatives, as an FMI
2.0 CS FMU (astftsmc.flatness; docs/vehicle.md, "Flatness").

The String parameter ``derivatives`` says where the references' derivatives come
from: "flatness" (default; from the trajectory's jerk and snap, exact along a motion
that follows the commanded acceleration) or "filter" (phi and theta through a
second-order command filter, filter_omega and filter_zeta, started at rest on the
command, integrated by RK4 with the command held over each step; what to use when
the trajectory gives no jerk and snap). psi_ref and its derivatives are the
trajectory's yaw, yaw rate and yaw acceleration in both. The thrust is |F| (the
norm, not RotorPy's projection on the measured body z: the loop takes no attitude).
The String parameter ``vehicle`` loads the mass of a set of astftsmc.vehicles.VEHICLES
(default "hummingbird"), and a mass the host sets overrides it (as the Multirotor's
constants: astftsmc.fmu_support.DeclaredSlave.declare_vehicle). The outputs and the
filter's step are one kernel call each, compiled or Python (parameter ``kernel``:
step_kernels.position_loop_*, csrc/flatness.c). Default gains:
RotorPy's SE3Control position gains (rotorpy/controllers/quadrotor_control.py).
"""

from math import isfinite
from operator import itemgetter

from astftsmc import flatness
from astftsmc.fmu_support import DeclaredSlave
from astftsmc.step_kernels import POSITION_FILTER, POSITION_FLATNESS, PYTHON
from astftsmc.trajectories import OUTPUTS as FLAT
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.variables import String

MODES = ("flatness", "filter")
STATE = ("x", "y", "z", "vx", "vy", "vz")
_POSITION = STATE + FLAT[:9]
#: the inputs each output reacts to within the instant, in the flatness mode (the
#: filter's are fewer: declared is the union, as the mode is a parameter)
_DEPENDS = {"thrust": _POSITION,
            "phi_ref": _POSITION + ("yaw_ref",),
            "dphi_ref": _POSITION + FLAT[9:12] + ("yaw_ref", "dyaw_ref"),
            "ddphi_ref": _POSITION + FLAT[9:15] + ("yaw_ref", "dyaw_ref", "ddyaw_ref"),
            "psi_ref": ("yaw_ref",), "dpsi_ref": ("dyaw_ref",),
            "ddpsi_ref": ("ddyaw_ref",)}
#: the 24 inputs in the kernels' order, in one call
_INPUT_VALUES = itemgetter(*(STATE + FLAT))
_UNITS = ("N", "rad", "rad", "rad", "rad/s", "rad/s", "rad/s", "rad/s2", "rad/s2",
          "rad/s2")


def _depends(name):
    return _DEPENDS.get(name, _DEPENDS.get(name.replace("theta", "phi")))


class PositionLoop(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Position loop: PD with feedforward, collective thrust and Z-Y-X "
                   "attitude references with derivatives from differential flatness "
                   "or a command filter")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_vehicle(("mass",))
        for axis, kp, kd in zip("xyz", (6.5, 6.5, 15.0), (4.0, 4.0, 9.0)):
            self.parameter(f"kp_{axis}", kp, f"position gain on {axis}", "1/s2")
            self.parameter(f"kd_{axis}", kd, f"velocity gain on {axis}", "1/s")
        self.parameter("derivatives", "flatness", 'where the references\' derivatives '
                       'come from: "flatness" (jerk and snap) or "filter" (command '
                       'filter)', kind=String)
        self.parameter("filter_omega", 20.0, "command filter's natural frequency",
                       "rad/s")
        self.parameter("filter_zeta", 1.0, "command filter's damping ratio", "1")
        self.parameter("internal_step", 1e-3, "longest RK4 step of the command filter "
                       "inside a communication step", "s")
        self.declare_kernel()
        units = dict(zip(STATE, ("m",) * 3 + ("m/s",) * 3))
        for name in STATE:
            self.declare(name, "input", f"measured {name} (world)", units[name],
                         start=0.0, invalidates=True)
        for i, name in enumerate(FLAT):
            unit = ("m", "m/s", "m/s2", "m/s3", "m/s4")[i // 3] if i < 15 else \
                ("rad", "rad/s", "rad/s2")[i - 15]
            self.declare(name, "input", f"trajectory's {name}", unit, start=0.0,
                         invalidates=True)
        for i, name in enumerate(flatness.OUTPUTS):
            self.declare(name, "output", "collective thrust |F|" if i == 0 else
                         f"attitude reference {name}", _UNITS[i],
                         depends_on=_depends(name), vector_index=i)
        self._filter = None      # (phi, phi', theta, theta') in the filter mode
        self._params = None      # the kernels' flat parameters
        self._ready = False      # initialization ended
        self._outputs = None

    def _gains(self):
        mass = self.vehicle_constants()["mass"] if not self._ready else self.mass
        return (mass, tuple(getattr(self, f"kp_{a}") for a in "xyz"),
                tuple(getattr(self, f"kd_{a}") for a in "xyz"))

    def _parameters(self):
        """The kernels' flat parameters (step_kernels.position_loop_outputs); fixed
        once initialization ends."""
        if self._params is None or not self._ready:
            mass, kp, kd = self._gains()
            mode = POSITION_FILTER if self.derivatives == "filter" else POSITION_FLATNESS
            self._params = tuple(float(v) for v in (
                mass, *kp, *kd, mode, self.filter_omega, self.filter_zeta))
        return self._params

    def output_vector(self):
        """The ten outputs, one kernel call."""
        if self._outputs is None:
            params, inputs = self._parameters(), _INPUT_VALUES(self.__dict__)
            x = self._filter
            if x is None and params[7] == POSITION_FILTER:   # initialization
                x = PYTHON.position_loop_start(params, inputs)
            outputs = self.kernels.position_loop_outputs(params, inputs, x)
            if not self._ready:
                return outputs
            self._outputs = outputs
        return self._outputs

    def inputs_changed(self):
        self._outputs = None

    def exit_initialization_mode(self):
        self.load_vehicle()
        reasons = flatness.gain_problems(*self._gains())
        if self.derivatives not in MODES:
            reasons.append(f"derivatives={self.derivatives!r} must be " +
                           " or ".join(map(repr, MODES)))
        for name in ("filter_omega", "filter_zeta", "internal_step"):
            value = getattr(self, name)
            if not (isfinite(value) and value > 0):
                reasons.append(f"{name}={value!r} must be positive")
        reasons += self.kernel_problems()
        if reasons:
            self.refuse(reasons)
        self._ready = True
        self._params = None
        params = self._parameters()
        if params[7] == POSITION_FILTER:
            self._filter = PYTHON.position_loop_start(params, _INPUT_VALUES(self.__dict__))
        self._outputs = None
        self.choose_kernels()

    def do_step(self, current_time, step_size):
        if self._filter is not None:
            self._filter = self.kernels.position_loop_step(
                self._params, _INPUT_VALUES(self.__dict__), self._filter, current_time,
                step_size, self.internal_step)
            self._outputs = None
        return True
