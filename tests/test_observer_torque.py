"""What the co-simulated observer estimates (issue 10): the controller holds the torque
of the communication point over the step, so in the default mode ("commanded")
observer channel 2 estimates the lumped matched disturbance d2 + d2_hold, not d2;
with observer_torque "applied" it estimates d2. Checked against the disturbance
FMU's d2, the controller's own d2_hold outputs, and the monolithic reference of the
same equations, continuous and sampled-data (astftsmc.reference_sim, sample_time).

Cheap by design: one 20 s co-simulation (the tracking after 15 s needs it; its first
2 s and 3 s serve the shorter checks of the default mode), the session's continuous
reference (tests/conftest.py, shared with other tests), and 2-3 s runs where the
quantity is already visible. Measured figures in the comments are from
this machine; bounds are those figures with the stated margin."""

from pathlib import Path

import numpy as np

from astftsmc.paper import CASE2
from astftsmc.reference_sim import simulate
from independent import memoized
from orchestrator.api import run

CASE2_TOML = Path(__file__).resolve().parent.parent / "scenarios" / "case2.toml"
AXES = ("phi", "theta", "psi")


@memoized
def cosim(fmu_dir, stop_time, observer_torque="commanded"):
    """Case 2 co-simulated at 1 ms (Gauss-Seidel, controller inputs ramped)."""
    r = run(CASE2_TOML, fmu_dir=fmu_dir, stop_time=stop_time,
            values={"controller.observer_torque": observer_torque})
    assert r.error is None, r.error
    return r.rows


def cosim_first(fmu_dir, stop_time):
    """The default mode's first ``stop_time`` seconds: the 20 s run's first rows, which
    a run stopped there gives bit for bit (measured for 2 s and 3 s: the master's
    fixed 1 ms grid, nothing of the FMUs depends on the stop time)."""
    rows = cosim(fmu_dir, 20.0)[:round(stop_time * 1e3) + 1]
    assert rows["time"][-1] == stop_time
    return rows


@memoized
def sampled(stop_time, observer_torque="commanded"):
    """The monolithic sampled-data reference: torque held over each 1 ms, controller
    continuous inside, RK4 at 1e-4 s."""
    return simulate(CASE2, stop_time=stop_time, sample_time=1e-3,
                    observer_torque=observer_torque)


def after(rows, t0):
    return rows["time"] >= t0 - 1e-9


def lumped_error(rows, ax):
    return (rows[f"controller.d2_hat_{ax}"] - rows[f"disturbance.d2_{ax}"]
            - rows[f"controller.d2_hold_{ax}"])


def test_default_mode_tracks_the_continuous_reference(fmu_dir, case2_reference):
    """Over 20 s at 1 ms: angles within 5.8e-4 rad of the continuous monolithic
    reference (measured 5.754e-4, the README's figure); tracking error after 15 s
    measured 2.43e-5 / 5.62e-5 / 4.95e-5 rad (phi / theta / psi), bound +10 %. The
    continuous reference tracks to about 5e-6: the rest is the sampled loop."""
    rows = cosim(fmu_dir, 20.0)
    mono = case2_reference
    late = after(rows, 15.0)
    angle = max(np.max(np.abs(rows[f"plant.{ax}"] - mono[ax])) for ax in AXES)
    tracking = [np.max(np.abs(rows[f"plant.{ax}"] - rows[f"reference.{ax}_ref"])[late])
                for ax in AXES]
    print(f"\nangles vs continuous reference {angle:.3e} rad, tracking after 15 s "
          + " / ".join(f"{e:.2e}" for e in tracking))
    assert angle < 5.8e-4
    for e, measured in zip(tracking, (2.43e-5, 5.62e-5, 4.95e-5)):
        assert e < 1.1 * measured
    mono_tracking = max(np.max(np.abs(mono[ax] - mono[f"{ax}_ref"])[after(mono, 15.0)])
                        for ax in AXES)
    assert mono_tracking < min(tracking) / 2


def test_default_mode_d2_hat_follows_the_lumped_disturbance(fmu_dir):
    """After 2 s of the 20 s run (max over the axes): d2_hat is 0.062 rad/s2 off d2
    at most (RMS 0.045), but its RMS distance to the lumped d2 + d2_hold is 0.0088
    (measured), 5 times less: the held torque's acceleration error is most of the
    rest. The maximum distance, 0.045, is where d2_hold jumps (sign switches of the
    law) faster than channel 2 can follow (|z21'| <= l21 L2 = 3 rad/s3). Bounds:
    measured + 10 %; the ratio at least 4."""
    rows = cosim(fmu_dir, 20.0)
    late = after(rows, 2.0)
    to_d2 = [rows[f"controller.d2_hat_{ax}"][late] - rows[f"disturbance.d2_{ax}"][late]
             for ax in AXES]
    to_lumped = [lumped_error(rows, ax)[late] for ax in AXES]
    rms = lambda e: float(np.sqrt(np.mean(e ** 2)))   # noqa: E731
    figures = dict(d2_max=max(np.max(np.abs(e)) for e in to_d2),
                   d2_rms=max(map(rms, to_d2)),
                   lumped_max=max(np.max(np.abs(e)) for e in to_lumped),
                   lumped_rms=max(map(rms, to_lumped)))
    print("\n" + ", ".join(f"{k} {v:.3e}" for k, v in figures.items()))
    assert figures["d2_max"] > 0.05                   # the finding of issue 10, still
    assert figures["lumped_rms"] < 1.1 * LUMPED_RMS
    assert figures["lumped_max"] < 1.1 * LUMPED_MAX
    assert figures["lumped_rms"] < figures["d2_rms"] / 4


