"""The three baseline controller FMUs (ASTSMC, ASTNTSMC, CascadedPID) alone, under FMPy,
against references written here from the spec (section 4 of
docs/mathematics.md and the FMUs' module docstrings).

Nothing of ``astftsmc`` is imported: Psi, Psidot, N = J Psidot - K[J Psi x2] Psi and
U = N x2 + J Psi a are written below with numpy matrices, and so are the three laws
and their gain rules, so an agreement is evidence that the FMUs compute the spec and
not merely that two copies of one piece of code agree.

FMPy 0.3.32's co-simulation loop (see tests/test_fmu_standalone.py for the details):
the inputs of t_0 are set before exitInitializationMode; before doStep(t_k, h_k) the
table is set at t_k (the step's start) and held over the step; the outputs recorded at
t_{k+1} are read right after doStep, before the inputs of t_{k+1} are set, so a
feedthrough output recorded at t_{k+1} combines the state at t_{k+1} with the inputs
of t_k. :func:`emulate_fmpy` reproduces that sequence around the references.

A property of all three baselines that shapes the tolerances: their sliding variable
(ASTSMC, ASTNTSMC) or rate error (PID) is a function of the inputs only, not of the
controller state, and the inputs are held over each communication step. The states
(w, K1 / nu, alpha / the integral) are therefore driven by quantities that both sides
compute with the same IEEE operations from the same floats, and the K1 > Km switch of
eq. 10 sees bit-identical K1 on both sides. Rounding is amplified through sign() only
if the two sides land on opposite sides of a switching point (s = 0, |s| = mu, K1 = Km)
within one rounding error, which over 0.5 s did not happen (measured: see TOL), even
with an adaptive gain chattering on its floor Km for 130 ms.
"""

import numpy as np
import pytest
from fmpy import read_model_description

from independent import (columns, comm_grid, cross_matrix, input_table, integrate_held,
                         memoized, psi_matrix, refusal, run, same_instant_reactions,
                         sig)

AXES = ("phi", "theta", "psi")
MEASURED = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")
REFERENCE = tuple(f"{a}_ref" for a in AXES) + tuple(f"d{a}_ref" for a in AXES) \
    + tuple(f"dd{a}_ref" for a in AXES)
CONTROLLER_INPUTS = MEASURED + REFERENCE
SMC_OUTPUTS = tuple(f"{k}_{a}" for k in ("u", "s", "K1", "K2") for a in AXES)
PID_OUTPUTS = tuple(f"u_{a}" for a in AXES) \
    + tuple(f"rate_error_integral_{a}" for a in AXES)
J_PAPER = (0.0552, 0.0552, 0.1104)            # spec Table 1 (Jzz = Jxx + Jyy)
GENERIC_J = dict(Jxx=0.05, Jyy=0.06, Jzz=0.1)  # no cancellation between the axes


# ----------------------------------------------------------------------------------
# FMPy's loop and its emulation (same timing as tests/test_fmu_standalone.py)
# ----------------------------------------------------------------------------------

def emulate_fmpy(t, inputs, model):
    """Rows of outputs at the communication points under FMPy's loop, and the same
    states' outputs with the inputs of t_{k+1}: the timing FMPy does NOT use, to show
    the test can tell (one integration gives both: only the recording differs).
    ``model`` is (initial_state, rates, outputs, internal_step)."""
    initial_state, rates, outputs, internal_step = model
    x = initial_state()
    rows = [outputs(x, inputs[0])]
    new_rows = [rows[0]]
    for k in range(len(t) - 1):
        u = inputs[k]
        x = integrate_held(lambda y: rates(y, u), x, t[k + 1] - t[k], internal_step)
        rows.append(outputs(x, u))
        new_rows.append(outputs(x, inputs[k + 1]))
    return np.array(rows), np.array(new_rows)


# ----------------------------------------------------------------------------------
# Spec section 1 with numpy matrices: Psi, Psidot, N, and U = N x2 + J Psi a
# ----------------------------------------------------------------------------------

