"""Each FMU's whole communication step, and its outputs, as one function.

These are the readable reference kernels: composed from the per-equation functions of
this package (:func:`~astftsmc.integrate.rk4_step`, :func:`~astftsmc.dynamics.plant_rates`,
:func:`~astftsmc.control.astftsmc_law`, ...) and lifted out of the FMUs' ``do_step``
and getters with exactly the floating-point operations, in the same order, that the
FMUs performed before, so an FMU running them gives its former results bit for bit.
``astftsmc/csrc/`` holds their C99 twin (:mod:`astftsmc.compiled` binds it), with
the same signatures at the Python level; :data:`PYTHON` and a loaded
:class:`astftsmc.compiled.CompiledKernels` are interchangeable.

Arguments are plain floats and tuples of floats; every kernel returns tuples.
Controller laws are named by a number (:data:`ASTFTSMC_LAW` ...) and take their
parameters as one flat tuple of floats (:func:`law_parameters`), the layout the C
kernels read.
"""

from functools import lru_cache
from math import cos, isfinite, pi

from . import flatness, trajectories
from .baselines import (ASTNTSMCGains, ASTSMCGains, PIDGains, astntsmc_law,
                        astsmc_law, pid_law)
from .control import OBSERVER_TORQUES, ASTFTSMCGains, astftsmc_law, held_torque_rates
from .dynamics import body_rates, plant_rates
from .integrate import rk4_step, substeps
from .mixer import Mixer
from .multirotor import P as MULTIROTOR, clipped, multirotor_outputs, multirotor_rates
from .rigid_body import euler_from_quaternion, euler_rates, normalized, rigid_body_rates
from .signals import DisturbanceProfile, SCHEDULE_POINTS, disturbance, harmonic

#: The values of the FMUs' ``kernel`` parameter.
KERNELS = ("compiled", "python")

#: Controller laws, numbered as the C kernels know them.
ASTFTSMC_LAW, ASTSMC_LAW, ASTNTSMC_LAW, PID_LAW = 0, 1, 2, 3
#: law -> (gains type, controller states). ASTFTSMC's 24: the 21 of
#: astftsmc.control.STATE_NAMES, integrated, then d2_hold per axis, not integrated:
#: the mean of the held torque's acceleration error over the last communication step
#: (set by :func:`controller_step`, 0 before the first).
LAWS = {ASTFTSMC_LAW: (ASTFTSMCGains, 24), ASTSMC_LAW: (ASTSMCGains, 6),
        ASTNTSMC_LAW: (ASTNTSMCGains, 6), PID_LAW: (PIDGains, 3)}

#: input_interpolation values (see :func:`input_ramp`)
HOLD, RAMP_FROM_PREVIOUS, EXTRAPOLATE = 0, 1, 2


#: Where ASTFTSMC's d2_hold starts in its kernel state.
D2_HOLD = 21


def law_parameters(law, gains, J, observer_feedback=True, observer_torque="commanded"):
    """The flat parameter tuple of a law: the gains in their NamedTuple's order, then
    Jxx, Jyy, Jzz, and for ASTFTSMC the observer feedback switch as 1.0 or 0.0 and
    ``observer_torque`` (astftsmc.control.OBSERVER_TORQUES) as 1.0 for "applied",
    else 0.0 (the FMU refuses other values when initialization ends)."""
    params = tuple(float(v) for v in gains) + tuple(float(v) for v in J)
    if law == ASTFTSMC_LAW:
        params += (1.0 if observer_feedback else 0.0,
                   1.0 if observer_torque == OBSERVER_TORQUES[1] else 0.0)
    return params


@lru_cache(maxsize=64)
def law_function(law, params):
    """(meas, ref, x) -> ((u), (s), state derivative) of a law with its parameters."""
    gains_type, _ = LAWS[law]
    n = len(gains_type._fields)
    g = gains_type(*params[:n])
    Jxx, Jyy, Jzz = params[n:n + 3]
    if law == ASTFTSMC_LAW:
        feedback = params[n + 3] != 0.0
        return lambda meas, ref, x: astftsmc_law(*meas, ref, x, g, Jxx, Jyy, Jzz,
                                                 feedback)
    law_of = {ASTSMC_LAW: astsmc_law, ASTNTSMC_LAW: astntsmc_law, PID_LAW: pid_law}[law]
    return lambda meas, ref, x: law_of(*meas, ref, x, g, Jxx, Jyy, Jzz)


