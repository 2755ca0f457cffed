"""The Wind FMU (issue 20) against independent truth: RotorPy 3.0.0's own wind classes
(rotorpy/wind/default_winds.py) at many times, the discrete gust against its closed
form and its integrals, and the FMU, under FMPy and under our master, against the
pure functions of astftsmc.wind at the times it is given.

Tolerances are measured figures with a stated margin (each constant says which)."""

import os

os.environ.setdefault("SCIPY_ARRAY_API", "1")   # before scipy: rotorpy's neighbours

import numpy as np
import pytest

import needs
from astftsmc import wind

from independent import refusal, run

ORIGIN = np.zeros(3)
#: times exact in binary (k / 64 s), so that a difference of two of them is exact and
#: RotorPy's ladder, which steps at the first update at least a duration after its
#: last step, steps exactly where ours does
DYADIC = np.arange(0, 20 * 64 + 1) / 64.0
SINUSOID = dict(amplitudes=(1.3, -0.7, 2.1), frequencies=(0.37, 1.1, 2.9),
                phases=(0.25, -0.4, 1.7))
#: per axis: min, max, Nstep, duration (three different ladders; z has one level; x's
#: levels are numpy's k step + min, not min + k (max - min) / (Nstep - 1))
LADDER = ((-1.3, 2.1, 7, 0.5), (0.25, 0.75, 3, 0.25), (3.0, 3.0, 1, 0.75))


def rotorpy_winds():
    return needs.module("rotorpy.wind.default_winds", "the vehicle extra")


def sampled(update, times):
    """One update per time, in order (RotorPy's ladder keeps state between them)."""
    return np.array([np.asarray(update(float(t), ORIGIN), dtype=float) for t in times])


def ladder_args():
    low, high, steps, duration = (np.array(c) for c in zip(*LADDER))
    return dict(min=low, max=high, Nstep=steps, duration=duration)


def rotorpy_case(name):
    """(RotorPy's wind, ours) of one kind, with the same arguments."""
    winds = rotorpy_winds()
    if name == "none":
        return winds.NoWind(), wind.no_wind()
    if name == "constant":
        return winds.ConstantWind(1.5, -0.25, 0.1), wind.constant((1.5, -0.25, 0.1))
    if name == "sinusoid":
        return winds.SinusoidWind(amplitudes=np.array(SINUSOID["amplitudes"]),
                                  frequencies=np.array(SINUSOID["frequencies"]),
                                  phase=np.array(SINUSOID["phases"])), \
            wind.sinusoid(**SINUSOID)
    return winds.LadderWind(**ladder_args(), random_flag=False), \
        wind.ladder([(*axis, ()) for axis in LADDER], 0.0)


@pytest.mark.parametrize("name", ["none", "constant", "sinusoid", "ladder"])
def test_rotorpy_kinds_equal_rotorpys_update_bit_for_bit(name):
    """At 1281 times over 20 s (the sinusoid also at 200001 times over 50 s, not
    dyadic): the same formula in the same order of operations, the same values.
    Measured: 0 difference (numpy's sin and libm's agree here)."""
    theirs, ours = rotorpy_case(name)
    times = np.linspace(0.0, 50.0, 200001) if name == "sinusoid" else DYADIC
    reference = sampled(theirs.update, times)
    np.testing.assert_array_equal(sampled(lambda t, _: ours(t), times), reference)
    if name == "ladder":      # it did step through every level, and cycled
        x = reference[:, 0]
        assert list(np.unique(x)) == list(np.linspace(-1.3, 2.1, 7))
        assert x[DYADIC == 3.5] == -1.3 and x[DYADIC == 3.5 - 1 / 64] == 2.1


def test_ladder_sequence_replays_a_random_ladder():
    """RotorPy's random_flag=True ladder draws each next level; given the levels it
    drew (read once per step, at the step's middle), ours replays the whole run."""
    winds = rotorpy_winds()
    np.random.seed(20)
    times = np.arange(0, 21 * 64 + 1) / 64.0    # the steps begun by 20 s, to the middle
    theirs = sampled(winds.LadderWind(**ladder_args(), random_flag=True).update, times)
    axes = []
    for i, (low, high, steps, duration) in enumerate(LADDER):
        levels = np.linspace(low, high, steps)
        middles = np.searchsorted(times, np.arange(duration / 2, 21.0, duration))
        sequence = [int(np.flatnonzero(levels == theirs[k, i])[0]) for k in middles]
        axes.append((low, high, steps, duration, sequence))
    assert len(set(axes[0][4])) > 2          # random indeed, not RotorPy's 0, 1, 2 ..
    ours = sampled(lambda t, _: wind.ladder(axes, 0.0)(t), DYADIC)
    np.testing.assert_array_equal(ours, theirs[:len(DYADIC)])