def psi_dot(x1, x2):
    """d/dt Psi along Theta' = x2, differentiated by hand entry by entry."""
    ph, th = x1[0], x1[1]
    dph, dth = x2[0], x2[1]
    sph, cph, sth, cth = np.sin(ph), np.cos(ph), np.sin(th), np.cos(th)
    return np.array([[0.0, 0.0, -cth * dth],
                     [0.0, -sph * dph, cph * cth * dph - sph * sth * dth],
                     [0.0, -cph * dph, -sph * cth * dph - cph * sth * dth]])


def coupling_matrix(x1, x2, J):
    """N(Theta, x2) = J Psidot - K[J Psi x2] Psi."""
    Jm = np.diag(J)
    Psi = psi_matrix(x1[0], x1[1])
    return Jm @ psi_dot(x1, x2) - cross_matrix(Jm @ Psi @ x2) @ Psi


def model_torque(x1, x2, acc, J):
    """U with f + g U = acc: U = J Psi (acc - f) = N x2 + J Psi acc."""
    JPsi = np.diag(J) @ psi_matrix(x1[0], x1[1])
    return coupling_matrix(x1, x2, J) @ x2 + JPsi @ acc


def test_reference_torque_inverts_euler_rigid_body_equations():
    """Self-check of the reference algebra: U = N x2 + J Psi a must make the Euler
    equations J w' + w x (J w) = U hold with w = Psi x2, w' = Psidot x2 + Psi a, for
    random states with |theta| < 1.4, and Psidot must be the time derivative of Psi
    (central difference). Guards the reference against sharing a sign error with the
    FMUs."""
    rng = np.random.default_rng(5)
    worst_euler = worst_dot = 0.0
    for _ in range(200):
        x1 = rng.uniform(-1.4, 1.4, 3)
        x2, acc = rng.normal(size=3), rng.normal(size=3)
        J = rng.uniform(0.02, 0.2, 3)
        U = model_torque(x1, x2, acc, J)
        Psi = psi_matrix(x1[0], x1[1])
        w, w_dot = Psi @ x2, psi_dot(x1, x2) @ x2 + Psi @ acc
        euler = J * w_dot + np.cross(w, J * w)
        worst_euler = max(worst_euler,
                          np.max(np.abs(euler - U)) / max(1.0, np.max(np.abs(U))))
        d = 1e-6
        fd = (psi_matrix(*(x1 + d * x2)[:2]) - psi_matrix(*(x1 - d * x2)[:2])) / (2 * d)
        worst_dot = max(worst_dot, np.max(np.abs(fd - psi_dot(x1, x2))))
    # Rounding only (measured 2.2e-16); the central difference has a truncation of
    # |x2|^3 d^2 / 6 ~ 1e-11 and rounding ~ 1e-16 / d = 1e-10 (measured 1.3e-10),
    # against entries of order 1: a wrong sign or a missing term is O(0.1..1).
    assert worst_euler < 1e-12
    assert worst_dot < 1e-8


# ----------------------------------------------------------------------------------
# The laws of spec section 4, numpy per axis (arrays of 3: phi, theta, psi)
# ----------------------------------------------------------------------------------

def _vec(P, prefix):
    return np.array([P[f"{prefix}_{ax}"] for ax in AXES], dtype=float)


def _J(P):
    return np.array([P["Jxx"], P["Jyy"], P["Jzz"]], dtype=float)


def _split(u):
    """(x1, x2, x1d, x1d', x1d'') from the 15 inputs in CONTROLLER_INPUTS order."""
    return u[0:3], u[3:6], u[6:9], u[9:12], u[12:15]


def _K0(P, name):
    return np.array([P[f"{name}_{ax}0"] for ax in AXES], dtype=float)


def adaptation_rate(s, K1, P):
    """Eq. 10: K1' = om1 sqrt(l1/2) sign(|s| - mu) if K1 > Km, else eta."""
    return np.where(K1 > P["Km"],
                    P["om1"] * np.sqrt(P["l1"] / 2.0) * np.sign(np.abs(s) - P["mu"]),
                    P["eta"])


def per_axis_torque(x1, x2, acc, J):
    """u = J a per axis: no Psi, no N (the PID's mapping)."""
    return J * acc


