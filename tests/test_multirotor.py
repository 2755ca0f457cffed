"""The Multirotor plant (issue 20 item 1): its equations against RotorPy's and
drone-models' own, its Python and C kernels against each other, its conventions
against physics, and the FMU through the master against RotorPy's integration.

Measured (x86-64, gcc 12.2): the state derivative agrees with RotorPy's
``Multirotor._s_dot_fn`` to 5.3e-15 of each block's norm (position, velocity,
quaternion, body-rate and rotor-speed derivatives) over 1000 random states, and with
drone-models' first-principles cf2x_L250 to 4.7e-15; single components differ more
where a sum cancels (up to 1.6e-12 of the component), hence the per-block measure.
The bound asked for is 1e-12.
"""

import ctypes
import os
import subprocess
import sys
from math import sqrt
from pathlib import Path

import numpy as np
import pytest

from astftsmc import compiled
from astftsmc import step_kernels as sk
from astftsmc.multirotor import (N_PARAMETERS, N_STATES, PARAMETERS, multirotor_rates,
                                 parameter_vector, vehicle_values)
from astftsmc.rigid_body import quaternion_from_euler
from astftsmc.vehicles import RPM_PER_RAD_S, VEHICLES

os.environ.setdefault("SCIPY_ARRAY_API", "1")     # before rotorpy and drone_models

ROOT = Path(__file__).resolve().parent.parent
HOVER = ROOT / "scenarios" / "vehicle" / "hover_open_loop.toml"
REL = 1e-12
#: the derivative's blocks: x', v', q', w', rotor speeds'
BLOCKS = ((0, 3), (3, 6), (6, 10), (10, 13), (13, 17))
#: RotorPy's state layout (_pack_state) without its wind, s[13:16]
OURS_IN_ROTORPY = list(range(13)) + [16, 17, 18, 19]


@pytest.fixture(scope="module")
def C(tmp_path_factory):
    """The compiled kernels, built here from astftsmc/csrc."""
    try:
        path = compiled.compile_library(tmp_path_factory.mktemp("kernels"))
    except compiled.CompilerError as e:
        pytest.skip(f"no C compiler: {e}")
    return compiled.load(path)


def c_rates(C):
    """astf_multirotor_rates of the library, with multirotor_rates' signature."""
    f = C.lib.astf_multirotor_rates
    d = ctypes.POINTER(ctypes.c_double)
    f.argtypes, f.restype = (d,) * 6, None

    def rates(s, cmd, wind, d2, p):
        arrays = [(ctypes.c_double * len(v))(*v) for v in (s, cmd, wind, d2, p)]
        out = (ctypes.c_double * N_STATES)()
        f(*arrays, out)
        return tuple(out)
    return rates


def kernel_rates(kernel, C):
    return multirotor_rates if kernel == "python" else c_rates(C)


def block_errors(ours, ref):
    """|ours - ref| / |ref| of each block (0 where both are 0)."""
    ours, ref = np.asarray(ours), np.asarray(ref)
    out = []
    for a, b in BLOCKS:
        norm = np.linalg.norm(ref[a:b])
        out.append(np.linalg.norm(ours[a:b] - ref[a:b]) / norm if norm else
                   np.linalg.norm(ours[a:b]))
    return np.array(out)


