"""The vehicle's guidance and mixing (issue 20 items 2-4): the Mixer, Trajectory and
PositionLoop FMUs and their equations, against independent truth: RotorPy 3.0.0's
allocation matrix, trajectories and SE3 controller, a linear program (scipy's HiGHS)
for the mixer's priorities, closed-form filter responses and finite differences.

Tolerances are measured figures with a stated margin (each constant says which)."""

import os

os.environ.setdefault("SCIPY_ARRAY_API", "1")   # before scipy: rotorpy's neighbours

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from astftsmc import flatness, multirotor, trajectories
from astftsmc.mixer import Mixer
from astftsmc.mixer import PARAMETERS as MIXER_PARAMETERS
from astftsmc.mixer import arguments as mixer_arguments
from astftsmc.vehicles import VEHICLES

from independent import comm_grid, input_table, refusal, run

HB = dict(mass=0.5, k_eta=5.57e-06, k_m=1.36e-07, w_min=0.0, w_max=1500.0)
ROTOR_XY = 0.17 * 0.70710678118 * np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]])
DIRECTIONS = (1, -1, 1, -1)


def hummingbird_mixer(w_min=HB["w_min"]):
    # Python floats, as the FMU holds them (numpy's scalars would not raise where
    # Python's do)
    return Mixer(list(map(float, ROTOR_XY[:, 0])), list(map(float, ROTOR_XY[:, 1])),
                 DIRECTIONS, HB["k_eta"], HB["k_m"], w_min, HB["w_max"])


def rotorpy_wrench_matrix():
    """(T, tau) = W w^2 from RotorPy's own Multirotor.f_to_TM (per rotor thrust to
    thrust and moments) times k_eta: the truth the mixer inverts."""
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor
    vehicle = Multirotor(quad_params)
    return vehicle.f_to_TM * quad_params["k_eta"]


W = None


def wrench(speeds):
    global W
    if W is None:
        W = rotorpy_wrench_matrix()
    return W @ np.square(speeds)


# -- Mixer --------------------------------------------------------------------------

#: measured: 4.1e-16 of the largest command on the wrench (margin 25x), 2.0e-15 of
#: w_max on the speeds (the squared speeds carry the rounding of the largest; 1e-14
#: allowed, margin 5x)
ROUND_TRIP = 1e-14


def test_mixer_inverts_rotorpys_allocation_exactly_when_unsaturated():
    """Rotor speeds inside the limits -> RotorPy's wrench -> the mixer: the same
    speeds back, saturation 0 (1000 random speed sets)."""
    mixer = hummingbird_mixer()
    rng = np.random.default_rng(20)
    worst_speed = worst_wrench = 0.0
    for speeds in rng.uniform(50.0, 1490.0, (1000, 4)):
        command = wrench(speeds)
        got, saturation, delivered = mixer.allocate(*map(float, command))
        assert saturation == 0.0
        worst_speed = max(worst_speed, np.max(np.abs(np.array(got) - speeds))
                          / HB["w_max"])
        worst_wrench = max(worst_wrench, np.max(np.abs(wrench(got) - command)
                                                / np.abs(command).max()))
        np.testing.assert_array_equal(delivered, command)
    print(f"\nround trip: speeds {worst_speed:.2e} of w_max, wrench {worst_wrench:.2e} "
          "of the largest command")
    assert worst_speed < ROUND_TRIP and worst_wrench < ROUND_TRIP


def lexicographic_reference(command, w_min=HB["w_min"], w_max=HB["w_max"]):
    """What the priority rule must deliver, by linear programs over s = w^2 in the
    box (scipy HiGHS, nothing of the mixer): the largest k_rp with k_rp (tau_x,
    tau_y) reachable at some thrust and yaw; then, with that, the largest k_yaw; then
    the reachable thrust nearest the command."""
    from scipy.optimize import linprog
    W_ = rotorpy_wrench_matrix()
    T, tx, ty, tz = command
    bounds = [(0, 1)] + [(w_min ** 2, w_max ** 2)] * 4

    def best(c, rows, rhs_k, rhs):
        # variables (k, s): rows @ s - k rhs_k = rhs
        A = np.hstack([-np.array(rhs_k)[:, None], rows])
        # each row in units of its largest coefficient: HiGHS' feasibility tolerance
        # is absolute (1e-7), and the yaw row's k_m is 1.4e-7 N.m.s2/rad2, so
        # unscaled a yaw of 1e-9 N.m would pass for none
        scale = np.abs(rows).max(axis=1)
        r = linprog(c, A_eq=A / scale[:, None], b_eq=np.asarray(rhs) / scale,
                    bounds=bounds, method="highs")
        assert r.status == 0, r.message
        return r
    k_rp = -best([-1, 0, 0, 0, 0], W_[1:3], [tx, ty], [0, 0]).fun
    k_rp = max(0.0, k_rp - 1e-12)      # the LP's optimum sits on the boundary
    k_yaw = -best([-1, 0, 0, 0, 0], W_[1:4], [0, 0, tz],
                  [k_rp * tx, k_rp * ty, 0]).fun
    k_yaw = max(0.0, k_yaw - 1e-12)
    fixed = [k_rp * tx, k_rp * ty, k_yaw * tz]
    lo = best([0] + list(W_[0]), W_[1:4], [0, 0, 0], fixed).fun
    hi = -best([0] + list(-W_[0]), W_[1:4], [0, 0, 0], fixed).fun
    return np.array([min(max(T, lo), hi), *fixed]), k_rp, k_yaw


