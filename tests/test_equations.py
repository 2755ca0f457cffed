"""The equation functions against independent truth: Euler's equations, the spec's
formulas written with numpy matrices, and hand-checked values."""

import math

import numpy as np
import pytest

from astftsmc import control, dynamics, observer
from astftsmc.sig import sig, sig_and_slope, sig_pair, sig_sqrt, sign

RNG = np.random.default_rng(20261212)


def psi_matrix(phi, theta):
    """Psi(Theta) of spec section 1; works on complex arguments for complex-step."""
    s, c = np.sin, np.cos
    return np.array([[1, 0, -s(theta)],
                     [0, c(phi), s(phi) * c(theta)],
                     [0, -s(phi), c(phi) * c(theta)]])


def psi_dot_complex_step(x1, x2, h=1e-30):
    """d/dt Psi(Theta) along Theta' = x2 by complex-step differentiation: exact to
    rounding and independent of the closed form in astftsmc.dynamics."""
    z = x1 + 1j * h * x2
    return np.imag(psi_matrix(z[0], z[1])) / h


def random_state(n=200):
    for _ in range(n):
        x1 = RNG.uniform([-math.pi, -1.4, -math.pi], [math.pi, 1.4, math.pi])
        x2 = RNG.uniform(-3, 3, 3)
        u = RNG.uniform(-2, 2, 3)
        J = RNG.uniform(0.01, 0.2, 3)
        yield x1, x2, u, J


def test_body_rate_acceleration_equals_eulers_equations():
    """Spec section 1 check: w' from the model equals J^-1 (U - w x J w) to 1e-10."""
    worst = 0.0
    for x1, x2, u, J in random_state():
        acc = np.array(dynamics.attitude_acceleration(*x1[:2], *x2, *u, *J))
        w = psi_matrix(*x1[:2]) @ x2
        w_dot_model = psi_dot_complex_step(x1, x2) @ x2 + psi_matrix(*x1[:2]) @ acc
        w_dot_euler = (u - np.cross(w, J * w)) / J
        worst = max(worst, np.max(np.abs(w_dot_model - w_dot_euler)))
        assert np.allclose(dynamics.body_rates(*x1[:2], *x2), w, rtol=0, atol=1e-14)
    assert worst < 1e-10, worst


def test_coupling_torque_is_the_spec_matrix_N():
    """N x2 = (J Psidot - K[J Psi x2] Psi) x2 with K[g] v = g x v, as matrices."""
    for x1, x2, _, J in random_state(50):
        P = psi_matrix(*x1[:2])
        gx = np.diag(J) @ P @ x2
        K = np.array([[0, -gx[2], gx[1]], [gx[2], 0, -gx[0]], [-gx[1], gx[0], 0]])
        N = np.diag(J) @ psi_dot_complex_step(x1, x2) - K @ P
        assert np.allclose(dynamics.coupling_torque(*x1[:2], *x2, *J), N @ x2,
                           rtol=1e-12, atol=1e-12)


def test_torque_for_acceleration_inverts_the_plant():
    """f + g U(a) = a: the control law's map needs no matrix inverse."""
    for x1, x2, _, J in random_state(50):
        a = RNG.uniform(-5, 5, 3)
        u = dynamics.torque_for_acceleration(*x1[:2], *x2, *a, *J)
        back = dynamics.attitude_acceleration(*x1[:2], *x2, *u, *J)
        assert np.allclose(back, a, rtol=1e-10, atol=1e-10)


def test_plant_rates_add_the_disturbances_where_the_spec_puts_them():
    x1, x2, u, J = next(random_state(1))
    d1, d2 = RNG.normal(size=3), RNG.normal(size=3)
    clean = np.array(dynamics.plant_rates(*x1, *x2, *u, 0, 0, 0, 0, 0, 0, *J))
    dist = np.array(dynamics.plant_rates(*x1, *x2, *u, *d1, *d2, *J))
    assert np.allclose(dist - clean, np.concatenate([d1, d2]), atol=1e-12)
    assert np.allclose(clean[:3], x2)