def random_unit_quaternion(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


#: both RotorPy sets have k_flap = 0: this one flaps, so that the term is checked
FLAPPING = 2e-6


def rotorpy_params(name):
    from rotorpy.vehicles.crazyflie_params import quad_params as crazyflie
    from rotorpy.vehicles.hummingbird_params import quad_params as hummingbird
    if name == "flapping hummingbird":
        return dict(hummingbird, k_flap=FLAPPING)
    return {"hummingbird": hummingbird, "crazyflie": crazyflie}[name]


def our_values(name):
    if name == "flapping hummingbird":
        return dict(vehicle_values("hummingbird"), k_flap=FLAPPING)
    return vehicle_values(name)


@pytest.mark.parametrize("kernel", ["python", "compiled"])
@pytest.mark.parametrize("aero", [True, False])
@pytest.mark.parametrize("name", ["hummingbird", "crazyflie", "flapping hummingbird"])
def test_state_derivative_is_rotorpys(name, aero, kernel, C):
    from rotorpy.vehicles.multirotor import Multirotor
    qp = rotorpy_params(name)
    truth = Multirotor(qp, aero=aero)
    p = parameter_vector(dict(our_values(name), aero=aero))
    rates = kernel_rates(kernel, C)
    rng = np.random.default_rng(20 + aero)
    top = qp["rotor_speed_max"]
    worst = np.zeros(len(BLOCKS))
    for _ in range(1000):
        s = np.concatenate([rng.normal(size=3), 5 * rng.normal(size=3),
                            random_unit_quaternion(rng), 3 * rng.normal(size=3),
                            5 * rng.normal(size=3), rng.uniform(0, top, 4)])
        cmd = rng.uniform(-0.1 * top, 1.1 * top, 4)
        ref = truth._s_dot_fn(0.0, s, cmd)
        assert not ref[13:16].any()                     # RotorPy's wind' is 0
        ours = rates(tuple(s[OURS_IN_ROTORPY]), tuple(cmd), tuple(s[13:16]),
                     (0.0, 0.0, 0.0), p)
        worst = np.maximum(worst, block_errors(ours, ref[OURS_IN_ROTORPY]))
    assert worst.max() <= REL, worst


@pytest.mark.parametrize("kernel", ["python", "compiled"])
def test_state_derivative_is_drone_models_cf2x_L250(kernel, C):
    """drone-models' first-principles model with its cf2x_L250 parameters, less what
    our set leaves out (docs/vehicle.md): its propeller gyroscopic torque
    (prop_inertia 0), its linear drag (drag_matrix 0), and its spin-up/spin-down pair
    (rotor_dyn_coef: the symmetric lag of our tau_m). Its quaternion derivative is not
    compared: drone-models applies a scalar-first Xi to its [x, y, z, w] quaternion
    and says to integrate the body rates instead; ours is RotorPy's, checked above."""
    from drone_models.core import load_params
    from drone_models.first_principles import dynamics
    params = load_params("first_principles", "cf2x_L250")
    values = vehicle_values("cf2x_L250")
    tau = values["tau_m"]
    kwargs = {k: params[k] for k in ("mass", "L", "gravity_vec", "J", "J_inv",
                                     "rpm2thrust", "rpm2torque", "mixing_matrix")}
    kwargs.update(prop_inertia=0.0, drag_matrix=np.zeros((3, 3)),
                  rotor_dyn_coef=np.array([1 / tau, 0.0, 1 / tau, 0.0]))
    p = parameter_vector(values)
    rates = kernel_rates(kernel, C)
    rng = np.random.default_rng(250)
    low, high = values["rotor_speed_min"], values["rotor_speed_max"]
    worst = np.zeros(4)
    for _ in range(1000):
        pos, vel, w = rng.normal(size=3), 3 * rng.normal(size=3), 5 * rng.normal(size=3)
        q = random_unit_quaternion(rng)
        speeds, cmd = rng.uniform(low, high, 4), rng.uniform(low, high, 4)
        dpos, _, dvel, dw, dspeeds = dynamics(pos, q, vel, w, cmd * RPM_PER_RAD_S,
                                              speeds * RPM_PER_RAD_S, **kwargs)
        ours = np.array(rates(tuple(np.concatenate([pos, vel, q, w, speeds])),
                              tuple(cmd), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), p))
        for i, ((a, b), ref) in enumerate(zip((BLOCKS[0], BLOCKS[1], BLOCKS[3], BLOCKS[4]),
                                              (dpos, dvel, dw, dspeeds / RPM_PER_RAD_S))):
            worst[i] = max(worst[i], np.linalg.norm(ours[a:b] - ref) / np.linalg.norm(ref))
    assert worst.max() <= REL, worst