#: measured against HiGHS: 2.2e-11 of the largest command (or of 1) over 600 random
#: commands (the LPs' tolerance); margin 45x
LP_TOL = 1e-9

HOVER_T = HB["mass"] * 9.81
PRIORITY_CASES = {
    # name: (command, the channels kept exactly, those that give way); a yaw beyond
    # what the hover thrust allows raises the thrust (yaw before thrust)
    "thrust gives way to yaw": ((HOVER_T, 0.0, 0.0, 0.3), "roll pitch yaw", "T"),
    "yaw and thrust give way": ((HOVER_T, 0.02, -0.01, 0.8), "roll pitch", "yaw T"),
    "yaw gives way to roll and pitch": ((HOVER_T, 2.0, 1.0, 0.3), "roll pitch",
                                        "yaw T"),
    "thrust gives way above": ((60.0, 0.1, 0.05, 0.01), "roll pitch yaw", "T"),
    "thrust gives way below": ((0.2, 0.2, 0.0, 0.0), "roll pitch yaw", "T"),
    "roll and pitch scaled": ((HOVER_T, 3.0, 2.0, 0.05), "", "roll pitch T"),
}


@pytest.mark.parametrize("case", PRIORITY_CASES)
def test_mixer_priorities_with_numbers(case):
    """Each priority case: the delivered wrench (RotorPy's matrix on the mixer's
    speeds) equals the linear programs' lexicographic optimum; the kept channels
    equal the command, those that give way do not, saturation is positive."""
    command, kept, gives = PRIORITY_CASES[case]
    speeds, saturation, _ = hummingbird_mixer().allocate(*command)
    got = wrench(speeds)
    ref, k_rp, k_yaw = lexicographic_reference(command)
    scale = max(np.abs(command))
    names = ("T", "roll", "pitch", "yaw")
    print(f"\n{case}: command {command} delivered {got} (k_rp {k_rp:.6f}, "
          f"k_yaw {k_yaw:.6f}), saturation {saturation:.4f}")
    np.testing.assert_allclose(got, ref, rtol=0, atol=LP_TOL * scale)
    for i, n in enumerate(names):
        if n in kept.split():
            assert abs(got[i] - command[i]) <= ROUND_TRIP * scale, n
        if n in gives.split():
            assert abs(got[i] - command[i]) > 1e-4 * scale, n
    assert 0.0 < saturation <= 1.0
    assert all(HB["w_min"] <= w <= HB["w_max"] for w in speeds)
    if case == "roll and pitch scaled":          # the direction of roll/pitch is kept
        assert got[1] / got[2] == pytest.approx(command[1] / command[2], rel=1e-12)


@settings(max_examples=150, deadline=None)
@given(st.tuples(st.floats(-5.0, 40.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0),
                 st.floats(-0.3, 0.3)), st.sampled_from([0.0, 200.0]))
@example((0.0, 0.0, 0.0, 9e-10), 0.0)    # a yaw too small for the unscaled LPs to see
def test_mixer_meets_the_linear_programs_optimum(command, w_min):
    """Any command, with and without a lowest rotor speed: the lexicographic optimum."""
    speeds, _, _ = hummingbird_mixer(w_min).allocate(*command)
    ref, _, _ = lexicographic_reference(command, w_min)
    np.testing.assert_allclose(wrench(speeds), ref, rtol=0,
                               atol=LP_TOL * max(1.0, *np.abs(command)))


finite_or_not = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=500, deadline=None)
@given(st.tuples(finite_or_not, finite_or_not, finite_or_not, finite_or_not),
       st.sampled_from([0.0, 200.0]))
def test_mixer_never_gives_nan_or_speeds_out_of_limits(command, w_min):
    speeds, saturation, delivered = hummingbird_mixer(w_min).allocate(*command)
    assert all(w_min <= w <= HB["w_max"] for w in speeds), speeds
    assert 0.0 <= saturation <= 1.0
    assert all(np.isfinite(delivered))
    if not all(np.isfinite(command)):
        assert saturation == 1.0


