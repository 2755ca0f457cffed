"""Each of the four FMUs alone, under FMPy, against references written here from the spec.

Nothing of ``astftsmc`` is imported: the plant, the observer, the control law and the
signal formulas below are re-derived from docs/mathematics.md (sections 1-3)
with numpy matrices, so an agreement is evidence that the FMU computes the spec and not
merely that two copies of one piece of code agree.

How FMPy 0.3.32 drives an FMI 2.0 co-simulation FMU (fmpy/simulation.py, simulateCS):

* communication points are ``t_k = start_time + k * output_interval`` (``step_size`` is
  ignored for co-simulation);
* inputs are applied at ``t_0`` before ``exitInitializationMode`` (so the controller's
  initial observer state sees the inputs at t_0), then before each ``doStep(t_k, h_k)``
  the table is interpolated at ``t_k`` (the *start* of the step), with
  ``h_k = t_{k+1} - t_k`` computed by subtraction;
* after ``doStep`` the outputs are read and recorded at ``t_{k+1}`` WITHOUT applying the
  inputs of ``t_{k+1}``. A direct-feedthrough output recorded at ``t_{k+1}`` therefore
  combines the state at ``t_{k+1}`` with the inputs of ``t_k``; row 0 uses the inputs
  of ``t_0``. :func:`emulate_fmpy` reproduces exactly this sequence.

Input tables are sampled exactly at the communication points, and FMPy's linear
interpolation at a sample time returns ``0 * v0 + 1 * v1 == v1`` bit for bit, so the
inputs the FMUs see are the table values.
"""

import math

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.util import read_csv

from independent import (columns, comm_grid, cross_matrix, fmpy_cli, input_table,
                         integrate_held, memoized, psi_matrix, refusal, run, sig,
                         substep_count)

AXES = ("phi", "theta", "psi")
PLANT_INPUTS = tuple(f"u_{a}" for a in AXES) + tuple(f"d1_{a}" for a in AXES) \
    + tuple(f"d2_{a}" for a in AXES)
PLANT_OUTPUTS = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi", "p", "q", "r")
MEASURED = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")
REFERENCE = tuple(f"{a}_ref" for a in AXES) + tuple(f"d{a}_ref" for a in AXES) \
    + tuple(f"dd{a}_ref" for a in AXES)
CONTROLLER_INPUTS = MEASURED + REFERENCE
CONTROLLER_OUTPUTS = tuple(f"{k}_{a}" for k in ("u", "s", "K1", "K2", "d1_hat", "d2_hat")
                           for a in AXES)
DISTURBANCES = tuple(f"d1_{a}" for a in AXES) + tuple(f"d2_{a}" for a in AXES)


@pytest.fixture(params=["compiled", "python"])
def kernel(request):
    """The FMUs' ``kernel`` parameter: the tests that take this fixture run with the
    compiled kernels (the default: nothing set) and with the Python ones."""
    return request.param


def with_kernel(start_values, kernel):
    """The start values, plus kernel = "python" for the Python kernel's run."""
    return start_values if kernel == "compiled" else dict(start_values, kernel=kernel)


# ----------------------------------------------------------------------------------
# Driving FMPy the way the brief asks, and emulating its co-simulation loop
# ----------------------------------------------------------------------------------

def emulate_fmpy(t, inputs, initial_state, advance, outputs, hold_end=False,
                 record_new_inputs=False):
    """FMPy's FMI 2.0 CS loop (see the module docstring) around a reference model.

    ``inputs[k]`` is the input vector at t_k; ``advance(x, u, step)`` integrates one
    communication step with u held; ``outputs(x, u)`` is what getReal returns.
    The two flags give the timings FMPy does NOT use, so that the tests can show the
    comparison tells them apart: ``hold_end`` holds u(t_{k+1}) over the step;
    ``record_new_inputs`` also records what the same states give with u(t_{k+1}),
    and returns (FMPy's rows, those rows).
    """
    x = initial_state(inputs[0])
    rows = [outputs(x, inputs[0])]
    new_rows = [rows[0]]
    for k in range(len(t) - 1):
        x = advance(x, inputs[k + 1] if hold_end else inputs[k], t[k + 1] - t[k])
        # Recorded at t_{k+1}; FMPy has not set u(t_{k+1}) yet: inputs are still u(t_k).
        rows.append(outputs(x, inputs[k]))
        if record_new_inputs:
            new_rows.append(outputs(x, inputs[k + 1]))
    return (np.array(rows), np.array(new_rows)) if record_new_inputs else np.array(rows)


# ----------------------------------------------------------------------------------
# Reference plant, spec section 1, with numpy matrices
# ----------------------------------------------------------------------------------

def psi_dot(angles, rates):
    """d/dt Psi along Theta' = rates, by complex step (exact to rounding: no
    subtraction, the O(eps^2) truncation is 1e-60)."""
    eps = 1e-30
    z = np.asarray(angles, dtype=complex) + 1j * eps * np.asarray(rates)
    return psi_matrix(z[0], z[1]).imag / eps


def coupling_matrix(x1, x2, J):
    """N(Theta, x2) = J Psidot - K[J Psi x2] Psi (Psidot evaluated with x2, spec)."""
    Jm = np.diag(J)
    Psi = psi_matrix(x1[0], x1[1])
    return Jm @ psi_dot(x1, x2) - cross_matrix(Jm @ Psi @ x2) @ Psi


def plant_rhs(x, U, d1, d2, J):
    """x1' = x2 + d1,  x2' = (J Psi)^-1 (U - N x2) + d2."""
    x1, x2 = x[:3], x[3:]
    JPsi = np.diag(J) @ psi_matrix(x1[0], x1[1])
    x2dot = np.linalg.solve(JPsi, U - coupling_matrix(x1, x2, J) @ x2) + d2
    return np.concatenate([x2 + d1, x2dot])


@memoized
def plant_reference(t, u_table, x0, J, internal_step, hold_end=False):
    """Rows (phi..dpsi, p, q, r) at the communication points, FMPy's input timing."""
    def advance(x, u, step):
        U, d1, d2 = u[0:3], u[3:6], u[6:9]
        return integrate_held(lambda y: plant_rhs(y, U, d1, d2, J), x, step,
                              internal_step)

    def outputs(x, _u):
        return np.concatenate([x, psi_matrix(x[0], x[1]) @ x[3:]])

    return emulate_fmpy(t, u_table, lambda _u: np.array(x0, dtype=float), advance,
                        outputs, hold_end=hold_end)


def test_reference_plant_obeys_euler_rigid_body_equations():
    """Self-check of the reference plant (spec section 1 "Check"): with d = 0, the body
    acceleration w' = Psidot x2 + Psi x2' equals J^-1 (U - w x J w) for random states
    with |theta| < 1.4. Guards the reference against sharing a sign error with the FMU."""
    rng = np.random.default_rng(12)
    worst = 0.0
    for _ in range(200):
        x1 = rng.uniform(-1.4, 1.4, 3)
        x2, U = rng.normal(size=3), rng.normal(size=3)
        J = rng.uniform(0.02, 0.2, 3)
        x2dot = plant_rhs(np.concatenate([x1, x2]), U, np.zeros(3), np.zeros(3), J)[3:]
        Psi = psi_matrix(x1[0], x1[1])
        w = Psi @ x2
        w_dot = psi_dot(x1, x2) @ x2 + Psi @ x2dot
        euler = (U - np.cross(w, J * w)) / J
        worst = max(worst, np.max(np.abs(w_dot - euler)) / max(1.0, np.max(np.abs(euler))))
    # cond(J Psi) <= ~ (0.2/0.02) / cos(1.4) ~ 60: rounding stays far below 1e-12
    # (measured 5.7e-16, relative).
    assert worst < 1e-12


