"""The third-party FMUs (fmus/thirdparty/): each co-simulated by our master gives what
the library gives called directly (RotorPy's Multirotor.step, SE3Control.update,
drone-controllers' Mellinger stages), and RotorPy's SE3 flying RotorPy's vehicle
through our master agrees with RotorPy's own simulate. They need the vehicle extra:
skipped without it, failed under CI=true (tests/needs.py)."""

import numpy as np
import pytest
from orchestrator.api import run

import needs

ROTORS = (1, 2, 3, 4)
STATE = ("x", "y", "z", "vx", "vy", "vz", "qx", "qy", "qz", "qw", "p", "q", "r")
REFERENCE = ("x_ref", "y_ref", "z_ref", "vx_ref", "vy_ref", "vz_ref", "ax_ref", "ay_ref",
             "az_ref", "jx_ref", "jy_ref", "jz_ref", "sx_ref", "sy_ref", "sz_ref",
             "yaw_ref", "dyaw_ref")


@pytest.fixture(scope="module")
def fmus(fmu_dir):
    """The folder of the session's FMUs, which has the three third-party ones where
    the vehicle extra imports (tests/conftest.py)."""
    needs.module("rotorpy", "the vehicle extra")
    needs.module("drone_controllers", "the vehicle extra")
    return fmu_dir


def write_table(path, times, columns):
    """An input table in FMPy's format; repr() so every value reads back exactly."""
    names = list(columns)
    lines = [",".join(["time"] + names)]
    for k, t in enumerate(times):
        lines.append(",".join([repr(float(t))] + [repr(float(columns[n][k])) for n in names]))
    path.write_text("\n".join(lines) + "\n")
    return path


def scenario(tmp_path, fmus, text, name="s"):
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace("FMUS", str(fmus)))
    return path


def column(result, name):
    return np.asarray(result.rows[name], dtype=float)


# -- the plant ---------------------------------------------------------------------------