def test_mixer_fmu_delivers_the_command_and_reports_saturation(fmu_paths):
    """The FMU under FMPy: a table of unsaturated and saturating commands; RotorPy's
    matrix on its speeds gives the command back (or the priority optimum) and the
    saturation output is 0 exactly when nothing gave way."""
    commands = np.array([(HOVER_T, 0.0, 0.0, 0.0), (HOVER_T, 0.01, -0.02, 0.003),
                         *(c for c, _, _ in PRIORITY_CASES.values())])
    t = np.arange(len(commands) + 1) * 0.01
    table = input_table(t, dict(zip(("thrust", "u_phi", "u_theta", "u_psi"),
                                    np.vstack([commands, commands[-1:]]).T)))
    r = run(fmu_paths["Mixer"], t[-1], 0.01, table)
    # FMPy records the outputs of t_k+1 before it sets the inputs of t_k+1: row k
    # (k >= 1) shows the command of t_k-1 (tests/test_fmu_standalone.py)
    speeds = np.column_stack([r[f"rotor_speed_cmd_{i}"] for i in range(1, 5)])[1:]
    saturation = r["saturation"][1:]
    hover = np.sqrt(HOVER_T / (4 * HB["k_eta"]))          # the hover identity
    np.testing.assert_allclose(speeds[0], hover, rtol=1e-15)
    for k, command in enumerate(commands):
        ref, _, _ = lexicographic_reference(command)
        np.testing.assert_allclose(wrench(speeds[k]), ref, rtol=0,
                                   atol=LP_TOL * max(np.abs(command)))
    np.testing.assert_array_equal(saturation[:2], 0.0)
    assert np.all(saturation[2:len(commands)] > 0)


def test_mixer_fmu_refuses_bad_vehicle_constants(fmu_paths):
    message = str(refusal(fmu_paths["Mixer"], {"rotor_direction_2": 2, "k_eta": -1.0}))
    assert "rotor_direction_2=2.0 must be 1 or -1" in message
    assert "k_eta=-1.0 must be positive" in message
    message = str(refusal(fmu_paths["Mixer"], {"rotor_y_1": 0.0, "rotor_y_2": 0.0,
                                               "rotor_y_3": 0.0, "rotor_y_4": 0.0}))
    assert "the allocation matrix is singular" in message



# -- the Mixer of each vehicle set: the Multirotor's own constants and wrench ----------

#: measured over 500 speed vectors per set in [5 %, 95 %] of the speed range: 1.46e-15
#: of w_max (hummingbird, paper), 1.38e-15 (crazyflie; the squared speeds' rounding),
#: 6.6e-16 (cf2x_L250, Newton on the polynomials); 1e-14 allowed (margin 6.8x)
VEHICLE_ROUND_TRIP = 1e-14
#: measured: the hover speeds within 1.3e-16 relative of the closed forms on every
#: set (margin 3x)
HOVER_ROUNDING = 4e-16


def vehicle_mixer(name):
    values = multirotor.vehicle_values(name)
    return Mixer(*mixer_arguments(values)), values


def true_wrench(values, speeds):
    """(T, tau_x, tau_y, tau_z) of the Multirotor's own body wrench at rest."""
    p = multirotor.parameter_vector({**values, "aero": False})
    (_, _, fz), moment = multirotor.body_wrench(0.0, 0.0, 0.0, speeds, 0.0, 0.0, 0.0, p)
    return (fz, *moment)


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_mixer_hover_command_of_every_vehicle(name):
    """Hover (T = m g, no torque): sqrt(m g / (4 k_eta)) on the quadratic curve, the
    positive root of the rpm polynomial at m g / 4 (numpy.roots) on cf2x_L250."""
    allocation, v = vehicle_mixer(name)
    weight = v["mass"] * multirotor.GRAVITY
    speeds, saturation, _ = allocation.allocate(weight, 0.0, 0.0, 0.0)
    if v["thrust_curve"] == "quadratic":
        hover = np.sqrt(weight / (4 * v["k_eta"]))
    else:
        a, b, c = (v[f"rpm2thrust_{k}"] for k in range(3))
        hover = max(np.roots([c, b, a - weight / 4]).real) * 2 * np.pi / 60
    np.testing.assert_allclose(speeds, hover, rtol=HOVER_ROUNDING)
    assert saturation == 0.0


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_mixer_inverts_the_multirotors_wrench_for_every_vehicle(name):
    """Speeds inside the limits -> astftsmc.multirotor.body_wrench -> the mixer of
    the same set: the same speeds, and no saturation reported."""
    allocation, v = vehicle_mixer(name)
    low, high = v["rotor_speed_min"], v["rotor_speed_max"]
    rng = np.random.default_rng(20)
    worst = 0.0
    for w in low + (high - low) * rng.uniform(0.05, 0.95, (500, 4)):
        speeds = list(map(float, w))
        got, saturation, _ = allocation.allocate(*true_wrench(v, speeds))
        assert saturation == 0.0
        worst = max(worst, np.max(np.abs(np.subtract(got, speeds))) / high)
    print(f"\n{name}: speeds back to {worst:.2e} of w_max")
    assert worst < VEHICLE_ROUND_TRIP


