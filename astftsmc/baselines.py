"""The controllers the paper compares against, and the everyday baseline (spec
section 4). Same conventions as :mod:`astftsmc.control`: per axis, scalar, pure.

- ASTSMC, the paper's intermediate design: linear surface, adaptive super-twisting,
  no observer. ``c`` is not given in the paper (assumed c = q).
- ASTNTSMC, the paper's ref. 1 in the standard literature form (its authors' exact
  law was not available): non-singular terminal surface plus adaptive
  super-twisting. Gains by :func:`astntsmc_beta`, never tuned to look worse.
- A cascaded PID as engineers fly it: angle P loop commanding a rate, rate PI loop
  commanding an acceleration with reference feed-forward, torque = J times it per
  axis (no model inversion). Gains by :func:`pid_gains`.
"""

from typing import NamedTuple

from .control import gain_adaptation_rate, super_twisting_powers, super_twisting_rate
from .dynamics import torque_for_acceleration
from .sig import sig, sig_sqrt, sign

# --- ASTSMC ----------------------------------------------------------------------

class ASTSMCGains(NamedTuple):
    c_phi: float
    c_theta: float
    c_psi: float
    rho1: float
    om1: float
    l1: float
    mu: float
    Km: float
    eta: float
    eps: float


def astsmc_axis(x1, x2, ref, dref, ddref, w, K1, c, g):
    """(commanded acceleration, s, w', K1'):
    s = (x2 - x1d') + c e,  a = x1d'' - c (x2 - x1d') - K1 sig(s)^rho1 - w."""
    ed = x2 - dref
    s = ed + c * (x1 - ref)
    sig_s, sig_s_rho2 = super_twisting_powers(s, g.rho1)
    acc = ddref - c * ed - K1 * sig_s - w
    return (acc, s, super_twisting_rate(sig_s_rho2, K1, g.rho1, g.eps),
            gain_adaptation_rate(s, K1, g.om1, g.l1, g.mu, g.Km, g.eta))


def astsmc_law(phi, theta, psi, dphi, dtheta, dpsi, ref, state, g: ASTSMCGains,
               Jxx, Jyy, Jzz):
    """((u), (s), state derivative) with state (w, K1) per axis, axis-major."""
    return _model_based(astsmc_axis, (phi, theta, psi, dphi, dtheta, dpsi), ref, state,
                        (g.c_phi, g.c_theta, g.c_psi), g, (Jxx, Jyy, Jzz))


def _model_based(axis, meas, ref, state, per_axis, g, J):
    """The three axes of a law whose ``axis`` function gives (a, s, two rates), with
    U = N x2 + J Psi a (two states per axis)."""
    out = [axis(meas[i], meas[3 + i], ref[i], ref[3 + i], ref[6 + i],
                state[2 * i], state[2 * i + 1], per_axis[i], g) for i in range(3)]
    u = torque_for_acceleration(meas[0], meas[1], meas[3], meas[4], meas[5],
                                out[0][0], out[1][0], out[2][0], *J)
    return u, tuple(o[1] for o in out), tuple(r for o in out for r in o[2:])


# --- ASTNTSMC --------------------------------------------------------------------

class ASTNTSMCGains(NamedTuple):
    beta_phi: float
    beta_theta: float
    beta_psi: float
    p_over_q: float     # p/q of the terminal surface, p > q odd, 1 < p/q < 2 (5/3)
    om1: float
    l1: float
    mu: float
    Km: float
    eta: float
    eps: float


def astntsmc_axis(x1, x2, ref, dref, ddref, nu, alpha, beta, g):
    """(commanded acceleration, s, nu', alpha'):
    s = e + (1/beta) sig(ed)^(p/q),  ed = x2 - x1d',
    a = x1d'' - beta (q/p) sig(ed)^(2 - p/q) - alpha sig(s)^(1/2) + nu,
    nu' = -beta_st sign(s), beta_st = 2 eps alpha, alpha' by the law of K1 (eq. 10)."""
    ed = x2 - dref
    s = (x1 - ref) + sig(ed, g.p_over_q) / beta
    acc = ddref - beta / g.p_over_q * sig(ed, 2.0 - g.p_over_q) - alpha * sig_sqrt(s) + nu
    return (acc, s, -2.0 * g.eps * alpha * sign(s),
            gain_adaptation_rate(s, alpha, g.om1, g.l1, g.mu, g.Km, g.eta))


def astntsmc_law(phi, theta, psi, dphi, dtheta, dpsi, ref, state, g: ASTNTSMCGains,
                 Jxx, Jyy, Jzz):
    """((u), (s), state derivative) with state (nu, alpha) per axis, axis-major."""
    return _model_based(astntsmc_axis, (phi, theta, psi, dphi, dtheta, dpsi), ref, state,
                        (g.beta_phi, g.beta_theta, g.beta_psi), g, (Jxx, Jyy, Jzz))


def astntsmc_beta(lam, a, q, e0=0.1, p_over_q=5.0 / 3.0):
    """beta giving the terminal surface the ASTFTSMC surface's error rate at e0.

    On s = 0 the ASTFTSMC surface has ed/e = -(lam |e0|^(1/a - 1) + q) and the
    terminal one ed/e = -beta^(q/p) |e0|^(q/p - 1); equal at e0 (the cases' initial
    error, 0.1 rad) gives beta = ((lam e0^(1/a-1) + q) e0^(1 - q/p))^(p/q). Chosen
    before any comparison was run."""
    rate = lam * e0 ** (1.0 / a - 1.0) + q
    return (rate * e0 ** (1.0 - 1.0 / p_over_q)) ** p_over_q


# --- cascaded PID ----------------------------------------------------------------

class PIDGains(NamedTuple):
    Ka_phi: float       # angle loop P (1/s)
    Ka_theta: float
    Ka_psi: float
    Kr_phi: float       # rate loop P (1/s)
    Kr_theta: float
    Kr_psi: float
    Ki_phi: float       # rate loop I (1/s^2)
    Ki_theta: float
    Ki_psi: float


def pid_gains(q_phi, q_theta, q_psi):
    """Ka = w/2, Kr = 2 w, Ki = 0.2 w^2 per axis with w the ASTFTSMC surface's q:
    without the integrator the error obeys e'' + Kr e' + Kr Ka e = 0, critically
    damped at natural frequency w; the integrator's zero sits at Ki/Kr = w/10."""
    w = (q_phi, q_theta, q_psi)
    return PIDGains(*(x / 2 for x in w), *(2 * x for x in w), *(0.2 * x * x for x in w))


def pid_law(phi, theta, psi, dphi, dtheta, dpsi, ref, state, g: PIDGains, Jxx, Jyy, Jzz):
    """((u), (rate error), state derivative): rate_cmd = x1d' + Ka (x1d - x1),
    er = rate_cmd - x2, u = J (x1d'' + Kr er + Ki integral(er)) per axis."""
    meas = (phi, theta, psi, dphi, dtheta, dpsi)
    J = (Jxx, Jyy, Jzz)
    u, er_all = [], []
    for i in range(3):
        er = ref[3 + i] + g[i] * (ref[i] - meas[i]) - meas[3 + i]
        u.append(J[i] * (ref[6 + i] + g[3 + i] * er + g[6 + i] * state[i]))
        er_all.append(er)
    return tuple(u), tuple(er_all), tuple(er_all)