def astsmc_model(P, torque=model_torque):
    """ASTSMC (spec section 4): s = (x2 - x1d') + c e,
    U = J Psi { -f + x1d'' - c (x2 - x1d') - K1 sig(s)^rho1 - w },
    w' = K2 sig(s)^rho2, rho2 = 2 rho1 - 1, K2 = 2 rho1 eps K1, K1' by eq. 10.
    State X: array (2, 3), rows w, K1. Outputs in SMC_OUTPUTS order."""
    c, J, rho1, eps = _vec(P, "c"), _J(P), P["rho1"], P["eps"]

    def law(X, u, with_torque=True):
        """(U, s, K2, X'); U is None without ``with_torque`` (the rates never read
        it: the RK4 stages skip the matrix algebra)."""
        x1, x2, xd, dxd, ddxd = _split(u)
        w, K1 = X
        ed = x2 - dxd
        s = ed + c * (x1 - xd)
        acc = ddxd - c * ed - K1 * sig(s, rho1) - w
        K2 = 2.0 * rho1 * eps * K1
        return torque(x1, x2, acc, J) if with_torque else None, s, K2, \
            np.array([K2 * sig(s, 2.0 * rho1 - 1.0), adaptation_rate(s, K1, P)])

    def initial_state():
        return np.array([np.zeros(3), _K0(P, "K1")])

    def outputs(X, u):
        U, s, K2, _ = law(X, u)
        return np.concatenate([U, s, X[1], K2])

    return initial_state, lambda X, u: law(X, u, False)[3], outputs, P["internal_step"]


def astntsmc_model(P, torque=model_torque):
    """ASTNTSMC (spec section 4, standard literature form):
    s = e + (1/beta) sig(ed)^(p/q), ed = x2 - x1d',
    U = J Psi { -f + x1d'' - beta (q/p) sig(ed)^(2 - p/q) - alpha sig(s)^(1/2) + nu },
    nu' = -beta_st sign(s), beta_st = 2 eps alpha, alpha' by the law of K1 (eq. 10).
    State X: array (2, 3), rows nu, alpha. Outputs: u, s, K1 = alpha, K2 = 2 eps alpha."""
    beta, J, pq, eps = _vec(P, "beta"), _J(P), P["p_over_q"], P["eps"]

    def law(X, u, with_torque=True):
        """(U, s, K2, X'); U is None without ``with_torque`` (as astsmc_model's)."""
        x1, x2, xd, dxd, ddxd = _split(u)
        nu, alpha = X
        ed = x2 - dxd
        s = (x1 - xd) + sig(ed, pq) / beta
        acc = ddxd - beta / pq * sig(ed, 2.0 - pq) - alpha * sig(s, 0.5) + nu
        beta_st = 2.0 * eps * alpha
        return torque(x1, x2, acc, J) if with_torque else None, s, beta_st, \
            np.array([-beta_st * np.sign(s), adaptation_rate(s, alpha, P)])

    def initial_state():
        return np.array([np.zeros(3), _K0(P, "alpha")])

    def outputs(X, u):
        U, s, K2, _ = law(X, u)
        return np.concatenate([U, s, X[1], K2])

    return initial_state, lambda X, u: law(X, u, False)[3], outputs, P["internal_step"]


def pid_model(P, torque=per_axis_torque):
    """Cascaded PID (fmus/pid_controller.py docstring): per axis, no model inversion,
    rate_cmd = x1d' + Ka (x1d - x1), er = rate_cmd - x2,
    u = J (x1d'' + Kr er + Ki integral(er)). State X: array (1, 3), the integrals."""
    Ka, Kr, Ki, J = _vec(P, "Ka"), _vec(P, "Kr"), _vec(P, "Ki"), _J(P)

    def law(X, u, with_torque=True):
        """(u or None without ``with_torque``, the rate error: the integral's rate)."""
        x1, x2, xd, dxd, ddxd = _split(u)
        er = dxd + Ka * (xd - x1) - x2
        return torque(x1, x2, ddxd + Kr * er + Ki * X[0], J) if with_torque else None, er

    def initial_state():
        return np.zeros((1, 3))

    def outputs(X, u):
        return np.concatenate([law(X, u)[0], X[0]])

    return initial_state, lambda X, u: law(X, u, False)[1][None, :], outputs, \
        P["internal_step"]


