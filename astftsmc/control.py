"""ASTFTSMC: sliding surface, control law, super-twisting and gain adaptation,
paper eqs. 7-11 (spec section 3), with the observer of eq. 6.

Per axis i:

    e   = x1 - x1d
    xt2 = x2 + d1_hat - x1d'                                   observer-corrected rate
    s   = xt2 + lam sig(e)^(1/a) + q e                         (7)
    U   = N x2 + J Psi { -d2_hat - v11 + x1d'' - (lam/a |e|^(1/a-1) + q) xt2
                         - K1 sig(s)^rho1 - w }                (8)
    w'  = K2 sig(s)^rho2,  rho2 = 2 rho1 - 1                   (9)
    K1' = om1 sqrt(l1/2) sign(|s| - mu) if K1 > Km else eta    (10)
    K2  = 2 rho1 eps K1                                        (11)

The braces are the commanded acceleration: U maps it through the controller's own
model, so that f + g U equals it exactly (J Psi (-f) = N x2 cancels the inverse).

Sampled data (a co-simulation, or :func:`astftsmc.reference_sim.simulate` with a
``sample_time``): the plant receives U of the communication point, held over the
step, while the law runs on inside it. Channel 2 of the observer is then told one of
two accelerations (``observer_torque``):

- ``"commanded"`` (the paper's law, the default): the acceleration the law commands
  at each instant. The plant gets f + g U_held instead, so channel 2 sees the matched
  disturbance d2 plus the held torque's acceleration error
  d2_hold = (f + g U_held) - a_commanded, and estimates their sum (the lumped matched
  disturbance d2 + d2_hold); the law subtracts the estimate, which compensates the
  hold as well as d2.
- ``"applied"``: f + g U_held, the acceleration of the torque the plant receives
  (in the controller's model). d2_hold is then zero and channel 2 estimates d2
  alone; the hold is no longer compensated.
"""

from typing import NamedTuple

from .dynamics import attitude_acceleration, torque_for_acceleration
from .observer import matched_observer_rates, mismatched_observer_rates
from .sig import sig_and_slope, sig_pair, sign

#: Controller state of one axis, in this order; the full state is axis-major
#: (phi, theta, psi), 21 values.
AXIS_STATE = ("z10", "z11", "z12", "z20", "z21", "w", "K1")
AXES = ("phi", "theta", "psi")
STATE_NAMES = tuple(f"{n}_{ax}" for ax in AXES for n in AXIS_STATE)

#: What channel 2 of the observer is told the plant's acceleration is, under a held
#: torque: the law's commanded acceleration (default) or that of the held torque.
OBSERVER_TORQUES = ("commanded", "applied")


class ASTFTSMCGains(NamedTuple):
    """Every gain of the law and of its observer (spec sections 2, 3, 5)."""
    lam: float
    a: float
    q_phi: float
    q_theta: float
    q_psi: float
    rho1: float
    om1: float
    l1: float
    mu: float
    Km: float
    eta: float
    eps: float
    l10: float = 10.0
    l11: float = 10.0
    l12: float = 1.0
    l20: float = 5.0
    l21: float = 3.0
    L1: float = 1.0
    L2: float = 1.0


def gain_problems(g: ASTFTSMCGains, Jxx: float, Jyy: float, Jzz: float) -> list[str]:
    """Reasons the law cannot take these values, one line each; empty when fine."""
    problems = []
    if not 0.5 < g.rho1 < 1.0:
        problems.append(f"rho1={g.rho1!r} must lie in (0.5, 1) so that rho2 = 2 rho1 - 1 "
                        f"is in (0, 1)")
    if not 0.0 < g.a < 1.0:
        problems.append(f"a={g.a!r} must lie in (0, 1) so that the surface exponent 1/a > 1")
    for name, value in g._asdict().items():
        if name not in ("rho1", "a") and not value >= 0.0:
            problems.append(f"{name}={value!r} must be a non-negative gain")
    for name, value in (("Jxx", Jxx), ("Jyy", Jyy), ("Jzz", Jzz)):
        if not value > 0.0:
            problems.append(f"{name}={value!r} must be a positive inertia")
    return problems