def test_mixer_on_the_polynomial_curve_saturates_inside_the_limits():
    """cf2x_L250 commands beyond its rotors: speeds within [min, max], saturation
    reported, and the delivered wrench is what the speeds give (thrust, roll and
    pitch exact; yaw to the Newton solution)."""
    allocation, v = vehicle_mixer("cf2x_L250")
    weight = v["mass"] * multirotor.GRAVITY
    for command in ((4 * weight, 0.0, 0.0, 0.0), (weight, 0.0, 0.0, 1e-2),
                    (weight, 2e-2, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)):
        speeds, saturation, delivered = allocation.allocate(*command)
        assert all(v["rotor_speed_min"] <= w <= v["rotor_speed_max"] for w in speeds)
        assert saturation > 0.0
        np.testing.assert_allclose(true_wrench(v, speeds), delivered, rtol=0,
                                   atol=1e-15 * max(1.0, *map(abs, command)))


def test_mixer_and_position_loop_fmus_take_the_vehicle_and_host_overrides(fmu_paths):
    """vehicle= loads the set (cf2x_L250: its polynomial hover; crazyflie: its mass
    and k_eta); a constant the host sets wins over the set's."""
    for name, values in (("cf2x_L250", {}), ("crazyflie", {"k_eta": 3e-8}),
                         ("paper", {"mass": 0.8})):
        expected = {**multirotor.vehicle_values(name), **values}
        weight = expected["mass"] * multirotor.GRAVITY
        speeds, _, _ = Mixer(*mixer_arguments(expected)).allocate(weight, 0, 0, 0)
        r = run(fmu_paths["Mixer"], 0.02, 0.01, start_values={
            "vehicle": name, "thrust": weight,
            **{k: x for k, x in values.items() if k in MIXER_PARAMETERS}})
        for i in range(1, 5):
            np.testing.assert_array_equal(r[f"rotor_speed_cmd_{i}"], speeds[i - 1])
        r = run(fmu_paths["PositionLoop"], 0.02, 0.01, start_values={
            "vehicle": name, **{k: x for k, x in values.items() if k == "mass"}})
        np.testing.assert_array_equal(r["thrust"], weight)


def test_mixer_and_position_loop_fmus_start_at_the_multirotors_constants(fmu_paths):
    """One source of truth: every constant the Mixer and PositionLoop share with the
    Multirotor has its name, unit and start value (the default set's)."""
    from fmpy import read_model_description
    plant = {v.name: v for v in read_model_description(
        str(fmu_paths["Multirotor"])).modelVariables}
    for fmu in ("Mixer", "PositionLoop"):
        own = {v.name: v for v in read_model_description(
            str(fmu_paths[fmu])).modelVariables if v.causality == "parameter"}
        shared = set(own) & {"vehicle", *multirotor.PARAMETERS}
        assert shared == ({"vehicle", "mass"} if fmu == "PositionLoop" else
                          {"vehicle", *MIXER_PARAMETERS})
        for n in shared:
            assert (own[n].start, own[n].unit, own[n].type) == \
                (plant[n].start, plant[n].unit, plant[n].type), n


@pytest.mark.parametrize("fmu", ["Mixer", "PositionLoop"])
def test_unknown_vehicle_is_refused_by_name(fmu_paths, fmu):
    message = str(refusal(fmu_paths[fmu], {"vehicle": "x500"}))
    assert "vehicle='x500' must be one of 'hummingbird', 'crazyflie', 'cf2x_L250', " \
           "'paper'" in message

# -- Trajectory ---------------------------------------------------------------------

def rotorpy_flat(traj, t):
    """RotorPy's flat output at t in our order (trajectories.OUTPUTS)."""
    f = traj.update(t)
    return np.concatenate([f["x"], f["x_dot"], f["x_ddot"], f["x_dddot"],
                           f["x_ddddot"], [f["yaw"], f["yaw_dot"], f["yaw_ddot"]]])


def fmu_flat(fmu_paths, values, stop, h):
    r = run(fmu_paths["Trajectory"], stop, h, start_values=values)
    return r["time"], np.column_stack([r[n] for n in trajectories.OUTPUTS])


#: measured: 0 (bit for bit) on this machine; allowed: 4 ulp of each column's largest
#: value, as numpy's and libm's sin, cos and w**k may differ by an ulp elsewhere
ANALYTIC = 1e-15
JERK_Z = trajectories.OUTPUTS.index("jz_ref")


def circle_case():
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    c, r, f = (0.5, -1.0, 2.0), (1.0, 0.7, 0.3), (0.2, 0.25, 0.4)
    values = {"kind": "circle", **{f"circle_center_{a}": v for a, v in zip("xyz", c)},
              **{f"circle_radius_{a}": v for a, v in zip("xyz", r)},
              **{f"circle_freq_{a}": v for a, v in zip("xyz", f)}}
    return values, ThreeDCircularTraj(np.array(c), np.array(r), np.array(f))


def lissajous_case():
    from rotorpy.trajectories.lissajous_traj import TwoDLissajous
    p = dict(A=1.5, B=0.8, a=1.3, b=0.9, delta=0.4, x_offset=0.2, y_offset=-0.3,
             height=1.2)
    return {"kind": "lissajous", **{f"lissajous_{k}": v for k, v in p.items()}}, \
        TwoDLissajous(**p)


