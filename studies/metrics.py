"""Tracking metrics on any recorded result (columns named as the FMU ports).

Every metric has one name and one definition, :data:`DEFINITIONS` (docs/metrics.md
is that table): ``ISE_sum`` and ``IAE_sum`` are sums over the samples, as the paper's
Tables 2 and 3 give ISE and IAE (ISE/MSE ~ 12,000 in every row: 12 s at 1 ms;
docs/mathematics.md, section 5); ``ISE_int`` and ``IAE_int`` are time integrals.

A result is compared with the paper's tables only over the paper's windows
(:func:`paper_comparison`): the sums need every 1 ms sample of 0-12 s, the means the
case's whole horizon (20 s for Cases 1 and 2, 30 s for the robustness test).
"""

import numpy as np

AXES = ("phi", "theta", "psi")

#: The logging of the paper's ISE and IAE sums: samples at 1 ms over 0-12 s.
PAPER_TS, PAPER_SUM_HORIZON = 1e-3, 12.0

#: Every metric of a tracking error e = angle - reference (per angle, then the mean
#: of the three) and of the torque u: name -> (formula, unit). Each is taken over the
#: samples t_0 .. t_N of its window; which window is said where the metric is
#: printed (docs/metrics.md lists them). tests/test_metrics.py computes each from
#: its formula and checks that every table and figure uses these names.
DEFINITIONS = {
    "MSE": ("mean over the samples of e^2", "rad^2"),
    "EV": ("population variance over the samples of e (mean of (e - mean e)^2)",
           "rad^2"),
    "ISE_sum": ("sum over the samples of e^2 (the paper's ISE)", "rad^2"),
    "IAE_sum": ("sum over the samples of |e| (the paper's IAE)", "rad"),
    "ISE_int": ("time integral of e^2, trapezoidal rule over the samples", "rad^2 s"),
    "IAE_int": ("time integral of |e|, trapezoidal rule over the samples", "rad s"),
    "peak": ("max over the samples of |e|", "rad"),
    "settling": ("the first sample time after which |e| stays within 0.01 rad to the "
                 "window's end; not settled if |e| is above it at the last sample",
                 "s"),
    "effort": ("time integral of u^2, trapezoidal rule", "N^2 m^2 s"),
    "chattering": ("total variation of u over the window, per second: "
                   "sum |u_k+1 - u_k| / (t_N - t_0)", "N m/s"),
}
#: The paper's four, as our names (its tables' ISE and IAE are ISE_sum, IAE_sum).
PAPER_FOUR = ("MSE", "EV", "ISE_sum", "IAE_sum")
#: How a settling time is shown when |e| is still outside the band at the end, and
#: a metric a run has no value of (it lacks the columns), in every table.
NOT_SETTLED, NOT_AVAILABLE = "not settled", "n/a"


def format_metric(name, value):
    """One table cell: the value to 4 significant figures, :data:`NOT_SETTLED` for
    a settling time of nan, :data:`NOT_AVAILABLE` for None or another nan."""
    if value is None:
        return NOT_AVAILABLE
    if isinstance(value, float) and np.isnan(value):
        return NOT_SETTLED if name == "settling" else NOT_AVAILABLE
    return f"{value:.4g}"


def label(name):
    """A metric's name with its unit, as figures label an axis: "ISE_int (rad^2 s)"."""
    if name in DEFINITIONS:
        return f"{name} ({DEFINITIONS[name][1]})"
    return name


def tracking_error(result, axis):
    return result[axis] - result[f"{axis}_ref"]


def _paper_four(e):
    """The paper's four over the samples of one error signal: MSE, EV (population
    variance), and ISE_sum, IAE_sum, sums over the samples."""
    return {"MSE": np.mean(e ** 2), "EV": np.var(e), "ISE_sum": np.sum(e ** 2),
            "IAE_sum": np.sum(np.abs(e))}


def _summary(per_axis):
    """{metric: [per-axis values]} -> {metric: (per-axis tuple, mean)}"""
    return {k: (tuple(float(x) for x in v), float(np.mean(v))) for k, v in per_axis.items()
            if v}


