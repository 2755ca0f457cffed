"""Multirotor: a 6-DOF quadrotor with rotors (issue 20) as an FMI 2.0 CS FMU.

RotorPy's ``Multirotor`` in RotorPy's terms (astftsmc.multirotor): quaternion attitude,
rotor speeds with a first-order lag and their commands clipped to [min, max],
thrust and yaw moment as the vehicle's curve, parasitic and rotor drag, wind (world,
an input), and the matched disturbance d2 of the attitude plants added to the body
angular acceleration. Fixed-step RK4 at ``internal_step`` with the inputs held over
the communication step, the quaternion renormalised and the rotor speeds clipped
after it (RotorPy's ``Multirotor.step``): astftsmc.step_kernels.multirotor_step,
compiled or Python (parameter ``kernel``). Outputs are states: no direct feedthrough.

The String parameter ``vehicle`` loads a set of astftsmc.vehicles.VEHICLES; every
constant is a parameter of its own too, and one the host sets overrides the set's
value (those it does not set take the set's: the start values written in the model
description are the default set's, "hummingbird").
"""

from math import isfinite
from operator import itemgetter

from astftsmc.fmu_support import DeclaredSlave
from astftsmc.multirotor import PARAMETERS, parameter_vector
from astftsmc.rigid_body import quaternion_from_euler
from astftsmc.step_kernels import PYTHON
from astftsmc.vehicles import THRUST_CURVES
from pythonfmu.default_experiment import DefaultExperiment

_AXES = ("x", "y", "z")

#: initial state: name -> (unit, description)
_STATE_DOCS = (
    [(f"{a}0", "m", f"initial position {a} (world)") for a in _AXES]
    + [(f"v{a}0", "m/s", f"initial velocity v{a} (world)") for a in _AXES]
    + [(f"{a}0", "rad", f"initial Z-Y-X Euler angle {a}") for a in ("phi", "theta", "psi")]
    + [(f"{a}0", "rad/s", f"initial body rate {a}") for a in ("p", "q", "r")]
    + [(f"rotor_speed0_{i}", "rad/s", f"initial speed of rotor {i}") for i in range(1, 5)])

#: outputs in multirotor_outputs order: name, unit, description
_OUTPUTS = (
    [(a, "m", f"position {a} (world, z up)") for a in _AXES]
    + [(f"v{a}", "m/s", f"velocity v{a} (world)") for a in _AXES]
    + [(a, "rad", f"Z-Y-X Euler angle {a} of the quaternion (continuous across +-pi)")
       for a in ("phi", "theta", "psi")]
    + [(f"d{a}", "rad/s", f"Euler angle rate d{a} of the body rates")
       for a in ("phi", "theta", "psi")]
    + [(a, "rad/s", f"body rate {a}") for a in ("p", "q", "r")]
    + [(f"q{a}", "1", f"attitude quaternion, component {a} (RotorPy's [i,j,k,w], "
                       "body to world)") for a in ("x", "y", "z", "w")]
    + [(f"rotor_speed_{i}", "rad/s", f"speed of rotor {i}") for i in range(1, 5)])

_INPUTS = (
    [(f"rotor_speed_cmd_{i}", "rad/s", f"speed command of rotor {i} (clipped to "
                                        "[rotor_speed_min, rotor_speed_max])")
     for i in range(1, 5)]
    + [(f"wind_{a}", "m/s", f"wind velocity {a} (world)") for a in _AXES]
    + [(f"d2_{a}", "rad/s2", f"matched disturbance added to the body angular "
                             f"acceleration about body {b}")
       for a, b in zip(("phi", "theta", "psi"), _AXES)])

#: the 10 inputs (commands, wind, d2) in one call, read once per step
_INPUT_VALUES = itemgetter(*(name for name, _, _ in _INPUTS))