# ----------------------------------------------------------------------------------
# Parameters: the documented defaults, re-derived here, and non-default sets
# ----------------------------------------------------------------------------------

def _per_axis(prefix, values):
    return {f"{prefix}_{ax}": float(v) for ax, v in zip(AXES, values)}


#: Spec section 5, robustness test, ASTSMC: ASTFTSMC's settings (q = 5, 2, 1) with
#: eps = 1, K1(0) = (3, 2, 3), c = q (assumed); J of Table 1 (CASE2's controller J).
ASTSMC_DEFAULT = dict(**_per_axis("c", (5.0, 2.0, 1.0)), rho1=0.8, om1=6.0, l1=2.0,
                      mu=0.05, Km=0.8, eta=0.8, eps=1.0,
                      K1_phi0=3.0, K1_theta0=2.0, K1_psi0=3.0,
                      **dict(zip(("Jxx", "Jyy", "Jzz"), J_PAPER)), internal_step=1e-4)

#: Case 2 settings (spec section 5): lam = 10, a = 9/11, q = (5, 3, 4).
_LAM, _A, _Q = 10.0, 9.0 / 11.0, (5.0, 3.0, 4.0)


def terminal_beta(lam, a, q, e0=0.1, pq=5.0 / 3.0):
    """The rule of the ASTNTSMC docstring: on s = 0 the terminal surface has
    ed/e = -beta^(q/p) |e|^(q/p - 1), the ASTFTSMC one -(lam |e|^(1/a - 1) + q);
    equal at e0 = 0.1 rad gives beta = ((lam e0^(1/a-1) + q) e0^(1 - q/p))^(p/q)."""
    return ((lam * e0 ** (1.0 / a - 1.0) + q) * e0 ** (1.0 - 1.0 / pq)) ** pq


#: ASTNTSMC defaults: Case 2's adaptation (om1, l1, eta, alpha(0) = Case 2's K1(0) =
#: (3.5, 5, 5.5)), p/q = 5/3, and beta, mu, Km, eps as tuned to the paper's Table 3
#: row (astftsmc.paper.ASTNTSMC_TUNED, issue 24; beta by :func:`terminal_beta` before).
ASTNTSMC_DEFAULT = dict(beta_phi=29.80233777786256, beta_theta=14.893086673700084,
                        beta_psi=12.08135841842034, p_over_q=5.0 / 3.0, om1=6.0, l1=2.0,
                        mu=0.0009670755270054537, Km=0.05663418901969513, eta=0.8,
                        eps=0.7514941208617097, alpha_phi0=3.5, alpha_theta0=5.0,
                        alpha_psi0=5.5, **dict(zip(("Jxx", "Jyy", "Jzz"), J_PAPER)),
                        internal_step=1e-4)

#: PID defaults: Ka = w/2, Kr = 2 w, Ki = 0.2 w^2 with w = Case 2's q per axis.
PID_DEFAULT = dict(**_per_axis("Ka", [w / 2 for w in _Q]),
                   **_per_axis("Kr", [2 * w for w in _Q]),
                   **_per_axis("Ki", [0.2 * w * w for w in _Q]),
                   **dict(zip(("Jxx", "Jyy", "Jzz"), J_PAPER)), internal_step=1e-4)

#: Non-default values of every parameter, a generic J and 4 RK4 substeps per 1 ms.
#: K1_theta0 = 0.3 < Km = 0.5 starts theta's gain on the eta branch of eq. 10; it
#: crosses Km upwards during the run.
ASTSMC_CUSTOM = dict(**_per_axis("c", (3.0, 4.0, 2.0)), rho1=0.7, om1=4.0, l1=3.0,
                     mu=0.03, Km=0.5, eta=1.2, eps=0.5,
                     K1_phi0=2.0, K1_theta0=0.3, K1_psi0=4.0, **GENERIC_J,
                     internal_step=2.5e-4)