def surface_and_slope(e, xt2, lam, a, q):
    """(s, ds/de) of the non-singular fast terminal surface (7), from one power:

    s = xt2 + lam sig(e)^(1/a) + q e,   ds/de = lam/a |e|^(1/a - 1) + q.
    |e|^(2/9), not sig(e)^(2/9): the derivative of an odd power is even.
    """
    power, slope_power = sig_and_slope(e, 1.0 / a)
    return xt2 + lam * power + q * e, lam / a * slope_power + q


def sliding_surface(e, xt2, lam, a, q):
    """s of eq. 7 (surface_and_slope)."""
    return surface_and_slope(e, xt2, lam, a, q)[0]


def surface_slope(e, lam, a, q):
    """ds/de = lam/a |e|^(1/a - 1) + q (surface_and_slope)."""
    return surface_and_slope(e, 0.0, lam, a, q)[1]


def commanded_acceleration(xt2, slope, sig_s, w, K1, d2_hat, dd1_hat, dd_ref):
    """The braces of eq. 8 without -f: the acceleration the law asks of the plant,
    given ds/de (``slope``) and sig(s)^rho1 (``sig_s``, from super_twisting_powers)."""
    return -d2_hat - dd1_hat + dd_ref - slope * xt2 - K1 * sig_s - w


def super_twisting_powers(s, rho1):
    """(sig(s)^rho1, sig(s)^rho2) with rho2 = 2 rho1 - 1 (eqs. 8-9), from one power."""
    return sig_pair(s, rho1)


def super_twisting_gain(K1, rho1, eps):
    """K2 = 2 rho1 eps K1 (eq. 11)."""
    return 2.0 * rho1 * eps * K1


def super_twisting_rate(sig_s_rho2, K1, rho1, eps):
    """w' = K2 sig(s)^rho2 (eq. 9), given sig(s)^rho2 (super_twisting_powers)."""
    return super_twisting_gain(K1, rho1, eps) * sig_s_rho2


def gain_adaptation_rate(s, K1, om1, l1, mu, Km, eta):
    """K1' of eq. 10: grows while |s| > mu, shrinks inside, never below Km."""
    if K1 > Km:
        return om1 * (l1 / 2.0) ** 0.5 * sign(abs(s) - mu)
    return eta


def axis_law(x1, x2, ref, dref, ddref, z10, z11, z12, z20, z21, w, K1, q,
             g: ASTFTSMCGains, observer_feedback, applied_acceleration=None):
    """One axis of the observer and the law.

    Returns (commanded acceleration, s, z10', z11', z12', z20', z21', w', K1').
    With ``observer_feedback`` false the estimates still run but d1_hat, d2_hat and
    v11 are zero inside s and U (the paper's Fig. 4 setting). ``applied_acceleration``
    (observer_torque "applied"): channel 2 is told f + g U_held of the held torque
    instead of the commanded acceleration.
    """
    dz10, dz11, dz12 = mismatched_observer_rates(z10, z11, z12, x1, x2,
                                                 g.l10, g.l11, g.l12, g.L1)
    if observer_feedback:
        d1_hat, dd1_hat, d2_hat = z11, dz11, z21
    else:
        d1_hat = dd1_hat = d2_hat = 0.0
    e = x1 - ref
    xt2 = x2 + d1_hat - dref
    s, slope = surface_and_slope(e, xt2, g.lam, g.a, q)
    sig_s, sig_s_rho2 = super_twisting_powers(s, g.rho1)
    acc = commanded_acceleration(xt2, slope, sig_s, w, K1, d2_hat, dd1_hat, ddref)
    # f + g U equals acc by construction of U, so channel 2 gets it directly.
    observed = acc if applied_acceleration is None else applied_acceleration
    dz20, dz21 = matched_observer_rates(z20, z21, x2, observed, g.l20, g.l21, g.L2)
    return (acc, s, dz10, dz11, dz12, dz20, dz21,
            super_twisting_rate(sig_s_rho2, K1, g.rho1, g.eps),
            gain_adaptation_rate(s, K1, g.om1, g.l1, g.mu, g.Km, g.eta))