#: measured on the 20 s default run, after 2 s (max over the axes)
LUMPED_RMS, LUMPED_MAX = 8.81e-3, 4.53e-2


def test_applied_mode_estimates_d2(fmu_dir):
    """observer_torque "applied": channel 2 is told the held torque's acceleration,
    d2_hold is 0 and d2_hat follows d2 itself: at most 1e-3 rad/s2 off after 2 s
    (the issue's bound; measured 3.04e-4 .. 3.08e-4 over 2-3 s, as the continuous
    reference's 3.1e-4)."""
    rows = cosim(fmu_dir, 3.0, "applied")
    late = after(rows, 2.0)
    for ax in AXES:
        assert np.all(rows[f"controller.d2_hold_{ax}"] == 0.0)
        err = np.max(np.abs(rows[f"controller.d2_hat_{ax}"]
                            - rows[f"disturbance.d2_{ax}"])[late])
        print(f"\napplied: max |d2_hat - d2| after 2 s, {ax}: {err:.3e}")
        assert err <= 1e-3


def test_sampled_reference_agrees_with_the_cosimulation(fmu_dir, case2_reference):
    """The sampled-data monolithic reference (torque held, controller continuous
    inside) against the co-simulation over 2 s at 1 ms: the angles agree to 6.0e-4
    rad (measured 5.485e-4: the co-simulation's input interpolation, the only
    difference left), while the sampled reference is 2.7e-5 from the continuous one
    (measured 2.693e-5): in the default mode the held torque itself costs the
    tracking little. Bounds: measured + 10 %."""
    rows, ref = cosim_first(fmu_dir, 2.0), sampled(2.0)
    mono = case2_reference[:len(ref)]
    assert np.all(ref["time"] == rows["time"]) and np.all(mono["time"] == ref["time"])
    cosim_vs_sampled = max(np.max(np.abs(rows[f"plant.{ax}"] - ref[ax])) for ax in AXES)
    sampled_vs_continuous = max(np.max(np.abs(ref[ax] - mono[ax])) for ax in AXES)
    print(f"\nco-simulation vs sampled reference {cosim_vs_sampled:.3e} rad, sampled vs "
          f"continuous {sampled_vs_continuous:.3e} rad")
    assert cosim_vs_sampled < 1.1 * 5.485e-4
    assert sampled_vs_continuous < 1.1 * 2.693e-5
    # the reference's lumped column is d2 + d2_hold, row by row
    for ax in AXES:
        np.testing.assert_array_equal(ref[f"d2_lumped_{ax}"],
                                      ref[f"d2_{ax}"] + ref[f"d2_hold_{ax}"])
    # the sampled reference's first d2_hold is the mean over [0, 1 ms], and u is held
    assert np.all(ref["d2_hold_phi"][:1] == 0.0) and np.any(ref["d2_hold_phi"][1:] != 0)


def test_case2_figure_draws_d2_hat_against_d2_and_the_lumped_term(fmu_dir):
    """The closed-loop figure's "matched estimate error" panel: per axis d2_hat - d2
    and d2_hat - (d2 + d2_hold), after 2 s, the curves being those differences."""
    from studies import plots
    rows = cosim_first(fmu_dir, 3.0)
    plain = rows.astype([(n.split(".", 1)[-1], rows.dtype[n]) for n in rows.dtype.names])
    fig = plots.closed_loop_figure(plain, "case2")
    try:
        panel, = [p for p in fig.axes if p.get_title() == "matched estimate error after 2 s"]
        assert len(panel.lines) == 6
        late = plain["time"] >= 2.0
        for i, ax in enumerate(AXES):
            off, lumped = panel.lines[2 * i], panel.lines[2 * i + 1]
            assert off.get_xdata().min() >= 2.0
            np.testing.assert_array_equal(off.get_ydata(), (plain[f"d2_hat_{ax}"]
                                                            - plain[f"d2_{ax}"])[late])
            np.testing.assert_array_equal(lumped.get_ydata(),
                                          lumped_error(rows, ax)[late])
    finally:
        plots.plt.close(fig)