# -- controllers (eqs. 6-11 and the baselines of spec section 4) ------------------------

def input_ramp(mode, t, step, t_last, last, current):
    """(inputs at the step's start, their slope) over [t, t + step], by the FMU
    parameter ``input_interpolation``: 0 held, 1 ramp from the previous communication
    point's inputs ``last`` to ``current``, 2 extrapolate from (t_last, last) through
    (t, current).

    Held inputs make a high-order sliding-mode observer chase a staircase: its
    fractional powers react to the jump at every communication point. A ramp keeps
    the measurement consistent with x1' = x2 + d1 to second order.
    """
    if mode == RAMP_FROM_PREVIOUS:
        return last, tuple((c - p) / step for p, c in zip(last, current))
    if mode == EXTRAPOLATE and t > t_last:
        return current, tuple((c - p) / (t - t_last) for p, c in zip(last, current))
    return current, (0.0,) * len(current)


@lru_cache(maxsize=64)
def held_torque_function(params):
    """(meas, ref, x, u_held) -> :func:`astftsmc.control.held_torque_rates` of the
    ASTFTSMC law with its parameters."""
    n = len(ASTFTSMCGains._fields)
    g = ASTFTSMCGains(*params[:n])
    Jxx, Jyy, Jzz = params[n:n + 3]
    feedback, applied = params[n + 3] != 0.0, params[n + 4] != 0.0
    return lambda meas, ref, x, u_held: held_torque_rates(
        *meas, ref, x, g, Jxx, Jyy, Jzz, feedback, applied, u_held)


def controller_step(law, params, x, last, current, mode, t, t_last, step,
                    internal_step, u_held=None):
    """The controller state after one communication step [t, t + step].

    ``x``: the law's state (ASTFTSMC: z10, z11, z12, z20, z21, w, K1 per axis, the
    observer of eq. 6 and the super-twisting and adaptive gains of eqs. 9-10);
    ``last``/``current``: the 15 inputs (phi .. dpsi, then the references with their
    derivatives) of the previous and of this communication point, ramped by
    :func:`input_ramp`; RK4 with :func:`~astftsmc.integrate.substeps` equal substeps
    no longer than ``internal_step``, every stage seeing the inputs of its own time.

    ASTFTSMC: ``u_held`` is the torque held over the step, the one the FMU last
    output (None: u(x, ``current``), the torque of this state and these inputs); its
    acceleration error d2_hold
    (:func:`astftsmc.control.held_torque_rates`) is integrated by the same RK4
    alongside the state and stored, divided by ``step``, as the step's mean.
    """
    n = substeps(step, internal_step)
    h = step / n
    start, slope = input_ramp(mode, t, step, t_last, last, current)
    held = not any(slope)
    if law == ASTFTSMC_LAW:
        if u_held is None:
            u_held = controller_outputs(law, params, x, current)[0]
        u_held = tuple(u_held)
        g = held_torque_function(params)

        def held_rates(tau, y):
            v = start if held else tuple(a + tau * b for a, b in zip(start, slope))
            return g(v[:6], v[6:], y, u_held)

        # the quadrature of d2_hold restarts at each step; RK4 treats the 24 values
        # element by element, so the 21 states are those of the law alone, bit for bit
        y = tuple(x[:D2_HOLD]) + (0.0, 0.0, 0.0)
        for k in range(n):
            y = rk4_step(held_rates, k * h, y, h)
        return y[:D2_HOLD] + tuple(v / step for v in y[D2_HOLD:])
    f = law_function(law, params)

    def rates(tau, x):
        v = start if held else tuple(a + tau * b for a, b in zip(start, slope))
        return f(v[:6], v[6:], x)[2]

    for k in range(n):
        x = rk4_step(rates, k * h, x, h)   # tau: time since the step's start
    return x