def astftsmc_law(phi, theta, psi, dphi, dtheta, dpsi, ref, state, g: ASTFTSMCGains,
                 Jxx, Jyy, Jzz, observer_feedback=True):
    """The whole controller: torques, sliding variables and state derivative.

    ``ref`` is (phi_ref, theta_ref, psi_ref, dphi_ref, dtheta_ref, dpsi_ref,
    ddphi_ref, ddtheta_ref, ddpsi_ref); ``state`` the 21 values of STATE_NAMES (more
    are ignored). Returns ((u_phi, u_theta, u_psi), (s_phi, s_theta, s_psi), state
    derivative).
    """
    a_phi, s_phi, *r_phi = axis_law(phi, dphi, ref[0], ref[3], ref[6], *state[0:7],
                                    g.q_phi, g, observer_feedback)
    a_th, s_th, *r_th = axis_law(theta, dtheta, ref[1], ref[4], ref[7], *state[7:14],
                                 g.q_theta, g, observer_feedback)
    a_psi, s_psi, *r_psi = axis_law(psi, dpsi, ref[2], ref[5], ref[8], *state[14:21],
                                    g.q_psi, g, observer_feedback)
    u = torque_for_acceleration(phi, theta, dphi, dtheta, dpsi, a_phi, a_th, a_psi,
                                Jxx, Jyy, Jzz)
    return u, (s_phi, s_th, s_psi), (*r_phi, *r_th, *r_psi)


def held_torque_rates(phi, theta, psi, dphi, dtheta, dpsi, ref, state,
                      g: ASTFTSMCGains, Jxx, Jyy, Jzz, observer_feedback, applied,
                      u_held):
    """The controller's state derivative inside a communication step whose torque
    ``u_held`` is held, and the held torque's acceleration error.

    Returns the 21 derivatives of STATE_NAMES followed by
    d2_hold = (f + g U_held) - (what channel 2 is told), per axis, in the controller's
    model (its J): with ``applied`` false (observer_torque "commanded") channel 2 is
    told the commanded acceleration and d2_hold is the part of the lumped matched
    disturbance d2 + d2_hold that the hold adds; with ``applied`` true channel 2 is
    told f + g U_held and d2_hold is zero. In "commanded" mode the 21 derivatives are
    those of :func:`astftsmc_law`, bit for bit.
    """
    a_held = attitude_acceleration(phi, theta, dphi, dtheta, dpsi, *u_held,
                                   Jxx, Jyy, Jzz)
    out, hold = [], []
    for i, (x1, x2, q) in enumerate(((phi, dphi, g.q_phi), (theta, dtheta, g.q_theta),
                                     (psi, dpsi, g.q_psi))):
        acc, _, *rates = axis_law(x1, x2, ref[i], ref[3 + i], ref[6 + i],
                                  *state[7 * i:7 * i + 7], q, g, observer_feedback,
                                  a_held[i] if applied else None)
        out += rates
        hold.append(a_held[i] - (a_held[i] if applied else acc))
    return (*out, *hold)


def initial_state(phi, theta, psi, dphi, dtheta, dpsi, K1_phi, K1_theta, K1_psi):
    """Spec section 2/3 (assumed): z10 = x1(0), z20 = x2(0), w = 0, the rest 0."""
    return (phi, 0.0, 0.0, dphi, 0.0, 0.0, K1_phi,
            theta, 0.0, 0.0, dtheta, 0.0, 0.0, K1_theta,
            psi, 0.0, 0.0, dpsi, 0.0, 0.0, K1_psi)
