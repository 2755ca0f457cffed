"""The whole quadrotor in closed loop (scenarios/vehicle/, issue 20): Trajectory ->
PositionLoop -> ASTFTSMC -> Mixer -> Multirotor against RotorPy. The same controller
on our plant and on RotorPy's (the RotorPyPlant variant); RotorPy's SE3 on our plant
(the SE3 variant) against rotorpy.simulate with RotorPy's vehicle; hover rotor
speeds against sqrt(m g / (4 k_eta)); a step that saturates the rotors. Every run is
made once for the module (FLIGHTS) and kept as short as shows its point. They need
the vehicle extra: skipped without it, failed under CI=true (tests/needs.py)."""

import numpy as np
import pytest
from orchestrator.api import load_system, run

import needs

ROOT = "scenarios/vehicle"
H = 1e-3
HOVER_SPEED = 469.2042233735731      # sqrt(0.5 * 9.81 / (4 * 5.57e-6)), the Hummingbird
#: a step of 1 m forward and 2 m up at 0.5 s from hover at (0, 0, 1), on a
#: Hummingbird whose rotors stop at 700 rad/s (plant and mixer: 10.9 N, 2.2 times
#: its weight): the climb asks for more (a_des (6.5, 0, 30) m/s2 at the step: 20 N)
#: while the vehicle tilts forward
SATURATING_STEP = {"trajectory.kind": "step", "trajectory.step_time": 0.5,
                   "trajectory.step_z0": 1.0, "trajectory.step_x1": 1.0,
                   "trajectory.step_z1": 3.0, "plant.x0": 0.0, "plant.y0": 0.0,
                   "plant.z0": 1.0, "plant.rotor_speed_max": 700.0,
                   "mixer.rotor_speed_max": 700.0}
#: (scenario, variant or variants in turn, stop time, values) of each flight
FLIGHTS = {
    "circle": ("circle.toml", None, 3.0, {}),
    "circle_rotorpy_plant": ("circle.toml", "RotorPyPlant", 3.0, {}),
    "circle_se3": ("circle.toml", "SE3", 3.0, {}),
    "circle_pid": ("circle.toml", ("CascadedPID",), 3.0, {}),
    "circle_pid_rotorpy_plant": ("circle.toml", ("CascadedPID", "RotorPyPlant"), 3.0,
                                 {}),
    "hover": ("hover.toml", None, 6.0, {}),
    "saturating_step": ("hover.toml", None, 1.5, SATURATING_STEP),
}


@pytest.fixture(scope="module")
def fmus(fmu_dir):
    """The session's FMUs, the third-party ones among them where the vehicle extra
    imports (tests/conftest.py)."""
    needs.module("rotorpy", "the vehicle extra")
    needs.module("drone_controllers", "the vehicle extra")
    return fmu_dir


def fly(fmus, scenario, variant, stop_time, values, step=None):
    with load_system(f"{ROOT}/{scenario}", fmus) as system:
        for name in (variant,) if isinstance(variant, str) else variant or ():
            system = system.with_variant(name)
        result = run(system, stop_time=stop_time, values=values, step=step)
    assert result.error is None, result.error
    return result.rows


@pytest.fixture(scope="module")
def flights(fmus):
    """name -> the rows of each of FLIGHTS, flown once for the module."""
    return {name: fly(fmus, *spec) for name, spec in FLIGHTS.items()}


def position(rows, prefix="plant."):
    return np.column_stack([rows[f"{prefix}{a}"] for a in "xyz"])


def reference(rows):
    return np.column_stack([rows[f"trajectory.{a}_ref"] for a in "xyz"])


def finite(rows):
    return all(np.isfinite(rows[n]).all() for n in rows.dtype.names
               if rows[n].dtype.kind == "f")


def test_same_controller_on_our_plant_and_on_rotorpy_s(flights):
    """circle.toml and its RotorPyPlant variant (RotorPy's Multirotor.step, solve_ivp
    RK45, in the plant's place; everything else the same) over 3 s. Measured: the
    positions agree to 1.9e-11 m up to 1.69 s and to 1.0e-8 m over 3 s (4.1e-5 m over
    10 s, 1e-6 m first crossed at 4.26 s). What limits it is the observer, not the
    plants: its channels end in sign() terms (z12' = -l12 L1 sign(z12 - v11), z21' =
    -l21 L2 sign(z21 - v20)), so a difference of 1e-11 in the state flips a sign at
    one RK4 stage of one internal step in one run and not in the other: at 1.694 s
    d1_hat_theta's difference jumps from 8e-13 to 1.6e-9 in one step, and from 3.45 s
    on d2_hat's differ by exact multiples of l21 L2 internal_step / 3 = 1e-4 rad/s2
    (one stage's weight). Bounds: 10 times the measured figures."""
    ours, theirs = flights["circle"], flights["circle_rotorpy_plant"]
    t = ours["time"]
    assert np.array_equal(t, theirs["time"]) and t[-1] == 3.0
    gap = np.linalg.norm(position(ours) - position(theirs), axis=1)
    assert gap[t <= 1.5].max() < 2e-10
    assert gap.max() < 1e-7, gap.max()
    # it flies the circle (what makes the agreement worth having)
    assert np.linalg.norm(position(ours) - reference(ours), axis=1).max() < 0.12


