"""Why the ASTFTSMC tracking error sits on a plateau (issue 24, item 5;
docs/mathematics.md section 8).

After the initial transient the super-twisting integral w of eq. (9) holds what it
integrated during it. The law cancels it with K1 sig(s)^rho1 (eq. 8 leaves
s' = -K1 sig(s)^rho1 - w - e21 - ..., eq. 13), and the adaptation of eq. (10) raises
K1 while |s| > mu and lowers it while |s| < mu: it holds |s| at mu, not at 0. On
|s| = mu with the observer converged (e11, e21 ~ 0) and xt2 ~ 0, the surface (7)
fixes the error at the root of

    lam |e|^(1/a) + q |e| = mu                         (the plateau level)

and w drains through eq. (9) at w' = K2 sig(s)^rho2 with K2 = 2 rho1 eps K1 (11)
and K1 = |w| / mu^rho1 (what holds |s| = mu):

    |w|' = -2 rho1 eps mu^(rho1 - 1) |w|               (exponential, rate r)

until K1 reaches its floor Km, i.e. |w| = Km mu^rho1; then |s| leaves mu and the
error decays. So the plateau ends at

    t_end = t_0 + ln(|w(t_0)| / (Km mu^rho1)) / r.

:func:`plateau_level` and :func:`plateau_end` are these two formulas;
:func:`measured` finds the plateau in a monolithic reference result
(:func:`astftsmc.reference_sim.simulate`, which records s, w and K1);
:func:`figure` draws both (``python -m orchestrator plateau CASE``).
"""

import math

import numpy as np

AXES = ("phi", "theta", "psi")
#: the plateau is where |s| >= this share of mu (the adaptation holds it at mu,
#: within 2 %: measured 0.0490-0.0512 on Case 1 with mu = 0.05)
ON_MU = 0.98


def plateau_level(mu, lam, a, q):
    """The |e| (rad) at which the surface (7) is mu with xt2 = 0: the root of
    lam e^(1/a) + q e = mu, e > 0 (increasing in e, so bisection)."""
    low, high = 0.0, mu / q
    for _ in range(200):
        mid = 0.5 * (low + high)
        if lam * mid ** (1 / a) + q * mid < mu:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def drain_rate(mu, rho1, eps):
    """r (1/s): |w|' = -r |w| on |s| = mu (eqs. 9 and 11 with K1 = |w| / mu^rho1)."""
    return 2 * rho1 * eps * mu ** (rho1 - 1)


def plateau_end(t0, w0, mu, Km, rho1, eps):
    """When |w| has drained from |w0| at t0 to Km mu^rho1, the least that K1 >= Km
    can cancel on |s| = mu: the end of the plateau (s)."""
    return t0 + math.log(abs(w0) / (Km * mu ** rho1)) / drain_rate(mu, rho1, eps)


def _q(gains, axis):
    return getattr(gains, f"q_{axis}")


def measured(result, case):
    """{axis: dict} of the plateau in a reference result: t0 and t_end (the last
    interval in which |s| >= ON_MU mu), level (the median |e| over it), w0 = w(t0),
    t_floor (when |w| first falls to Km mu^rho1 after t0), and the predictions
    level_pred and end_pred. None for an axis without one."""
    g, t = case.gains, result["time"]
    out = {}
    for ax in AXES:
        on = np.abs(result[f"s_{ax}"]) >= ON_MU * g.mu
        if not on.any():
            out[ax] = None
            continue
        last = np.nonzero(on)[0][-1]
        off_before = np.nonzero(~on[:last])[0]
        first = off_before[-1] + 1 if len(off_before) else 0
        e = np.abs(result[ax] - result[f"{ax}_ref"])[first:last + 1]
        w0 = float(result[f"w_{ax}"][first])
        drained = np.nonzero((t >= t[first])
                             & (np.abs(result[f"w_{ax}"]) <= g.Km * g.mu ** g.rho1))[0]
        out[ax] = dict(t0=float(t[first]), t_end=float(t[last]),
                       t_floor=float(t[drained[0]]) if len(drained) else math.nan,
                       level=float(np.median(e)), w0=w0,
                       level_pred=plateau_level(g.mu, g.lam, g.a, _q(g, ax)),
                       end_pred=plateau_end(float(t[first]), w0, g.mu, g.Km, g.rho1,
                                            g.eps))
    return out


def figure(result, case, title=""):
    """Per angle (columns): |e| with the predicted level, |s| with mu, |w| with its
    predicted drain and the floor Km mu^rho1, K1 with |w| / mu^rho1."""
    from .plots import plt, save  # noqa: F401  (the Agg backend, set there)
    g, t = case.gains, result["time"]
    found = measured(result, case)
    fig, ax = plt.subplots(4, 3, figsize=(14, 11), sharex=True, squeeze=False,
                           layout="constrained")
    for col, a in enumerate(AXES):
        p = found[a]
        e = np.abs(result[a] - result[f"{a}_ref"])
        w = np.abs(result[f"w_{a}"])
        ax[0, col].semilogy(t, e, lw=0.8, label="|e|")
        ax[1, col].semilogy(t, np.abs(result[f"s_{a}"]), lw=0.8, label="|s|")
        ax[1, col].axhline(g.mu, color="k", ls="--", lw=0.8, label=r"$\mu$")
        ax[2, col].semilogy(t, w, lw=0.8, label="|w|")
        ax[2, col].axhline(g.Km * g.mu ** g.rho1, color="k", ls="--", lw=0.8,
                           label=r"$K_m \mu^{\rho_1}$")
        ax[3, col].plot(t, result[f"K1_{a}"], lw=0.8, label="$K_1$")
        ax[3, col].plot(t, w / g.mu ** g.rho1, lw=0.8, ls="--",
                        label=r"$|w| / \mu^{\rho_1}$")
        if p is not None:
            ax[0, col].axhline(p["level_pred"], color="tab:red", ls=":", lw=1.2,
                               label=r"root of $\lambda e^{1/a} + q e = \mu$")
            span = (t >= p["t0"]) & (t <= p["end_pred"])
            ax[2, col].semilogy(t[span], abs(p["w0"]) * np.exp(
                -drain_rate(g.mu, g.rho1, g.eps) * (t[span] - p["t0"])), color="tab:red",
                ls=":", lw=1.2, label="predicted drain")
            for row in range(4):
                ax[row, col].axvline(p["end_pred"], color="0.6", lw=3, alpha=0.5,
                                     zorder=0)
        ax[0, col].set_title(f"{a}: |e| (rad); grey bar: predicted end")
        for row, unit in enumerate(("|e| (rad)", "|s| (rad/s)", "|w| (rad/s$^2$)",
                                    "(-)")):
            ax[row, col].set_ylabel(unit)
            ax[row, col].grid(True, alpha=0.3)
            ax[row, col].legend(fontsize=7, loc="upper right")
        ax[3, col].set_xlabel("time (s)")
        ax[0, col].set_ylim(1e-5, 0.2)
        ax[1, col].set_ylim(1e-3, 2.0)
    fig.suptitle(title or f"{case.name}: the plateau of |e| is |s| held at mu by the "
                 "adaptation while w drains (monolithic reference)")
    return fig
