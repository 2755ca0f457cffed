"""The compiled step kernels (astftsmc/csrc, bound by astftsmc.compiled) against the
Python ones (astftsmc.step_kernels): per call, inside the FMUs, over the whole Case 2
co-simulation, and the FMUs' fallback when the library is missing or cannot load.

Measured on the development machine (x86-64, gcc 12.2, glibc; -O2
-ffp-contract=off -fno-fast-math): every kernel agrees with its Python twin BIT FOR
BIT on every random and corner case below, and so does the whole 20 s Case 2 run.
Both sides perform the same IEEE operations in the same order and call the same libm
(pow, sin, cos, atan2, asin, log, sqrt), so identity is what to expect; the tests
assert it, and also the brief's 1e-13 relative bound, which is what would remain
should another libm or compiler round one pow differently.

A test that needs a C compiler skips without one, except with CI=true: there it fails.
"""

import math
import os
import shutil
import time
import zipfile
from ctypes import byref
from pathlib import Path

import numpy as np
import pytest

from astftsmc import compiled
from astftsmc import step_kernels as sk
from astftsmc.paper import ASTSMC_ROBUSTNESS, CASE2, astntsmc_settings, pid_settings
from astftsmc.rigid_body import quaternion_from_euler
from astftsmc.signals import DisturbanceProfile, Harmonic
from independent import memoized

ROOT = Path(__file__).resolve().parent.parent
IN_CI = os.environ.get("CI") == "true"
N_RANDOM = 250            # random calls per kernel (the brief asks for >= 200)
REL_TOL = 1e-13


def needs_compiler(reason):
    if IN_CI:
        pytest.fail(f"CI=true: the compiled kernels are required ({reason})")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def C(tmp_path_factory):
    """The compiled kernels, built here from astftsmc/csrc."""
    try:
        path = compiled.compile_library(tmp_path_factory.mktemp("kernels"))
    except compiled.CompilerError as e:
        needs_compiler(f"no C compiler: {e}")
    return compiled.load(path)


P = sk.PYTHON


def flat(value):
    """Every float of a nested result, in order (None for 'no lock')."""
    if value is None:
        return []
    if isinstance(value, (tuple, list)):
        return [v for item in value for v in flat(item)]
    return [value]


def assert_agree(python, compiled_, what):
    """Same structure, bit-identical floats (and within REL_TOL, the brief's bound)."""
    a, b = flat(python), flat(compiled_)
    assert (python is None) == (compiled_ is None) or len(a) == len(b), what
    assert len(a) == len(b), what
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    scale = np.maximum(np.abs(a), np.finfo(float).tiny)
    assert np.all(np.abs(a - b) <= REL_TOL * scale), (what, a, b)
    # Bit identity (measured): the same operations in the same order, the same libm.
    assert a.tobytes() == b.tobytes(), (what, a - b)


# -- per-call agreement on random states and inputs ------------------------------------

J_CONTROLLER = CASE2.J_controller
LAW_PARAMETERS = {
    sk.ASTFTSMC_LAW: sk.law_parameters(sk.ASTFTSMC_LAW, CASE2.gains, J_CONTROLLER, True),
    sk.ASTSMC_LAW: sk.law_parameters(sk.ASTSMC_LAW, ASTSMC_ROBUSTNESS[0], J_CONTROLLER),
    sk.ASTNTSMC_LAW: sk.law_parameters(sk.ASTNTSMC_LAW, astntsmc_settings(CASE2)[0],
                                       J_CONTROLLER),
    sk.PID_LAW: sk.law_parameters(sk.PID_LAW, pid_settings(CASE2), J_CONTROLLER),
}
#: ASTFTSMC without observer feedback, other gains and J: the other branch of eq. 8.
OTHER_ASTFTSMC = sk.law_parameters(
    sk.ASTFTSMC_LAW, CASE2.gains._replace(lam=8.0, q_theta=2.0, L1=1.5, L2=2.0, l11=8.0,
                                          eps=0.2, mu=0.03),
    (0.05, 0.06, 0.12), False)
#: ASTFTSMC with observer_torque "applied": channel 2 told the held torque's
#: acceleration (control.held_torque_rates' other branch).
APPLIED_ASTFTSMC = sk.law_parameters(sk.ASTFTSMC_LAW, CASE2.gains, J_CONTROLLER, True,
                                     "applied")