def hover_case():
    from rotorpy.trajectories.hover_traj import HoverTraj
    return {"kind": "hover", "hover_x": 0.3, "hover_y": -0.2, "hover_z": 1.0}, \
        HoverTraj(np.array([0.3, -0.2, 1.0]))


@pytest.mark.parametrize("case", [hover_case, circle_case, lissajous_case])
def test_analytic_trajectories_equal_rotorpys(fmu_paths, case):
    """The FMU's 18 outputs at 2001 times equal RotorPy's to rounding, but for the
    circle's z jerk, where RotorPy 3.0.0 has the sign wrong (+rz w^3 cos w t, while
    its acceleration is -rz w^2 sin w t): ours is the negative of RotorPy's, and
    the finite-difference test below checks ours is the derivative."""
    values, traj = case()
    t, got = fmu_flat(fmu_paths, values, 20.0, 0.01)
    ref = np.array([rotorpy_flat(traj, ti) for ti in t])
    if values["kind"] == "circle":
        ref[:, JERK_Z] *= -1
    scale = np.maximum(np.abs(ref).max(axis=0), 1e-300)
    worst = np.max(np.abs(got - ref) / scale)
    print(f"\n{values['kind']}: {worst:.2e} of each column's largest value")
    assert worst < ANALYTIC


def test_step_trajectory_holds_then_jumps(fmu_paths):
    values = {"kind": "step", "step_time": 0.5, "step_x0": 1.0, "step_z0": 2.0,
              "step_x1": -1.0, "step_y1": 3.0, "step_z1": 0.5, "yaw": 0.25}
    t, got = fmu_flat(fmu_paths, values, 1.0, 0.05)
    expected = np.where((t >= 0.5)[:, None], [-1.0, 3.0, 0.5], [1.0, 0.0, 2.0])
    np.testing.assert_array_equal(got[:, :3], expected)
    np.testing.assert_array_equal(got[:, 3:15], 0.0)
    np.testing.assert_array_equal(got[:, 15:], np.array([[0.25, 0.0, 0.0]] * len(t)))


MINSNAP_POINTS = np.array([[0, 0, 0], [1, 0, 0.25], [1, 1, 0.5], [0, 1, 1],
                           [0, 2, 1.25], [2, 2, 1.5]], dtype=float)
MINSNAP_YAW = np.array([0, np.pi / 2, 0, np.pi / 4, 3 * np.pi / 2, 0])
#: measured against RotorPy's cvxopt QP, relative to each column's largest value: no
#: bound active, 6.3e-13 (margin 15x); with yaw-rate bounds active (RotorPy's own
#: example, v_avg 2), 1.3e-7, cvxopt's interior-point tolerance (margin 7x)
MINSNAP_FREE, MINSNAP_BOUND = 1e-11, 1e-6


@pytest.mark.parametrize("v_avg, v_max, bound", [(1.0, 3.0, MINSNAP_FREE),
                                                  (2.0, 5.0, MINSNAP_BOUND)])
def test_minsnap_equals_rotorpys(fmu_paths, v_avg, v_max, bound):
    """RotorPy's MinSnap through its own example's waypoints and yaws, at 2001 times
    (before the start and after the end too)."""
    from rotorpy.trajectories.minsnap import MinSnap
    traj = MinSnap(MINSNAP_POINTS, MINSNAP_YAW, v_max=v_max, v_avg=v_avg, verbose=False)
    text = "; ".join(" ".join(repr(float(v)) for v in (*p, y))
                     for p, y in zip(MINSNAP_POINTS, MINSNAP_YAW))
    values = {"kind": "minsnap", "waypoints": text, "minsnap_v_avg": v_avg,
              "minsnap_v_max": v_max}
    stop = traj.t_keyframes[-1] + 1.0
    t, got = fmu_flat(fmu_paths, values, round(stop, 2), 0.005)
    ref = np.array([rotorpy_flat(traj, ti) for ti in t])
    worst = np.max(np.abs(got - ref) / np.abs(ref).max(axis=0))
    print(f"\nmin-snap v_avg {v_avg}: {worst:.2e} of each column's largest value")
    assert worst < bound


def minsnap_function():
    points = [tuple(p) + (y,) for p, y in zip(MINSNAP_POINTS, MINSNAP_YAW)]
    return trajectories.MinSnap(points, v_avg=1.0)


def central_differences(function, times, h):
    """d/dt of each value by central differences: (f(t + h) - f(t - h)) / 2h."""
    return np.array([(np.array(function(t + h)) - np.array(function(t - h))) / (2 * h)
                     for t in times])


#: measured, relative to each derivative's largest value (h = 1e-4: h^2 truncation
#: and rounding / h): circle 1.1e-8, Lissajous 2.8e-9, min-snap 1.0e-7; margin 5x
FINITE_DIFFERENCE = 5e-7
_CHAIN = [(i, i + 3) for i in range(12)] + [(15, 16), (16, 17)]   # value, derivative