# ----------------------------------------------------------------------------------
# 1. Plant alone
# ----------------------------------------------------------------------------------

PLANT_START = dict(phi0=0.2, theta0=-0.3, psi0=0.5, dphi0=0.1, dtheta0=-0.2, dpsi0=0.3,
                   Jxx=0.05, Jyy=0.06, Jzz=0.1)


def plant_inputs(t):
    """Sinusoidal torques of 0.02-0.04 N.m and small disturbances on every channel."""
    return {"u_phi": 0.03 * np.sin(5.0 * t), "u_theta": 0.01 - 0.02 * np.cos(3.0 * t),
            "u_psi": 0.04 * np.sin(2.0 * t + 0.3),
            "d1_phi": 0.01 * np.sin(t), "d1_theta": 0.005 * np.cos(2.0 * t),
            "d1_psi": np.full_like(t, -0.008),
            "d2_phi": 0.02 * np.cos(t), "d2_theta": -0.01 * np.sin(3.0 * t),
            "d2_psi": np.full_like(t, 0.015)}


def _plant_x0_J(start):
    x0 = [start[f"{n}0"] for n in MEASURED]
    return x0, np.array([start["Jxx"], start["Jyy"], start["Jzz"]])


def test_plant_matches_independent_rk4_reference(fmu_paths, kernel):
    """Plant under simulate_fmu with inputs, non-default J and start values, against
    our RK4 of the spec equations at the same substep with the same held inputs: all
    nine outputs, p, q, r included."""
    h, T, internal_step = 2e-3, 1.0, 5e-4          # 4 substeps per communication step
    t = comm_grid(T, h)
    table = input_table(t, plant_inputs(t))
    start = dict(PLANT_START, internal_step=internal_step)
    result = run(fmu_paths["QuadrotorAttitude"], T, h, table, with_kernel(start, kernel))
    np.testing.assert_array_equal(result["time"], t)

    x0, J = _plant_x0_J(start)
    u = columns(table, PLANT_INPUTS)
    ref = plant_reference(t, u, x0, J, internal_step)
    got = columns(result, PLANT_OUTPUTS)
    diff = np.max(np.abs(got - ref))
    # Both sides are RK4 with identical substeps and identical held inputs; only the
    # arithmetic differs (closed-form Psi^-1 vs LU solve, complex-step Psidot), so the
    # difference is accumulated rounding. Measured: 1.1e-16 on states of order 0.5
    # after 2000 substeps. 1e-10 leaves room for other platforms yet is 9 orders
    # below a modelling error (a sign error in either term of N gives > 0.2 here).
    assert diff < 1e-10, f"max |FMU - reference| = {diff:.3e}"
    # The run must have moved the state well away from its start (non-trivial check).
    assert np.max(np.abs(got[-1, :6] - got[0, :6])) > 0.05
    # The comparison can tell: the paper's J, or holding u(t_{k+1}) instead of u(t_k)
    # over each step, would be off by far more than the tolerance.
    paper_J = np.max(np.abs(got - plant_reference(t, u, x0, (0.0552, 0.0552, 0.1104),
                                                  internal_step)))
    late = np.max(np.abs(got - plant_reference(t, u, x0, J, internal_step,
                                               hold_end=True)))
    print(f"\nplant vs reference: max abs diff {diff:.3e} (paper J: {paper_J:.2e}, "
          f"inputs held from the step end: {late:.2e})")
    assert paper_J > 1e-3 and late > 1e-6


def test_plant_honours_internal_step(fmu_paths):
    """With a coarse communication step (0.05 s) and internal_step = 0.02 the FMU must
    take ceil(2.5) = 3 substeps: the reference with 3 substeps agrees to rounding, the
    ones with 2 or 5 substeps (or the default 1e-4) are measurably different."""
    h, T = 0.05, 1.0
    t = comm_grid(T, h)
    inputs = plant_inputs(t)
    inputs["u_phi"] = 0.5 * np.sin(5.0 * t)            # strong torques: large RK4 error
    inputs["u_psi"] = -0.8 * np.cos(4.0 * t)
    table = input_table(t, inputs)
    start = dict(PLANT_START, dphi0=2.0, dpsi0=-1.5, internal_step=0.02)
    got = columns(run(fmu_paths["QuadrotorAttitude"], T, h, table, start), PLANT_OUTPUTS)
    x0, J = _plant_x0_J(start)
    u = columns(table, PLANT_INPUTS)

    def diff_with(internal_step):
        return np.max(np.abs(got - plant_reference(t, u, x0, J, internal_step)))

    same = diff_with(0.02)                 # 3 substeps of 1/60 s
    others = {n: diff_with(h / n) for n in (2, 5)}
    fine = diff_with(1e-3)                 # ~exact solution, stands in for the default
    print(f"\nplant internal_step: 3 substeps {same:.3e}, 2: {others[2]:.3e}, "
          f"5: {others[5]:.3e}, fine: {fine:.3e}")
    assert same < 1e-10                    # rounding only (measured 3.3e-15)
    # The RK4 truncation error at these steps is 1e-5..5e-5 (measured), far above the
    # rounding level, so a different substep count could not pass the first assert.
    assert min(others[2], others[5], fine) > 1e3 * max(same, 1e-12)


def test_plant_refuses_gimbal_lock(fmu_paths, kernel):
    """Spec section 1: the plant refuses to continue when |cos(theta)| drops below
    cos_theta_min. Started at theta0 = 1.3 rad with dtheta0 = 3 rad/s it crosses
    acos(0.05) = 1.5208 rad at t ~ 0.0736 s; FMPy sees fmi2Discard + terminated and
    returns a truncated result (no exception), so the host must check the last time."""
    result = run(fmu_paths["QuadrotorAttitude"], 0.3, 1e-3,
                 start_values=with_kernel(dict(theta0=1.3, dtheta0=3.0), kernel))
    assert result["time"][-1] < 0.08
    assert np.all(np.abs(np.cos(result["theta"])) >= 0.05)
    with pytest.raises(Exception):          # already locked at the start: refused
        run(fmu_paths["QuadrotorAttitude"], 0.1, 1e-3,
            start_values=with_kernel(dict(theta0=1.56), kernel))


# ----------------------------------------------------------------------------------
# 2. Controller alone: observer (spec section 2) and law (section 3), numpy per axis
# ----------------------------------------------------------------------------------

#: The paper's Case 2 controller settings, written from spec sections 2 and 5.
CASE2_CONTROLLER = dict(lam=10.0, a=9.0 / 11.0, q_phi=5.0, q_theta=3.0, q_psi=4.0,
                        rho1=0.8, om1=6.0, l1=2.0, mu=0.05, Km=0.8, eta=0.8, eps=0.1,
                        l10=10.0, l11=10.0, l12=1.0, l20=5.0, l21=3.0, L1=1.0, L2=1.0,
                        K1_phi0=3.5, K1_theta0=5.0, K1_psi0=5.5,
                        Jxx=0.0552, Jyy=0.0552, Jzz=0.1104,
                        observer_feedback=True, internal_step=1e-4)