def test_on_a_grid_without_the_step_times_rotorpys_ladder_lags_ours():
    """RotorPy restarts its timer at the update that saw a step due, so on a grid
    that misses k duration (1 ms, as our master's, 0.3 s steps: 1.2 - 0.9 <
    0.3 in floats) each of its steps comes up to a grid step late and the lags add
    up. Ours is a function of time: the same levels in the same order, each from
    start + k duration on. Measured over 20 s: 1114 of 20001 samples differ, RotorPy
    0 to 32 ms behind over 66 steps."""
    winds = rotorpy_winds()
    times = np.arange(20001) / 1000
    args = dict(min=np.array([-1, -1, -1]), max=np.array([1, 1, 1]),
                duration=np.array([0.3] * 3), Nstep=np.array([5] * 3))
    theirs = sampled(winds.LadderWind(**args).update, times)[:, 0]
    ours = sampled(lambda t, _: wind.ladder([(-1.0, 1.0, 5, 0.3, ())] * 3, 0.0)(t),
                   times)[:, 0]
    step_of = lambda w: np.flatnonzero(np.diff(w)) + 1        # noqa: E731
    theirs_at, ours_at = step_of(theirs), step_of(ours)
    assert np.array_equal(theirs[theirs_at], ours[ours_at[:len(theirs_at)]])
    lag = theirs_at - ours_at[:len(theirs_at)]
    print(f"\n{np.count_nonzero(theirs != ours)} samples differ, lag {lag.min()} to "
          f"{lag.max()} ms after {len(lag)} steps")
    assert np.all(lag >= 0) and np.all(np.diff(lag) >= 0) and lag.max() > 0
    assert np.all(ours_at == np.round(np.arange(1, len(ours_at) + 1) * 300))


def test_ladder_steps_at_multiples_of_its_duration_on_any_grid():
    """Where k duration is not a float the division rounds across (0.3 / 0.1 =
    2.9999999999999996): the step is still where t - start >= k duration, as
    RotorPy compares."""
    for duration in (0.1, 0.3, 0.7, 1e-3):
        for k in range(1, 200):
            t = k * duration
            assert wind.switches(t, duration) == k, (duration, k)
            assert wind.switches(np.nextafter(t, 0.0), duration) == k - 1
    assert wind.switches(-1.0, 0.5) == 0
    assert wind.linspace(2.0, 2.0, 4) == (2.0,) * 4


# -- the gust -----------------------------------------------------------------------

GUST = ((0.5, 1.2, 2.0), (1.0, 0.4, -0.8), (2.5, 3.0, 0.3))   # onset, length, amplitude


def gust_closed_form(t, onset, length, amplitude, shape):
    """MIL-F-8785C 3.7.3's discrete gust (v_m / 2) (1 - cos(pi x / d_m)), in time,
    and the full 1-cosine gust (A / 2) (1 - cos(2 pi tau / T)), written with numpy."""
    tau = t - onset
    inside = (tau >= 0) & (tau <= length)
    if shape == "MIL-F-8785C":
        return np.where(inside, amplitude / 2 * (1 - np.cos(np.pi * tau / length)),
                        np.where(tau > length, amplitude, 0.0))
    return np.where(inside, amplitude / 2 * (1 - np.cos(2 * np.pi * tau / length)), 0.0)


#: measured: 5.6e-16 of the amplitude (the two write the angle's product in another
#: order); margin 3.6x
CLOSED_FORM = 2e-15


@pytest.mark.parametrize("shape", wind.GUST_SHAPES)
def test_gust_equals_its_closed_form(shape):
    times = np.concatenate([np.linspace(0.0, 8.0, 8001),
                            [o + f * length for o, length, _ in GUST
                             for f in (0.0, 0.25, 0.5, 0.75, 1.0)]])
    ours = np.array([wind.gust(GUST, shape)(float(t)) for t in times])
    for i, (onset, length, amplitude) in enumerate(GUST):
        closed = gust_closed_form(times, onset, length, amplitude, shape)
        worst = np.max(np.abs(ours[:, i] - closed)) / abs(amplitude)
        print(f"\n{shape} axis {i}: {worst:.1e} of the amplitude")
        assert worst < CLOSED_FORM
        peak = onset + (length if shape == "MIL-F-8785C" else length / 2)
        assert abs(wind.gust(GUST, shape)(peak)[i] - amplitude) < CLOSED_FORM * \
            abs(amplitude)