def random_inputs(rng):
    """15 controller inputs: angles within +-0.6 rad (theta within +-1.2), rates
    within +-2 rad/s, references and their derivatives of the cases' size."""
    angles = rng.uniform(-0.6, 0.6, 3) * (1.0, 2.0, 1.0)
    rates = rng.normal(0.0, 0.7, 3)
    ref = rng.uniform(-0.3, 0.3, 3)
    dref, ddref = rng.normal(0.0, 0.3, 3), rng.normal(0.0, 0.3, 3)
    return tuple(float(v) for v in np.concatenate([angles, rates, ref, dref, ddref]))


def random_state(rng, law, Km=0.8):
    """A law's state: for ASTFTSMC z10 near an angle, small estimates, w of order 1,
    K1 spread on both sides of Km; (w or nu, K1 or alpha) for the SMCs; integrals."""
    if law == sk.ASTFTSMC_LAW:
        axes = [(rng.uniform(-0.6, 0.6), rng.normal(0, 0.1), rng.normal(0, 0.1),
                 rng.normal(0, 0.7), rng.normal(0, 0.2), rng.normal(0, 1.0),
                 rng.uniform(0.3 * Km, 10.0)) for _ in range(3)]
        # d2_hold of a previous step: overwritten by a step, ignored by the outputs
        axes.append(tuple(rng.normal(0, 0.05, 3)))
    elif law in (sk.ASTSMC_LAW, sk.ASTNTSMC_LAW):
        axes = [(rng.normal(0, 1.0), rng.uniform(0.3 * Km, 10.0)) for _ in range(3)]
    else:
        axes = [(rng.normal(0, 0.1),) for _ in range(3)]
    return tuple(float(v) for axis in axes for v in axis)


@pytest.mark.parametrize("law, params", [
    pytest.param(law, params, id=name) for name, law, params in (
        ("ASTFTSMC", sk.ASTFTSMC_LAW, LAW_PARAMETERS[sk.ASTFTSMC_LAW]),
        ("ASTFTSMC-no-feedback", sk.ASTFTSMC_LAW, OTHER_ASTFTSMC),
        ("ASTFTSMC-applied", sk.ASTFTSMC_LAW, APPLIED_ASTFTSMC),
        ("ASTSMC", sk.ASTSMC_LAW, LAW_PARAMETERS[sk.ASTSMC_LAW]),
        ("ASTNTSMC", sk.ASTNTSMC_LAW, LAW_PARAMETERS[sk.ASTNTSMC_LAW]),
        ("CascadedPID", sk.PID_LAW, LAW_PARAMETERS[sk.PID_LAW]))])
def test_controller_kernels_agree_on_random_states(C, law, params):
    """controller_step (every input_interpolation mode, steps of 1 ms in 10 substeps
    and odd ones) and controller_outputs, on N_RANDOM random states and inputs."""
    rng = np.random.default_rng(2024 + law + (params == APPLIED_ASTFTSMC))
    for k in range(N_RANDOM):
        x = random_state(rng, law)
        last, current = random_inputs(rng), random_inputs(rng)
        mode = k % 3
        step = (1e-3, 2e-3, 7.3e-4, 1e-4)[k % 4]
        t, t_last = float(rng.uniform(0, 20)), float(rng.uniform(-1e-3, 20))
        args = (law, params, x, last, current, mode, t, t_last, step, 1e-4)
        assert_agree(P.controller_step(*args), C.controller_step(*args),
                     ("controller_step", k))
        assert_agree(P.controller_outputs(law, params, x, current),
                     C.controller_outputs(law, params, x, current),
                     ("controller_outputs", k))