#: Non-default gains for the second and third runs. mu = 0.03, not 0.02: with these
#: inputs s_theta(0) = 0.08 - 0.1 = -0.02 in real arithmetic, so with mu = 0.02 the
#: sign of |s_theta| - mu at t = 0, and K1_theta's first direction, would be a
#: rounding error's.
CUSTOM_CONTROLLER = dict(CASE2_CONTROLLER, lam=8.0, q_theta=2.0, K1_theta0=4.0,
                         K1_psi0=0.5, om1=5.0, mu=0.03, eps=0.2, l20=4.0, l11=8.0,
                         L1=1.5, L2=2.0, Jxx=0.05, Jzz=0.12, internal_step=2.5e-4)


def controller_law(P):
    """evaluate(X, u) -> (U, s, K2, X') of the ASTFTSMC written from the spec, for the
    state X (array (7, 3), rows z10, z11, z12, z20, z21, w, K1, columns the axes) and
    the 15 inputs u in CONTROLLER_INPUTS order."""
    q = np.array([P["q_phi"], P["q_theta"], P["q_psi"]])
    J = np.array([P["Jxx"], P["Jyy"], P["Jzz"]])
    lam, a, rho1 = P["lam"], P["a"], P["rho1"]
    feedback = bool(P["observer_feedback"])
    last = {}               # the inputs of the last call -> (J Psi, f) of them

    def geometry(x1, x2, u):
        """J Psi and f = -(J Psi)^-1 N x2, functions of the inputs only: every RK4
        stage of a step with held inputs would compute them again, to the same bits,
        so the last inputs' pair is kept."""
        key = u.tobytes()
        if key not in last:
            JPsi = np.diag(J) @ psi_matrix(x1[0], x1[1])
            last.clear()
            last[key] = JPsi, -np.linalg.solve(JPsi, coupling_matrix(x1, x2, J) @ x2)
        return last[key]

    def evaluate(X, u, observed=None):
        x1, x2 = u[0:3], u[3:6]
        xd, dxd, ddxd = u[6:9], u[9:12], u[12:15]
        z10, z11, z12, z20, z21, w, K1 = X
        # Observer channel 1 (mismatched d1)
        v10 = -P["l10"] * P["L1"] ** (1 / 3) * sig(z10 - x1, 2 / 3) + z11
        v11 = -P["l11"] * P["L1"] ** 0.5 * sig(z11 - v10, 0.5) + z12
        dz10, dz11, dz12 = v10 + x2, v11, -P["l12"] * P["L1"] * np.sign(z12 - v11)
        if feedback:
            d1_hat, dd1_hat, d2_hat = z11, v11, z21
        else:                                   # estimates computed but not used
            d1_hat = dd1_hat = d2_hat = np.zeros(3)
        # Surface and law (eqs. 7-8), in the spec's first form with f = -(J Psi)^-1 N x2
        e = x1 - xd
        xt2 = x2 + d1_hat - dxd
        s = xt2 + lam * sig(e, 1 / a) + q * e
        JPsi, f = geometry(x1, x2, u)
        braces = (-f - d2_hat - dd1_hat + ddxd - (lam / a * np.abs(e) ** (1 / a - 1) + q)
                  * xt2 - K1 * sig(s, rho1) - w)
        U = JPsi @ braces
        # Observer channel 2 (matched d2) gets the model's f + g U, or (observer_torque
        # "applied") the acceleration ``observed`` of the torque held
        v20 = -P["l20"] * P["L2"] ** 0.5 * sig(z20 - x2, 0.5) + z21
        dz20 = v20 + (f + np.linalg.solve(JPsi, U) if observed is None else observed)
        dz21 = -P["l21"] * P["L2"] * np.sign(z21 - v20)
        # Super-twisting and adaptation (eqs. 9-11)
        K2 = 2 * rho1 * P["eps"] * K1
        dw = K2 * sig(s, 2 * rho1 - 1)
        dK1 = np.where(K1 > P["Km"],
                       P["om1"] * np.sqrt(P["l1"] / 2) * np.sign(np.abs(s) - P["mu"]),
                       P["eta"])
        return U, s, K2, np.array([dz10, dz11, dz12, dz20, dz21, dw, dK1])

    return evaluate


def controller_reference_model(P):
    """(initial_state, advance, outputs) of the ASTFTSMC written from the spec.

    State: array (7, 3), rows z10, z11, z12, z20, z21, w, K1, columns the axes.
    """
    evaluate = controller_law(P)

    def initial_state(u):
        """z10 = measured angle, z20 = measured rate, w = 0, K1 = K1_<axis>0."""
        X = np.zeros((7, 3))
        X[0], X[3] = u[0:3], u[3:6]
        X[6] = [P["K1_phi0"], P["K1_theta0"], P["K1_psi0"]]
        return X

    def advance(X, u, step):
        return integrate_held(lambda Y: evaluate(Y, u)[3], X, step, P["internal_step"])

    def outputs(X, u):
        U, s, K2, _ = evaluate(X, u)
        return np.concatenate([U, s, X[6], K2, X[1], X[4]])   # CONTROLLER_OUTPUTS order

    return initial_state, advance, outputs


def controller_inputs(t):
    """Measured signals near the Case 2 reference, with x2 = x1' - d1 for a d1 of
    0.05 sin t (channel 1 then has something to estimate), and the Case 2 reference
    0.1 cos t, 0.1 sin t, 0.1 sin t with analytic derivatives."""
    s, c = np.sin(t), np.cos(t)
    d1 = 0.05 * s
    phi = 0.12 * c + 0.02 * np.sin(6 * t)
    dphi = -0.12 * s + 0.12 * np.cos(6 * t)
    theta = 0.08 * s - 0.03 * np.cos(4 * t) + 0.03
    dtheta = 0.08 * c + 0.12 * np.sin(4 * t)
    psi = 0.1 * s + 0.05 * np.sin(3 * t) + 0.02
    dpsi = 0.1 * c + 0.15 * np.cos(3 * t)
    return {"phi": phi, "theta": theta, "psi": psi,
            "dphi": dphi - d1, "dtheta": dtheta - d1, "dpsi": dpsi - d1,
            "phi_ref": 0.1 * c, "theta_ref": 0.1 * s, "psi_ref": 0.1 * s,
            "dphi_ref": -0.1 * s, "dtheta_ref": 0.1 * c, "dpsi_ref": 0.1 * c,
            "ddphi_ref": -0.1 * c, "ddtheta_ref": -0.1 * s, "ddpsi_ref": -0.1 * s}


def controller_inputs_at(t):
    return columns(input_table(t, controller_inputs(t)), CONTROLLER_INPUTS)


@memoized
def controller_reference(t, P, **timing):
    return emulate_fmpy(t, controller_inputs_at(t), *controller_reference_model(P),
                        **timing)


def controller_run_and_reference(path, P, T, h, start_values, **timing):
    """The FMU's outputs and the reference's (``timing``: see emulate_fmpy)."""
    t = comm_grid(T, h)
    table = input_table(t, controller_inputs(t))
    result = run(path, T, h, table, start_values)
    np.testing.assert_array_equal(result["time"], t)
    return columns(result, CONTROLLER_OUTPUTS), controller_reference(t, P, **timing)


def _report(label, got, ref):
    """Max abs difference per output group (u, s, K1, K2, d1_hat, d2_hat)."""
    d = np.max(np.abs(got - ref), axis=0).reshape(6, 3).max(axis=1)
    print(f"\n{label}: " + ", ".join(f"{g} {v:.2e}" for g, v in
                                     zip(("u", "s", "K1", "K2", "d1_hat", "d2_hat"), d)))
    return d