def test_vehicle_sets_are_their_sources():
    """The sets carry their sources' values (the RotorPy files, drone-models' TOML)."""
    from drone_models.core import load_params
    for name in ("hummingbird", "crazyflie"):
        qp, ours = rotorpy_params(name), VEHICLES[name]
        for key in ("mass", "Ixx", "Iyy", "Izz", "k_eta", "k_m", "k_d", "k_z", "k_h",
                    "k_flap", "tau_m", "rotor_speed_min", "rotor_speed_max", "c_Dx",
                    "c_Dy", "c_Dz"):
            assert ours[key] == qp[key], (name, key)
        assert np.array_equal(np.array(ours["rotor_pos"]),
                              np.array([qp["rotor_pos"][f"r{i}"][:2] for i in range(1, 5)]))
        assert tuple(ours["rotor_directions"]) == tuple(qp["rotor_directions"])
    dm, cf = load_params("first_principles", "cf2x_L250"), VEHICLES["cf2x_L250"]
    assert cf["mass"] == dm["mass"] and (cf["Ixx"], cf["Iyy"], cf["Izz"]) == \
        tuple(np.diag(dm["J"]))
    assert cf["rpm2thrust"] == tuple(dm["rpm2thrust"])
    assert cf["rpm2torque"] == tuple(dm["rpm2torque"])
    lo, hi = (np.polyval(dm["rpm2thrust"][::-1], cf[k] * RPM_PER_RAD_S)
              for k in ("rotor_speed_min", "rotor_speed_max"))
    assert abs(lo - dm["thrust_min"]) < 1e-15 and abs(hi - dm["thrust_max"]) < 1e-15
    from astftsmc.paper import CASE2
    paper = VEHICLES["paper"]
    assert (paper["Ixx"], paper["Iyy"], paper["Izz"]) == tuple(CASE2.J_plant)
    assert {k: v for k, v in paper.items() if k not in ("Ixx", "Iyy", "Izz", "source")} \
        == {k: v for k, v in VEHICLES["hummingbird"].items()
            if k not in ("Ixx", "Iyy", "Izz", "source")}


@pytest.mark.parametrize("kernel", ["python", "compiled"])
def test_euler_outputs_are_scipys_and_drone_models(kernel, C):
    """phi, theta, psi of a step's quaternion are scipy's Z-Y-X angles of it
    (``as_euler("xyz")``, extrinsic x-y-z: roll, pitch, yaw), and dphi, dtheta, dpsi
    drone-models' ``ang_vel2rpy_rates`` of the body rates, on 500 random states."""
    from drone_models.utils.rotation import ang_vel2rpy_rates
    from scipy.spatial.transform import Rotation
    kernels = sk.PYTHON if kernel == "python" else C
    p = parameter_vector(vehicle_values("hummingbird"))
    rng = np.random.default_rng(5)
    for _ in range(500):
        q = random_unit_quaternion(rng)
        s = tuple(np.concatenate([rng.normal(size=6), q, 3 * rng.normal(size=3),
                                  rng.uniform(0, 1500, 4)]))
        start = tuple(Rotation.from_quat(q).as_euler("xyz"))
        x, angles = kernels.multirotor_step(s, start, tuple(rng.uniform(0, 1500, 4)),
                                            (0.0,) * 3, (0.0,) * 3, p, 1e-5, 1e-5)
        out = kernels.multirotor_outputs(x, angles)
        assert out[15:19] == x[6:10] and out[12:15] == x[10:13] and out[:6] == x[:6]
        assert out[19:] == x[13:]
        euler = Rotation.from_quat(x[6:10]).as_euler("xyz")
        assert np.allclose(out[6:9], euler, rtol=0, atol=1e-12)
        rates = ang_vel2rpy_rates(np.array(x[6:10]), np.array(x[10:13]))
        assert np.allclose(out[9:12], rates, rtol=1e-10, atol=1e-12)


# -- Python and C ---------------------------------------------------------------------

@pytest.mark.parametrize("name", list(VEHICLES))
def test_python_and_compiled_steps_bit_for_bit(name, C):
    """400 steps of 1 ms (RK4 at 1e-4 s) with random commands (some beyond the
    rotors' range, so clipped), winds and d2, through +-pi in yaw: identical states,
    angles and outputs."""
    rng = np.random.default_rng(7)
    p = parameter_vector(vehicle_values(name))
    high = VEHICLES[name]["rotor_speed_max"]
    w, x, y, z = quaternion_from_euler(0.3, -0.2, 3.0)
    state = (0.0,) * 6 + (x, y, z, w) + (0.5, -0.4, 4.0) + (0.5 * high,) * 4
    py = cc = (state, (0.3, -0.2, 3.0))
    for _ in range(400):
        cmd = tuple(rng.uniform(-0.1 * high, 1.2 * high, 4))
        wind, d2 = tuple(rng.uniform(-3, 3, 3)), tuple(rng.uniform(-2, 2, 3))
        py = sk.PYTHON.multirotor_step(*py, cmd, wind, d2, p, 1e-3, 1e-4)
        cc = C.multirotor_step(*cc, cmd, wind, d2, p, 1e-3, 1e-4)
        assert py == cc
        assert sk.PYTHON.multirotor_outputs(*py) == C.multirotor_outputs(*cc)
    assert max(py[1][2], cc[1][2]) > np.pi or min(py[1][2], cc[1][2]) < -np.pi