def paper_metrics(result, horizon=None, sample_time=None):
    """{metric: (per-axis tuple, mean)} for MSE, EV, ISE_sum, IAE_sum over the
    samples, "samples": their number, and "sample_time": the spacing of the samples
    used (their median step, s; nan for fewer than two).

    With ``horizon`` and ``sample_time`` the samples are those at 0, Ts, 2 Ts, ...
    up to ``horizon`` taken from the result's own rows (which must lie on that grid:
    a 2 ms run has every second one); without, every row is used.
    """
    t = result["time"]
    rows = np.ones(len(t), bool)
    if sample_time is not None:
        k = np.round((t - t[0]) / sample_time)
        rows = np.isclose(t - t[0], k * sample_time, rtol=0, atol=1e-9)
    if horizon is not None:
        rows &= t <= t[0] + horizon + 1e-9
    four = [_paper_four(tracking_error(result, ax)[rows]) for ax in AXES]
    out = _summary({k: [f[k] for f in four] for k in PAPER_FOUR})
    out["samples"] = int(rows.sum())
    out["sample_time"] = float(np.median(np.diff(t[rows]))) if rows.sum() > 1 \
        else float("nan")
    return out


def _covers(result, horizon, sample_time):
    """(True, "") if the result has every sample at 0, Ts, ..., horizon; else
    (False, why not)."""
    t = result["time"]
    if abs(t[0]) > 1e-9:
        return False, f"it starts at {t[0]:g} s, not 0"
    if t[-1] < horizon - 1e-9:
        return False, ""
    n = paper_metrics(result, horizon, sample_time)["samples"]
    expected = int(round(horizon / sample_time)) + 1
    if n != expected:
        return False, (f"{n} of the {expected} samples at {sample_time * 1e3:g} ms "
                       f"are rows of it")
    return True, ""


def paper_comparison(result, horizon=None, sample_time=PAPER_TS,
                     sum_horizon=PAPER_SUM_HORIZON):
    """The paper's four metrics of a result and whether each is comparable with the
    paper's tables. The rule:

    - ISE and IAE, the paper's sums over 1 ms samples of 0-12 s, are compared only
      if the run has every one of those samples (it starts at 0, lasts at least 12 s,
      and its rows lie on the 1 ms grid); a shorter run's sums are over its own
      0-T s;
    - MSE and EV, means over the case's whole horizon (``horizon``: 20 s for Cases 1
      and 2, 30 s for the robustness test), are compared only if the run covers that
      horizon the same way; they are then taken over 0-horizon, else over every row.

    Returns {"mean": paper_metrics(...), "sums": paper_metrics(...), "mean_window",
    "sum_window", "span": (t0, t_end) pairs, "mean_covered", "sums_covered": bool,
    "why": the reason a window is not covered beyond its length ("" if none)}."""
    t = result["time"]
    span = (float(t[0]), float(t[-1]))
    sums_covered, why_sums = _covers(result, sum_horizon, sample_time)
    sums = paper_metrics(result, horizon=min(sum_horizon, span[1] - span[0]),
                         sample_time=sample_time)
    mean_covered, why_mean = (False, "") if horizon is None else \
        _covers(result, horizon, sample_time)
    if mean_covered:
        mean = paper_metrics(result, horizon=horizon, sample_time=sample_time)
        mean_window = (0.0, float(horizon))
    else:
        mean, mean_window = paper_metrics(result), span
    sum_window = (span[0], span[0] + min(sum_horizon, span[1] - span[0]))
    return {"mean": mean, "sums": sums, "mean_window": mean_window,
            "sum_window": sum_window, "span": span, "mean_covered": mean_covered,
            "sums_covered": sums_covered,
            "why": "; ".join(dict.fromkeys(w for w in (why_sums, why_mean) if w))}