#: Tolerance of the controller comparisons. The law and the observer are algebraically
#: identical on both sides; only rounding differs (LU solve and the inverse form of the
#: law here, closed forms in the FMU). But rounding is NOT harmless here: sign() is
#: discontinuous and sig(.)^(2/3), sig(.)^(1/2) have unbounded slope at 0, so the
#: observer amplifies an ulp. Measured on this machine:
#:   * FMU vs this reference over 0.5 s (500 steps, 2000-5000 substeps): at most
#:     2.2e-16 for u and s, 7e-18 for d1_hat, exactly 0 for K1, K2 and d2_hat;
#:   * this reference vs itself with every input moved by one ulp, same 0.5 s runs:
#:     up to 7.1e-9 (max over the outputs, run with internal_step 5e-4), i.e. what
#:     a different but equally correct evaluation order may legitimately produce;
#:   * the same ulp experiment over 4 s: 2e-5 in u, 1.5e-6 in d1_hat (the FMU vs
#:     reference difference over 4 s is the same size, 2.4e-5 / 1.4e-6), which is why
#:     the horizons here are 0.5 s.
#: 1e-7 is 14x the ulp-sensitivity bound and still 4-5 orders below every error the
#: comparison must catch (wrong gain or switch: > 1e-2; wrong input timing: 0.3).
CONTROLLER_TOL = 1e-7


def test_controller_defaults_are_case2_and_match_reference(fmu_paths, kernel):
    """Controller with its default parameters (only inputs given) against the spec
    reference with the paper's Case 2 gains: proves both the defaults and the law."""
    # one integration of the reference, recorded both ways
    got, (ref, naive) = controller_run_and_reference(
        fmu_paths["ASTFTSMC"], CASE2_CONTROLLER, 0.5, 1e-3, with_kernel({}, kernel),
        record_new_inputs=True)
    d = _report("controller Case 2 defaults", got, ref)
    assert np.max(d) < CONTROLLER_TOL
    # FMPy's timing matters for the feedthrough outputs: recording u(t_{k+1}) with the
    # inputs of t_{k+1} (the "obvious" reading) would differ by far more.
    naive_diff = np.max(np.abs(got[:, 0:6] - naive[:, 0:6]))
    print(f"u, s recorded with the inputs of t_(k+1): off by {naive_diff:.2e}")
    assert naive_diff > 1e-4
    # Non-trivial: the observer and the adaptation really moved.
    assert np.max(np.abs(got[:, 12:18])) > 1e-3          # d1_hat, d2_hat
    assert np.max(np.abs(got[-1, 6:9] - got[0, 6:9])) > 0.1   # K1


def test_controller_custom_gains_match_reference(fmu_paths, kernel):
    """Non-default gains, observer constants, controller J and internal_step, all set
    through start_values, against the reference with the same values."""
    got, ref = controller_run_and_reference(fmu_paths["ASTFTSMC"], CUSTOM_CONTROLLER,
                                            0.5, 1e-3,
                                            with_kernel(CUSTOM_CONTROLLER, kernel))
    d = _report("controller custom gains", got, ref)
    assert np.max(d) < CONTROLLER_TOL
    # K1_psi0 = 0.5 < Km: K1_psi must grow at eta = 0.8 from the start.
    k1_psi = got[:, 8]
    assert k1_psi[0] == pytest.approx(0.5) and k1_psi[1] > k1_psi[0]
    # The parameters are applied: the Case 2 gains give a clearly different run.
    case2 = controller_reference(comm_grid(0.5, 1e-3),
                                 dict(CASE2_CONTROLLER, internal_step=2.5e-4))
    assert np.max(np.abs(got[:, 0:3] - case2[:, 0:3])) > 1e-2


def test_controller_without_observer_feedback(fmu_paths, kernel):
    """observer_feedback=False: the hats still run (and are reported) but are zero
    inside s and U. Matches the reference with that switch, differs from True."""
    T, h = 0.5, 1e-3
    on = dict(CUSTOM_CONTROLLER, internal_step=5e-4)
    off = dict(on, observer_feedback=False)
    got_off, ref_off = controller_run_and_reference(fmu_paths["ASTFTSMC"], off, T, h,
                                                    with_kernel(off, kernel))
    d = _report("controller observer_feedback=False", got_off, ref_off)
    assert np.max(d) < CONTROLLER_TOL
    got_on, ref_on = controller_run_and_reference(fmu_paths["ASTFTSMC"], on, T, h,
                                                  with_kernel(on, kernel))
    assert np.max(np.abs(got_on - ref_on)) < CONTROLLER_TOL
    # The switch changes the torques and the surface noticeably, ...
    assert np.max(np.abs(got_on[:, 0:3] - got_off[:, 0:3])) > 1e-2
    assert np.max(np.abs(got_on[:, 3:6] - got_off[:, 3:6])) > 1e-3
    # ... while the estimates are still produced (non-zero) without feedback.
    assert np.max(np.abs(got_off[:, 12:18])) > 1e-3
    # At t = 0 all hats are 0, so s and u coincide in the first row.
    np.testing.assert_allclose(got_on[0, 0:6], got_off[0, 0:6], rtol=0, atol=1e-12)


@memoized
def held_torque_reference(P, t, applied, torque_read_with_new_inputs=False):
    """(d2_hat, d2_hold) at t_k of the spec's controller in FMPy's loop, with the
    torque of the communication point held: the torque the FMU last output, which
    FMPy read at t_k with the inputs of t_(k-1) still set (at t_0: those of t_0).
    d2_hold is the step mean of (f + g U_held) - (what channel 2 is told): the
    commanded acceleration, or with ``applied`` f + g U_held itself (then 0)."""
    evaluate = controller_law(P)
    J = np.array([P["Jxx"], P["Jyy"], P["Jzz"]])
    inputs = controller_inputs_at(t)
    X = controller_reference_model(P)[0](inputs[0])
    hold = np.zeros(3)
    rows = [np.concatenate([X[4], hold])]
    read = evaluate(X, inputs[0])[0]
    for k in range(len(t) - 1):
        u, step = inputs[k], t[k + 1] - t[k]
        if torque_read_with_new_inputs:
            read = evaluate(X, u)[0]
        x1, x2 = u[0:3], u[3:6]
        JPsi = np.diag(J) @ psi_matrix(x1[0], x1[1])
        N = coupling_matrix(x1, x2, J) @ x2
        a_held = np.linalg.solve(JPsi, read - N)          # f + g U_held

        def rates(Y):
            U, _, _, dX = evaluate(Y[:7], u, a_held if applied else None)
            a_told = a_held if applied else np.linalg.solve(JPsi, U - N)
            return np.vstack([dX, (a_held - a_told)[None]])

        Y = integrate_held(rates, np.vstack([X, np.zeros((1, 3))]), step,
                           P["internal_step"])
        X, hold = Y[:7], Y[7] / step
        read = evaluate(X, u)[0]            # recorded at t_(k+1), inputs of t_k
        rows.append(np.concatenate([X[4], hold]))
    return np.array(rows)