def test_controller_corner_cases(C):
    """s = 0 exactly with e = 0 (x1 = ref, x2 = ref' and z11 = 0 give xt2 = 0), e = 0
    alone, K1 exactly at Km (the switch of eq. 10), and a held step at s = 0."""
    rng = np.random.default_rng(7)
    params = LAW_PARAMETERS[sk.ASTFTSMC_LAW]
    Km = CASE2.gains.Km
    cases = 0
    for k in range(60):
        inputs = list(random_inputs(rng))
        x = list(random_state(rng, sk.ASTFTSMC_LAW))
        for i in range(3):
            if k % 3 != 2:                 # e = 0
                inputs[i] = inputs[6 + i]
            if k % 3 == 0:                 # and xt2 = 0, so s = 0 exactly
                inputs[3 + i] = inputs[9 + i]
                x[7 * i + 1] = 0.0
            if k % 2 == 0:
                x[7 * i + 6] = Km          # K1 == Km
        inputs, x = tuple(inputs), tuple(x)
        u, s = P.controller_outputs(sk.ASTFTSMC_LAW, params, x, inputs)
        if k % 3 == 0:
            assert s == (0.0, 0.0, 0.0)
        assert_agree((u, s), C.controller_outputs(sk.ASTFTSMC_LAW, params, x, inputs),
                     ("corner outputs", k))
        for mode in (0, 1, 2):
            args = (sk.ASTFTSMC_LAW, params, x, inputs, inputs, mode, 0.0, 0.0, 1e-3,
                    1e-4)
            assert_agree(P.controller_step(*args), C.controller_step(*args),
                         ("corner step", k, mode))
            cases += 1
    # the baselines at s = 0 and K1 (alpha) = Km, e = ed = 0
    for law in (sk.ASTSMC_LAW, sk.ASTNTSMC_LAW, sk.PID_LAW):
        params = LAW_PARAMETERS[law]
        inputs = list(random_inputs(rng))
        inputs[0:6] = inputs[6:12]
        x = (0.3, Km, -0.2, Km, 0.0, 2.0) if law != sk.PID_LAW else (0.0, 0.1, -0.1)
        args = (law, params, x, tuple(inputs), tuple(inputs), 0, 0.0, 0.0, 1e-3, 1e-4)
        assert_agree(P.controller_step(*args), C.controller_step(*args), law)
        assert_agree(P.controller_outputs(law, params, x, tuple(inputs)),
                     C.controller_outputs(law, params, x, tuple(inputs)), law)
    assert cases == 180


def random_plant_inputs(rng):
    u = tuple(float(v) for v in rng.normal(0, 0.1, 3))
    d1 = tuple(float(v) for v in rng.normal(0, 0.05, 3))
    d2 = tuple(float(v) for v in rng.normal(0, 0.1, 3))
    return u, d1, d2


def test_plant_kernels_agree_on_random_states(C):
    rng = np.random.default_rng(11)
    for k in range(N_RANDOM):
        x = tuple(float(v) for v in np.concatenate([rng.uniform(-0.7, 0.7, 3)
                                                    * (1.0, 2.0, 1.0),
                                                    rng.normal(0, 1.0, 3)]))
        u, d1, d2 = random_plant_inputs(rng)
        J = tuple(float(v) for v in rng.uniform(0.03, 0.15, 3))
        step = (1e-3, 2e-3, 5e-4, 0.05)[k % 4]
        args = (x, u, d1, d2, J, float(rng.uniform(0, 20)), step, 1e-4, 0.05)
        assert_agree(P.plant_step(*args), C.plant_step(*args), ("plant_step", k))
        assert_agree(P.plant_outputs(x), C.plant_outputs(x), ("plant_outputs", k))


def test_plant_gimbal_lock_guard_on_both_sides(C):
    """theta just below and just above acos(cos_theta_min), moving towards and away
    from it: the lock (its substep time and angle) or its absence must agree."""
    rng = np.random.default_rng(13)
    edge = math.acos(0.05)
    locks = clear = 0
    for k in range(100):
        side = (-1.0, 1.0)[k % 2]
        theta = side * edge + float(rng.uniform(-2e-4, 2e-4))
        dtheta = float(rng.choice((-1.0, 1.0)) * rng.uniform(0.01, 0.5))
        x = (0.1, theta, -0.2, 0.05, dtheta, 0.02)
        u, d1, d2 = random_plant_inputs(rng)
        args = (x, u, d1, d2, CASE2.J_plant, 1.0, 1e-3, 1e-4, 0.05)
        py = P.plant_step(*args)
        assert_agree(py, C.plant_step(*args), ("gimbal", k))
        if py[1] is None:
            clear += 1
        else:
            locks += 1
            assert py[0] == x                      # the whole step is discarded
    assert locks > 10 and clear > 10, (locks, clear)