@pytest.mark.parametrize("name, function", [
    ("circle", trajectories.circle((0.5, -1.0, 2.0), (1.0, 0.7, 0.3), (0.2, 0.25, 0.4),
                                   0.1)),
    ("lissajous", trajectories.lissajous(1.5, 0.8, 1.3, 0.9, 0.4, 0.2, -0.3, 1.2, 0.0)),
    ("minsnap", minsnap_function())])
def test_trajectory_derivatives_against_finite_differences(name, function):
    """Each output up to jerk (and yaw, yaw rate): its central difference is the next
    output, at times inside the segments (a min-snap segment's ends are avoided:
    snap is continuous there, its derivative is not)."""
    if name == "minsnap":
        times = [s + f * d for s, d in zip(function.starts, function.durations)
                 for f in np.linspace(0.05, 0.95, 20)]
    else:
        times = np.linspace(0.0, 10.0, 200)
    values = np.array([function(t) for t in times])
    slopes = central_differences(function, times, 1e-4)
    worst = 0.0
    for value, derivative in _CHAIN:
        scale = max(np.abs(values[:, derivative]).max(), 1e-12)
        worst = max(worst, np.max(np.abs(slopes[:, value] - values[:, derivative]))
                    / scale)
    print(f"\n{name}: finite differences {worst:.2e} of each derivative's largest")
    assert worst < FINITE_DIFFERENCE


@pytest.mark.parametrize("values, message", [
    ({"kind": "spiral"}, "kind='spiral' must be one of 'hover', 'step', 'circle', "
                         "'lissajous', 'minsnap'"),
    ({"kind": "minsnap", "waypoints": "0 0 0; 1 2"},
     "every waypoint must have 3 numbers (x y z) or every one 4 (x y z yaw)"),
    ({"kind": "minsnap", "waypoints": "0 0 0; 0 0 0.05; 1 1 1"},
     "waypoints 1 and 2 are 0.05 m apart, not more than 0.1 m"),
    ({"kind": "minsnap", "waypoints": "0 0 0; 1 x 1"}, "could not convert string"),
    ({"kind": "circle", "circle_freq_x": float("inf")}, "circle_freq_x=inf must be "
                                                        "finite"),
])
def test_trajectory_refuses_bad_parameters(fmu_paths, values, message):
    assert message in str(refusal(fmu_paths["Trajectory"], values))


# -- PositionLoop -------------------------------------------------------------------

STATE = ("x", "y", "z", "vx", "vy", "vz")
LOOP_OUT = ("thrust", "phi_ref", "theta_ref", "psi_ref", "dphi_ref", "dtheta_ref",
            "dpsi_ref", "ddphi_ref", "ddtheta_ref", "ddpsi_ref")
KP, KD = np.array([6.5, 6.5, 15.0]), np.array([4.0, 4.0, 9.0])   # the FMU's defaults
#: as the FMU holds them: Python floats, whose division by zero raises where numpy's
#: gives NaN with a warning
GAINS = (tuple(map(float, KP)), tuple(map(float, KD)))


def yaw_signal(t):
    return 0.4 * np.sin(0.7 * t), 0.28 * np.cos(0.7 * t), -0.196 * np.sin(0.7 * t)


def nominal_error(t, e0=(0.3, -0.2, 0.1), de0=(-0.1, 0.2, 0.0)):
    """(e_p, e_v) of the nominal closed loop e'' + kd e' + kp e = 0 from (e0, de0),
    per axis by the matrix exponential (scipy), independent of astftsmc."""
    from scipy.linalg import expm
    out = np.array([expm(np.array([[0, 1], [-KP[i], -KD[i]]]) * t) @ [e0[i], de0[i]]
                    for i in range(3)])
    return out[:, 0], out[:, 1]


def loop_inputs(times, with_error=True):
    """The PositionLoop's 24 inputs along a circle with a turning yaw, the vehicle off
    the reference by the nominal closed loop's error (or on it)."""
    circle = trajectories.circle((0.0, 0.0, 1.0), (1.0, 1.0, 0.2), (0.3, 0.3, 0.15), 0.0)
    rows = []
    for t in times:
        ref = np.array(circle(t))
        e_p, e_v = nominal_error(t) if with_error else (np.zeros(3), np.zeros(3))
        rows.append(np.concatenate([ref[:3] - e_p, ref[3:6] - e_v, ref[:15],
                                    yaw_signal(t)]))
    return dict(zip(STATE + trajectories.OUTPUTS, np.array(rows).T))


#: measured (h = 1e-3 central differences of the FMU's own rows, relative to each
#: derivative's largest value): 1.2e-6 with the vehicle on the circle, 1.1e-5 off it
#: by the nominal error, whose z mode is fast (h^2 truncation); margin 4.5x
LOOP_FD = 5e-5