#: measured: 1.6e-15 relative at most (scipy's adaptive quadrature, epsrel 1e-13, on
#: a smooth integrand); margin 6x
QUADRATURE = 1e-14


@pytest.mark.parametrize("shape", wind.GUST_SHAPES)
def test_gust_integral_and_energy(shape):
    """Over the gust's length both shapes carry A T / 2 of wind and 3 A^2 T / 8 of
    its square (the mean of (1 - cos)^2 / 4 is 3 / 8); the 1-cosine gust is 0 before
    and after, the MIL-F-8785C one 0 before and A after."""
    from scipy.integrate import quad
    for i, (onset, length, amplitude) in enumerate(GUST):
        w = lambda t: wind.gust(GUST, shape)(t)[i]   # noqa: E731
        span = (onset, onset + length)
        area = quad(w, *span, epsabs=0, epsrel=1e-13, limit=200)[0]
        energy = quad(lambda t: w(t) ** 2, *span, epsabs=0, epsrel=1e-13, limit=200)[0]
        assert abs(area / (amplitude * length / 2) - 1) < QUADRATURE
        assert abs(energy / (3 * amplitude ** 2 * length / 8) - 1) < QUADRATURE
        before = [w(onset - d) for d in (1e-9, 0.1, onset)]
        after = [w(onset + length + d) for d in (1e-9, 0.1, 10.0)]
        assert before == [0.0] * 3
        assert after == [amplitude if shape == "MIL-F-8785C" else 0.0] * 3


# -- the FMU --------------------------------------------------------------------------

def fmu_values(shape="1-cosine"):
    """Parameters of every kind but the default ones, and the pure function each is."""
    v = {"gust_shape": shape}
    for i, axis in enumerate("xyz"):
        v[f"constant_{axis}"] = (1.5, -0.25, 0.1)[i]
        for field, key in (("amplitude", "amplitudes"), ("frequency", "frequencies"),
                           ("phase", "phases")):
            v[f"sinusoid_{field}_{axis}"] = SINUSOID[key][i]
        for field, value in zip(("min", "max", "steps", "duration"), LADDER[i]):
            v[f"ladder_{field}_{axis}"] = value
        for field, value in zip(("onset", "length", "amplitude"), GUST[i]):
            v[f"gust_{field}_{axis}"] = value
    v["ladder_sequence_y"] = "2 0 1 1"
    functions = {"none": wind.no_wind(), "constant": wind.constant((1.5, -0.25, 0.1)),
                 "sinusoid": wind.sinusoid(**SINUSOID), "ladder": fmu_ladder(0.0),
                 "gust": wind.gust(GUST, shape)}
    return v, functions


def fmu_ladder(start):
    """The ladder of fmu_values(): RotorPy's order on x and z, y's levels in turn 2, 0,
    1, 1."""
    ladder = [(*axis, ()) for axis in LADDER]
    ladder[1] = (*LADDER[1], (2, 0, 1, 1))
    return wind.ladder(ladder, start)


def fmu_times(t):
    """The times the FMU holds: FMI 2.0 gives it t_k and the step t_k+1 - t_k."""
    return np.concatenate([t[:1], t[:-1] + np.diff(t)])


def expected(function, t):
    return np.array([function(float(ti)) for ti in fmu_times(t)])


KINDS = [(k, "1-cosine") for k in wind.KINDS] + [("gust", "MIL-F-8785C")]


@pytest.mark.parametrize("kind, shape", KINDS)
def test_fmu_under_fmpy_gives_the_pure_function(fmu_paths, kind, shape):
    """FMPy's simulate_fmu, 1 ms for 6 s: the outputs are the function's values, bit
    for bit, at the times the FMU is given."""
    values, functions = fmu_values(shape)
    r = run(fmu_paths["Wind"], 6.0, 1e-3, start_values={**values, "kind": kind})
    got = np.column_stack([r[f"wind_{a}"] for a in "xyz"])
    want = expected(functions[kind], r["time"])
    np.testing.assert_array_equal(got, want)
    if kind not in ("none", "constant"):
        assert np.ptp(want, axis=0).max() > 0.5      # the wind did change
    assert kind == "none" or np.abs(want).max() > 0.5