def test_step_clips_and_renormalises():
    """RotorPy's Multirotor.step: commands clipped to the range before, the quaternion
    renormalised and the rotor speeds clipped after the integration (tau_m = 5 ms:
    after 50 ms a rotor is e^-10 of its gap away from its command)."""
    p = parameter_vector(vehicle_values("hummingbird"))

    def step(speed, cmd):
        state = (0.0,) * 6 + (0.0, 0.0, 0.0, 1.1) + (0.0,) * 3 + (speed,) * 4
        return sk.PYTHON.multirotor_step(state, (0.0, 0.0, 0.0), (cmd,) * 4, (0.0,) * 3,
                                         (0.0,) * 3, p, 0.05, 1e-4)[0]
    up = step(1400.0, 9e9)
    assert up[6:10] == (0.0, 0.0, 0.0, 1.0)
    assert up[13] == pytest.approx(1500.0 - 100.0 * np.exp(-10.0), abs=1e-6)
    down = step(10.0, -5.0)
    assert down[13] == pytest.approx(10.0 * np.exp(-10.0), abs=1e-9)
    assert step(1600.0, 1600.0)[13:] == (1500.0,) * 4     # 1500 + 100 e^-10, clipped


# -- conventions --------------------------------------------------------------------

def hover_speed(name):
    v = VEHICLES[name]
    return sqrt(v["mass"] * 9.81 / (4 * v["k_eta"]))


def rotor_speeds_for(name, thrust, moments):
    """RotorPy's own allocation (Multirotor.TM_to_f) of a wrench to rotor speeds."""
    from rotorpy.vehicles.multirotor import Multirotor
    forces = Multirotor(rotorpy_params(name)).TM_to_f @ np.array([thrust, *moments])
    return np.sqrt(forces / VEHICLES[name]["k_eta"])


def hovering(name, speeds):
    return (0.0,) * 6 + (0.0, 0.0, 0.0, 1.0) + (0.0,) * 3 + tuple(speeds)


@pytest.mark.parametrize("axis", [0, 1])
def test_positive_roll_and_pitch_torques_raise_phi_and_theta(axis):
    """Rotor speeds as an allocator gives them for +1 mN.m about body x (y): p' (q')
    is that torque over Ixx (Iyy), and phi (theta) rises."""
    name = "hummingbird"
    v = VEHICLES[name]
    moments = [0.0, 0.0, 0.0]
    moments[axis] = 1e-3
    speeds = rotor_speeds_for(name, v["mass"] * 9.81, moments)
    p = parameter_vector(dict(vehicle_values(name), aero=False))
    s = hovering(name, speeds)
    d = multirotor_rates(s, tuple(speeds), (0.0,) * 3, (0.0,) * 3, p)
    assert d[10 + axis] == pytest.approx(1e-3 / v[("Ixx", "Iyy")[axis]], rel=1e-12)
    x, angles = sk.PYTHON.multirotor_step(s, (0.0,) * 3, tuple(speeds), (0.0,) * 3,
                                          (0.0,) * 3, p, 0.1, 1e-4)
    assert angles[axis] > 1e-3 and abs(angles[1 - axis]) < 1e-9