@pytest.mark.parametrize("with_error", [False, True])
def test_position_loop_derivatives_against_its_own_finite_differences(fmu_paths,
                                                                      with_error):
    """Along a circle with a turning yaw: d/dt of each reference (central differences
    of the FMU's rows) is its derivative output, on the reference and off it by the
    nominal closed loop's error (the motion the flatness derivatives assume)."""
    h = 1e-3
    t = comm_grid(3.0, h)
    r = run(fmu_paths["PositionLoop"], 3.0, h, input_table(t, loop_inputs(t, with_error)))
    # outputs react to the inputs within the instant, and FMPy records row k + 1
    # before it sets the inputs of t_k+1: rows 1.. are the outputs of t_0, t_1, ...
    out = {n: r[n][1:] for n in LOOP_OUT}
    worst = 0.0
    for value, derivative in (("phi_ref", "dphi_ref"), ("theta_ref", "dtheta_ref"),
                              ("psi_ref", "dpsi_ref"), ("dphi_ref", "ddphi_ref"),
                              ("dtheta_ref", "ddtheta_ref"), ("dpsi_ref", "ddpsi_ref")):
        slope = (out[value][2:] - out[value][:-2]) / (2 * h)
        exact = out[derivative][1:-1]
        worst = max(worst, np.max(np.abs(slope - exact)) / np.abs(exact).max())
    print(f"\nposition loop, error {with_error}: finite differences {worst:.2e}")
    assert worst < LOOP_FD
    assert np.ptp(out["phi_ref"]) > 0.05 and np.ptp(out["theta_ref"]) > 0.05


def test_position_loop_hover_gives_level_references_and_mg(fmu_paths):
    """At the hover point, with a yaw: thrust m g, phi = theta = 0, psi = the yaw."""
    values = {"x": 0.5, "x_ref": 0.5, "z": 2.0, "z_ref": 2.0, "yaw_ref": 0.7,
              "mass": 0.75}
    for mode in ("flatness", "filter"):
        r = run(fmu_paths["PositionLoop"], 0.1, 0.01,
                start_values={**values, "derivatives": mode})
        np.testing.assert_array_equal(r["thrust"], 0.75 * 9.81)
        for name in LOOP_OUT[1:]:
            np.testing.assert_array_equal(r[name], 0.7 if name == "psi_ref" else 0.0)


def zyx_matrix(phi, theta, psi):
    """R = Rz(psi) Ry(theta) Rx(phi), world z up (numpy, from the convention)."""
    cx, sx, cy, sy, cz, sz = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta),
                              np.cos(psi), np.sin(psi))
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


#: measured over 400 states near the circle: body z 3.3e-16, thrust 3.9e-16 relative,
#: SE3's frame rebuilt from our body z and yaw 3.3e-16, b1 . c2 5.6e-17 (rounding;
#: margin 5x)
SE3_ROUNDING = 2e-15