def controller_outputs(law, params, x, inputs):
    """((u_phi, u_theta, u_psi), (s_phi, s_theta, s_psi)) of the law (eq. 8 and the
    surface of eq. 7 for ASTFTSMC) at state ``x`` and the 15 ``inputs``; for the PID
    the second triple is its rate error."""
    u, s, _ = law_function(law, params)(inputs[:6], inputs[6:], x)
    return u, s


# -- plants --------------------------------------------------------------------------

def plant_step(x, u, d1, d2, J, t0, step, internal_step, cos_theta_min):
    """One communication step of the Euler-angle plant (eqs. 1-5): RK4 of
    x1' = x2 + d1, x2' = f + g U + d2 with u, d1, d2 held, in equal substeps no
    longer than ``internal_step``.

    Returns (new state, None), or, when |cos(theta)| falls below ``cos_theta_min``
    after a substep (gimbal lock, spec section 1), (``x`` unchanged, (t, theta)) with
    the time and the angle of that substep: the whole step is discarded.
    """
    n = substeps(step, internal_step)
    h = step / n
    args = tuple(u) + tuple(d1) + tuple(d2) + tuple(J)

    def rates(t, x):
        return plant_rates(*x, *args)

    y = x
    for k in range(n):
        y = rk4_step(rates, 0.0, y, h)
        if abs(cos(y[1])) < cos_theta_min:
            return x, (t0 + (k + 1) * h, y[1])
    return y, None


def plant_outputs(x):
    """(phi, theta, psi, dphi, dtheta, dpsi, p, q, r): the state and the body rates
    w = Psi(Theta) x2 (eq. 1)."""
    phi, theta, _, dphi, dtheta, dpsi = x
    return tuple(x) + body_rates(phi, theta, dphi, dtheta, dpsi)


def unwrapped_angles(x, previous):
    """Z-Y-X Euler angles of the quaternion x[:4], each moved by a multiple of 2 pi to
    the branch nearest its ``previous`` value (continuous across +-pi)."""
    out = []
    for a, prev in zip(euler_from_quaternion(*x[:4]), previous):
        a += 2.0 * pi * round((prev - a) / (2.0 * pi))
        out.append(a)
    return tuple(out)


def quaternion_step(x, angles, u, d1, d2, J, step, internal_step):
    """One communication step of the rigid-body plant (astftsmc.rigid_body): RK4 of
    the quaternion and body rates with inputs held, the quaternion renormalized after
    each substep. Returns (new state, its unwrapped Euler angles)."""
    n = substeps(step, internal_step)
    h = step / n
    u0, u1, u2 = u
    d1, d2 = tuple(d1), tuple(d2)
    Jxx, Jyy, Jzz = J

    def rates(t, x):
        return rigid_body_rates(*x, u0, u1, u2, d1, d2, Jxx, Jyy, Jzz)

    for _ in range(n):
        x = rk4_step(rates, 0.0, x, h)
        x = normalized(*x[:4]) + x[4:]
    return x, unwrapped_angles(x, angles)


def quaternion_outputs(x, angles):
    """The plant port contract's (phi .. psi, dphi .. dpsi, p, q, r) of the rigid-body
    state: the unwrapped angles, their rates (inverse kinematic map), the body rates."""
    return tuple(angles) + euler_rates(angles[0], angles[1], *x[4:]) + tuple(x[4:])


def multirotor_step(x, angles, cmd, wind, d2, params, step, internal_step):
    """One communication step of the multirotor (astftsmc.multirotor): the commands
    clipped to [rotor_speed_min, rotor_speed_max], then RK4 of
    :func:`~astftsmc.multirotor.multirotor_rates` with the inputs held, in equal
    substeps no longer than ``internal_step``; then, as RotorPy's ``Multirotor.step``
    does after its integration over a step, the quaternion renormalised and the rotor
    speeds clipped to their range. Returns (new state, its unwrapped Euler angles)."""
    low, high = params[MULTIROTOR["rotor_speed_min"]], params[MULTIROTOR["rotor_speed_max"]]
    cmd = tuple(clipped(c, low, high) for c in cmd)
    wind, d2 = tuple(wind), tuple(d2)
    n = substeps(step, internal_step)
    h = step / n

    def rates(t, s):
        return multirotor_rates(s, cmd, wind, d2, params)

    for _ in range(n):
        x = rk4_step(rates, 0.0, x, h)
    q = normalized(*x[6:10])
    x = tuple(x[:6]) + q + tuple(x[10:13]) + tuple(clipped(w, low, high) for w in x[13:])
    return x, unwrapped_angles((q[3], q[0], q[1], q[2]), angles)