#: p/q = 7/5; alpha_psi0 = 0.7 just above Km = 0.6 with |s_psi| < mu most of the
#: time: alpha_psi falls onto its floor and chatters there (eq. 10's switch).
ASTNTSMC_CUSTOM = dict(**_per_axis("beta", (4.0, 6.0, 5.0)), p_over_q=7.0 / 5.0,
                       om1=5.0, l1=1.5, mu=0.03, Km=0.6, eta=1.5, eps=0.3,
                       alpha_phi0=2.5, alpha_theta0=4.0, alpha_psi0=0.7, **GENERIC_J,
                       internal_step=2.5e-4)
PID_CUSTOM = dict(**_per_axis("Ka", (3.0, 1.0, 2.5)), **_per_axis("Kr", (7.0, 9.0, 5.0)),
                  **_per_axis("Ki", (4.0, 2.5, 6.0)), **GENERIC_J, internal_step=2.5e-4)

BASELINES = {
    "ASTSMC": (astsmc_model, SMC_OUTPUTS, ASTSMC_DEFAULT, ASTSMC_CUSTOM),
    "ASTNTSMC": (astntsmc_model, SMC_OUTPUTS, ASTNTSMC_DEFAULT, ASTNTSMC_CUSTOM),
    "CascadedPID": (pid_model, PID_OUTPUTS, PID_DEFAULT, PID_CUSTOM),
}


@pytest.mark.parametrize("model", BASELINES)
def test_declared_defaults_are_the_documented_ones(fmu_paths, model):
    """Every parameter's start value in modelDescription.xml is the value written
    above from the spec and the gain rules, and no other parameter exists (besides
    input_interpolation, 0 = held, and kernel, "compiled"). pythonfmu 0.7.0 writes Real starts with 16
    significant digits ('.16g'), which does not round-trip every double (5/3 is
    written 1.666666666666667): hence a relative 1e-15, not equality."""
    _, _, default, _ = BASELINES[model]
    md = read_model_description(str(fmu_paths[model]))
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    assert set(params) == set(default) | {"input_interpolation", "kernel"}
    assert int(params["input_interpolation"].start) == 0
    assert params["kernel"].start == "compiled"
    for name, value in default.items():
        assert float(params[name].start) == pytest.approx(value, rel=1e-15, abs=0), name


# ----------------------------------------------------------------------------------
# 1. Each baseline under simulate_fmu against its reference
# ----------------------------------------------------------------------------------

def controller_inputs(t):
    """Measured = reference + a smooth error, plus a constant rate bias (as a
    mismatched d1 would leave), every term active. References: large enough angles
    (0.3 rad, theta around 0.25) that Psi and N are far from identity and zero.

    At t = 0 no sign() argument is zero by construction: e = (0.08, -0.03, 0.02),
    ed = (0.23, 0.57, 0.04), so every s(0) and |s(0)| - mu is at least 5e-3 away from
    0 for both parameter sets (checked by :func:`check_no_sign_trap`; with these
    inputs the ASTSMC's default s_psi(0) = 0.04 + 1 * 0.02 is 0.01 above mu)."""
    e = (0.08 * np.cos(5 * t) + 0.03 * np.sin(7 * t),
         -0.03 + 0.1 * np.sin(6 * t),
         0.07 - 0.05 * np.cos(2.5 * t))
    de = (-0.4 * np.sin(5 * t) + 0.21 * np.cos(7 * t),
          0.6 * np.cos(6 * t),
          0.125 * np.sin(2.5 * t))
    bias = (0.02, -0.03, 0.04)
    ref = (0.3 * np.cos(t), 0.25 + 0.2 * np.sin(2 * t), 0.5 * np.sin(0.5 * t) - 0.1)
    dref = (-0.3 * np.sin(t), 0.4 * np.cos(2 * t), 0.25 * np.cos(0.5 * t))
    ddref = (-0.3 * np.cos(t), -0.8 * np.sin(2 * t), -0.125 * np.sin(0.5 * t))
    signals = {}
    for i, ax in enumerate(AXES):
        signals[ax] = ref[i] + e[i]
    for i, ax in enumerate(AXES):
        signals[f"d{ax}"] = dref[i] + de[i] + bias[i]
    for prefix, values in (("", ref), ("d", dref), ("dd", ddref)):
        for i, ax in enumerate(AXES):
            signals[f"{prefix}{ax}_ref"] = values[i]
    return {n: signals[n] for n in CONTROLLER_INPUTS}