@pytest.mark.parametrize("name", ["hummingbird", "crazyflie", "cf2x_L250"])
def test_rotor_1_faster_turns_the_way_its_direction_says(name):
    """docs/vehicle.md: rotor i's drag torque on the body is rotor_direction_i Q_i e3;
    rotor 1 faster than the others (direction +1 on RotorPy's sets, -1 on cf2x_L250)
    gives r' = direction_1 (Q(w1) - Q(w)) / Izz, and psi follows its sign."""
    v = VEHICLES[name]
    values = dict(vehicle_values(name), aero=False)
    p = parameter_vector(values)
    w0 = 0.5 * v["rotor_speed_max"]
    speeds = (1.1 * w0, w0, w0, w0)
    s = hovering(name, speeds)
    d = multirotor_rates(s, speeds, (0.0,) * 3, (0.0,) * 3, p)
    if v["thrust_curve"] == "quadratic":
        torque = v["k_m"] * (speeds[0] ** 2 - w0 ** 2)
    else:
        a, b, c = v["rpm2torque"]
        n1, n = speeds[0] * RPM_PER_RAD_S, w0 * RPM_PER_RAD_S
        torque = b * (n1 - n) + c * (n1 ** 2 - n ** 2)
    direction = v["rotor_directions"][0]
    assert d[12] == pytest.approx(direction * torque / v["Izz"], rel=1e-9)
    _, angles = sk.PYTHON.multirotor_step(s, (0.0,) * 3, speeds, (0.0,) * 3, (0.0,) * 3,
                                          p, 0.05, 1e-4)
    assert np.sign(angles[2]) == direction and abs(angles[2]) > 1e-4


@pytest.mark.parametrize("name", list(VEHICLES))
def test_hover_speed_balances_weight(name):
    """sqrt(m g / (4 k_eta)) on every rotor: thrust = weight, so v' = 0 (to rounding);
    1 % slower and the vehicle sinks at 4 k_eta w^2 / m - g. cf2x_L250's curve is
    drone-models' polynomial: its hover speed solves 4 (a + b n + c n^2) = m g."""
    v = VEHICLES[name]
    p = parameter_vector(vehicle_values(name))
    if v["thrust_curve"] == "quadratic":
        w = hover_speed(name)
    else:
        a, b, c = v["rpm2thrust"]
        n = (-b + sqrt(b * b - 4 * c * (a - v["mass"] * 9.81 / 4))) / (2 * c)
        w = n / RPM_PER_RAD_S
    d = multirotor_rates(hovering(name, (w,) * 4), (w,) * 4, (0.0,) * 3, (0.0,) * 3, p)
    assert max(abs(x) for x in d) < 1e-12
    if v["thrust_curve"] == "quadratic":
        slow = 0.99 * w
        d = multirotor_rates(hovering(name, (slow,) * 4), (slow,) * 4, (0.0,) * 3,
                             (0.0,) * 3, p)
        assert d[5] == pytest.approx(4 * v["k_eta"] * slow ** 2 / v["mass"] - 9.81,
                                     rel=1e-12)


def test_matched_disturbance_adds_to_body_angular_acceleration():
    p = parameter_vector(vehicle_values("paper"))
    w = hover_speed("paper")
    s = (0.0,) * 6 + (0.1, -0.2, 0.3, 0.927) + (0.4, -0.5, 0.6) + (w, 1.1 * w, w, 0.9 * w)
    base = multirotor_rates(s, (w,) * 4, (1.0, 2.0, 3.0), (0.0,) * 3, p)
    with_d2 = multirotor_rates(s, (w,) * 4, (1.0, 2.0, 3.0), (0.5, -1.5, 2.5), p)
    assert with_d2[:10] == base[:10] and with_d2[13:] == base[13:]
    assert np.allclose(np.subtract(with_d2[10:13], base[10:13]), (0.5, -1.5, 2.5),
                       rtol=0, atol=1e-13)


# -- the FMU through the master ---------------------------------------------------------

def run_hover(fmu_dir, **kwargs):
    from orchestrator.api import run
    result = run(str(HOVER), fmu_dir=fmu_dir, **kwargs)
    assert result.error is None, result.error
    return result.rows


def test_hover_scenario_holds_altitude(fmu_dir):
    """hover_open_loop.toml: 1 s at the hover speed. Measured: x, y, z stay exactly 0
    (thrust and weight cancel to the last bit); the bound 1e-12 m leaves rounding
    room for another libm."""
    rows = run_hover(fmu_dir)
    assert len(rows) == 1001 and rows["time"][-1] == 1.0
    for c in ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi"):
        assert np.abs(rows[f"plant.{c}"]).max() <= 1e-12, c
    assert np.all(rows["plant.rotor_speed_1"] == hover_speed("hummingbird"))