@pytest.mark.parametrize("observer_torque", ["commanded", "applied"])
def test_controller_held_torque_outputs_match_reference(fmu_paths, kernel,
                                                        observer_torque):
    """d2_hat and d2_hold_* of both observer_torque modes against the spec's
    controller with the torque held (held_torque_reference). Measured: at most
    2.7e-15 apart over 0.5 s (bound CONTROLLER_TOL); d2_hold of "commanded" up to
    1.8 rad/s2 with these inputs, exactly 0 for "applied". Holding the torque of the new inputs instead (the other
    reading of 'the torque at the communication point') is off by more than 1e-4."""
    T, h = 0.5, 1e-3
    P = dict(CUSTOM_CONTROLLER, internal_step=5e-4)
    t = comm_grid(T, h)
    names = [f"d2_hat_{a}" for a in AXES] + [f"d2_hold_{a}" for a in AXES]
    result = run(fmu_paths["ASTFTSMC"], T, h, input_table(t, controller_inputs(t)),
                 with_kernel(dict(P, observer_torque=observer_torque), kernel))
    got = columns(result, names)
    ref = held_torque_reference(P, t, observer_torque == "applied")
    d = np.max(np.abs(got - ref))
    print(f"\nobserver_torque={observer_torque}: d2_hat, d2_hold off by {d:.2e}, "
          f"max |d2_hold| {np.max(np.abs(got[:, 3:])):.2e}")
    assert d < CONTROLLER_TOL
    if observer_torque == "applied":
        assert np.all(got[:, 3:] == 0.0)
    else:
        assert np.max(np.abs(got[1:, 3:])) > 1e-3
        other = held_torque_reference(P, t, False, torque_read_with_new_inputs=True)
        assert np.max(np.abs(got[:, 3:] - other[:, 3:])) > 1e-4
    # "commanded" is the law without d2_hold: its d2_hat is the plain reference's
    if observer_torque == "commanded":
        plain = controller_reference(t, P)
        np.testing.assert_allclose(got[:, 0:3], plain[:, 15:18], rtol=0,
                                   atol=CONTROLLER_TOL)


def test_controller_refuses_an_unknown_observer_torque(fmu_paths):
    error = refusal(str(fmu_paths["ASTFTSMC"]), {"observer_torque": "held"})
    assert "observer_torque='held' must be 'commanded' or 'applied'" in str(error)


# ----------------------------------------------------------------------------------
# 2b. Controller input_interpolation (0 held, 1 ramp from the previous point, 2 linear
#     extrapolation), each mode against a reference that interpolates by itself
# ----------------------------------------------------------------------------------

HOLD, RAMP_FROM_PREVIOUS, EXTRAPOLATE = 0, 1, 2     # the parameter's documented values


def input_ramp(mode, t, step, t_last, last, current):
    """(v0, slope) with v(t + tau) = v0 + tau * slope inside the step [t, t + step].

    ``current``: the inputs set before this doStep; ``last``, ``t_last``: the inputs
    and the time of the previous communication point (end of initialization and the
    start time for the first step). Written from the parameter's definition:
      0: v = current;
      1: v = last + tau (current - last) / step   (from ``last`` at tau = 0 to
         ``current`` at tau = step);
      2: v = current + tau (current - last) / (t - t_last), held when t = t_last.
    """
    if mode == RAMP_FROM_PREVIOUS:
        return last, (current - last) / step
    if mode == EXTRAPOLATE and t > t_last:
        return current, (current - last) / (t - t_last)
    return current, np.zeros_like(current)


def integrate_ramped(rates, x, v0, slope, step, internal_step):
    """One communication step: n RK4 substeps of x' = rates(x, v(tau)), every stage
    evaluating the inputs at its own tau (time since the step's start)."""
    n = substep_count(step, internal_step)
    hs = step / n
    for j in range(n):
        tau = j * hs
        f = lambda y, dt, tau=tau: rates(y, v0 + (tau + dt) * slope)
        k1 = f(x, 0.0)
        k2 = f(x + 0.5 * hs * k1, 0.5 * hs)
        k3 = f(x + 0.5 * hs * k2, 0.5 * hs)
        k4 = f(x + hs * k3, hs)
        x = x + hs / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


@memoized
def controller_host_reference(P, mode, times, init_inputs, step_inputs, ramp=input_ramp):
    """The controller reference with input_interpolation = mode under any host.

    The host sets ``init_inputs`` before exitInitializationMode (at ``times[0]``, the
    start time), then ``step_inputs[k]`` before doStep(times[k], times[k+1] -
    times[k]). Rows: the outputs after initialization, then after each doStep (state
    there, inputs last set: step_inputs[k]). ``ramp`` replaces :func:`input_ramp`
    to build deliberately wrong references. Memoized: both kernels' runs of a test
    compare against the same two references.
    """
    evaluate = controller_law(P)
    initial_state, _, outputs = controller_reference_model(P)
    x = initial_state(init_inputs)
    rows = [outputs(x, init_inputs)]
    t_last, last = times[0], init_inputs        # end of initialization
    for k, current in enumerate(step_inputs):
        step = times[k + 1] - times[k]
        v0, slope = ramp(mode, times[k], step, t_last, last, current)
        x = integrate_ramped(lambda X, v: evaluate(X, v)[3], x, v0, slope, step,
                             P["internal_step"])
        t_last, last = times[k], current
        rows.append(outputs(x, current))
    return np.array(rows)


@memoized
def controller_reference_interpolated(t, P, mode, inputs=None, end_inputs=False):
    """The controller reference under FMPy's loop with input_interpolation = mode.

    FMPy sets the table at t_0 before exitInitializationMode (so the first "previous
    communication point" is (t_0, u(t_0))) and the table at t_k before doStep(t_k):
    in mode 1 the ramp over [t_k, t_{k+1}] therefore runs from u(t_{k-1}) to u(t_k)
    (one step late), in mode 2 it extrapolates u(t_k) with the slope of the last two
    points. The first step is held in both. Outputs recorded at t_{k+1} use the state
    there and the inputs last set, u(t_k), as in :func:`emulate_fmpy`.

    ``end_inputs=True`` is the timing FMPy does NOT use (the host sets u(t_{k+1})
    before doStep(t_k), as a Gauss-Seidel master would): for mode 1 this is the
    "intended" ramp u(t_k) -> u(t_{k+1}); the test uses it to show the comparison
    can tell the lag.
    """
    u = controller_inputs_at(t) if inputs is None else inputs
    return controller_host_reference(P, mode, t, u[0], u[1:] if end_inputs else u[:-1])


#: Parameters of the interpolation runs: non-default gains, 4 RK4 substeps per 1 ms.
INTERP_CONTROLLER = dict(CUSTOM_CONTROLLER, internal_step=2.5e-4)
#: 0.35 s, not the 0.5 s of the held-input tests: with the ramped or extrapolated
#: inputs the rounding blow-up starts earlier (see the tolerance note in the test).
INTERP_T, INTERP_H = 0.35, 1e-3


@pytest.fixture(scope="module")
def interpolation_runs(fmu_paths):
    """FMU outputs (CONTROLLER_OUTPUTS columns) for modes 0, 1, 2 on the same smooth
    input table, parameters INTERP_CONTROLLER."""
    t = comm_grid(INTERP_T, INTERP_H)
    table = input_table(t, controller_inputs(t))
    runs = {}
    for mode in (HOLD, RAMP_FROM_PREVIOUS, EXTRAPOLATE):
        result = run(fmu_paths["ASTFTSMC"], INTERP_T, INTERP_H, table,
                     dict(INTERP_CONTROLLER, input_interpolation=mode))
        np.testing.assert_array_equal(result["time"], t)
        runs[mode] = columns(result, CONTROLLER_OUTPUTS)
    return runs