class Multirotor(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("6-DOF multirotor in RotorPy's terms: quaternion attitude, rotor "
                   "lag and saturation, thrust curves, drag, wind, matched "
                   "disturbance; fixed-step RK4")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_vehicle(PARAMETERS)
        for name, unit, what in _STATE_DOCS:
            self.parameter(name, 0.0, what, unit)
        self.parameter("internal_step", 1e-4, "longest RK4 step inside a communication "
                       "step", "s")
        self.declare_kernel()
        for name, unit, what in _INPUTS:
            self.declare(name, "input", what, unit, start=0.0)
        for i, (name, unit, what) in enumerate(_OUTPUTS):
            self.declare(name, "output", what, unit, vector_index=i)
        self._params = None     # the flat parameter tuple, once initialization ends
        self._state = None      # astftsmc.multirotor's 17 states
        self._angles = None     # their unwrapped Euler angles
        self._outputs = None

    def _start(self):
        """(state, angles) of the initial state parameters."""
        w, x, y, z = quaternion_from_euler(self.phi0, self.theta0, self.psi0)
        state = (self.x0, self.y0, self.z0, self.vx0, self.vy0, self.vz0, x, y, z, w,
                 self.p0, self.q0, self.r0) \
            + tuple(getattr(self, f"rotor_speed0_{i}") for i in range(1, 5))
        return state, (self.phi0, self.theta0, self.psi0)

    def output_vector(self):
        """The 23 outputs (step_kernels.multirotor_outputs), once per state."""
        if self._state is None:
            return PYTHON.multirotor_outputs(*self._start())
        if self._outputs is None:
            self._outputs = self.kernels.multirotor_outputs(self._state, self._angles)
        return self._outputs

    def exit_initialization_mode(self):
        self.load_vehicle()
        problems = parameter_problems(self) + self.kernel_problems()
        if problems:
            self.refuse(problems)
        self._params = parameter_vector({n: getattr(self, n) for n in PARAMETERS})
        self._state, self._angles = self._start()
        self._outputs = None
        self.choose_kernels()

    def do_step(self, current_time, step_size):
        v = _INPUT_VALUES(self.__dict__)
        self._state, self._angles = self.kernels.multirotor_step(
            self._state, self._angles, v[:4], v[4:7], v[7:], self._params, step_size,
            self.internal_step)
        self._outputs = None
        return True


_POSITIVE = ("mass", "Ixx", "Iyy", "Izz", "tau_m", "internal_step")
_NON_NEGATIVE = ("g", "c_Dx", "c_Dy", "c_Dz", "k_d", "k_z", "k_h", "k_flap",
                 "rotor_speed_min")


def parameter_problems(slave):
    """The reasons the effective parameters of ``slave`` are refused, one line each."""
    numbers = [n for n in PARAMETERS if n not in ("thrust_curve", "aero")] \
        + [n for n, _, _ in _STATE_DOCS] + ["internal_step"]
    problems = [f"{n}={getattr(slave, n)!r} must be finite" for n in numbers
                if not isfinite(getattr(slave, n))]
    if problems:
        return problems
    problems += [f"{n}={getattr(slave, n)!r} must be positive" for n in _POSITIVE
                 if not getattr(slave, n) > 0.0]
    problems += [f"{n}={getattr(slave, n)!r} must be non-negative" for n in _NON_NEGATIVE
                 if not getattr(slave, n) >= 0.0]
    low, high = slave.rotor_speed_min, slave.rotor_speed_max
    if not high >= low:
        problems.append(f"rotor_speed_max={high!r} must be at least rotor_speed_min="
                        f"{low!r}")
    for i in range(1, 5):
        d = getattr(slave, f"rotor_direction_{i}")
        if d not in (1.0, -1.0):
            problems.append(f"rotor_direction_{i}={d!r} must be 1 or -1")
        w = getattr(slave, f"rotor_speed0_{i}")
        if not low <= w <= high:
            problems.append(f"rotor_speed0_{i}={w!r} must be in [rotor_speed_min, "
                            f"rotor_speed_max] = [{low!r}, {high!r}]")
    if slave.thrust_curve not in THRUST_CURVES:
        problems.append(f"thrust_curve={slave.thrust_curve!r} must be "
                        + " or ".join(map(repr, THRUST_CURVES)))
    elif slave.thrust_curve == "quadratic" and not slave.k_eta > 0.0:
        problems.append(f"k_eta={slave.k_eta!r} must be positive (quadratic curve)")
    return problems