def control_metrics(result, start=None, stop=None, band=0.01):
    """{metric: (per-axis tuple, mean)} over start <= t <= stop:

    - MSE, EV: mean of e^2 and population variance of e over the samples;
    - ISE_sum, IAE_sum: the paper's sums of e^2 and |e| over the samples;
    - ISE_int, IAE_int: time integrals of e^2 and |e| (trapezoidal rule);
    - peak: max |e|;
    - settling: the first time after which |e| stays within ``band`` rad (nan if never);
    - effort: time integral of u^2 (N^2 m^2 s), if torques are recorded;
    - chattering: total variation of u per second (N m / s), if torques are recorded.
    """
    t = result["time"]
    rows = np.ones(len(t), bool)
    if start is not None:
        rows &= t >= start - 1e-12
    if stop is not None:
        rows &= t <= stop + 1e-12
    t = t[rows]
    duration = t[-1] - t[0]
    per = {k: [] for k in DEFINITIONS}
    for ax in AXES:
        e = tracking_error(result, ax)[rows]
        for name, value in _paper_four(e).items():
            per[name].append(value)
        per["ISE_int"].append(np.trapezoid(e ** 2, t))
        per["IAE_int"].append(np.trapezoid(np.abs(e), t))
        per["peak"].append(np.max(np.abs(e)))
        outside = np.nonzero(np.abs(e) > band)[0]
        per["settling"].append(t[0] if len(outside) == 0 else
                               (t[outside[-1] + 1] if outside[-1] + 1 < len(t) else np.nan))
        if f"u_{ax}" in result.dtype.names:
            u = result[f"u_{ax}"][rows]
            per["effort"].append(np.trapezoid(u ** 2, t))
            per["chattering"].append(np.sum(np.abs(np.diff(u))) / duration)
    return _summary(per)


class StreamedControlMetrics:
    """:func:`control_metrics` of a result seen a chunk at a time, without holding
    its rows: a sink of the master's recorder (``Master(system, sinks=[m],
    keep_bytes=0)``, then ``m.result()``). Columns may be the ports ("phi") or
    "component.variable". The same figures as control_metrics over the same rows,
    summed in another order (EV merged per chunk, Chan et al.): 1.1e-15 apart at
    most, relative, on Case 2 (tests/test_streaming.py holds them to 1e-13)."""

    def __init__(self, start=None, stop=None, band=0.01):
        self.start, self.stop, self.band = start, stop, band
        self.first = self.last = None           # time of the first, last row in window
        self.axes = {}

    def begin(self, dtype):
        ports = {}
        for name in dtype.names:
            port = name.partition(".")[2] or name
            if port in ports:
                raise ValueError(f"variables {[port]} exist in several components")
            ports[port] = name
        self.column = ports
        self.torques = all(f"u_{ax}" in ports for ax in AXES)
        self.axes = {ax: dict(n=0, mean=0.0, m2=0.0, e2=0.0, abs=0.0, ise=0.0, iae=0.0,
                              peak=0.0, settling=None, pending=False, e=None, u=None,
                              effort=0.0, tv=0.0) for ax in AXES}

    def write(self, chunk):
        t = chunk[self.column["time"]]
        rows = np.ones(len(t), bool)
        if self.start is not None:
            rows &= t >= self.start - 1e-12
        if self.stop is not None:
            rows &= t <= self.stop + 1e-12
        t = t[rows]
        if not len(t):
            return
        previous = self.last
        self.first = t[0] if self.first is None else self.first
        self.last = t[-1]
        for ax, s in self.axes.items():
            e = (chunk[self.column[ax]] - chunk[self.column[f"{ax}_ref"]])[rows]
            u = chunk[self.column[f"u_{ax}"]][rows] if self.torques else None
            self._add(s, t, e, u, previous)

    def _add(self, s, t, e, u, previous):
        """One chunk of an axis: sums, the variance merged, the trapezoids from the
        row before the chunk on, the settling time and the torque's variation."""
        n, mean = len(e), float(np.mean(e))
        m2 = float(np.sum((e - mean) ** 2))
        total = s["n"] + n
        delta = mean - s["mean"]
        s["m2"] += m2 + delta ** 2 * s["n"] * n / total
        s["mean"] += delta * n / total
        s["n"] = total
        s["e2"] += float(np.sum(e ** 2))
        s["abs"] += float(np.sum(np.abs(e)))
        tt, ee = (t, e) if s["e"] is None else (np.r_[previous, t], np.r_[s["e"], e])
        s["ise"] += float(np.trapezoid(ee ** 2, tt))
        s["iae"] += float(np.trapezoid(np.abs(ee), tt))
        s["peak"] = max(s["peak"], float(np.max(np.abs(e))))
        outside = np.nonzero(np.abs(e) > self.band)[0]
        if s["pending"] or (s["settling"] is None and not len(outside)):
            s["settling"], s["pending"] = float(t[0]), False
        if len(outside):
            after = outside[-1] + 1
            s["settling"], s["pending"] = (float(t[after]), False) if after < n \
                else (None, True)
        if u is not None:
            uu = u if s["u"] is None else np.r_[s["u"], u]
            s["effort"] += float(np.trapezoid(uu ** 2, tt))
            s["tv"] += float(np.sum(np.abs(np.diff(uu))))
            s["u"] = u[-1:]
        s["e"] = e[-1:]

    def result(self):
        """{metric: (per-axis tuple, mean)} as :func:`control_metrics` gives it."""
        per = {k: [] for k in DEFINITIONS}
        duration = self.last - self.first
        for s in self.axes.values():
            per["MSE"].append(s["e2"] / s["n"])
            per["EV"].append(s["m2"] / s["n"])
            per["ISE_sum"].append(s["e2"])
            per["IAE_sum"].append(s["abs"])
            per["ISE_int"].append(s["ise"])
            per["IAE_int"].append(s["iae"])
            per["peak"].append(s["peak"])
            per["settling"].append(np.nan if s["pending"] else s["settling"])
            if self.torques:
                per["effort"].append(s["effort"])
                per["chattering"].append(s["tv"] / duration)
        return _summary(per)