def test_without_sign_terms_the_two_plants_agree_to_their_integration(flights):
    """What limits the test above is the ASTFTSMC, not the plants: the same circle
    flown by the CascadedPID (no sign() terms, no observer) on our plant and on
    RotorPy's agrees to 4.2e-12 m over 1.5 s, 3 s and 10 s alike (measured; our RK4
    at 1e-4 s against RotorPy's RK45, as the SE3 test below finds; not 0: the plants
    differ), where the ASTFTSMC's agreement, 1.0e-8 m at 3 s (the flights above),
    grows to 4.1e-5 to 5.4e-5 m at 10 s (two measurements). Bound 10 times."""
    ours, theirs = flights["circle_pid"], flights["circle_pid_rotorpy_plant"]
    assert np.array_equal(ours["time"], theirs["time"]) and ours["time"][-1] == 3.0
    gap = np.linalg.norm(position(ours) - position(theirs), axis=1)
    assert 0 < gap.max() < 4.2e-11, gap.max()
    astftsmc = np.linalg.norm(position(flights["circle"])
                              - position(flights["circle_rotorpy_plant"]), axis=1)
    assert astftsmc.max() > 100 * gap.max()
    # and it flies: within 19.6 cm of the circle (measured; the PID's start
    # transient, in its first 1.5 s), bound 25
    assert np.linalg.norm(position(ours) - reference(ours), axis=1).max() < 0.25