@pytest.mark.parametrize("mode", [RAMP_FROM_PREVIOUS, EXTRAPOLATE])
def test_controller_input_interpolation_matches_reference(mode, interpolation_runs):
    """Modes 1 and 2 under simulate_fmu against the reference that ramps or
    extrapolates the inputs itself (FMPy timing: see controller_reference_interpolated).
    Same tolerance as the held-input comparisons (CONTROLLER_TOL): both sides evaluate
    v0 + tau * slope with the same IEEE operations, the only differences are the
    law's rounding, amplified through sign() and the fractional powers. Measured:
      * FMU vs reference: <= 2.2e-16 (u, s), 8.7e-19 (d1_hat), 0 (K1, K2, d2_hat);
      * reference vs itself with the inputs moved by one ulp (all up, all down, or
        randomly +-1 per value, 12 draws): 4.3e-11 (mode 1), 1.3e-11 (mode 2) over
        0.35 s, but 3e-9 / 4.7e-5 (mode 1) at 0.4 / 0.45 s and 1.5e-5 (mode 2) at
        0.5 s: the ramps bring the observer into its chattering regime sooner than
        held inputs (mode 0: 5e-11 at 0.5 s), hence INTERP_T = 0.35 s.
    1e-7 is then > 2000x the ulp sensitivity and 5 orders below the wrong
    references checked below (7.5e-2 .. 1.2e-1)."""
    t = comm_grid(INTERP_T, INTERP_H)
    got = interpolation_runs[mode]
    ref = controller_reference_interpolated(t, INTERP_CONTROLLER, mode)
    d = _report(f"controller input_interpolation={mode}", got, ref)
    assert np.max(d) < CONTROLLER_TOL
    # The comparison can tell: the held reference, the other mode's reference, and
    # (mode 1) the ramp without FMPy's one-step lag, u(t_k) -> u(t_{k+1}), are all far
    # outside the tolerance on the states (K1, K2, d1_hat, d2_hat: no feedthrough).
    other = EXTRAPOLATE if mode == RAMP_FROM_PREVIOUS else RAMP_FROM_PREVIOUS
    wrong = {"held": controller_reference_interpolated(t, INTERP_CONTROLLER, HOLD),
             f"mode {other}": controller_reference_interpolated(t, INTERP_CONTROLLER,
                                                                other)}
    if mode == RAMP_FROM_PREVIOUS:
        wrong["no lag"] = controller_reference_interpolated(t, INTERP_CONTROLLER, mode,
                                                            end_inputs=True)
    off = {k: np.max(np.abs(got[:, 6:] - w[:, 6:])) for k, w in wrong.items()}
    print("  other references off by " + ", ".join(f"{k} {v:.2e}" for k, v in off.items()))
    assert min(off.values()) > 1e3 * CONTROLLER_TOL


def test_controller_input_interpolation_changes_the_run(interpolation_runs):
    """Same inputs, modes 0, 1, 2: the first step is held in every mode (mode 1 ramps
    from u(t_0) to u(t_0), mode 2 has no previous point), so rows 0 and 1 agree bit for
    bit; afterwards the three runs differ clearly in torques and estimates."""
    held = interpolation_runs[HOLD]
    for mode in (RAMP_FROM_PREVIOUS, EXTRAPOLATE):
        got = interpolation_runs[mode]
        np.testing.assert_array_equal(got[:2], held[:2])
        du = np.max(np.abs(got[:, 0:3] - held[:, 0:3]))
        dhat = np.max(np.abs(got[:, 12:18] - held[:, 12:18]))
        print(f"\nmode {mode} vs mode 0: u {du:.2e}, hats {dhat:.2e}")
        assert du > 1e-3 and dhat > 1e-4
        assert np.any(got[2] != held[2])
    d12 = np.max(np.abs(interpolation_runs[1][:, 6:] - interpolation_runs[2][:, 6:]))
    assert d12 > 1e-4


def _slope_over_step(mode, t, step, t_last, last, current):
    """WRONG mode 2 on purpose: slope over the step size instead of t - t_last."""
    if t > t_last:
        return current, (current - last) / step
    return current, np.zeros_like(current)


def _first_step_held(mode, t, step, t_last, last, current):
    """WRONG mode 1 on purpose: ignores the inputs of the end of initialization."""
    if t == t_last:                    # only the first step (start time = t_last)
        return current, np.zeros_like(current)
    return input_ramp(mode, t, step, t_last, last, current)


@pytest.mark.parametrize("mode", [RAMP_FROM_PREVIOUS, EXTRAPOLATE])
def test_controller_input_interpolation_under_a_custom_host(mode, fmu_paths, kernel):
    """What FMPy cannot exercise, driven through orchestrator.slave.Slave: unequal
    steps (1, 2, 0.5, 1.5 ms repeated, so t - t_last differs from the step), and the
    end-of-step inputs set before each doStep (Gauss-Seidel timing: u(t_{k+1}) before
    doStep(t_k)), which differ from the inputs of the end of initialization u(t_0).
    Mode 1 must then ramp u(t_0) -> u(t_1) over the first step, mode 2 must hold
    u(t_1) over it (no previous point) and later divide by t_k - t_{k-1}.
    Measured: FMU vs reference <= 2.2e-16; one-ulp input moves (12 draws) change the
    reference by <= 6.8e-11 over these 0.2 s, so CONTROLLER_TOL applies unchanged."""
    from orchestrator.slave import Slave

    steps = np.tile([1e-3, 2e-3, 5e-4, 1.5e-3], 40)               # 0.2 s
    times = np.concatenate([[0.0], np.cumsum(steps)])
    u = controller_inputs_at(times)
    P = dict(INTERP_CONTROLLER, input_interpolation=mode)
    slave = Slave(fmu_paths["ASTFTSMC"], "ctrl")
    try:
        slave.setup(0.0)
        slave.set(with_kernel(P, kernel))
        slave.enter_initialization()
        slave.set(dict(zip(CONTROLLER_INPUTS, u[0])))
        slave.exit_initialization()
        rows = [slave.get(CONTROLLER_OUTPUTS)]
        for k in range(len(steps)):
            slave.set(dict(zip(CONTROLLER_INPUTS, u[k + 1])))
            slave.do_step(times[k], times[k + 1] - times[k])
            rows.append(slave.get(CONTROLLER_OUTPUTS))
    finally:
        slave.free()
    got = np.array(rows)
    ref = controller_host_reference(P, mode, times, u[0], u[1:])
    d = _report(f"controller input_interpolation={mode}, custom host", got, ref)
    assert np.max(d) < CONTROLLER_TOL
    wrong = _first_step_held if mode == RAMP_FROM_PREVIOUS else _slope_over_step
    off = np.max(np.abs(got[:, 6:] - controller_host_reference(
        P, mode, times, u[0], u[1:], ramp=wrong)[:, 6:]))
    print(f"  {wrong.__name__} reference off by {off:.2e}")
    assert off > 1e2 * CONTROLLER_TOL


def test_controller_refuses_invalid_input_interpolation(fmu_paths):
    """input_interpolation = 3 is refused at exitInitializationMode: simulate_fmu
    raises, and the FMU's logged reason names the parameter and the value.
    (pythonfmu 0.7.0 turns the Python exception of the refusal into fmi2Fatal, not
    fmi2Error; the reason itself is logged at error level before.)"""
    from fmpy.fmi1 import FMICallException
    t = comm_grid(0.01, 1e-3)
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        run(fmu_paths["ASTFTSMC"], 0.01, 1e-3, input_table(t, controller_inputs(t)),
            {"input_interpolation": 3})

    error = refusal(fmu_paths["ASTFTSMC"], {"input_interpolation": 3}, "ctrl")
    print(f"\nrefusal: {error}")
    assert "input_interpolation=3" in str(error)
    assert error.call == "fmi2ExitInitializationMode"