def test_position_loop_against_rotorpys_se3_attitude_command():
    """RotorPy's SE3Control.update (Hummingbird) at 400 states off a 1 m circle at
    0.2 Hz (the issue's) with a turning yaw: our references' body z (R = Rz Ry Rx of
    phi_ref, theta_ref, psi_ref) is SE3's b3_des (cmd_q); our thrust is SE3's u1 =
    F . b3 when the vehicle's attitude is cmd_q. The full attitudes differ in how
    yaw fixes the heading: SE3's b2 is normal to c1 = (cos yaw, sin yaw, 0), a Z-Y-X
    yaw's b1 is normal to c2 = (-sin yaw, cos yaw, 0); SE3's construction applied to
    our body z gives its attitude, and ours has b1 . c2 = 0, both to rounding; the
    angle between the two attitudes is printed (second order in the tilt)."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.hummingbird_params import quad_params
    from scipy.spatial.transform import Rotation
    se3 = SE3Control(quad_params)
    rng = np.random.default_rng(7)
    circle = trajectories.circle((0.0, 0.0, 1.0), (1.0, 1.0, 0.0), (0.2, 0.2, 0.0), 0.0)
    worst = dict(b3=0.0, thrust=0.0, frame=0.0, c2=0.0, angle=0.0)
    for t in np.linspace(0, 10, 400):
        ref = np.array(circle(t))
        yaw = np.array(yaw_signal(t))
        x, v = ref[:3] + rng.normal(0, 0.1, 3), ref[3:6] + rng.normal(0, 0.2, 3)
        flat = dict(x=ref[:3], x_dot=ref[3:6], x_ddot=ref[6:9], x_dddot=ref[9:12],
                    x_ddddot=ref[12:15], yaw=yaw[0], yaw_dot=yaw[1], yaw_ddot=yaw[2])
        level = dict(x=x, v=v, q=np.array([0, 0, 0, 1.0]), w=np.zeros(3))
        cmd_q = se3.update(t, level, flat)["cmd_q"]
        u1 = se3.update(t, dict(level, q=cmd_q), flat)["cmd_thrust"]
        ours = flatness.references(0.5, tuple(KP), tuple(KD), tuple(x), tuple(v),
                                   tuple(ref[:15]), tuple(yaw))
        R = zyx_matrix(ours[1], ours[2], ours[3])
        R_se3 = Rotation.from_quat(cmd_q).as_matrix()
        c1 = np.array([np.cos(yaw[0]), np.sin(yaw[0]), 0.0])
        b2 = np.cross(R[:, 2], c1)
        b2 /= np.linalg.norm(b2)
        rebuilt = np.column_stack([np.cross(b2, R[:, 2]), b2, R[:, 2]])
        for key, value in (("b3", np.max(np.abs(R[:, 2] - R_se3[:, 2]))),
                           ("thrust", abs(ours[0] - u1) / u1),
                           ("frame", np.max(np.abs(rebuilt - R_se3))),
                           ("c2", abs(R[:, 0] @ [-np.sin(yaw[0]), np.cos(yaw[0]), 0])),
                           ("angle", Rotation.from_matrix(R.T @ R_se3).magnitude())):
            worst[key] = max(worst[key], value)
    print("\nSE3: " + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
    assert max(worst[k] for k in ("b3", "thrust", "frame", "c2")) < SE3_ROUNDING


#: measured: 2.1e-10 rad on theta_ref and 5.4e-9 rad/s on dtheta_ref against the
#: closed form (RK4 at 1 ms of a 20 rad/s filter); allowed 1e-9 rad (4.8x) and
#: 50 times that in rad/s (9x)
FILTER_TOL = 1e-9


def test_position_loop_filter_is_the_critically_damped_second_order_response(fmu_paths):
    """derivatives = "filter": a step of x_ref at t = 0.5 s turns the pitch command
    from 0 to atan2(kp_x 0.2, g) at once; theta_ref and dtheta_ref follow
    c (1 - (1 + w s) e^-ws) and c w^2 s e^-ws (s = t - 0.5, zeta = 1), and the roll
    reference stays 0."""
    h, omega = 1e-3, 20.0
    t = comm_grid(1.0, h)
    t_in = np.concatenate([t[t <= 0.5], t[t >= 0.5]])     # the step: 0.5 twice
    x_ref = np.where(np.arange(len(t_in)) > np.searchsorted(t_in, 0.5), 0.2, 0.0)
    r = run(fmu_paths["PositionLoop"], 1.0, h, input_table(t_in, {"x_ref": x_ref}),
            start_values={"derivatives": "filter", "filter_omega": omega,
                          "filter_zeta": 1.0})
    c = np.arctan2(6.5 * 0.2, 9.81)
    s = np.clip(r["time"] - 0.5, 0.0, None)
    theta = c * (1 - (1 + omega * s) * np.exp(-omega * s))
    dtheta = c * omega ** 2 * s * np.exp(-omega * s)
    err = np.max(np.abs(r["theta_ref"] - theta)), np.max(np.abs(r["dtheta_ref"] - dtheta))
    print(f"\nfilter: theta {err[0]:.2e} rad, dtheta {err[1]:.2e} rad/s")
    assert err[0] < FILTER_TOL and err[1] < 50 * FILTER_TOL
    np.testing.assert_array_equal(r["phi_ref"], 0.0)
    assert np.all(r["thrust"] > 0)


@pytest.mark.parametrize("values, message", [
    ({"derivatives": "spline"}, "derivatives='spline' must be 'flatness' or 'filter'"),
    ({"mass": 0.0}, "mass=0.0 must be positive"),
    ({"kd_y": -1.0}, "kd_y=-1.0 must be finite and >= 0"),
    ({"filter_omega": 0.0}, "filter_omega=0.0 must be positive"),
])
def test_position_loop_refuses_bad_parameters(fmu_paths, values, message):
    assert message in str(refusal(fmu_paths["PositionLoop"], values))


def test_position_loop_in_free_fall_gives_zero_thrust_and_no_nan():
    """A reference falling freely (a_ref = -g e3) with the vehicle on it: F = 0, so
    thrust 0 and no direction: the angles atan2 gives (0) and zero derivatives."""
    ref = (0.0,) * 8 + (-9.81, 0.3, -0.2, 0.1, 1.0, 2.0, 3.0)
    out = flatness.references(0.5, *GAINS, (0.0,) * 3, (0.0,) * 3, ref,
                              (0.2, 0.1, 0.0))
    assert out == (0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=27, max_size=27))
def test_position_loop_never_gives_nan(values):
    """Any state, reference and yaw within +-1e3: every output finite."""
    out = flatness.references(0.5, *GAINS, tuple(values[:3]),
                              tuple(values[3:6]), tuple(values[6:21]),
                              tuple(values[21:24]))
    assert all(np.isfinite(out)) and out[0] >= 0
    filtered = flatness.tilt_commands(0.5, *GAINS, tuple(values[:3]),
                                      tuple(values[3:6]), tuple(values[6:21]),
                                      values[21])
    assert all(np.isfinite(filtered))
