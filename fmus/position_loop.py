"""PositionLoop: PD with feedforward on position, giving the collective thrust and
the attitude references (Z-Y-X) with their first and second derivatives, as an FMI
2.0 CS FMU (astftsmc.flatness; docs/vehicle_gnc.md, "Flatness").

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
constants: astftsmc.fmu_support.DeclaredSlave.declare_vehicle). Default gains:
RotorPy's SE3Control position gains (rotorpy/controllers/quadrotor_control.py).
"""

from math import isfinite

from astftsmc import flatness
from astftsmc.fmu_support import DeclaredSlave
from astftsmc.integrate import rk4_step, substeps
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
        self._ready = False      # initialization ended
        self._outputs = None

    def _gains(self):
        mass = self.vehicle_constants()["mass"] if not self._ready else self.mass
        return (mass, tuple(getattr(self, f"kp_{a}") for a in "xyz"),
                tuple(getattr(self, f"kd_{a}") for a in "xyz"))

    def _inputs(self):
        get = self.__dict__.__getitem__
        return (tuple(map(get, STATE[:3])), tuple(map(get, STATE[3:])),
                tuple(map(get, FLAT[:15])), tuple(map(get, FLAT[15:])))

    def _commands(self):
        position, velocity, ref, yaw = self._inputs()
        return flatness.tilt_commands(*self._gains(), position, velocity, ref, yaw[0])

    def output_vector(self):
        if self._outputs is None:
            outputs = self._compute()
            if not self._ready:
                return outputs
            self._outputs = outputs
        return self._outputs

    def _compute(self):
        position, velocity, ref, yaw = self._inputs()
        if self.derivatives != "filter":
            return flatness.references(*self._gains(), position, velocity, ref, yaw)
        thrust, *commands = self._commands()
        x = self._filter or (commands[0], 0.0, commands[1], 0.0)
        rates = flatness.filter_rates(x, commands, self.filter_omega, self.filter_zeta)
        out = (thrust, x[0], x[2], yaw[0], x[1], x[3], yaw[1], rates[1], rates[3], yaw[2])
        return tuple(v if isfinite(v) else 0.0 for v in out)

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
        if reasons:
            self.refuse(reasons)
        if self.derivatives == "filter":
            _, phi, theta = self._commands()
            self._filter = (phi, 0.0, theta, 0.0)
        self._ready = True
        self._outputs = None

    def do_step(self, current_time, step_size):
        if self._filter is not None:
            _, *commands = self._commands()
            omega, zeta = self.filter_omega, self.filter_zeta
            rates = lambda t, x: flatness.filter_rates(x, commands, omega, zeta)  # noqa
            n = substeps(step_size, self.internal_step)
            x = self._filter
            for k in range(n):
                x = rk4_step(rates, current_time + k * step_size / n, x, step_size / n)
            self._filter = x
            self._outputs = None
        return True