H = hover_speed("hummingbird")
#: unequal commands, a wind and a tumbling start: every term of the model moves
MOTION = {"plant.rotor_speed_cmd_1": 1.02 * H, "plant.rotor_speed_cmd_2": 0.99 * H,
          "plant.rotor_speed_cmd_3": 1.01 * H, "plant.rotor_speed_cmd_4": 0.985 * H,
          "plant.wind_x": 2.0, "plant.wind_y": -1.0, "plant.wind_z": 0.5,
          "plant.p0": 0.3, "plant.q0": -0.2, "plant.r0": 0.5, "plant.phi0": 0.1,
          "plant.theta0": -0.05, "plant.d2_psi": 0.2}


@pytest.mark.parametrize("kernel", ["compiled", "python"])
def test_fmu_follows_rotorpys_integration(fmu_dir, kernel):
    """The FMU at 10 ms communication steps against RotorPy's Multirotor.step over the
    same 10 ms steps (DOP853, rtol = atol = 1e-12; its renormalisation after each
    step is ours), 1 s, with the commands, wind and start of MOTION. The matched
    disturbance d2 has no RotorPy input: its d2_psi enters RotorPy's w' through a
    _s_dot_fn wrapper. Measured: position 1.5e-13 m, quaternion 3.3e-14, body
    rates 2.3e-12 rad/s, rotor speeds 3.4e-9 rad/s (over 1.2 m of travel). What
    limits it is our RK4 at internal_step = 1e-4 s on the 5 ms rotor lag: at 2.5e-5 s
    the rotor speeds come 81 times closer. Bounds: 10 times the measured figures."""
    from rotorpy.vehicles.multirotor import Multirotor
    rows = run_hover(fmu_dir, step=1e-2, values=dict(MOTION, **{"plant.kernel": kernel}))
    truth = Multirotor(rotorpy_params("hummingbird"),
                       integrator_kwargs={"method": "DOP853", "rtol": 1e-12, "atol": 1e-12})
    plain = truth._s_dot_fn

    def with_d2(t, s, cmd):
        d = plain(t, s, cmd)
        d[12] += MOTION["plant.d2_psi"]
        return d
    truth._s_dot_fn = with_d2
    w, x, y, z = quaternion_from_euler(0.1, -0.05, 0.0)
    state = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([x, y, z, w]),
             "w": np.array([0.3, -0.2, 0.5]), "wind": np.array([2.0, -1.0, 0.5]),
             "rotor_speeds": np.full(4, H)}
    cmd = np.array([MOTION[f"plant.rotor_speed_cmd_{i}"] for i in range(1, 5)])
    ref = []
    for _ in range(100):
        state = truth.step(state, {"cmd_motor_speeds": cmd}, 1e-2)
        ref.append(np.concatenate([state[k] for k in ("x", "q", "w", "rotor_speeds")]))
    ref = np.array(ref)
    ours = np.column_stack([rows[f"plant.{c}"][1:] for c in
                            ("x", "y", "z", "qx", "qy", "qz", "qw", "p", "q", "r")
                            + tuple(f"rotor_speed_{i}" for i in range(1, 5))])
    assert np.abs(ref[:, :3]).max() > 1.0              # it moved
    for (a, b), bound in (((0, 3), 1.5e-12), ((3, 7), 3.3e-13), ((7, 10), 2.3e-11),
                          ((10, 14), 3.4e-8)):
        assert np.abs(ours[:, a:b] - ref[:, a:b]).max() <= bound, (a, b)


def test_vehicle_parameter_loads_the_set_and_overrides_win(fmu_dir):
    """vehicle = "crazyflie" at its own hover speed holds altitude; a mass set beside
    it overrides the set's (and the vehicle then sinks at T/m - g; aero off, so that
    no rotor drag brakes the fall)."""
    w = hover_speed("crazyflie")
    values = {"plant.vehicle": "crazyflie", "plant.aero": False}
    values.update({f"plant.rotor_speed{k}_{i}": w for i in range(1, 5)
                   for k in ("0", "_cmd")})
    rows = run_hover(fmu_dir, stop_time=0.2, values=values)
    assert np.abs(rows["plant.z"]).max() <= 1e-12
    rows = run_hover(fmu_dir, stop_time=0.2, values=dict(values, **{"plant.mass": 0.04}))
    accel = 4 * VEHICLES["crazyflie"]["k_eta"] * w * w / 0.04 - 9.81
    assert rows["plant.z"][-1] == pytest.approx(0.5 * accel * 0.2 ** 2, rel=1e-9)