def plant_commands(rng, hover, n):
    """Rotor speed commands held for a few steps each, around hover, and wind."""
    held = np.repeat(rng.uniform(0.85, 1.15, size=(n // 5 + 1, 4)) * hover, 5, axis=0)[:n]
    wind = np.repeat(rng.uniform(-3, 3, size=(n // 10 + 1, 3)), 10, axis=0)[:n]
    return held, wind


@pytest.mark.parametrize("vehicle,aero", [("hummingbird", True), ("crazyflie", True),
                                          ("hummingbird", False)])
def test_the_plant_steps_as_rotorpy_s_multirotor_step(fmus, tmp_path, vehicle, aero):
    """Each communication step of RotorPyMultirotor is RotorPy's Multirotor.step over
    the same held commands and wind, from the same start: every state output equals
    the library's bit for bit, and the Euler outputs are the Z-Y-X
    angles of its quaternion (scipy) whose rates map to its body rates."""
    from rotorpy.vehicles.multirotor import Multirotor
    from scipy.spatial.transform import Rotation
    from astftsmc.third_party import ROTORPY_VEHICLES
    import importlib
    params = importlib.import_module(ROTORPY_VEHICLES[vehicle]).quad_params
    hover = np.sqrt(params["mass"] * 9.81 / (4 * params["k_eta"]))
    h, n = 2.0 ** -7, 40     # every grid time exact in binary and in ns
    rng = np.random.default_rng(20)
    commands, wind = plant_commands(rng, hover, n + 1)
    times = np.arange(n + 1) * h
    table = {f"rotor_speed_cmd_{i}": commands[:, i - 1] for i in ROTORS}
    table |= {f"wind_{a}": wind[:, j] for j, a in enumerate("xyz")}
    write_table(tmp_path / "commands.csv", times, table)
    start = dict(x0=0.3, y0=-0.2, z0=1.0, vx0=0.5, vy0=0.1, vz0=-0.2, phi0=0.1,
                 theta0=-0.2, psi0=3.0, p0=0.3, q0=-0.4, r0=1.5)
    sets = "\n".join(f"{k} = {v!r}" for k, v in start.items())
    result = run(scenario(tmp_path, fmus, f"""
[experiment]
stop_time = {n * h!r}
step = {h!r}
[components.plant]
fmu = "FMUS/RotorPyMultirotor.fmu"
[components.plant.parameters]
vehicle = "{vehicle}"
aero = {str(aero).lower()}
{sets}
[inputs]
plant = "commands.csv"
"""))
    assert result.error is None, result.error
    # the library starts from the FMU's start quaternion (row 0), so that the runs
    # are comparable bit for bit; that quaternion is scipy's of the Euler angles
    q0 = np.array([column(result, f"plant.{c}")[0] for c in ("qx", "qy", "qz", "qw")])
    w, x, y, z = _quaternion_from_euler(start["phi0"], start["theta0"], start["psi0"])
    assert np.abs(q0 - [x, y, z, w]).max() < 1e-15
    state = {"x": np.array([start["x0"], start["y0"], start["z0"]]),
             "v": np.array([start["vx0"], start["vy0"], start["vz0"]]),
             "q": q0, "w": np.array([start["p0"], start["q0"],
                                                          start["r0"]]),
             "wind": np.zeros(3), "rotor_speeds": np.full(4, hover)}
    vehicle_ = Multirotor(params, initial_state=state, control_abstraction="cmd_motor_speeds",
                          aero=aero)
    expected = [state]
    for k in range(n):
        state = dict(state, wind=wind[k])
        state = vehicle_.step(state, {"cmd_motor_speeds": commands[k]}, h)
        expected.append(state)
    pick = {"x": ("x", "y", "z"), "v": ("vx", "vy", "vz"), "q": ("qx", "qy", "qz", "qw"),
            "w": ("p", "q", "r"), "rotor_speeds": tuple(f"rotor_speed_{i}" for i in ROTORS)}
    for key, names in pick.items():
        want = np.array([s[key] for s in expected])
        got = np.column_stack([column(result, f"plant.{n_}") for n_ in names])
        # bit for bit: on a grid of 1/128 s every time is exact in binary and in ns,
        # so the table gives each row's values exactly (at 5 ms the interpolation at
        # an ulp's offset moved a command by a fraction of its jump: 2.3e-15 relative)
        assert np.array_equal(got, want), (key, np.abs(got - want).max())
    q = np.column_stack([column(result, f"plant.{n_}") for n_ in pick["q"]])
    zyx = Rotation.from_quat(q).as_euler("ZYX")
    euler = np.column_stack([column(result, f"plant.{a}") for a in ("phi", "theta", "psi")])
    wrapped = np.angle(np.exp(1j * (euler - zyx[:, ::-1])))
    assert np.abs(wrapped).max() < 1e-12
    phi, theta = euler[:, 0], euler[:, 1]
    dphi, dtheta, dpsi = (column(result, f"plant.d{a}") for a in ("phi", "theta", "psi"))
    body = np.column_stack([dphi - np.sin(theta) * dpsi,
                            np.cos(phi) * dtheta + np.sin(phi) * np.cos(theta) * dpsi,
                            -np.sin(phi) * dtheta + np.cos(phi) * np.cos(theta) * dpsi])
    rates = np.column_stack([column(result, f"plant.{n_}") for n_ in ("p", "q", "r")])
    assert np.abs(body - rates).max() < 1e-12


def _quaternion_from_euler(phi, theta, psi):
    """(w, x, y, z) of Z-Y-X angles, by scipy: not the FMU's own conversion."""
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_euler("ZYX", [psi, theta, phi]).as_quat()
    return w, x, y, z


# -- the controllers ---------------------------------------------------------------------

H = 2.0 ** -7       # a grid whose times are exact: each table row reaches the FMU as written


def random_states_and_references(rng, n):
    """n rows of vehicle states near hover and references near them."""
    q = rng.normal(size=(n, 4)) * [0.15, 0.15, 0.6, 0] + [0, 0, 0, 1]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rows = {n_: rng.uniform(-1, 1, n) for n_ in ("x", "y", "vx", "vy", "vz")}
    rows |= {"z": rng.uniform(0.5, 2, n), "p": rng.uniform(-2, 2, n),
             "q": rng.uniform(-2, 2, n), "r": rng.uniform(-1, 1, n)}
    rows |= dict(zip(("qx", "qy", "qz", "qw"), q.T))
    rows |= {n_: rng.uniform(-1, 1, n) for n_ in REFERENCE}
    rows["z_ref"] = rng.uniform(0.5, 2, n)
    rows["yaw_ref"] = rng.uniform(-3, 3, n)
    return rows


def run_controller(tmp_path, fmus, fmu, rows, n, step_multiple=1, sets=""):
    write_table(tmp_path / "inputs.csv", np.arange(n) * H, rows)
    result = run(scenario(tmp_path, fmus, f"""
[experiment]
stop_time = {(n - 1) * H!r}
step = {H!r}
[components.controller]
fmu = "FMUS/{fmu}.fmu"
step_multiple = {step_multiple}
[components.controller.parameters]
{sets}
[inputs]
controller = "inputs.csv"
"""))
    assert result.error is None, result.error
    return result


@pytest.mark.parametrize("vehicle", ["hummingbird", "crazyflie"])
def test_se3_control_outputs_are_rotorpy_s_update(fmus, tmp_path, vehicle):
    """At every communication point SE3Control's outputs are SE3Control.update of the
    inputs set there, bit for bit (rotor speeds, thrust, moments)."""
    import importlib
    from rotorpy.controllers.quadrotor_control import SE3Control
    from astftsmc.third_party import ROTORPY_VEHICLES
    n = 40
    rows = random_states_and_references(np.random.default_rng(5), n)
    result = run_controller(tmp_path, fmus, "SE3Control", rows, n,
                            sets=f'vehicle = "{vehicle}"')
    controller = SE3Control(importlib.import_module(ROTORPY_VEHICLES[vehicle]).quad_params)
    for k in range(n):
        r = {key: v[k] for key, v in rows.items()}
        v3 = lambda *names: np.array([r[m] for m in names])  # noqa: E731
        u = controller.update(k * H, {"x": v3("x", "y", "z"), "v": v3("vx", "vy", "vz"),
                                      "q": v3("qx", "qy", "qz", "qw"),
                                      "w": v3("p", "q", "r")},
                              {"x": v3(*REFERENCE[0:3]), "x_dot": v3(*REFERENCE[3:6]),
                               "x_ddot": v3(*REFERENCE[6:9]), "x_dddot": v3(*REFERENCE[9:12]),
                               "x_ddddot": v3(*REFERENCE[12:15]), "yaw": r["yaw_ref"],
                               "yaw_dot": r["dyaw_ref"]})
        want = list(u["cmd_motor_speeds"]) + [u["cmd_thrust"]] + list(u["cmd_moment"])
        got = [column(result, f"controller.{c}")[k] for c in
               ("rotor_speed_cmd_1", "rotor_speed_cmd_2", "rotor_speed_cmd_3",
                "rotor_speed_cmd_4", "thrust", "tau_x", "tau_y", "tau_z")]
        assert got == want, k


def test_mellinger_outputs_are_drone_controllers_stages(fmus, tmp_path):
    """Mellinger at 128 Hz (its ctrl_freq, one call per communication step) gives
    drone-controllers' state2attitude -> attitude2force_torque ->
    force_torque2rotor_vel on the same sequence, with their integral errors and
    previous rates carried from call to call, to rounding: the rotor speeds
    converted from rpm to rad/s and put in RotorPy's numbering (their M4, M1, M2,
    M3), thrust and torques as returned."""
    from drone_controllers import parametrize
    from drone_controllers.mellinger import (attitude2force_torque, force_torque2rotor_vel,
                                             state2attitude)
    n, freq = 30, 1 / H
    rows = random_states_and_references(np.random.default_rng(7), n)
    rows["z"] = rows["z_ref"] + np.random.default_rng(8).uniform(-0.05, 0.05, n)
    result = run_controller(tmp_path, fmus, "Mellinger", rows, n, sets=f"ctrl_freq = {freq!r}")
    stages = [parametrize(f, "cf2x_L250") for f in (state2attitude, attitude2force_torque,
                                                     force_torque2rotor_vel)]
    int_pos = int_att = prev = None
    for k in range(n):
        r = {key: v[k] for key, v in rows.items()}
        v3 = lambda *names: np.array([r[m] for m in names])  # noqa: E731
        pos, vel, quat, w = (v3("x", "y", "z"), v3("vx", "vy", "vz"),
                             v3("qx", "qy", "qz", "qw"), v3("p", "q", "r"))
        cmd = np.array([r[m] for m in REFERENCE[:9]] + [r["yaw_ref"], 0, 0, r["dyaw_ref"]])
        rpyt, int_pos = stages[0](pos, quat, vel, w, cmd, ctrl_errors=None if int_pos is None
                                  else (int_pos,), ctrl_freq=freq)
        force, torque, int_att = stages[1](pos, quat, vel, w, rpyt, prev_ang_vel=prev,
                                           ctrl_errors=None if int_att is None
                                           else (int_att,), ctrl_freq=freq)
        prev = w
        rpm = stages[2](force, torque)
        want = [rpm[3] * np.pi / 30, rpm[0] * np.pi / 30, rpm[1] * np.pi / 30,
                rpm[2] * np.pi / 30, force[0], *torque]
        got = [column(result, f"controller.{c}")[k] for c in
               ("rotor_speed_cmd_1", "rotor_speed_cmd_2", "rotor_speed_cmd_3",
                "rotor_speed_cmd_4", "thrust", "tau_x", "tau_y", "tau_z")]
        # the conversion's rounding only (pi / 30 here, 2 pi / 60 there: measured
        # 1.7e-16 relative on the rotor speeds; the rest bit for bit)
        np.testing.assert_allclose(got[:4], want[:4], rtol=4e-16, atol=0, err_msg=str(k))
        assert got[4:] == want[4:], k


# -- closed loop -------------------------------------------------------------------------

def circle_table(path, times, radius, freq, center):
    """RotorPy's ThreeDCircularTraj sampled at ``times`` as the controller's table."""
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    traj = ThreeDCircularTraj(center=np.array(center), radius=np.array(radius),
                              freq=np.array(freq))
    flats = [traj.update(t) for t in times]
    keys = ("x", "x_dot", "x_ddot", "x_dddot", "x_ddddot")
    columns = {name: [f[key][i] for f in flats]
               for j, key in enumerate(keys) for i, name in enumerate(REFERENCE[3 * j:3 * j + 3])}
    columns |= {"yaw_ref": [f["yaw"] for f in flats], "dyaw_ref": [f["yaw_dot"] for f in flats]}
    write_table(path, times, columns)
    return traj


def test_se3_on_rotorpy_s_vehicle_co_simulated_agrees_with_rotorpy_s_simulate(fmus, tmp_path):
    """RotorPyMultirotor + SE3Control + RotorPy's circle (an input table) co-simulated
    by our Gauss-Seidel master over 3 s, against rotorpy.simulate with the same
    vehicle, controller and trajectory at the same step. Their loop updates the
    controller once per step on the state at its start and steps the vehicle with
    that command; ours exchanges at each communication point in the same order (the
    plant has no feedthrough, the controller has), so at equal steps the two are the
    same computation: measured 0 difference (bit for bit); a grid of 1/128 s keeps
    every time exact on both sides (their time is a running sum of the step)."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.estimators.nullestimator import NullEstimator
    from rotorpy.sensors.external_mocap import MotionCapture
    from rotorpy.sensors.imu import Imu
    from rotorpy.simulate import simulate
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.wind.default_winds import NoWind
    from rotorpy.world import World
    t_final, n = 3.0, 384
    times = np.arange(n + 1) * H
    traj = circle_table(tmp_path / "circle.csv", times, radius=(1, 1, 0),
                        freq=(0.2, 0.2, 0), center=(0, 0, 1))
    result = run(scenario(tmp_path, fmus, f"""
connections = ["plant -> controller", "controller -> plant"]
[experiment]
stop_time = {t_final!r}
step = {H!r}
[components.plant]
fmu = "FMUS/RotorPyMultirotor.fmu"
parameters = {{ x0 = 1.0, z0 = 1.0 }}
[components.controller]
fmu = "FMUS/SE3Control.fmu"
[inputs]
controller = "circle.csv"
"""))
    assert result.error is None, result.error
    hover = np.sqrt(quad_params["mass"] * 9.81 / (4 * quad_params["k_eta"]))
    start = {"x": np.array([1.0, 0, 1]), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]),
             "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, hover)}
    vehicle = Multirotor(quad_params, initial_state=start)
    time, state, *_ = simulate(
        World.empty((-3, 3, -3, 3, -3, 3)), start, vehicle, SE3Control(quad_params), traj,
        NoWind(), Imu(sampling_rate=1 / H), MotionCapture(sampling_rate=1 / H), NullEstimator(),
        t_final, H, 0.25, False, terminate=False)
    assert len(time) == n + 1 and time[-1] == t_final
    ours = np.column_stack([column(result, f"plant.{a}") for a in "xyz"])
    assert np.array_equal(ours, state["x"]), np.abs(ours - state["x"]).max()
    q = np.column_stack([column(result, f"plant.{c}") for c in ("qx", "qy", "qz", "qw")])
    assert np.array_equal(q, state["q"])
    # and it flies the circle (what makes the agreement worth having): within 7 cm
    # of RotorPy's reference after 2 s (measured 5.6 cm: SE3's lag behind a 1.26 m/s
    # circle with the Hummingbird's drag; 25 % margin)
    late = times >= 2.0
    reference = np.array([traj.update(t)["x"] for t in times[late]])
    assert np.linalg.norm(ours[late] - reference, axis=1).max() < 0.07


def test_mellinger_flies_rotorpy_s_crazyflie(fmus, tmp_path):
    """Mellinger (drone-controllers' cf2x_L250 gains and thrust curve) on RotorPy's
    Crazyflie, co-simulated at its 500 Hz over 3 s of a slow circle: it tracks, which
    a wrong rotor numbering, spin direction or rpm conversion would not allow (each
    of those breaks it: checked by swapping rotors 1 and 2, and by leaving the
    speeds in rpm)."""
    h, t_final = 2e-3, 3.0
    times = np.arange(round(t_final / h) + 1) * h
    traj = circle_table(tmp_path / "circle.csv", times, radius=(0.3, 0.3, 0),
                        freq=(0.2, 0.2, 0), center=(0, 0, 1))
    result = run(scenario(tmp_path, fmus, f"""
connections = ["plant -> controller", "controller -> plant"]
[experiment]
stop_time = {t_final!r}
step = {h!r}
[components.plant]
fmu = "FMUS/RotorPyMultirotor.fmu"
parameters = {{ vehicle = "crazyflie", x0 = 0.3, z0 = 1.0 }}
[components.controller]
fmu = "FMUS/Mellinger.fmu"
parameters = {{ ctrl_freq = 500.0 }}
[inputs]
controller = "circle.csv"
"""))
    assert result.error is None, result.error
    ours = np.column_stack([column(result, f"plant.{a}") for a in "xyz"])
    reference = np.array([traj.update(t)["x"] for t in times])
    error = np.linalg.norm(ours - reference, axis=1)
    tilt = np.hypot(column(result, "plant.phi"), column(result, "plant.theta"))
    # measured: 2.0 cm after the first second (6.3 cm before: the start from rest on
    # a moving reference), tilt at most 0.21 rad; 25 % margins
    assert error[times >= 1].max() < 0.025
    assert tilt.max() < 0.27


# -- without the vehicle extra -----------------------------------------------------------

def _without(tmp_path, package):
    """An environment whose Python cannot import ``package`` (a stub that raises
    ImportError shadows it), this checkout first."""
    import os
    stub = tmp_path / "stub" / package
    stub.mkdir(parents=True)
    (stub / "__init__.py").write_text(f'raise ImportError("No module named {package}")\n')
    return dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(tmp_path / "stub"), os.environ["PYTHONPATH"]]))


@pytest.mark.parametrize("fmu,package", [("RotorPyMultirotor", "rotorpy"),
                                         ("SE3Control", "rotorpy"),
                                         ("Mellinger", "drone_controllers")])
def test_without_the_package_the_fmu_refuses_in_one_line(fmus, tmp_path, fmu, package):
    """A host without the package: the run stops at the FMU's instantiation with one
    line naming the FMU, the package and the command that installs it."""
    from independent import orchestrator_cli
    path = scenario(tmp_path, fmus, f"""
[experiment]
stop_time = 0.01
step = 0.005
[components.c]
fmu = "FMUS/{fmu}.fmu"
""")
    done = orchestrator_cli("run", path, "--output-file", tmp_path / "out.csv",
                            env=_without(tmp_path, package), timeout=120)
    assert done.returncode == 1
    # (the command may also report removing leftovers of other processes' dead runs)
    lines = [line for line in done.stderr.splitlines() if line.startswith("error")]
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert lines[0].startswith("error: c: fmi2Instantiate returned error")
    assert f"{fmu}: {package} cannot be imported in this Python" in lines[0]
    assert 'pip install -e ".[vehicle]"' in lines[0]


def test_build_fmus_leaves_them_out_saying_how_to_install(tmp_path):
    """Without the vehicle extra build_fmus.py builds every other FMU and says in one
    line why the third-party ones are not built and how to install what they need."""
    import subprocess
    import sys
    from fmus.build import FMUS, THIRD_PARTY_FMUS
    code = ("from fmus.build import models_to_build; m, note = models_to_build([]); "
            "print(m); print(note)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_without(tmp_path, "drone_models"), timeout=120)
    models, note = done.stdout.strip().splitlines()
    assert models == repr(list(FMUS))
    assert note.startswith(f"third-party FMUs ({', '.join(THIRD_PARTY_FMUS)}) skipped: ")
    assert note.endswith(": the vehicle extra: drone_models cannot be imported in this "
                         "Python (No module named drone_models): pip install -e "
                         '".[vehicle]"'), note
    # with it, they are built too
    for package in ("rotorpy", "drone_models", "drone_controllers"):
        needs.module(package, "the vehicle extra")
    from fmus.build import models_to_build
    assert models_to_build([]) == (list(FMUS) + list(THIRD_PARTY_FMUS), None)


def test_mellinger_refuses_a_step_other_than_its_rate(fmus, tmp_path):
    """Their integrators and rate derivative take 1 / ctrl_freq as the interval: a
    communication step of another length stops the run, saying which."""
    result = run(scenario(tmp_path, fmus, """
[experiment]
stop_time = 0.01
step = 0.001
[components.controller]
fmu = "FMUS/Mellinger.fmu"
parameters = { ctrl_freq = 500.0 }
"""))
    assert result.n_rows == 1
    # pythonfmu answers a do_step that returns False with fmi2Discard
    assert "controller: fmi2DoStep at t=0 s returned discard: controller: at t=0.0 a " \
           "communication step of 0.001 s; this controller runs at ctrl_freq=500.0 " \
           "Hz, so every step must be 0.002 s (step_multiple x base step)" \
           in str(result.error), result.error