def check_no_sign_trap(model, P, u0):
    """The sign() arguments at t = 0 (s, and |s| - mu of eq. 10) are not near 0, so
    the first direction of every state is not decided by a rounding error: at least
    2e-3 from it, 1e9 times the comparison's TOL (the tuned ASTNTSMC defaults of
    issue 24, mu = 9.7e-4, put theta's |s| - mu at 2.7e-3 here)."""
    if model == "CascadedPID":
        return
    x1, x2, xd, dxd, _ = _split(u0)
    ed = x2 - dxd
    if model == "ASTSMC":
        s = ed + _vec(P, "c") * (x1 - xd)
    else:
        s = (x1 - xd) + sig(ed, P["p_over_q"]) / _vec(P, "beta")
    assert np.min(np.abs(s)) > 2e-3 and np.min(np.abs(np.abs(s) - P["mu"])) > 2e-3, s


T, H = 0.5, 1e-3
KERNELS = ("compiled", "python")    # the FMUs' kernel parameter


@pytest.fixture(scope="module")
def inputs_at_grid():
    t = comm_grid(T, H)
    table = input_table(t, controller_inputs(t))
    return t, table, columns(table, CONTROLLER_INPUTS)


@pytest.fixture(scope="module")
def baseline_runs(fmu_paths, inputs_at_grid):
    """(model, 'default' | 'custom', kernel) -> FMU outputs. The default run with the
    compiled kernel sets no parameter at all (only the input table); the Python
    kernel's runs add kernel = "python" and nothing else."""
    t, table, _ = inputs_at_grid
    runs = {}
    for model, (_, outputs, _, custom) in BASELINES.items():
        for label, start in (("default", {}), ("custom", custom)):
            for kernel in KERNELS:
                values = start if kernel == "compiled" else dict(start, kernel=kernel)
                result = run(fmu_paths[model], T, H, table, values)
                np.testing.assert_array_equal(result["time"], t)
                runs[model, label, kernel] = columns(result, outputs)
    return runs


@memoized
def _references(model, P, inputs, torque):
    make, _, _, _ = BASELINES[model]
    built = make(P) if torque is None else make(P, torque)
    return emulate_fmpy(comm_grid(T, H), inputs, built)


def reference(model, P, inputs, torque=None, record_new_inputs=False):
    """The reference's rows under FMPy's loop (``record_new_inputs``: recorded with
    the inputs of t_{k+1}, see emulate_fmpy)."""
    return _references(model, P, inputs, torque)[1 if record_new_inputs else 0]


def _groups(model):
    return ("u", "s", "K1", "K2") if model != "CascadedPID" else ("u", "integral")


def _report(label, model, got, ref):
    d = np.max(np.abs(got - ref), axis=0).reshape(-1, 3).max(axis=1)
    print(f"\n{label}: " + ", ".join(f"{g} {v:.2e}" for g, v in zip(_groups(model), d)))
    return d