def test_se3_on_our_plant_agrees_with_rotorpy_s_simulate(flights):
    """The SE3 variant of circle.toml (RotorPy's SE3Control on our Multirotor, our
    Trajectory FMU, 1 ms) against rotorpy.simulate with the same controller on
    RotorPy's Multirotor and its ThreeDCircularTraj, from the same start (on the
    circle at (1, 0, 1) with its velocity, rotors at hover), 3 s. The two loops are
    the same computation (tests/test_thirdparty_fmus.py: with RotorPy's vehicle in
    ours they agree bit for bit), so what is left is the plants' integration (our
    RK4 at 1e-4 s against RotorPy's RK45 at solve_ivp's default tolerances) and the
    times (theirs a running sum of the step, 2.2e-13 s off ours at 3 s). Measured:
    9.4e-11 m (reached by 0.5 s and not growing: SE3 has no discontinuous term);
    bound 10 times. And it flies: within 5.6 cm of the circle after 2 s (bound 7)."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.estimators.nullestimator import NullEstimator
    from rotorpy.sensors.external_mocap import MotionCapture
    from rotorpy.sensors.imu import Imu
    from rotorpy.simulate import simulate
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.wind.default_winds import NoWind
    from rotorpy.world import World
    ours = flights["circle_se3"]
    start = {"x": np.array([1.0, 0, 1]), "v": np.array([0, 2 * np.pi * 0.2, 0]),
             "q": np.array([0, 0, 0, 1.0]), "w": np.zeros(3), "wind": np.zeros(3),
             "rotor_speeds": np.full(4, HOVER_SPEED)}
    traj = ThreeDCircularTraj(center=np.array([0, 0, 1.0]), radius=np.array([1.0, 1, 0]),
                              freq=np.array([0.2, 0.2, 0]))
    time, state, *_ = simulate(
        World.empty((-3, 3, -3, 3, -3, 3)), start,
        Multirotor(quad_params, initial_state=start),
        SE3Control(quad_params), traj, NoWind(), Imu(sampling_rate=1 / H),
        MotionCapture(sampling_rate=1 / H), NullEstimator(), 3.0, H, 0.25, False,
        terminate=False)
    # their time is a running sum of the step, which passes 3 s before it stops
    # (3002 samples): the first 3001 are ours, to the sum's rounding
    n = len(ours["time"])
    assert len(time) >= n
    np.testing.assert_allclose(time[:n], ours["time"], rtol=0, atol=1e-11)
    gap = np.linalg.norm(position(ours) - state["x"][:n], axis=1)
    assert gap.max() < 1e-9, gap.max()
    late = ours["time"] >= 2
    assert np.linalg.norm(position(ours) - reference(ours), axis=1)[late].max() < 0.07



def test_hover_rotor_speeds_are_sqrt_m_g_over_4_k_eta(flights):
    """hover.toml: from 0.2 m off the hover point in x, y and z, at rest, back to it.
    At rest there is no drag, so the thrust k_eta sum w_i^2 must equal m g: the
    rotors' root mean square speed is sqrt(m g / (4 k_eta)) = 469.2042233735731 rad/s
    (the Hummingbird). Measured over the last second (5-6 s): within 1.35e-3 rad/s
    of it (the vehicle 1.4 cm from the point, still settling); each rotor within
    0.80 rad/s (1.7e-3 relative: the attitude controller still puts out small
    torques, its observer's d2_hat not yet at 0). Bounds twice those; and at the
    start (the climb) they were 75 rad/s away."""
    rows = flights["hover"]
    t = rows["time"]
    speeds = np.column_stack([rows[f"plant.rotor_speed_{i}"] for i in range(1, 5)])
    late = t >= 5.0
    rms = np.sqrt(np.mean(speeds[late] ** 2, axis=1))
    assert np.abs(rms - HOVER_SPEED).max() < 2.7e-3
    assert np.abs(speeds[late] - HOVER_SPEED).max() < 1.6
    assert np.abs(speeds[t <= 1.0] - HOVER_SPEED).max() > 40
    assert np.linalg.norm(position(rows)[late] - [0, 0, 1], axis=1).max() < 0.028


def test_a_step_that_saturates_the_rotors_keeps_attitude_and_says_so(flights):
    """SATURATING_STEP on hover.toml: the climb asks for more thrust than the rotors
    give. The Mixer reports it (saturation > 0: measured 0.5-0.683 s, 184 rows, up
    to 0.55), its largest command sits at rotor_speed_max = 700 rad/s, and it gives
    up thrust, not attitude: while saturated the pitch stays within 0.022 rad of its
    reference (which reaches 0.18 rad then; 0.027 rad is the largest pitch error
    unsaturated, after the step), roll and yaw within 4.5e-6 rad of theirs (0). No
    NaN anywhere. Bounds: twice the measured figures."""
    rows = flights["saturating_step"]
    assert finite(rows)
    saturated = rows["mixer.saturation"] > 0
    assert saturated.sum() >= 90 and rows["mixer.saturation"].max() > 0.27
    commands = np.column_stack([rows[f"mixer.rotor_speed_cmd_{i}"] for i in range(1, 5)])
    assert commands.max() == 700.0 and commands.min() >= 0.0
    for axis, bound in (("phi", 9e-6), ("theta", 0.044), ("psi", 9e-6)):
        error = rows[f"plant.{axis}"] - rows[f"position.{axis}_ref"]
        assert np.abs(error[saturated]).max() < bound, axis
    assert np.abs(rows["position.theta_ref"][saturated]).max() > 0.09  # it was tilting


@pytest.mark.parametrize("scenario, variants", [
    ("hover.toml", ()),
    ("circle.toml", ("RotorPyPlant", "SE3", "ASTNTSMC", "CascadedPID")),
    ("gust.toml", ("RotorPyPlant", "SE3", "ASTNTSMC", "CascadedPID")),
    ("circle_crazyflie.toml", ("Mellinger", "ASTNTSMC", "CascadedPID")),
    ("gust_crazyflie.toml", ("Mellinger", "ASTNTSMC", "CascadedPID"))])
def test_vehicle_scenarios_and_their_variants_load(fmus, scenario, variants):
    """Each scenario of scenarios/vehicle/ with every variant it names, checked
    against its FMUs (ports, values, connections) without running."""
    from orchestrator.api import apply_overrides
    with load_system(f"{ROOT}/{scenario}", fmus) as system:
        assert tuple(system.variants) == variants
        assert set(system.components) >= {"trajectory", "position", "controller",
                                           "mixer", "plant"}
        for label in variants:
            apply_overrides(system.with_variant(label), None, None, None, None, None)


def test_the_vehicle_campaign_file_is_valid(fmus):
    """scenarios/campaigns/vehicle_gusts.toml reads and checks against gust.toml's
    FMUs and variants: 4 controllers x 40 samples, the named-column metrics."""
    from studies.campaign import load_campaign
    campaign = load_campaign("scenarios/campaigns/vehicle_gusts.toml", fmus)
    assert list(campaign.variants) == ["ASTFTSMC", "ASTNTSMC", "CascadedPID", "SE3"]
    assert campaign.metrics == ("position_rms", "attitude_rms", "saturated_time",
                                "rotor_energy")
    assert campaign.samples == 40