def test_quaternion_kernels_agree_on_random_states(C):
    rng = np.random.default_rng(17)
    for k in range(N_RANDOM):
        angles = tuple(float(v) for v in rng.uniform(-3.0, 3.0, 3) * (1.0, 0.45, 1.0))
        x = quaternion_from_euler(*angles) + tuple(float(v) for v in rng.normal(0, 1, 3))
        u, d1, d2 = random_plant_inputs(rng)
        J = tuple(float(v) for v in rng.uniform(0.03, 0.15, 3))
        # previous angles up to a few turns away: exercises the unwrapping
        previous = tuple(a + 2 * math.pi * int(rng.integers(-2, 3)) for a in angles)
        args = (x, previous, u, d1, d2, J, (1e-3, 3e-3)[k % 2], 1e-4)
        py = P.quaternion_step(*args)
        assert_agree(py, C.quaternion_step(*args), ("quaternion_step", k))
        assert_agree(P.quaternion_outputs(*py), C.quaternion_outputs(*py),
                     ("quaternion_outputs", k))


def test_mixer_kernels_agree_on_random_commands(C):
    """Every vehicle set's allocation (the rpm polynomial's Newton too): commands that
    fit, that saturate each priority, and NaN, infinities and huge values."""
    from astftsmc.mixer import Mixer, arguments
    from astftsmc.multirotor import vehicle_values
    from astftsmc.vehicles import VEHICLES
    rng = np.random.default_rng(20)
    odd = (float("nan"), float("inf"), -float("inf"), 1e300, -0.0)
    for name in VEHICLES:
        table = Mixer(*arguments(vehicle_values(name))).table()
        weight = VEHICLES[name]["mass"] * 9.81
        for k in range(N_RANDOM):
            scale = (0.01, 0.2, 2.0)[k % 3]
            command = [float(weight * rng.uniform(-0.2, 2.0))] + \
                [float(weight * scale * v) for v in rng.uniform(-1.0, 1.0, 3)]
            if k % 7 == 0:
                command[k % 4] = odd[k % len(odd)]
            assert_agree(P.mixer_outputs(table, command),
                         C.mixer_outputs(table, command), ("mixer_outputs", name, k))


def test_position_loop_kernels_agree_on_random_states(C):
    """Both modes: flatness references (also a thrust that is not upward: free fall
    and f_x = f_z = 0), the command filter's start, outputs and RK4 step."""
    rng = np.random.default_rng(21)
    for k in range(N_RANDOM):
        params = (float(rng.uniform(0.03, 1.0)), *map(float, rng.uniform(0, 20, 6)),
                  float(k % 2), float(rng.uniform(5, 30)), float(rng.uniform(0.5, 1.5)))
        inputs = [float(v) for v in rng.normal(0.0, 2.0, 24)]
        if k % 5 == 0:        # the loop asks for -g (free fall), or for a sideways
            inputs[:21] = [0.0] * 21            # thrust: f_x = f_z = 0
            inputs[14] = -9.81                  # az_ref
            inputs[13] = 0.0 if k % 10 == 0 else 3.0    # ay_ref
            inputs[21] = 0.0                    # yaw
        inputs = tuple(inputs)    # as the FMU passes them
        x = tuple(float(v) for v in rng.normal(0.0, 0.5, 4))
        step = (1e-3, 1e-2)[k % 2]
        for name, args in (("position_loop_start", (params, inputs)),
                           ("position_loop_outputs", (params, inputs, x)),
                           ("position_loop_step", (params, inputs, x, 0.1, step, 3e-4))):
            assert_agree(getattr(P, name)(*args), getattr(C, name)(*args), (name, k))


def test_position_loop_fmu_filter_mode_compiled_and_python(fmu_paths):
    """The PositionLoop FMU in its filter mode (state, RK4), 100 steps both ways."""
    compiled_rows, messages = run_fmu(fmu_paths["PositionLoop"], {"derivatives": "filter"})
    python_rows, _ = run_fmu(fmu_paths["PositionLoop"], {"derivatives": "filter",
                                                        "kernel": "python"})
    assert _fallbacks(messages) == []
    assert np.ptp(compiled_rows, axis=0).max() > 0, "the run must move"
    np.testing.assert_array_equal(compiled_rows, python_rows)