# -- the vehicle's mixer ------------------------------------------------------------------

@lru_cache(maxsize=64)
def _mixer_of(table):
    return Mixer.from_table(table)


def mixer_outputs(table, command):
    """(rotor_speed_cmd_1..4, saturation) of the Mixer FMU: astftsmc.mixer.Mixer's
    allocation of ``command`` (thrust, u_phi, u_theta, u_psi) by the allocation
    ``table`` (:meth:`astftsmc.mixer.Mixer.table`)."""
    speeds, saturation, _ = _mixer_of(table).allocate(*command)
    return (*speeds, saturation)


# -- the vehicle's position loop ----------------------------------------------------------

#: PositionLoop ``derivatives`` modes, numbered as the C kernels know them
POSITION_FLATNESS, POSITION_FILTER = 0, 1
#: the loop's flat parameters: mass, kp_x..z, kd_x..z, mode, filter_omega, filter_zeta
POSITION_PARAMETERS = 10


def _position_split(params, inputs):
    """(mass, kp, kd), (position, velocity, the 15 flat references, yaw, yaw',
    yaw'') of the flat parameters and the 24 inputs (x .. vz, trajectories.OUTPUTS)."""
    return ((params[0], params[1:4], params[4:7]),
            (inputs[:3], inputs[3:6], inputs[6:21], inputs[21:24]))


def position_loop_start(params, inputs):
    """The command filter's start, at rest on the command: (phi, 0, theta, 0)."""
    gains, (position, velocity, ref, yaw) = _position_split(params, inputs)
    _, phi, theta = flatness.tilt_commands(*gains, position, velocity, ref, yaw[0])
    return (phi, 0.0, theta, 0.0)


def position_loop_outputs(params, inputs, x):
    """The PositionLoop's 10 outputs (flatness.OUTPUTS): the flatness references, or
    in the filter mode the filter's state ``x`` (phi, phi', theta, theta') with its
    accelerations, the trajectory's yaw in both; never NaN."""
    gains, (position, velocity, ref, yaw) = _position_split(params, inputs)
    if params[7] == POSITION_FLATNESS:
        return flatness.references(*gains, position, velocity, ref, yaw)
    thrust, *commands = flatness.tilt_commands(*gains, position, velocity, ref, yaw[0])
    rates = flatness.filter_rates(x, commands, params[8], params[9])
    out = (thrust, x[0], x[2], yaw[0], x[1], x[3], yaw[1], rates[1], rates[3], yaw[2])
    return tuple(v if isfinite(v) else 0.0 for v in out)


def position_loop_step(params, inputs, x, t, step, internal_step):
    """The command filter's state after [t, t + step], the command held: RK4 in
    :func:`~astftsmc.integrate.substeps` equal substeps."""
    gains, (position, velocity, ref, yaw) = _position_split(params, inputs)
    _, *commands = flatness.tilt_commands(*gains, position, velocity, ref, yaw[0])
    omega, zeta = params[8], params[9]

    def rates(tau, x):
        return flatness.filter_rates(x, commands, omega, zeta)
    n = substeps(step, internal_step)
    for k in range(n):
        x = rk4_step(rates, t + k * step / n, x, step / n)
    return x


# -- the vehicle's trajectory -------------------------------------------------------------

@lru_cache(maxsize=64)
def _trajectory_of(table):
    return trajectories.from_table(table)


def trajectory_outputs(table, t):
    """The Trajectory FMU's 18 outputs (trajectories.OUTPUTS) at t of the trajectory
    ``table`` (:func:`astftsmc.trajectories.table`)."""
    return tuple(_trajectory_of(table)(t))


