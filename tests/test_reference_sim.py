"""The monolithic reference simulator: the paper's closed-loop identity (eq. 13) and the
Case 2 accuracy the spec states."""

import numpy as np
import pytest

from astftsmc.control import STATE_NAMES
from astftsmc.paper import CASE1, CASE2, PAPER_TABLES
from orchestrator.timegrid import StepGrid
from astftsmc.reference_sim import ClosedLoop, PLANT_STATES, simulate
from independent import memoized

AXES = ("phi", "theta", "psi")


def sig(y, p):
    return np.sign(y) * np.abs(y) ** p


def eq13_rhs(r, ax, g, q):
    """s' = -K1 sig(s)^rho1 - w - e21 - (lam/a |e|^(2/9) + q) e11 (paper eq. 13), with
    the Case 2 disturbances written here from the spec, not read from the simulator."""
    t = r["time"]
    d1, d2 = 0.05 * np.sin(t), 0.05 * np.cos(t)
    e = r[ax] - r[f"{ax}_ref"]
    e11 = r[f"z11_{ax}"] - d1
    e21 = r[f"z21_{ax}"] - d2
    slope = g.lam / g.a * np.abs(e) ** (1 / g.a - 1) + q
    return -r[f"K1_{ax}"] * sig(r[f"s_{ax}"], g.rho1) - r[f"w_{ax}"] - e21 - slope * e11


@pytest.fixture(scope="module")
def case2(case2_reference):
    """Case 2 over 20 s at step 1e-4, rows every 1 ms (computed once per session).
    A shorter run of the same step and output interval is its first rows bit for bit
    (fixed-step RK4 on an integer time grid; checked for 0.5 s and 3 s), so the
    tests below read their 0.5 s and 3 s trajectories from it."""
    return case2_reference


def first_seconds(rows, stop_time):
    """The rows of ``rows`` (one every 1 ms from t = 0) up to ``stop_time``."""
    head = rows[:round(stop_time * 1e3) + 1]
    assert head["time"][-1] == stop_time
    return head


@memoized
def recorded_at_every_step(h):
    """Case 2 over 0.5 s at step h, every step recorded (shared by the three axes)."""
    return simulate(CASE2, step=h, output_interval=h, stop_time=0.5)


def test_case2_tracks_and_estimates_as_the_spec_says(case2):
    r = case2
    for col in r.dtype.names:
        assert np.all(np.isfinite(r[col])), col
    assert r["time"][-1] == 20.0 and len(r) == 20001
    late = r["time"] >= 2.0
    t = r["time"]
    for ax in AXES:
        final_error = abs(r[ax][-1] - r[f"{ax}_ref"][-1])
        assert final_error < 2e-5, (ax, final_error)
        assert np.max(np.abs(r[f"d1_hat_{ax}"] - 0.05 * np.sin(t))[late]) < 1e-5
        assert np.max(np.abs(r[f"d2_hat_{ax}"] - 0.05 * np.cos(t))[late]) < 1e-3


def test_case2_mse_is_near_the_papers_table(case2):
    """Table 3, proposed: MSE 9.98e-5 (mean of the angles). MSE is a mean, so it hardly
    depends on the paper's unknown logging; the spec measured about 9.3e-5 at T = 20 s."""
    mse = np.mean([np.mean((case2[ax] - case2[f"{ax}_ref"]) ** 2) for ax in AXES])
    paper = PAPER_TABLES[("case2", "ASTFTSMC")]["MSE"]
    assert 1 / 1.5 < mse / paper < 1.5, mse
    assert mse == pytest.approx(9.3e-5, rel=0.02)


def test_closed_loop_identity_eq13_along_the_vector_field(case2):
    """ds/dt by central differences along the closed loop's own vector field at every
    sampled state of a trajectory equals eq. 13 to a relative 1e-5.

    x(t +- delta) = x +- delta F(t, x) is the flow to first order, so the difference
    quotient is ds/dt to O(delta^2); s is C1 in the state even where the observer's
    sign() terms switch, which a difference of RK4 samples would straddle. Where e
    crosses 0 the surface's third derivative is singular (|e|^(-7/9)), hence the small
    delta: measured worst 5.5e-8 (rounding), against 1.7e-4 with delta = 1e-6."""
    r = first_seconds(case2, 3.0)      # RK4 at 1e-4, rows every 1 ms, 3 s
    loop = ClosedLoop(CASE2)
    g = CASE2.gains
    delta = 1e-9
    fd = {ax: [] for ax in AXES}
    for row in r:
        t = row["time"]
        x = np.array([row[n] for n in PLANT_STATES + STATE_NAMES])
        F = np.array(loop.derivative(t, tuple(x)))
        s_plus = loop.evaluate(t + delta, tuple(x + delta * F))[2]
        s_minus = loop.evaluate(t - delta, tuple(x - delta * F))[2]
        for i, ax in enumerate(AXES):
            fd[ax].append((s_plus[i] - s_minus[i]) / (2 * delta))
    for ax, q in zip(AXES, (g.q_phi, g.q_theta, g.q_psi)):
        rhs = eq13_rhs(r, ax, g, q)
        err = np.max(np.abs(np.array(fd[ax]) - rhs)) / np.max(np.abs(rhs))
        assert err < 1e-5, (ax, err)


