"""Tracking metrics on any recorded result (columns named as the FMU ports).

The paper's Tables 2 and 3 report, per angle and averaged over the three, MSE and EV
(means over samples) and ISE and IAE, which are *sums over logged samples*
(ISE/MSE ~ 12,000 in every row: 12 s at 1 ms), not time integrals (spec section 5).
"""

import numpy as np

AXES = ("phi", "theta", "psi")


def tracking_error(result, axis):
    return result[axis] - result[f"{axis}_ref"]


def paper_metrics(result, horizon=None, sample_time=None):
    """{metric: (per-axis tuple, mean)} for MSE, EV, ISE, IAE over the samples.

    With ``horizon`` and ``sample_time`` the samples are those at 0, Ts, 2 Ts, ...
    up to ``horizon`` taken from the result's own rows (which must lie on that grid);
    without, every row is used.
    """
    t = result["time"]
    rows = np.ones(len(t), bool)
    if sample_time is not None:
        k = np.round((t - t[0]) / sample_time)
        rows = np.isclose(t - t[0], k * sample_time, rtol=0, atol=1e-9)
    if horizon is not None:
        rows &= t <= t[0] + horizon + 1e-9
    out = {}
    errors = [tracking_error(result, ax)[rows] for ax in AXES]
    for name, f in (("MSE", lambda e: np.mean(e ** 2)), ("EV", np.var),
                    ("ISE", lambda e: np.sum(e ** 2)), ("IAE", lambda e: np.sum(np.abs(e)))):
        per_axis = tuple(float(f(e)) for e in errors)
        out[name] = (per_axis, float(np.mean(per_axis)))
    out["samples"] = int(rows.sum())
    return out