def test_sig_is_the_odd_power_and_never_nan():
    with np.errstate(invalid="ignore"):
        assert np.isnan(np.float64(-0.5) ** (11 / 9))      # the trap sig avoids
    assert sig(-0.5, 11 / 9) == pytest.approx(-(0.5 ** (11 / 9)))
    assert sig(0.5, 11 / 9) == pytest.approx(0.5 ** (11 / 9))
    assert sig(0.0, 0.5) == 0.0 and sign(0.0) == 0.0
    assert sign(-3.0) == -1.0 and sign(2.0) == 1.0


def _exact_power(y, p):
    """|y|^p sign(y) in 40-digit decimal arithmetic, rounded once to a double; ``p``
    a Decimal (the double's exact value, or exactly 2/3)."""
    from decimal import Decimal, localcontext
    with localcontext() as ctx:
        ctx.prec = 40
        m = abs(Decimal(y)) ** p
    return math.copysign(float(m), y)


def test_the_cheap_forms_of_sig_are_sig_to_a_few_ulp():
    """sqrt and the pairs from one power (astftsmc/sig.py) against the exact power
    (40 digits, rounded once) over 20 decades, both signs and the smallest subnormal.
    Measured worst, in ulp of the rounded exact value: libm pow itself 1, sqrt 0,
    the first power of a pair 1 (it is pow), y |y|^(p-1) 1, t (t / |y|) 2.
    Bound: pow's 1 ulp plus 1."""
    from decimal import Decimal
    worst = {}
    ys = np.concatenate([10.0 ** RNG.uniform(-12, 8, 600), [1.0, 2.0 ** -1074, 5e-300]])
    for m in ys:
        for y in (float(m), -float(m)):
            r = sig_and_slope(y, 11 / 9)
            pairs = {"sqrt": (sig_sqrt(y), _exact_power(y, Decimal("0.5"))),
                     "pair_p": (sig_pair(y, 0.8)[0], _exact_power(y, Decimal(0.8))),
                     # 2 * 0.8 - 1, the exponent of eq. 9 as the law computes it
                     "pair_2p_1": (sig_pair(y, 0.8)[1],
                                   _exact_power(y, Decimal(2 * 0.8 - 1))),
                     "surface": (r[0], _exact_power(y, Decimal(11 / 9))),
                     "slope": (r[1], abs(_exact_power(y, Decimal(11 / 9 - 1)))),
                     "libm pow": (sig(y, 0.8), _exact_power(y, Decimal(0.8)))}
            for name, (got, exact) in pairs.items():
                ulps = abs(got - exact) / math.ulp(exact)
                worst[name] = max(worst.get(name, 0.0), ulps)
    assert all(u <= 2.0 for u in worst.values()), str(sorted(worst.items()))
    assert sig_sqrt(0.0) == 0.0 and sig_sqrt(-0.0) == 0.0 and sig_sqrt(math.nan) == 0.0
    assert sig_pair(0.0, 0.8) == (0.0, 0.0) and sig_and_slope(0.0, 11 / 9) == (0.0, 0.0)


def test_sliding_surface_and_slope_from_the_spec():
    lam, a, q = 10.0, 9 / 11, 5.0
    for e in (-0.3, -1e-3, 0.0, 2e-4, 0.7):
        xt2 = 0.2
        expected = xt2 + lam * np.sign(e) * abs(e) ** (11 / 9) + q * e
        assert control.sliding_surface(e, xt2, lam, a, q) == pytest.approx(expected)
        # ds/de by central difference: the slope is even in e (|e|^(2/9), not sig)
        h = 1e-7
        fd = (control.sliding_surface(e + h, 0, lam, a, q)
              - control.sliding_surface(e - h, 0, lam, a, q)) / (2 * h)
        if e != 0.0:
            assert control.surface_slope(e, lam, a, q) == pytest.approx(fd, rel=1e-6)
    assert control.surface_slope(-0.2, lam, a, q) == control.surface_slope(0.2, lam, a, q)