# -- metrics of named columns (compare) --------------------------------------------------

def _window(result, start):
    t = result["time"]
    return np.ones(len(t), bool) if start is None else t >= start - 1e-12


def norm_rms(result, columns, references, start=None):
    """Root mean square over the rows at or after ``start`` of the Euclidean norm of
    the differences of the named ``columns`` from the named ``references``."""
    rows = _window(result, start)
    squares = sum((result[c][rows] - result[r][rows]) ** 2
                  for c, r in zip(columns, references))
    return float(np.sqrt(np.mean(squares)))


def time_where_positive(result, column, start=None):
    """Time (s) at or after ``start`` during which the named column is above 0: the
    intervals between rows that begin at such a row (a sampled-and-held signal)."""
    rows = _window(result, start)
    t, v = result["time"][rows], result[column][rows]
    return float(np.sum(np.diff(t)[v[:-1] > 0]))


def integral_of_powers(result, columns, power, start=None):
    """The time integral (trapezoidal) at or after ``start`` of the sum over the named
    columns of column ** power."""
    rows = _window(result, start)
    total = sum(np.abs(result[c][rows]) ** power for c in columns)
    return float(np.trapezoid(total, result["time"][rows]))


_ROTORS = tuple(f"rotor_speed_{i}" for i in range(1, 5))
#: compare's metrics of named columns: name -> (function, its arguments after the
#: result, what it is). A run whose rows lack a column a metric names has none of it.
NAMED_METRICS = {
    "position_rms": (norm_rms, (("x", "y", "z"), ("x_ref", "y_ref", "z_ref")),
                     "RMS of |p - p_ref| (m)"),
    "attitude_rms": (norm_rms, (("phi", "theta", "psi"),
                                ("phi_ref", "theta_ref", "psi_ref")),
                     "RMS of the norm of the Euler angle errors (rad)"),
    "saturated_time": (time_where_positive, ("saturation",),
                       "time with the mixer's saturation > 0 (s)"),
    "rotor_energy": (integral_of_powers, (_ROTORS, 3),
                     "integral of sum w_i^3 (rad3/s2): the rotors' aerodynamic "
                     "energy over k_m (P = k_m w^3)"),
}


def _names(spec_args):
    for a in spec_args:
        if isinstance(a, str):
            yield a
        elif isinstance(a, tuple):
            yield from _names(a)


def named_metrics(result, start=None):
    """{name: value, or None when the rows lack a column it needs} of NAMED_METRICS
    over the rows at or after ``start``."""
    have = set(result.dtype.names)
    return {name: function(result, *args, start=start)
            if set(_names(args)) <= have else None
            for name, (function, args, _) in NAMED_METRICS.items()}