@pytest.mark.parametrize("ax", AXES)
def test_eq13_by_differences_of_the_trajectory_converges_first_order(ax):
    """Central differences of the recorded s(t) against eq. 13. The observer's sign()
    terms chatter at the step (discrete sliding mode), so RK4 samples satisfy eq. 13
    only to O(h) (spec section 6): the residual must shrink with the step and stay
    below 2 h (measured: 0.68 h to 1.15 h on the three axes at h = 1e-4 and 5e-5,
    ratios 1.5 to 2.0 when h halves). A wrong law would leave a residual that does not
    shrink, of the order of the term it gets wrong."""
    g = CASE2.gains
    q = dict(zip(AXES, (g.q_phi, g.q_theta, g.q_psi)))[ax]
    errors = []
    for h in (1e-4, 5e-5):
        r = recorded_at_every_step(h)
        fd = (r[f"s_{ax}"][2:] - r[f"s_{ax}"][:-2]) / (2 * h)
        rhs = eq13_rhs(r, ax, g, q)[1:-1]
        errors.append(np.max(np.abs(fd - rhs)))
        assert errors[-1] < 2.0 * h, (h, errors[-1])
    assert 1.3 < errors[0] / errors[1] < 2.5, errors


def test_case1_channel_one_stays_idle():
    """With d1 = 0 the mismatched channel never leaves zero (spec section 2 note)."""
    r = simulate(CASE1, step=1e-4, output_interval=1e-3, stop_time=1.0)
    for ax in AXES:
        assert np.all(r[f"z11_{ax}"] == 0.0) and np.all(r[f"z12_{ax}"] == 0.0)


def test_step_grid_is_integer_and_refuses_a_step_that_does_not_fit():
    grid = StepGrid.of(0.0, 20.0, 1e-3)
    assert grid.n_steps == 20000 and grid.time(grid.n_steps) == 20.0
    assert [grid.time(k) for k in range(1000)] == [k / 1000 for k in range(1000)]
    with pytest.raises(ValueError, match="nanoseconds"):
        StepGrid.of(0.0, 1.0, 1e-10)
    with pytest.raises(ValueError, match="does not divide"):
        StepGrid.of(0.0, 1.0, 0.3)
    with pytest.raises(ValueError, match="whole multiple"):
        simulate(CASE2, step=1e-4, output_interval=2.5e-4, stop_time=0.01)


def test_observer_feedback_switch_changes_the_loop_but_not_the_estimates_inputs(case2):
    """Without feedback the hats are computed but unused: s and U differ from the
    fed-back loop at the first instant d1_hat is non-zero."""
    on = first_seconds(case2, 0.5)     # simulate(CASE2, stop_time=0.5)
    off = simulate(CASE2.replace(observer_feedback=False), stop_time=0.5)
    assert on["u_phi"][0] == off["u_phi"][0]          # hats are zero at t = 0
    assert np.max(np.abs(on["u_phi"] - off["u_phi"])) > 1e-3
    assert np.max(np.abs(off["d1_hat_phi"])) > 1e-3   # the observer still runs


def test_sampled_mode_holds_the_torque_over_each_period():
    """sample_time: u is computed at each sampling instant and held (rows every RK4
    step show it constant over each period of 25 steps, changing between periods);
    d2_hold is 0 until the first period is over, then non-zero ("commanded") or
    exactly 0 ("applied", where d2_lumped is d2 itself); the first period's d2_hold
    is the mean of (f + g u_held) - commanded acceleration over it, here recomputed
    from the rows' states by the trapezoid rule: agrees to 1e-5 rad/s2 (measured
    4.8e-6, of d2_hold values about 1e-2: the trapezoid's own error)."""
    from astftsmc.control import astftsmc_law
    from astftsmc.dynamics import attitude_acceleration
    h, period = 2e-5, 5e-4
    n = round(period / h)
    r = simulate(CASE2, step=h, output_interval=h, stop_time=4 * period,
                 sample_time=period)
    u = r["u_phi"]
    for k in range(0, 4 * n, n):
        assert np.all(u[k:k + n] == u[k])
    assert len(set(u[0:4 * n:n])) == 4
    assert np.all(r["d2_hold_phi"][:n] == 0.0) and np.all(r["d2_hold_phi"][n:] != 0.0)
    # the first period's mean, from the recorded states
    g, J = CASE2.gains, CASE2.J_controller
    u_held = tuple(r[0][f"u_{ax}"] for ax in AXES)
    delta = []
    for row in r[:n + 1]:
        meas = tuple(row[c] for c in PLANT_STATES)
        ref = tuple(row[f"{p}{ax}_ref"] for p in ("", "d", "dd") for ax in AXES)
        state = tuple(row[c] for c in STATE_NAMES)
        # the commanded acceleration is f + g u of the law's own torque
        u_law = astftsmc_law(*meas, ref, state, g, *J)[0]
        a_cmd = attitude_acceleration(*meas[:2], *meas[3:], *u_law, *J)
        a_held = attitude_acceleration(*meas[:2], *meas[3:], *u_held, *J)
        delta.append(np.subtract(a_held, a_cmd))
    mean = np.trapezoid(np.array(delta), dx=h, axis=0) / period
    got = np.array([r[n][f"d2_hold_{ax}"] for ax in AXES])
    np.testing.assert_allclose(got, mean, rtol=0, atol=1e-5)
    applied = simulate(CASE2, step=1e-4, output_interval=1e-4, stop_time=0.002,
                       sample_time=5e-4, observer_torque="applied")
    for ax in AXES:
        assert np.all(applied[f"d2_hold_{ax}"] == 0.0)
        assert np.all(applied[f"d2_lumped_{ax}"] == applied[f"d2_{ax}"])
    with pytest.raises(ValueError, match="sample_time"):
        simulate(CASE2, stop_time=0.01, sample_time=2.5e-4)
    with pytest.raises(ValueError, match="observer_torque"):
        simulate(CASE2, stop_time=0.01, sample_time=1e-3, observer_torque="held")