@pytest.mark.parametrize("setting, reasons", [
    (["plant.mass=-1", "plant.rotor_direction_2=0.5"],
     ["plant: mass=-1.0 must be positive", "plant: rotor_direction_2=0.5 must be 1 or -1"]),
    (["plant.vehicle=bumblebee"],
     ["plant: vehicle='bumblebee' must be one of 'hummingbird', 'crazyflie', "
      "'cf2x_L250', 'paper'"]),
    (["plant.rotor_speed_max=100"],
     [f"plant: rotor_speed0_{i}=469.2042233735731 must be in [rotor_speed_min, "
      "rotor_speed_max] = [0.0, 100.0]" for i in range(1, 5)]),
    (["plant.k_flap=-0.1", "plant.rotor_speed0_3=-1", "plant.kernel=fast"],
     ["plant: k_flap=-0.1 must be non-negative", "plant: rotor_speed0_3=-1.0 must be "
      "in [rotor_speed_min, rotor_speed_max] = [0.0, 1500.0]",
      "plant: kernel='fast' must be 'compiled' or 'python'"]),
    (["plant.tau_m=0", "plant.thrust_curve=cubic", "plant.internal_step=-1"],
     ["plant: tau_m=0.0 must be positive", "plant: internal_step=-1.0 must be positive",
      "plant: thrust_curve='cubic' must be 'quadratic' or 'rpm_polynomial'"]),
])
def test_bad_parameters_are_refused_in_one_line(fmu_dir, tmp_path, setting, reasons):
    args = [sys.executable, "-m", "orchestrator", "run", str(HOVER), "--fmu-dir",
            str(fmu_dir), "--output-file", str(tmp_path / "out.csv")]
    for s in setting:
        args += ["--set", s]
    p = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr
    # only the error line: the command may also report what killed runs left
    lines = [line for line in p.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("error: plant: fmi2ExitInitializationMode at t=0 s")
    logged = lines[0].split("returned fatal: ", 1)[1].split("; ")
    assert [m for m in logged if m.startswith("plant: ")
            and "parameters refused" not in m] == reasons


@pytest.mark.parametrize("values", [
    MOTION,
    dict(MOTION, **{"plant.vehicle": "paper", "plant.aero": False, "plant.k_d": 1e-4}),
    {"plant.vehicle": "cf2x_L250", "plant.mass": 0.05, "plant.wind_y": 1.5,
     **{f"plant.rotor_speed{k}_{i}": 1900.0 + 10 * i for i in range(1, 5)
        for k in ("0", "_cmd")}},
], ids=["hummingbird", "paper", "cf2x_L250"])
def test_native_multirotor_is_the_pythonfmu_run(native_fmu_dir, fmu_dir, values):
    """The native FMU (fmus/native.py: the same kernel in C, the vehicle sets as a
    generated table, the host's values over them) gives the pythonfmu FMU's rows bit
    for bit."""
    native, twin = (run_hover(d, values=values) for d in (native_fmu_dir, fmu_dir))
    assert native.dtype == twin.dtype
    for name in twin.dtype.names:
        assert np.array_equal(native[name], twin[name]), name
    assert np.abs(twin["plant.x"]).max() > 1e-3 or np.abs(twin["plant.y"]).max() > 1e-3


def test_parameter_layout_is_the_c_twins():
    """multirotor.c's enum reads the flat tuple at these indices."""
    text = (ROOT / "astftsmc" / "csrc" / "multirotor.c").read_text()
    for c_name, name in (("MR_ROTOR_XY = 5", "rotor_x_1"), ("MR_DIRECTION = 13",
                         "rotor_direction_1"), ("MR_CURVE = 17", "thrust_curve"),
                         ("MR_RPM2THRUST = 20", "rpm2thrust_0"),
                         ("MR_RPM2TORQUE = 23", "rpm2torque_0"), ("MR_TAU_M = 26", "tau_m"),
                         ("MR_C_D = 29", "c_Dx"), ("MR_AERO = 36", "aero")):
        assert c_name in text and PARAMETERS.index(name) == int(c_name.split("= ")[1])
    assert N_PARAMETERS == compiled.MULTIROTOR_PARAMETERS == 37