# ----------------------------------------------------------------------------------
# 3. Disturbance alone
# ----------------------------------------------------------------------------------

def _every(channel, **fields):
    """start_values setting fields on the three axes of channel d1 or d2."""
    return {f"{channel}_{ax}_{k}": v for ax in AXES for k, v in fields.items()}


def _disturbance(fmu_paths, T, h, start):
    result = run(fmu_paths["Disturbance"], T, h, start_values=start)
    np.testing.assert_array_equal(result["time"], comm_grid(T, h))
    return result


#: d(t) formulas are evaluated at the same times by both sides; the only difference
#: is libm vs numpy sin (<= 1 ulp) and sin(t + pi/2) vs cos(t), ~1e-17 here.
SIGNAL_TOL = 1e-12


def test_disturbance_case1_by_parameters(fmu_paths):
    """Case 1: d2 = 0.01 sin 4t on every axis, d1 = 0."""
    start = {**_every("d1", amplitude=0.0),
             **_every("d2", amplitude=0.01, omega=4.0, phase=0.0)}
    r = _disturbance(fmu_paths, 3.0, 1e-2, start)
    t = r["time"]
    for ax in AXES:
        np.testing.assert_array_equal(r[f"d1_{ax}"], 0.0)
        np.testing.assert_allclose(r[f"d2_{ax}"], 0.01 * np.sin(4 * t), rtol=0,
                                   atol=SIGNAL_TOL)


def test_disturbance_defaults_are_case2(fmu_paths):
    """Case 2 are the defaults: d1 = 0.05 sin t, d2 = 0.05 cos t on every axis."""
    r = _disturbance(fmu_paths, 3.0, 1e-2, {})
    t = r["time"]
    diff = max(max(np.max(np.abs(r[f"d1_{ax}"] - 0.05 * np.sin(t))),
                   np.max(np.abs(r[f"d2_{ax}"] - 0.05 * np.cos(t)))) for ax in AXES)
    print(f"\ndisturbance Case 2 max diff {diff:.2e}")
    assert diff < SIGNAL_TOL


def test_disturbance_robustness_amplitude_schedule(fmu_paths, kernel):
    """Robustness test: d2 = A(t) sin t, A = 0 (t < 10), 0.1 (10 <= t < 20), 0.5 after,
    by the schedule parameters only; d1 = 0. The grid contains t = 10 and t = 20
    exactly, so the [t >= t_k] side of each breakpoint is checked too."""
    start = {**_every("d1", amplitude=0.0),
             **_every("d2", amplitude=0.0, omega=1.0, phase=0.0, schedule_n=2,
                      schedule_t1=10.0, schedule_A1=0.1, schedule_t2=20.0,
                      schedule_A2=0.5)}
    r = _disturbance(fmu_paths, 25.0, 0.05, with_kernel(start, kernel))
    t = r["time"]
    assert 10.0 in t and 20.0 in t
    A = np.where(t < 10, 0.0, np.where(t < 20, 0.1, 0.5))
    for ax in AXES:
        np.testing.assert_array_equal(r[f"d1_{ax}"], 0.0)
        np.testing.assert_allclose(r[f"d2_{ax}"], A * np.sin(t), rtol=0, atol=SIGNAL_TOL)
    assert r["d2_phi"][t == 10.0][0] == pytest.approx(0.1 * np.sin(10.0), abs=1e-15)


def test_disturbance_step_offset_and_phase(fmu_paths):
    """A step, an offset and a shifted sine on separate outputs (port contract)."""
    start = {**_every("d1", amplitude=0.0), **_every("d2", amplitude=0.0),
             "d1_phi_step_time": 0.25, "d1_phi_step_height": 0.02,
             "d1_theta_offset": -0.03,
             "d2_psi_amplitude": 0.07, "d2_psi_omega": 2.5, "d2_psi_phase": -0.4,
             "d2_psi_offset": 0.01}
    r = _disturbance(fmu_paths, 1.0, 0.05, start)
    t = r["time"]
    assert 0.25 in t
    np.testing.assert_array_equal(r["d1_phi"], np.where(t >= 0.25, 0.02, 0.0))
    np.testing.assert_array_equal(r["d1_theta"], -0.03)
    np.testing.assert_allclose(r["d2_psi"], 0.01 + 0.07 * np.sin(2.5 * t - 0.4),
                               rtol=0, atol=SIGNAL_TOL)
    for name in ("d1_psi", "d2_phi", "d2_theta"):
        np.testing.assert_array_equal(r[name], 0.0)


NOISE = _every("d2", amplitude=0.0, noise_std=0.02, noise_sample_time=0.01)


def test_disturbance_noise_reproducible_across_host_steps(fmu_paths, kernel):
    """Same seed: identical values at the common times of two host steps (1 ms and
    4 ms); different seed: a different signal. Noise is a function of (seed, t)."""
    start = {**_every("d1", amplitude=0.0), **NOISE, "d2_phi_noise_seed": 7,
             "d2_theta_noise_seed": 7, "d2_psi_noise_seed": 8}
    start = with_kernel(start, kernel)
    fine = _disturbance(fmu_paths, 2.0, 1e-3, start)
    coarse = _disturbance(fmu_paths, 2.0, 4e-3, start)
    common = fine[::4]
    np.testing.assert_allclose(common["time"], coarse["time"], rtol=0, atol=1e-15)
    # Times may differ by an ulp (k*1e-3 vs j*4e-3); the noise is piecewise linear
    # with slopes ~ 2*0.02*3/0.01 = 12 /s at most, so 1e-12 is generous.
    diff = max(np.max(np.abs(common[n] - coarse[n])) for n in ("d2_phi", "d2_psi"))
    print(f"\nnoise host-step independence: max diff {diff:.2e}")
    assert diff < 1e-12
    np.testing.assert_array_equal(fine["d2_phi"], fine["d2_theta"])     # same seed
    assert np.max(np.abs(fine["d2_phi"] - fine["d2_psi"])) > 0.02        # other seed
    corr = np.corrcoef(fine["d2_phi"], fine["d2_psi"])[0, 1]
    # 200 knots: |r| of independent streams ~ N(0, 1/sqrt(200)) ~ 0.07; 0.4 is 5 sigma.
    assert abs(corr) < 0.4