def test_trajectory_kernels_agree(C):
    """Every kind with random arguments, at random times and at the edges: a step's
    time, a min-snap's segment boundaries, before its start and after its end."""
    from astftsmc import trajectories as T
    rng = np.random.default_rng(22)

    def r(k, scale=2.0):
        return tuple(float(v) for v in rng.uniform(-scale, scale, k))
    snap = T.MinSnap(T.parse_waypoints("0 0 0 0; 1 0 0.25 0.5; 1 1 0.5 1; 0 1 1 0; "
                                       "0 2 1.25 -1; 2 2 1.5 0"), 1.3, 1.0)
    for k in range(N_RANDOM // 5):
        tables = (T.table(T.HOVER, r(3), r(1)[0]),
                  T.table(T.STEP, r(3), r(3), 1.0, r(1)[0]),
                  T.table(T.CIRCLE, r(3), r(3), r(3, 0.5), r(1)[0]),
                  T.table(T.LISSAJOUS, *r(9)), T.table(T.MINSNAP, snap))
        times = list(r(4, 12.0)) + [1.0, -1.0, snap.starts[-1] + 1.0,
                                    snap.starts[k % len(snap.starts)]]
        for table in tables:
            for t in times:
                assert_agree(P.trajectory_outputs(table, t),
                             C.trajectory_outputs(table, t), ("trajectory", table[0], t))


@pytest.mark.parametrize("kind", ["circle", "lissajous", "minsnap", "step"])
def test_trajectory_fmu_compiled_and_python(fmu_paths, kind):
    """The Trajectory FMU: 100 steps of 0.05 s, compiled and Python, bit for bit."""
    values = {"kind": kind, "step_time": 2.0}
    compiled_rows, messages = run_fmu(fmu_paths["Trajectory"], values, h=0.05)
    python_rows, _ = run_fmu(fmu_paths["Trajectory"], {**values, "kernel": "python"},
                             h=0.05)
    assert _fallbacks(messages) == []
    assert np.ptp(compiled_rows, axis=0).max() > 0, "the run must move"
    np.testing.assert_array_equal(compiled_rows, python_rows)


def test_signal_kernels_agree(C):
    """Disturbance profiles with every term (step, schedule, noise of several seeds,
    negative ones included) and harmonic references, at random times (negative ones,
    breakpoints and noise knots exactly, too)."""
    rng = np.random.default_rng(19)
    profiles = tuple(DisturbanceProfile(
        offset=float(rng.normal(0, 0.1)), amplitude=float(rng.normal(0, 0.1)),
        omega=float(rng.uniform(0.1, 5)), phase=float(rng.uniform(-3, 3)),
        step_time=float(rng.uniform(0, 5)), step_height=float(rng.normal(0, 0.1)),
        schedule=tuple((float(t), float(rng.normal(0, 0.2)))
                       for t in sorted(rng.uniform(0, 10, i % 5))),
        noise_std=(0.0, 0.02)[i % 2], noise_sample_time=(0.01, 0.003)[i % 2],
        noise_seed=(1, -7, 123456789, 0, 2 ** 31 - 1, 5)[i]) for i in range(6))
    harmonics = tuple(Harmonic(*(float(v) for v in rng.normal(0, 1, 4)))
                      for _ in range(3))
    times = list(rng.uniform(-2, 25, N_RANDOM)) + [0.0, 0.01, 0.3, 10.0, 20.0]
    times += [p.step_time for p in profiles] + [t for p in profiles for t, _ in p.schedule]
    for t in times:
        t = float(t)
        assert_agree(P.disturbance_outputs(t, profiles), C.disturbance_outputs(t, profiles),
                     ("disturbance", t))
        assert_agree(P.reference_outputs(t, harmonics), C.reference_outputs(t, harmonics),
                     ("reference", t))


def test_kernel_speed(C, capsys):
    """Not a pass/fail criterion (the machine is shared): the measured cost of one
    communication step (1 ms in 10 RK4 substeps) per kernel, printed."""
    rng = np.random.default_rng(3)
    lines = []

    def best(f, n):
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(n):
                f()
            times.append((time.perf_counter() - t0) / n)
        return min(times) * 1e6

    inputs = random_inputs(rng)
    for name, law in (("ASTFTSMC", sk.ASTFTSMC_LAW), ("ASTSMC", sk.ASTSMC_LAW),
                      ("ASTNTSMC", sk.ASTNTSMC_LAW), ("CascadedPID", sk.PID_LAW)):
        x = random_state(rng, law)
        args = (law, LAW_PARAMETERS[law], x, inputs, inputs, 1, 0.0, 0.0, 1e-3, 1e-4)
        py = best(lambda: P.controller_step(*args), 20)
        c = best(lambda: C.controller_step(*args), 200)
        lines.append(f"{name:12s} controller_step python {py:8.1f} us, compiled "
                     f"{c:6.1f} us: {py / c:5.1f}x")
    x = (0.0, 0.1, 0.1, 0.01, 0.02, 0.03)
    u, d1, d2 = random_plant_inputs(rng)
    args = (x, u, d1, d2, CASE2.J_plant, 0.0, 1e-3, 1e-4, 0.05)
    py, c = best(lambda: P.plant_step(*args), 20), best(lambda: C.plant_step(*args), 200)
    lines.append(f"{'plant':12s} plant_step      python {py:8.1f} us, compiled "
                 f"{c:6.1f} us: {py / c:5.1f}x")
    with capsys.disabled():
        print("\n" + "\n".join(lines))


# -- the library: loading, and refusing what it cannot use ------------------------------

def test_load_refuses_with_one_line_reasons(C, tmp_path):
    good = Path(C.path)
    with pytest.raises(compiled.KernelUnavailable, match="no compiled kernel library"):
        compiled.load(tmp_path / good.name)
    garbage = tmp_path / f"garbage_{good.name}"
    garbage.write_bytes(bytes(range(256)) * 64)
    with pytest.raises(compiled.KernelUnavailable, match="cannot load") as info:
        compiled.load(garbage)
    assert "\n" not in str(info.value)
    renamed = tmp_path / "astftsmc_kernels_000000000000.so"
    shutil.copy(good, renamed)
    with pytest.raises(compiled.KernelUnavailable, match="built from sources"):
        compiled.load(renamed)


def test_compile_without_compiler_says_so(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(compiled.CompilerError, match="no C compiler"):
        compiled.compile_library(tmp_path)


# -- inside the FMUs -----------------------------------------------------------------

class Instance:
    """An FMU instance through FMPy's FMU2Slave, keeping every logged message."""

    def __init__(self, path, name="k", unzip_dir=None):
        from fmpy import calloc, extract, free, read_model_description
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                               fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy
        md = self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        self.inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        self.dir = extract(str(path), unzipdir=unzip_dir)
        self.messages = []
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.dir, instanceName=name,
                             modelIdentifier=md.coSimulation.modelIdentifier)
        cb = self._callbacks = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(
            lambda env, inst, status, cat, msg: self.messages.append(
                (status, msg.decode("utf-8", "replace"))))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self.fmu.instantiate(callbacks=cb, loggingOn=True)

    def set(self, values):
        for name, value in values.items():
            getattr(self.fmu, f"set{self.types[name]}")([self.vr[name]], [value])

    def initialize(self, values=None):
        self.fmu.setupExperiment(startTime=0.0)
        self.set(values or {})
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def get(self):
        return self.fmu.getReal([self.vr[n] for n in self.outputs])

    def free(self):
        self.fmu.terminate()
        self.fmu.fmi2FreeInstance(self.fmu.component)


#: inputs of each FMU kind for a short open-loop run (functions of the step k)
def _inputs(names, k):
    return {n: 0.02 * math.sin(0.01 * (k + 1) * (i + 1)) + 0.01 * (i % 3)
            for i, n in enumerate(names)}


def run_fmu(path, values, steps=100, h=1e-3, unzip_dir=None):
    """(rows of all outputs after initialization and after each step, messages)."""
    s = Instance(path, unzip_dir=unzip_dir)
    try:
        s.set(_inputs(s.inputs, -1))
        s.initialize(values)
        rows = [s.get()]
        for k in range(steps):
            s.set(_inputs(s.inputs, k))
            s.fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            rows.append(s.get())
        return np.array(rows), list(s.messages)
    finally:
        s.free()


@memoized
def python_kernel_run(path):
    """run_fmu with kernel = "python": the run every compiled or fallen-back run of the
    same FMU is compared with (computed once per FMU)."""
    return run_fmu(path, {"kernel": "python"})


#: The FMUs of the fallback test (and of the build without a compiler it runs).
FALLBACK_MODELS = ("QuadrotorAttitude", "ASTFTSMC", "Disturbance")
KERNEL_MODELS = ("QuadrotorAttitude", "ASTFTSMC", "ASTSMC", "ASTNTSMC", "CascadedPID",
                 "Disturbance", "AttitudeReference", "QuaternionAttitude",
                 "Multirotor", "Mixer", "PositionLoop")


def _fallbacks(messages):
    return [m for status, m in messages if "compiled kernel not used" in m]


def _has_kernel_library(fmu):
    with zipfile.ZipFile(fmu) as z:
        return any(Path(n).name.startswith("astftsmc_kernels_") for n in z.namelist())


@pytest.mark.parametrize("model", KERNEL_MODELS)
def test_fmu_compiled_and_python_kernels_give_the_same_run(fmu_paths, model):
    """Every FMU of ours: 100 steps with the compiled kernel (default, and nothing
    logged) equal 100 steps with kernel = "python", bit for bit."""
    if not _has_kernel_library(fmu_paths[model]):
        needs_compiler(f"{model} was built without the compiled kernels (no compiler)")
    compiled_rows, messages = run_fmu(fmu_paths[model], {})
    python_rows, python_messages = python_kernel_run(fmu_paths[model])
    assert _fallbacks(messages) == [] and _fallbacks(python_messages) == []
    assert np.ptp(compiled_rows, axis=0).max() > 0, "the run must move"
    np.testing.assert_array_equal(compiled_rows, python_rows)


def _rewrite(fmu, out, change):
    """A copy of ``fmu`` with its zip entries mapped by change(name, data) -> data
    (None drops the entry)."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            data = change(info.filename, src.read(info))
            if data is not None:
                dst.writestr(info.filename, data)
    return out


def _library_entry(name):
    return Path(name).name.startswith("astftsmc_kernels_")


def _elf_for_another_machine(data):
    """The same shared object with e_machine set to AArch64 (183): a valid ELF of the
    right class for another architecture."""
    assert data[:4] == b"\x7fELF"
    order = "little" if data[5] == 1 else "big"
    return data[:18] + (183).to_bytes(2, order) + data[20:]


@pytest.mark.parametrize("how", ["built without", "garbage bytes", "windows DLL",
                                 "ELF of another machine"])
@pytest.mark.parametrize("model", FALLBACK_MODELS)
def test_fmu_without_a_usable_kernel_falls_back_once(fmu_paths, tmp_path, model, how,
                                                     built_without_a_compiler):
    """The library missing from the FMU (built without it), corrupt, a Windows DLL
    where the Linux library belongs, or an ELF for another machine: the FMU still
    runs, logs ONE warning naming the reason and the path, and gives the Python
    kernel's result exactly."""
    if how == "built without":
        proc, folder = built_without_a_compiler
        assert proc.returncode == 0, proc.stdout + proc.stderr
        fmu = folder / f"{model}.fmu"
        assert not _has_kernel_library(fmu)
    else:
        if not _has_kernel_library(fmu_paths[model]):
            needs_compiler(f"{model} was built without the compiled kernels")
        with zipfile.ZipFile(fmu_paths[model]) as z:
            dll = next(z.read(n) for n in z.namelist() if n.startswith("binaries/win64/"))
        replacement = {"garbage bytes": lambda d: os.urandom(len(d)),
                       "windows DLL": lambda d: dll,
                       "ELF of another machine": _elf_for_another_machine}[how]
        fmu = _rewrite(fmu_paths[model], tmp_path / f"{model}.fmu",
                       lambda n, d: replacement(d) if _library_entry(n) else d)
    rows, messages = run_fmu(fmu, {}, unzip_dir=tmp_path / "unzipped")
    expected, _ = python_kernel_run(fmu_paths[model])
    fallbacks = _fallbacks(messages)
    print(f"\n{model}, {how}: {fallbacks}")
    assert len(fallbacks) == 1, messages
    assert [s for s, m in messages if "compiled kernel not used" in m] == [1]  # warning
    reason = fallbacks[0]
    assert "Python kernel" in reason and str(tmp_path / "unzipped") in reason
    if how == "built without":
        assert "no compiled kernel library at" in reason
    else:
        assert "cannot load" in reason
    np.testing.assert_array_equal(rows, expected)


@pytest.mark.parametrize("model", ["QuadrotorAttitude", "CascadedPID",
                                   "AttitudeReference"])
def test_fmu_refuses_an_unknown_kernel(fmu_paths, model):
    from fmpy.fmi1 import FMICallException
    s = Instance(fmu_paths[model])
    try:                      # pythonfmu 0.7.0 turns the refusal into fmi2Fatal
        s.fmu.setupExperiment(startTime=0.0)
        s.set({"kernel": "fast"})
        s.fmu.enterInitializationMode()
        with pytest.raises(FMICallException):
            s.fmu.exitInitializationMode()
        errors = [m for status, m in s.messages if status == 3]
    finally:
        pass    # no fmi2FreeInstance after the fatal refusal (see orchestrator/slave.py)
    assert any("kernel='fast' must be 'compiled' or 'python'" in m for m in errors), errors


# -- the whole Case 2 through the orchestrator ---------------------------------------------

def test_case2_compiled_and_python_kernels(fmu_dir, fmu_paths, case2_python_kernels):
    """Case 2 (20 s, 1 ms, RK4 at 1e-4 s inside the FMUs, Gauss-Seidel) through
    orchestrator.api.run with every FMU on its compiled kernel and with every FMU on
    the Python one (run in the background, conftest.py). Measured: identical angles
    (max |difference| 0 over 20001 rows), though sign() chattering would amplify a
    single ulp, so identity is asserted."""
    from orchestrator.api import run
    if not _has_kernel_library(fmu_paths["ASTFTSMC"]):
        needs_compiler("the FMUs were built without the compiled kernels")
    fast = run(ROOT / "scenarios" / "case2.toml", fmu_dir=fmu_dir)
    slow = case2_python_kernels
    assert fast.error is None, fast.error
    names = [f"plant.{ax}" for ax in ("phi", "theta", "psi")]
    a = np.column_stack([fast.rows[n] for n in names])
    b = np.column_stack([slow[n] for n in names])
    assert a.shape == b.shape == (20001, 3)
    print(f"Case 2: max |angle difference| {float(np.max(np.abs(a - b))):.3e} rad")
    np.testing.assert_array_equal(a, b)
    # every recorded column, not only the angles
    assert fast.rows.dtype.names == slow.dtype.names
    for name in fast.rows.dtype.names:
        np.testing.assert_array_equal(fast.rows[name], slow[name], err_msg=name)


@pytest.fixture(scope="module")
def built_without_a_compiler(tmp_path_factory):
    """(the finished process, its folder) of build_fmus.py with CC naming no compiler,
    for the fallback models: the build test checks the command, and the fallback test
    runs the FMUs it built (one build of each instead of two)."""
    import subprocess
    import sys
    out = tmp_path_factory.mktemp("built-without")
    env = dict(os.environ, CC=str(out / "no-such-cc"))
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "-o", str(out),
                           *FALLBACK_MODELS], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=300)
    return proc, out


def test_build_without_a_compiler_skips_the_kernels_in_one_line(built_without_a_compiler):
    """CC naming no compiler: build_fmus.py still builds and validates, says once why
    the compiled kernels were skipped, exits 0, and the FMUs have no kernel library."""
    proc, out = built_without_a_compiler
    assert proc.returncode == 0, proc.stdout + proc.stderr
    skipped = [line for line in proc.stdout.splitlines() if "compiled kernels" in line]
    assert len(skipped) == 1 and "skipped" in skipped[0] and "no-such-cc" in skipped[0]
    assert proc.stdout.count("built and validated") == len(FALLBACK_MODELS)
    for model in FALLBACK_MODELS:
        assert not _has_kernel_library(out / f"{model}.fmu"), model