#: Tolerance of the comparisons. Both sides are RK4 with the same substeps and the
#: same held inputs; the torques differ by the matrix form here vs the closed forms in
#: the FMU, the states only by the rounding of the law's arithmetic (module docstring).
#: Measured on this machine, 0.5 s (500 steps, 2000-5000 substeps), default / custom:
#:   * ASTSMC: u <= 1.1e-16; s, K1 and K2 exactly equal;
#:   * ASTNTSMC: u <= 1.7e-16, s <= 2.8e-17; K1 and K2 exactly equal;
#:   * CascadedPID: u and the integrals exactly equal;
#: and the sensitivity of the references to rounding, i.e. what a different but
#: equally correct evaluation order may legitimately produce:
#:   * every input moved by +-1 ulp at random (5 draws): <= 9.9e-16 (SMCs),
#:     3.3e-16 (PID);
#:   * any one parameter moved by 1e-13 relative: <= 9.6e-13 (rho1 of ASTSMC),
#:     linear in the move (no sign() blow-up in this horizon: a sign flip would cost
#:     ~ internal_step * om1 ~ 1e-3 at once).
#: 1e-12 is > 1000x the one-ulp sensitivity and 8-10 orders below what the test must
#: catch (measured below: default instead of custom gains 0.13-0.31, the paper's J
#: instead of the custom one 0.024-0.046, the other torque mapping 0.099-0.18, the
#: inputs of t_(k+1) in recorded outputs 1.8e-3 .. 8e-2).
TOL = 1e-12


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("label", ["default", "custom"])
@pytest.mark.parametrize("model", BASELINES)
def test_baseline_matches_spec_reference(model, label, kernel, baseline_runs,
                                         inputs_at_grid):
    """u (and s, K1, K2 / the rate-error integrals) of the FMU against the reference
    written from the spec, with its documented defaults (no parameter set) or with
    non-default values of every parameter set through start_values; with the
    compiled kernels (the default) and with the Python ones."""
    _, _, default, custom = BASELINES[model]
    P = default if label == "default" else custom
    _, _, u = inputs_at_grid
    check_no_sign_trap(model, P, u[0])
    got = baseline_runs[model, label, kernel]
    ref = reference(model, P, u)
    d = _report(f"{model} {label}", model, got, ref)
    assert np.max(d) < TOL

    # Non-trivial: the torques vary, the states moved, the sliding variables cross 0.
    assert np.ptp(got[:, 0:3], axis=0).min() > 1e-3
    if model == "CascadedPID":
        assert np.min(np.abs(got[-1, 3:6])) > 1e-3
    else:
        K1 = got[:, 6:9]
        assert np.max(np.abs(K1[-1] - K1[0])) > 0.1
        assert np.any(np.diff(np.sign(got[:, 3:6]), axis=0) != 0), "no zero of s"
        # Both branches of eq. 10 are exercised where the parameters say so: ASTSMC
        # custom K1_theta starts below Km (eta branch) and crosses it upwards;
        # ASTNTSMC custom alpha_psi falls onto Km and chatters about it (at >= 100
        # communication points within 3e-3 of Km, some of them below).
        if (model, label) == ("ASTSMC", "custom"):
            assert K1[0, 1] < P["Km"] < K1[-1, 1]
            assert K1[1, 1] - K1[0, 1] == pytest.approx(P["eta"] * H, rel=1e-9)
        if (model, label) == ("ASTNTSMC", "custom"):
            near = np.abs(K1[:, 2] - P["Km"]) < 3e-3
            assert near.sum() >= 100 and np.any(K1[near, 2] < P["Km"])

    # The comparison can tell: recording with the inputs of t_{k+1} differs.
    naive = reference(model, P, u, record_new_inputs=True)
    naive_diff = np.max(np.abs(got[:, 0:3] - naive[:, 0:3]))
    print(f"  u recorded with the inputs of t_(k+1): off by {naive_diff:.2e}")
    assert naive_diff > 1e-4


@pytest.mark.parametrize("model", BASELINES)
def test_baseline_parameters_are_applied(model, baseline_runs, inputs_at_grid):
    """The custom run differs clearly from the reference with the defaults (every
    parameter set is applied), and the J-dependent part of the torque is the one
    written in the spec: for the SMCs U = N x2 + J Psi a (not J a), for the PID
    u = J a per axis (not N x2 + J Psi a)."""
    _, _, default, custom = BASELINES[model]
    _, _, u = inputs_at_grid
    got = baseline_runs[model, "custom", "compiled"]
    other = reference(model, dict(default, internal_step=custom["internal_step"]), u)
    off = np.max(np.abs(got[:, 0:3] - other[:, 0:3]))
    paper_J = dict(zip(("Jxx", "Jyy", "Jzz"), J_PAPER))
    wrong_J = reference(model, dict(custom, **paper_J), u)
    off_J = np.max(np.abs(got[:, 0:3] - wrong_J[:, 0:3]))

    # The other mapping: J a per axis for the SMCs, N x2 + J Psi a for the PID.
    swapped = model_torque if model == "CascadedPID" else per_axis_torque
    wrong_map = reference(model, custom, u, torque=swapped)
    off_map = np.max(np.abs(got[:, 0:3] - wrong_map[:, 0:3]))
    print(f"\n{model} custom vs: default gains {off:.2e}, paper J {off_J:.2e}, "
          f"other torque mapping {off_map:.2e}")
    assert off > 1e-2 and off_J > 1e-3 and off_map > 1e-3