# -- signals -----------------------------------------------------------------------------

def disturbance_outputs(t, profiles):
    """(d1_phi, d1_theta, d1_psi, d2_phi, d2_theta, d2_psi) at t, one
    :class:`~astftsmc.signals.DisturbanceProfile` each (at most SCHEDULE_POINTS
    breakpoints)."""
    return tuple(disturbance(t, p) for p in profiles)


def reference_outputs(t, harmonics):
    """(phi_ref, theta_ref, psi_ref, dphi_ref, ..., ddpsi_ref) at t of three
    :class:`~astftsmc.signals.Harmonic`, derivatives analytic."""
    values = [harmonic(t, h) for h in harmonics]
    return tuple(v[order] for order in range(3) for v in values)


class PythonKernels:
    """The kernels of this module as one object, interchangeable with a loaded
    :class:`astftsmc.compiled.CompiledKernels`."""
    name = "python"
    controller_step = staticmethod(controller_step)
    controller_outputs = staticmethod(controller_outputs)
    plant_step = staticmethod(plant_step)
    plant_outputs = staticmethod(plant_outputs)
    quaternion_step = staticmethod(quaternion_step)
    quaternion_outputs = staticmethod(quaternion_outputs)
    multirotor_step = staticmethod(multirotor_step)
    multirotor_outputs = staticmethod(multirotor_outputs)
    mixer_outputs = staticmethod(mixer_outputs)
    position_loop_start = staticmethod(position_loop_start)
    position_loop_outputs = staticmethod(position_loop_outputs)
    position_loop_step = staticmethod(position_loop_step)
    trajectory_outputs = staticmethod(trajectory_outputs)
    disturbance_outputs = staticmethod(disturbance_outputs)
    reference_outputs = staticmethod(reference_outputs)


PYTHON = PythonKernels()

__all__ = ["D2_HOLD", "KERNELS", "LAWS", "PYTHON", "DisturbanceProfile", "SCHEDULE_POINTS",
           "controller_outputs", "controller_step", "disturbance_outputs",
           "input_ramp", "law_parameters", "mixer_outputs", "multirotor_outputs",
           "multirotor_step", "position_loop_outputs", "position_loop_start",
           "position_loop_step", "trajectory_outputs",
           "plant_outputs", "plant_step",
           "quaternion_outputs", "quaternion_step", "reference_outputs",
           "unwrapped_angles"]