def test_disturbance_noise_statistics(fmu_paths):
    """Sample statistics over 20 s (2000 independent knots at noise_sample_time=0.01).

    At the knots (host step = sample time) the samples are iid N(0, noise_std^2): the
    std estimate has a relative standard error 1/sqrt(2N) = 1.6 %, so +-8 % is 5 sigma.
    Between knots the signal is linearly interpolated: its time-averaged variance is
    noise_std^2 * E[(1-f)^2 + f^2] = 2/3 noise_std^2, so a fine host step sees
    std ~ 0.816 noise_std (same 5-sigma band, the estimate is dominated by the knots).
    """
    std = 0.02
    start = {**_every("d1", amplitude=0.0), **NOISE}
    knots = _disturbance(fmu_paths, 20.0, 0.01, start)
    n = len(knots) - 1
    for name in ("d2_phi", "d2_theta", "d2_psi"):
        x = knots[name][1:]
        assert abs(np.std(x) / std - 1.0) < 5 / math.sqrt(2 * n), name
        assert abs(np.mean(x)) < 5 * std / math.sqrt(n), name
        lag1 = np.corrcoef(x[:-1], x[1:])[0, 1]
        assert abs(lag1) < 5 / math.sqrt(n), name            # white at the knots
    fine = _disturbance(fmu_paths, 20.0, 2.5e-3, start)
    for name in ("d2_phi", "d2_theta", "d2_psi"):
        ratio = np.std(fine[name]) / std
        print(f"\nnoise {name}: std/noise_std at knots "
              f"{np.std(knots[name][1:]) / std:.3f}, at 2.5 ms {ratio:.3f}")
        assert abs(ratio / math.sqrt(2 / 3) - 1.0) < 5 / math.sqrt(2 * n), name
    # Linear interpolation between knots: the value half-way equals the mean of the
    # two neighbouring knots (fine grid: 4 samples per knot).
    y = fine["d2_phi"]
    np.testing.assert_allclose(y[2:-2:4], 0.5 * (y[0:-4:4] + y[4::4]), rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------------
# 4. AttitudeReference alone
# ----------------------------------------------------------------------------------

REF_PARAMS = {"phi": dict(offset=0.1, amplitude=0.3, omega=2.0, phase=0.4),
              "theta": dict(offset=-0.05, amplitude=0.2, omega=3.0, phase=-1.0),
              "psi": dict(offset=0.5, amplitude=0.7, omega=0.5, phase=math.pi / 2)}


def test_attitude_reference_analytic_and_consistent(fmu_paths, kernel):
    """x_ref = offset + A sin(wt + phase), x' = A w cos(.), x'' = -A w^2 sin(.), for
    non-default parameters on every axis; then a loose finite-difference check."""
    start = {f"{ax}_{k}": v for ax, p in REF_PARAMS.items() for k, v in p.items()}
    h, T = 1e-3, 2.0
    r = run(fmu_paths["AttitudeReference"], T, h, start_values=with_kernel(start, kernel))
    t = r["time"]
    np.testing.assert_array_equal(t, comm_grid(T, h))
    for ax, p in REF_PARAMS.items():
        A, w = p["amplitude"], p["omega"]
        arg = w * t + p["phase"]
        np.testing.assert_allclose(r[f"{ax}_ref"], p["offset"] + A * np.sin(arg),
                                   rtol=0, atol=SIGNAL_TOL)
        np.testing.assert_allclose(r[f"d{ax}_ref"], A * w * np.cos(arg), rtol=0,
                                   atol=SIGNAL_TOL)
        np.testing.assert_allclose(r[f"dd{ax}_ref"], -A * w * w * np.sin(arg), rtol=0,
                                   atol=SIGNAL_TOL)
        # Central differences of the recorded values: truncation <= A w^3 h^2 / 6
        # (first derivative) and A w^4 h^2 / 12 (second), rounding ~1e-16/h and
        # 1e-16/h^2 = 1e-10. Loose bound: 10x the truncation plus 1e-9.
        for lower, upper, bound in ((f"{ax}_ref", f"d{ax}_ref", A * w ** 3 / 6),
                                    (f"d{ax}_ref", f"dd{ax}_ref", A * w ** 4 / 12)):
            fd = (r[lower][2:] - r[lower][:-2]) / (2 * h)
            np.testing.assert_allclose(fd, r[upper][1:-1], rtol=0,
                                       atol=10 * bound * h * h + 1e-9)


def test_attitude_reference_defaults_are_case2(fmu_paths):
    """Defaults: phi_d = 0.1 cos t, theta_d = 0.1 sin t, psi_d = 0.1 sin t."""
    r = run(fmu_paths["AttitudeReference"], 2.0, 0.01)
    t = r["time"]
    for name, expected in (("phi_ref", 0.1 * np.cos(t)), ("theta_ref", 0.1 * np.sin(t)),
                           ("psi_ref", 0.1 * np.sin(t)), ("dphi_ref", -0.1 * np.sin(t)),
                           ("ddtheta_ref", -0.1 * np.sin(t))):
        np.testing.assert_allclose(r[name], expected, rtol=0, atol=SIGNAL_TOL)


# ----------------------------------------------------------------------------------
# 5. The fmpy command line
# ----------------------------------------------------------------------------------

def write_input_csv(path, table):
    """CSV in FMPy's format (quoted header, one row per time); repr() round-trips
    every float exactly, so the command line sees the same inputs as the API."""
    names = table.dtype.names
    with open(path, "w") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        for row in table:
            f.write(",".join(repr(float(row[n])) for n in names) + "\n")


def _cli_case(model):
    """(stop_time, step, input columns or None, start values, expected outputs)."""
    if model == "QuadrotorAttitude":
        return 0.2, 2e-3, plant_inputs, dict(PLANT_START, internal_step=5e-4), \
            PLANT_OUTPUTS
    if model == "ASTFTSMC":
        return 0.2, 1e-3, controller_inputs, \
            dict(lam=8.0, q_theta=2.0, K1_theta0=4.0, observer_feedback=False,
                 internal_step=2.5e-4), CONTROLLER_OUTPUTS
    if model == "Disturbance":
        return 1.0, 1e-2, None, dict(d2_phi_noise_std=0.01, d1_psi_step_time=0.5,
                                     d1_psi_step_height=0.1), DISTURBANCES
    return 1.0, 1e-2, None, dict(phi_amplitude=0.4, theta_omega=2.0), REFERENCE


@pytest.mark.parametrize("model", ["QuadrotorAttitude", "ASTFTSMC", "Disturbance",
                                   "AttitudeReference"])
def test_fmpy_command_line_matches_api(model, fmu_paths, tmp_path):
    """`python -m fmpy simulate` (fmpy/__main__.py -> fmpy.cli.main; there is no
    fmpy.command_line module in 0.3.32, independent.fmpy_cli runs it here) with
    --input-file / --output-file: exit code 0, the expected columns and rows, and the
    same values as simulate_fmu."""
    T, h, make_inputs, start, outputs = _cli_case(model)
    t = comm_grid(T, h)
    cmd = ["simulate", str(fmu_paths[model]),
           "--start-time", "0", "--stop-time", repr(T), "--output-interval", repr(h),
           "--output-file", str(tmp_path / "out.csv")]
    table = None
    if make_inputs is not None:
        write_input_csv(tmp_path / "in.csv", input_table(t, make_inputs(t)))
        table = read_csv(tmp_path / "in.csv")          # the very values the CLI reads
        cmd += ["--input-file", str(tmp_path / "in.csv")]
    if start:
        cmd += ["--start-values"]
        for name, value in start.items():
            cmd += [name, str(value).lower() if isinstance(value, bool) else repr(value)]
    proc = fmpy_cli(*cmd)       # in this process: its exit is test_fmpy_exit's
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Warning" not in proc.stdout, proc.stdout   # e.g. 'missing input'

    cli = read_csv(tmp_path / "out.csv")
    md = read_model_description(str(fmu_paths[model]))
    expected_cols = ("time",) + tuple(v.name for v in md.modelVariables
                                      if v.causality == "output")
    assert cli.dtype.names == expected_cols
    assert set(outputs) <= set(expected_cols)
    np.testing.assert_array_equal(cli["time"], t)

    api = run(fmu_paths[model], T, h, table, start)
    # write_csv uses str(np.float64), which round-trips; the computation is the same
    # deterministic code in both processes: the values must be identical bit for bit.
    for name in expected_cols:
        np.testing.assert_array_equal(cli[name], api[name], err_msg=name)