# ----------------------------------------------------------------------------------
# 2. Refused parameters
# ----------------------------------------------------------------------------------

@pytest.mark.parametrize("model, values, expected", [
    ("ASTSMC", {"rho1": 1.2}, ["rho1=1.2"]),
    ("ASTNTSMC", {"p_over_q": 2.5}, ["p_over_q=2.5"]),
    ("ASTNTSMC", {"beta_theta": 0.0}, ["beta_theta=0.0"]),
    ("ASTNTSMC", {"p_over_q": 2.5, "beta_theta": 0.0},
     ["p_over_q=2.5", "beta_theta=0.0"]),
    ("CascadedPID", {"Kr_phi": -1.0}, ["Kr_phi=-1.0"]),
])
def test_baseline_refuses_invalid_parameters(fmu_paths, model, values, expected):
    """exitInitializationMode refuses the values; the FMUError of orchestrator.slave
    carries the FMU's logged reasons, which name each offending parameter and value."""
    error = refusal(fmu_paths[model], values, "ctrl")
    message = str(error)
    print(f"\n{model} refusal: {message}")
    assert error.call == "fmi2ExitInitializationMode"
    for text in expected:
        assert text in message
    # Only the offending parameters are named.
    others = [n for n in ("rho1=", "p_over_q=", "beta_phi=", "beta_theta=", "beta_psi=",
                          "Kr_phi=", "Jxx=", "internal_step=")
              if not any(e.startswith(n) for e in expected)]
    assert not any(n in message for n in others), message


# ----------------------------------------------------------------------------------
# 3. Declared same-instant dependencies = measured feedthrough
# ----------------------------------------------------------------------------------

@pytest.mark.parametrize("model", BASELINES)
def test_declared_dependencies_are_exactly_the_measured_feedthrough(fmu_paths, model):
    """ModelStructure/Outputs must list exactly the inputs each output reacts to
    within the instant: for the SMCs u needs every measured signal (N x2 and Psi),
    u_phi the phi and psi references, u_theta and u_psi the theta and psi ones (J Psi a:
    Psi's first row has no theta entry, its lower rows no phi entry), s only its own
    axis, K1 and K2 nothing; for the PID each u only its own axis, the integrals
    nothing.
    Generic J: the paper's Jzz = Jxx + Jyy would cancel u_theta's dependence on dphi."""
    md = read_model_description(str(fmu_paths[model]))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert set(inputs) == set(CONTROLLER_INPUTS)
    assert set(outputs) == set(BASELINES[model][1])
    rng = np.random.default_rng(11)
    base = {n: float(rng.uniform(0.05, 0.3)) for n in inputs}
    reacts = same_instant_reactions(str(fmu_paths[model]), inputs, outputs, base,
                                    GENERIC_J)
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert set(declared) == set(outputs)
    for o in outputs:
        measured = {i for i in inputs if o in reacts[i]}
        assert measured == declared[o], (o, measured ^ declared[o])
    # Spot checks against the structure written in the docstring above.
    if model == "CascadedPID":
        assert declared["u_theta"] == {"theta", "dtheta", "theta_ref", "dtheta_ref",
                                       "ddtheta_ref"}
        assert declared["rate_error_integral_phi"] == set()
    else:
        assert declared["u_theta"] == set(MEASURED) | {
            f"{d}{ax}_ref" for d in ("", "d", "dd") for ax in ("theta", "psi")}
        assert declared["s_psi"] == {"psi", "dpsi", "psi_ref", "dpsi_ref"}
        assert declared["K2_phi"] == set()