def self_check_calls(n=8, seed=1):
    """(kernel name, arguments) of a few deterministic calls of every kernel, from the
    paper's settings with pseudo-random states: what a build compares between the
    compiled kernels and these, so that a library that does not reproduce its Python
    reference (a changed equation on one side only) is never shipped."""
    import random
    from .paper import ASTSMC_ROBUSTNESS, CASE2, astntsmc_settings, pid_settings
    from .mixer import arguments as mixer_arguments
    from .multirotor import parameter_vector, vehicle_values
    from .vehicles import VEHICLES
    rnd = random.Random(seed)
    J = CASE2.J_controller
    multirotor_vehicles = [parameter_vector(vehicle_values(v)) for v in VEHICLES]
    mixers = [(Mixer(*mixer_arguments(vehicle_values(v))).table(),
               VEHICLES[v]["mass"] * 9.81) for v in VEHICLES]
    laws = ((ASTFTSMC_LAW, law_parameters(ASTFTSMC_LAW, CASE2.gains, J, True)),
            (ASTFTSMC_LAW, law_parameters(ASTFTSMC_LAW, CASE2.gains, J, True,
                                          "applied")),
            (ASTSMC_LAW, law_parameters(ASTSMC_LAW, ASTSMC_ROBUSTNESS[0], J)),
            (ASTNTSMC_LAW, law_parameters(ASTNTSMC_LAW, astntsmc_settings(CASE2)[0], J)),
            (PID_LAW, law_parameters(PID_LAW, pid_settings(CASE2), J)))

    def values(k, scale=0.5):
        return tuple(rnd.uniform(-scale, scale) for _ in range(k))

    T = trajectories
    paths = (T.table(T.HOVER, values(3), 0.3),
             T.table(T.STEP, values(3), values(3), 1.0, 0.2),
             T.table(T.CIRCLE, values(3), values(3), values(3), 0.1),
             T.table(T.LISSAJOUS, *values(9)),
             T.table(T.MINSNAP, T.MinSnap(T.parse_waypoints(
                 "0 0 0 0; 1 0 0.25 0.5; 1 1 0.5 1; 0 1 1 0; 0 2 1.25 -1"))))
    profiles = tuple(DisturbanceProfile(*values(4), step_time=0.5, step_height=0.1,
                                        schedule=((1.0, 0.2),), noise_std=0.01,
                                        noise_seed=i) for i in range(6))
    harmonics = tuple(_harmonic(*values(4)) for _ in range(3))
    calls = []
    for k in range(n):
        for law, params in laws:
            x = tuple(v + 2.0 for v in values(LAWS[law][1]))
            inputs = values(15)
            calls.append(("controller_step", (law, params, x, values(15), inputs, k % 3,
                                              0.01, 0.009, 1e-3, 1e-4,
                                              values(3) if k % 2 else None)))
            calls.append(("controller_outputs", (law, params, x, inputs)))
        x, u, d1, d2 = values(6), values(3), values(3), values(3)
        calls.append(("plant_step", (x, u, d1, d2, J, 0.0, 1e-3, 1e-4, 0.05)))
        calls.append(("plant_outputs", (x,)))
        q = _quaternion(*x[:3]) + x[3:]
        calls.append(("quaternion_step", (q, x[:3], u, d1, d2, J, 1e-3, 1e-4)))
        calls.append(("quaternion_outputs", (q, x[:3])))
        s = values(6, 2.0) + tuple(q[1:4]) + (q[0],) + values(3, 3.0) \
            + tuple(rnd.uniform(0.0, 1500.0) for _ in range(4))
        cmd = tuple(rnd.uniform(-100.0, 1600.0) for _ in range(4))
        mr = multirotor_vehicles[k % len(multirotor_vehicles)]
        calls.append(("multirotor_step", (s, x[:3], cmd, values(3, 3.0), d2, mr, 1e-3,
                                          1e-4)))
        calls.append(("multirotor_outputs", (s, x[:3])))
        table, weight = mixers[k % len(mixers)]     # each set unsaturated, then not
        command = (weight * rnd.uniform(-0.1, 1.5),) + tuple(
            weight * v for v in values(3, 0.02 if k < len(mixers) else 0.5))
        calls.append(("mixer_outputs", (table, command)))
        loop = (rnd.uniform(0.03, 1.0),) \
            + tuple(rnd.uniform(0.0, 20.0) for _ in range(6)) \
            + (float(k % 2), rnd.uniform(5.0, 30.0), rnd.uniform(0.5, 1.5))
        flat = values(24, 1.5)
        calls.append(("position_loop_start", (loop, flat)))
        calls.append(("position_loop_outputs", (loop, flat, values(4) if k % 2 else None)))
        calls.append(("position_loop_step", (loop, flat, values(4), 0.01, 1e-3, 3e-4)))
        for path in paths:
            calls.append(("trajectory_outputs", (path, rnd.uniform(-1.0, 12.0))))
        t = rnd.uniform(0.0, 2.0)
        calls.append(("disturbance_outputs", (t, profiles)))
        calls.append(("reference_outputs", (t, harmonics)))
    return calls


def disagreements(kernels, reference=PYTHON):
    """The names of the kernels whose results differ from ``reference``'s on
    :func:`self_check_calls` (compared exactly: measured bit-identical)."""
    return sorted({name for name, args in self_check_calls()
                   if getattr(kernels, name)(*args) != getattr(reference, name)(*args)})


def _harmonic(*fields):
    from .signals import Harmonic
    return Harmonic(*fields)


def _quaternion(phi, theta, psi):
    from .rigid_body import quaternion_from_euler
    return quaternion_from_euler(phi, theta, psi)