def test_gain_adaptation_and_super_twisting_laws():
    # K1' = om1 sqrt(l1/2) sign(|s| - mu) above Km, eta at or below it (eq. 10)
    assert control.gain_adaptation_rate(0.2, 3.0, 6, 2, 0.05, 0.8, 0.8) == 6.0
    assert control.gain_adaptation_rate(0.01, 3.0, 6, 2, 0.05, 0.8, 0.8) == -6.0
    assert control.gain_adaptation_rate(0.2, 0.8, 6, 2, 0.05, 0.8, 0.8) == 0.8
    # w' = 2 rho1 eps K1 sig(s)^(2 rho1 - 1) (eqs. 9, 11)
    sig_s, sig_s_rho2 = control.super_twisting_powers(-0.25, 0.8)
    assert (sig_s, sig_s_rho2) == pytest.approx((-0.25 ** 0.8, -0.25 ** 0.6))
    assert control.super_twisting_rate(sig_s_rho2, 4.0, 0.8, 0.1) == pytest.approx(
        -2 * 0.8 * 0.1 * 4.0 * 0.25 ** 0.6)


def test_observer_channels_match_the_spec_formulas():
    z10, z11, z12, x1, x2 = 0.3, -0.1, 0.05, 0.25, 1.5
    l10, l11, l12, L1 = 10, 10, 1, 2.0
    v10 = -l10 * L1 ** (1 / 3) * np.sign(z10 - x1) * abs(z10 - x1) ** (2 / 3) + z11
    v11 = -l11 * L1 ** 0.5 * np.sign(z11 - v10) * abs(z11 - v10) ** 0.5 + z12
    got = observer.mismatched_observer_rates(z10, z11, z12, x1, x2, l10, l11, l12, L1)
    assert got == pytest.approx((v10 + x2, v11, -l12 * L1 * np.sign(z12 - v11)))
    z20, z21, a = -0.2, 0.4, 3.0
    v20 = -5 * 1.5 ** 0.5 * np.sign(z20 - x2) * abs(z20 - x2) ** 0.5 + z21
    got = observer.matched_observer_rates(z20, z21, x2, a, 5, 3, 1.5)
    assert got == pytest.approx((v20 + a, -3 * 1.5 * np.sign(z21 - v20)))


def test_gain_problems_name_each_refused_value():
    from astftsmc.paper import CASE2
    g = CASE2.gains
    assert control.gain_problems(g, 1, 1, 1) == []
    bad = g._replace(rho1=1.2, a=1.5, lam=-1.0)
    problems = control.gain_problems(bad, 0.05, 0.0, 0.1)
    text = "\n".join(problems)
    for word in ("rho1=1.2", "a=1.5", "lam=-1.0", "Jyy=0.0"):
        assert word in text
    assert len(problems) == 4


def test_astntsmc_beta_matches_the_astftsmc_surface_rate_at_e0():
    """The documented gain rule: on s = 0 both surfaces give the same ed/e at e0."""
    from astftsmc.baselines import astntsmc_beta
    lam, a, q, e0, pq = 10.0, 9 / 11, 3.0, 0.1, 5 / 3
    beta = astntsmc_beta(lam, a, q, e0, pq)
    # ASTFTSMC surface: ed = -(lam e^(11/9) + q e); terminal: ed = -(beta e)^(q/p)
    rate_ft = (lam * e0 ** (1 / a) + q * e0) / e0
    rate_nt = (beta * e0) ** (1 / pq) / e0
    assert rate_nt == pytest.approx(rate_ft, rel=1e-12)


def test_pid_gains_are_critically_damped_at_q():
    from astftsmc.baselines import pid_gains
    g = pid_gains(5.0, 3.0, 4.0)
    for w, Ka, Kr in zip((5.0, 3.0, 4.0), g[0:3], g[3:6]):
        # e'' + Kr e' + Kr Ka e = 0: natural frequency w, damping 1
        assert Kr * Ka == pytest.approx(w * w) and Kr == pytest.approx(2 * w)