def test_fmu_ladder_starts_at_the_experiments_start(fmu_paths):
    """RotorPy's ladder starts its timers at its first update; the FMU's at the start
    time the host gives (here 0.75 s)."""
    from fmpy import simulate_fmu
    values, _ = fmu_values()
    r = simulate_fmu(str(fmu_paths["Wind"]), start_time=0.75, stop_time=4.0,
                     step_size=1 / 64, output_interval=1 / 64,
                     start_values={**values, "kind": "ladder"})
    got = np.column_stack([r[f"wind_{a}"] for a in "xyz"])
    np.testing.assert_array_equal(got, expected(fmu_ladder(0.75), r["time"]))
    assert got[r["time"] == 1.25][0, 0] == np.linspace(-1.3, 2.1, 7)[1]   # at 0.75 + 0.5


def test_fmu_through_our_master_gives_the_pure_function(fmu_paths, tmp_path):
    """A scenario of the Wind alone, run by orchestrator.api.run for each kind (the
    values as --set would give them): the same values as the pure function."""
    from orchestrator.api import run as api_run
    scenario = tmp_path / "wind.toml"
    scenario.write_text(f'[experiment]\nstop_time = 4.0\nstep = 0.002\n'
                        f'[components.wind]\nfmu = "{fmu_paths["Wind"]}"\n')
    values, functions = fmu_values()
    for kind in wind.KINDS:
        r = api_run(scenario, values={f"wind.{k}": v for k, v in
                                      {**values, "kind": kind}.items()})
        assert r.error is None, r.error
        got = np.column_stack([r.rows[f"wind.wind_{a}"] for a in "xyz"])
        assert len(got) == 2001
        np.testing.assert_array_equal(got, expected(functions[kind], r.rows["time"]))


@pytest.mark.parametrize("values, message", [
    ({"kind": "breeze"}, "kind='breeze' must be one of 'none', 'constant', 'sinusoid', "
                         "'ladder', 'gust'"),
    ({"kind": "none", "sinusoid_frequency_y": float("nan")},
     "sinusoid_frequency_y=nan must be finite"),
    ({"kind": "ladder", "ladder_steps_x": 0}, "ladder_steps_x=0 must be at least 1 "
     "(RotorPy: the number of steps must be greater than or equal to 1)"),
    ({"kind": "ladder", "ladder_max_y": -2.0}, "ladder_max_y=-2.0 must not be below "
     "ladder_min_y=-1.0 (RotorPy: the max value must be greater than the min value)"),
    ({"kind": "ladder", "ladder_duration_z": 0.0}, "ladder_duration_z=0.0 must be "
                                                   "positive"),
    ({"kind": "ladder", "ladder_sequence_x": "0 5"},
     "ladder_sequence_x='0 5': level 5 is not in 0..4 (ladder_steps_x=5)"),
    ({"kind": "ladder", "ladder_sequence_z": "1, a"}, "ladder_sequence_z='1, a' must "
     "be level indices (integers) separated by spaces or commas"),
    ({"kind": "gust", "gust_length_y": -1.0}, "gust_length_y=-1.0 must be positive"),
    ({"kind": "gust", "gust_shape": "square"}, "gust_shape='square' must be one of "
                                               "'1-cosine', 'MIL-F-8785C'"),
])
def test_fmu_refuses_bad_parameters(fmu_paths, values, message):
    assert message in str(refusal(fmu_paths["Wind"], values))


def test_a_refused_wind_is_one_line_naming_the_component(fmu_paths, tmp_path):
    """The command line: exit status 1, the component and the reason on one line, no
    traceback."""
    from independent import orchestrator_cli
    scenario = tmp_path / "wind.toml"
    scenario.write_text(f'[experiment]\nstop_time = 1.0\nstep = 0.01\n'
                        f'[components.wind]\nfmu = "{fmu_paths["Wind"]}"\n')
    p = orchestrator_cli("run", scenario, "--set", "wind.kind=gust", "--set",
                         "wind.gust_length_x=0", "--output-file", tmp_path / "w.csv")
    assert p.returncode == 1, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    lines = [line for line in p.stderr.splitlines() if "gust_length_x" in line]
    assert lines and "wind" in lines[0] and "gust_length_x=0.0 must be positive" in \
        lines[0], p.stderr
