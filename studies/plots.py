"""Every figure of the project, drawn with matplotlib's Agg backend (no display
needed); the front ends (``run --plot``, ``reference --plot``, ``compare``,
``reproduce``) call this module and nothing else draws.

- :func:`closed_loop_figure`: one closed-loop run, like the paper's Figs. 3 to 7 for
  one controller: each angle against its reference in its own panel, |e| on a log
  scale, the torques over the whole run and after the initial transient, the
  adaptive gains, the disturbances and their estimates.
- :func:`tracking_figure`: several runs overlaid, angle and |e| per axis, with
  events (disturbance steps) marked.
- :func:`overlay_figure`: several runs overlaid, one quantity per axis, optionally
  with a second column after the transient.
- :func:`vehicle_figure`: one vehicle run, its path, position error and rotor
  speeds in one figure; :func:`path_figure`, :func:`position_error_figure`,
  :func:`rotor_speed_figure`: several runs of a vehicle (columns x, y, z with
  x_ref, y_ref, z_ref, and rotor_speed_1..4): the 3-D path against the
  reference, |p - p_ref| on a log scale, the rotor speeds with their bounds.
- :func:`outputs_figure`: any result (columns ``component.variable`` or port
  names): every recorded output against time, one panel per component and unit.

The closed-loop and comparison figures work on any result whose columns are named as
the FMU ports (``recording.unqualified``). Legends sit above or beside the panels,
never over the data.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

AXES = ("phi", "theta", "psi")
SYMBOL = {"phi": r"$\phi$", "theta": r"$\theta$", "psi": r"$\psi$"}
COLORS = dict(zip(AXES, ("tab:blue", "tab:orange", "tab:green")))
#: line styles of the three axes where they share a panel (theta and psi of the
#: paper's cases share a reference and nearly coincide)
AXIS_STYLES = dict(zip(AXES, ("-", "--", "-.")))
#: line styles of overlaid runs, in their order: two runs that coincide stay visible
STYLES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)))
#: after this time (s) the initial transient is over in the paper's cases
STEADY_AFTER = 2.0
#: the columns without which the closed-loop figure cannot be drawn
CLOSED_LOOP_COLUMNS = ("time",) + AXES + tuple(f"{a}_ref" for a in AXES)


def can_draw_closed_loop(result):
    """The columns the closed-loop figure needs that ``result`` lacks (empty: it can)."""
    names = set(result.dtype.names or ())
    return [c for c in CLOSED_LOOP_COLUMNS if c not in names]


def _legend_above(panel, ncol=None, **kw):
    """The legend of ``panel`` in a row above it, outside the data."""
    handles, labels = panel.get_legend_handles_labels()
    if not handles:
        return None
    return panel.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.0, 1.0),
                        ncol=ncol or len(handles), fontsize=7, frameon=False,
                        borderaxespad=0.2, handlelength=2.5, **kw)


def _figure_legend(fig, panel, ncol=None):
    """One legend for the whole figure, below its panels (outside the data), with
    the entries of ``panel`` (the runs every panel shares)."""
    handles, labels = panel.get_legend_handles_labels()
    if not handles:
        return None
    return fig.legend(handles, labels, loc="outside lower center",
                      ncol=ncol or min(len(handles), 5), fontsize=8, frameon=False,
                      handlelength=3.0)


def _legend_beside(panel, **kw):
    """The legend of ``panel`` to its right, outside the data."""
    handles, labels = panel.get_legend_handles_labels()
    if not handles:
        return None
    return panel.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                        fontsize=7, frameon=False, borderaxespad=0.0,
                        handlelength=2.5, **kw)


def _abs_log(panel, values):
    """Log scale for |e|, its lower limit set so the dips of |e| at the zero
    crossings do not stretch the axis over decades nobody reads."""
    panel.set_yscale("log")
    positive = np.concatenate([v[v > 0] for v in values if np.any(v > 0)] or [[]])
    if len(positive):
        low = np.percentile(positive, 2)
        high = np.max(positive)
        if high > low > 0:
            panel.set_ylim(10 ** np.floor(np.log10(low)), 10 ** np.ceil(np.log10(high)))


def _steady(t, after=STEADY_AFTER):
    """Rows after the transient; all rows if the run ends before ``after``."""
    mask = t >= after
    return mask if mask.sum() >= 2 else np.ones(len(t), bool)


def _not_recorded(panel, what):
    panel.text(0.5, 0.5, f"{what} not recorded", transform=panel.transAxes,
               ha="center", va="center", color="0.4")


def closed_loop_figure(result, title=""):
    """One closed-loop run in four rows of panels.

    Row 1: each angle with its reference (own panel, so angles sharing a reference
    stay visible). Row 2: the tracking error e, |e| on a log scale (transient and
    steady state on one axis), the adaptive gain K1. Row 3: the torques over the
    whole run and after 2 s (the steady state, scaled by itself). Row 4: the
    mismatched disturbance d1 and the matched d2 with their estimates, and (with the
    controller's d2_hold_* recorded) what the matched estimate is off by after 2 s:
    from d2, and from the lumped d2 + d2_hold that observer channel 2 estimates under
    the held torque (README, "What the observer estimates"). Where the three axes
    share a panel they differ in colour and line style.
    Columns other than time, the angles and their references are optional.
    """
    missing = can_draw_closed_loop(result)
    if missing:
        raise KeyError(f"the closed-loop figure needs the columns {', '.join(missing)}")
    t = result["time"]
    steady = _steady(t)
    fig = plt.figure(figsize=(15, 13), constrained_layout=True)
    ax = _closed_loop_panels(fig)
    abs_e = [_draw_axis(ax, result, a, steady) for a in AXES]
    _abs_log(ax["abs_e"], abs_e)
    _label_closed_loop(fig, ax, STEADY_AFTER if steady.sum() < len(t) else t[0])
    if title:
        fig.suptitle(title)
    return fig


def _closed_loop_panels(fig):
    """{panel name: axes} of the closed-loop figure's grid of 4 rows."""
    grid = fig.add_gridspec(4, 6)
    ax = {a: fig.add_subplot(grid[0, 2 * k:2 * k + 2]) for k, a in enumerate(AXES)}
    for key, cell in (("e", grid[1, 0:2]), ("abs_e", grid[1, 2:4]), ("K1", grid[1, 4:6]),
                      ("u", grid[2, 0:3]), ("u_steady", grid[2, 3:6]),
                      ("d1", grid[3, 0:2]), ("d2", grid[3, 2:4]),
                      ("d2_error", grid[3, 4:6])):
        ax[key] = fig.add_subplot(cell)
    return ax


def _draw_axis(ax, result, a, steady):
    """Every curve of angle ``a`` in the closed-loop figure's panels; returns |e|."""
    names, t = set(result.dtype.names), result["time"]
    c, ls = COLORS[a], AXIS_STYLES[a]
    p = ax[a]
    p.plot(t, result[f"{a}_ref"], color="k", ls="--", lw=1.0, label="reference")
    p.plot(t, result[a], color=c, lw=1.2, label=SYMBOL[a])
    p.set_title(f"attitude {SYMBOL[a]} and reference", pad=22)
    p.set_ylabel(f"{SYMBOL[a]} (rad)")
    e = result[a] - result[f"{a}_ref"]
    ax["e"].plot(t, e, color=c, ls=ls, lw=1.0, label=SYMBOL[a])
    ax["abs_e"].plot(t, np.abs(e), color=c, ls=ls, lw=0.8, label=SYMBOL[a])
    if f"u_{a}" in names:
        ax["u"].plot(t, result[f"u_{a}"], color=c, ls=ls, lw=0.8, label=SYMBOL[a])
        ax["u_steady"].plot(t[steady], result[f"u_{a}"][steady], color=c, ls=ls,
                            lw=0.8, label=SYMBOL[a])
    if f"K1_{a}" in names:
        ax["K1"].plot(t, result[f"K1_{a}"], color=c, ls=ls, lw=1.0, label=SYMBOL[a])
    for k in (1, 2):
        if f"d{k}_{a}" in names:
            ax[f"d{k}"].plot(t, result[f"d{k}_{a}"], color=c, lw=1.6, ls="--",
                             label=f"$d_{k}$ {SYMBOL[a]}")
        if f"d{k}_hat_{a}" in names:
            ax[f"d{k}"].plot(t, result[f"d{k}_hat_{a}"], color=c, ls=ls, lw=0.8,
                             label=rf"$\hat d_{k}$ {SYMBOL[a]}")
    _matched_estimate_error(ax["d2_error"], result, a, steady)
    return np.abs(e)


#: the closed-loop figure's panels other than the angles: (title, y label); a title
#: with {after} is of the steady state
_CLOSED_LOOP_LABELS = {
    "e": ("tracking error", "e (rad)"),
    "abs_e": ("|tracking error|, log scale", "|e| (rad)"),
    "K1": ("adaptive gain", "$K_1$ (-)"),
    "u": ("control torque", "U (N m)"),
    "u_steady": ("control torque after {after:g} s", "U (N m)"),
    "d1": ("mismatched disturbance and estimate", "$d_1$ (rad/s)"),
    "d2": ("matched disturbance and estimate", r"$d_2$ (rad/s$^2$)"),
    "d2_error": ("matched estimate error after {after:g} s",
                 r"$\hat d_2$ error (rad/s$^2$)"),
}
_NOT_RECORDED = {"u": "torques", "u_steady": "torques", "d2_error": "d2, d2_hat or d2_hold"}


def _label_closed_loop(fig, ax, after):
    """Titles, units, grids and legends (above each panel, outside the data: the
    matched estimate error's six long entries in three rows of two, which fit the
    panel's width; in one row of three they ran past the figure's edge)."""
    for key, (name, unit) in _CLOSED_LOOP_LABELS.items():
        p = ax[key]
        p.set_title(name.format(after=after), pad=62 if key == "d2_error" else 22)
        p.set_ylabel(unit)
        if not p.lines:
            _not_recorded(p, _NOT_RECORDED.get(key, key))
    for p in fig.axes:
        p.grid(True, alpha=0.3)
        p.set_xlabel("time (s)")
        _legend_above(p, ncol=2 if p is ax["d2_error"] else 6)


def _matched_estimate_error(panel, result, a, steady):
    """d2_hat - d2 (solid) and d2_hat - (d2 + d2_hold) (thin, lighter) of axis ``a``
    after STEADY_AFTER: the second is what observer channel 2 is left with once the
    held torque's acceleration error is counted (the lumped matched disturbance)."""
    names = result.dtype.names
    if not all(f"{n}_{a}" in names for n in ("d2", "d2_hat", "d2_hold")):
        return
    t = result["time"][steady]
    off = result[f"d2_hat_{a}"][steady] - result[f"d2_{a}"][steady]
    panel.plot(t, off, color=COLORS[a], ls=AXIS_STYLES[a], lw=0.9,
               label=rf"$\hat d_2 - d_2$ {SYMBOL[a]}")
    panel.plot(t, off - result[f"d2_hold_{a}"][steady], color=COLORS[a], lw=0.5,
               alpha=0.6, label=rf"$\hat d_2 - (d_2 + d_{{2,hold}})$ {SYMBOL[a]}")


def save_closed_loop_figure(result, path, title=""):
    return save(closed_loop_figure(result, title), path)


#: how an event (a disturbance step) is marked: a broad pale solid bar behind the
#: data, which no run's line looks like (a dotted mark read as the dotted fourth run)
EVENT_STYLE = dict(color="0.75", ls="-", lw=4.0, alpha=0.6, zorder=0.5)


def _events(panel, events):
    for t_event, label in events:
        panel.axvline(t_event, **EVENT_STYLE)
        panel.annotate(label, (t_event, 1.0), xycoords=("data", "axes fraction"),
                       xytext=(3, -3), textcoords="offset points", ha="left",
                       va="top", fontsize=7, color="0.3")


def _run_style(i, n):
    """Line style and z-order of the i-th of n runs: the first run on top."""
    return dict(ls=STYLES[i % len(STYLES)], zorder=2 + n - i)


def tracking_figure(results, title="", events=()):
    """Several runs ({label: result}) per axis: left the angle with its reference,
    right |e| on a log scale (where the runs differ by orders of magnitude and the
    steady state is visible). ``events``: (time, label) drawn as vertical lines."""
    fig, ax = plt.subplots(3, 2, figsize=(13, 9), sharex=True, constrained_layout=True,
                           squeeze=False)
    n = len(results)
    abs_e = []
    for row, a in enumerate(AXES):
        angle, err = ax[row, 0], ax[row, 1]
        first = next(iter(results.values()), None)
        if first is not None:
            angle.plot(first["time"], first[f"{a}_ref"], color="k", lw=1.6, alpha=0.35,
                       label="reference", zorder=1)
        for i, (label, r) in enumerate(results.items()):
            style = _run_style(i, n)
            angle.plot(r["time"], r[a], lw=1.0, label=label, **style)
            e = np.abs(r[a] - r[f"{a}_ref"])
            abs_e.append(e)
            err.plot(r["time"], e, lw=0.8, label=label, **style)
        angle.set_ylabel(f"{SYMBOL[a]} (rad)")
        err.set_ylabel(f"|e| {SYMBOL[a]} (rad)")
        for p in (angle, err):
            p.grid(True, alpha=0.3)
            _events(p, events)
    for row in range(len(AXES)):        # one log range for the three rows: comparable
        _abs_log(ax[row, 1], abs_e)
    ax[0, 0].set_title("attitude and reference")
    ax[0, 1].set_title("|tracking error|, log scale (one range for every angle)")
    if title:
        fig.suptitle(title)
    _figure_legend(fig, ax[0, 0])
    for p in ax[-1]:
        p.set_xlabel("time (s)")
    return fig


_QUANTITIES = {"angle": ("{ax}", "angle (rad)"), "error": (None, "e (rad)"),
               "abs_error": (None, "|e| (rad)"), "torque": ("u_{ax}", "U (N m)"),
               "gain": ("K1_{ax}", "$K_1$ (-)")}


def overlay_figure(results, quantity, title="", reference=True, t_range=None,
                   steady_after=None, events=()):
    """One panel per axis overlaying several runs ({label: result}) of one quantity:
    "angle" (with the reference), "error" (e), "abs_error" (|e|, log scale),
    "torque" or "gain" (K1). Runs are told apart by colour and line style, the first
    drawn on top. ``steady_after`` (s) adds a second column from that time on, scaled
    by the data there (the steady state, not the initial transient). ``events``:
    (time, label) drawn as vertical lines."""
    column, unit = _QUANTITIES[quantity]
    if steady_after is not None and all(r["time"][-1] <= steady_after
                                        for r in results.values()):
        steady_after = None         # the runs end before the transient does
    columns = 2 if steady_after is not None else 1
    fig, ax = plt.subplots(3, columns, figsize=(10 + 4 * (columns - 1), 8), sharex="col",
                           constrained_layout=True, squeeze=False)
    n = len(results)
    values = {col: [] for col in range(columns)}    # |e| of a column: one log range
    for row, a in enumerate(AXES):
        for col in range(columns):
            panel = ax[row, col]
            drawn_reference = False
            for i, (label, r) in enumerate(results.items()):
                t = r["time"]
                mask = np.ones(len(t), bool)
                if t_range is not None:
                    mask &= (t >= t_range[0]) & (t <= t_range[1])
                if col == 1:
                    mask &= _steady(t, steady_after)
                if quantity in ("error", "abs_error"):
                    y = r[a] - r[f"{a}_ref"]
                    y = np.abs(y) if quantity == "abs_error" else y
                elif column.format(ax=a) in r.dtype.names:
                    y = r[column.format(ax=a)]
                else:
                    continue
                if quantity == "angle" and reference and not drawn_reference:
                    panel.plot(t[mask], r[f"{a}_ref"][mask], color="k", lw=1.6,
                               alpha=0.35, label="reference", zorder=1)
                    drawn_reference = True
                panel.plot(t[mask], y[mask], lw=0.9, label=label, **_run_style(i, n))
                values[col].append(y[mask])
            panel.set_ylabel(f"{SYMBOL[a]}: {unit}")
            panel.grid(True, alpha=0.3)
            _events(panel, events)
    if quantity == "abs_error":
        for row in range(len(AXES)):
            for col in range(columns):
                _abs_log(ax[row, col], values[col])
    ax[0, 0].set_title(f"{quantity.replace('_', ' ')}, whole run" if columns == 2
                       else quantity.replace("_", " "))
    if columns == 2:
        ax[0, 1].set_title(f"after {steady_after:g} s (steady state)")
    if title:
        fig.suptitle(title)
    _figure_legend(fig, ax[0, 0])
    for col in range(columns):
        ax[-1, col].set_xlabel("time (s)")
    return fig


def outputs_figure(result, title="", units=None, max_panels=40):
    """Every recorded column against time, for a result the closed-loop figure does
    not know: one panel per component and unit (columns ``component.variable``;
    port-named columns form one group per unit). ``units``: {column: unit}. At most
    ``max_panels`` panels (ValueError beyond: too many to read)."""
    units = units or {}
    names = [n for n in result.dtype.names if n != "time"]
    if "time" not in result.dtype.names or not names:
        raise ValueError("the result has no time column or no recorded variable")
    groups = {}
    for n in names:
        component, dot, _ = n.partition(".")
        groups.setdefault((component if dot else "", units.get(n, "")), []).append(n)
    if len(groups) > max_panels:
        raise ValueError(f"{len(groups)} groups of outputs are too many for one figure "
                         f"(at most {max_panels}); record fewer variables")
    cols = 2 if len(groups) > 3 else 1
    rows = -(-len(groups) // cols)
    fig, ax = plt.subplots(rows, cols, figsize=(8 * cols + 3, 2.6 * rows + 1),
                           sharex=True, constrained_layout=True, squeeze=False)
    t = result["time"]
    for panel, ((component, unit), columns) in zip(ax.flat, groups.items()):
        for i, n in enumerate(columns):
            panel.plot(t, result[n], lw=0.9, ls=STYLES[(i // 10) % len(STYLES)],
                       label=n.partition(".")[2] or n)
        panel.set_title(component or "outputs")
        panel.set_ylabel(unit or "(no unit)")
        panel.grid(True, alpha=0.3)
        _legend_beside(panel, ncol=1 if len(columns) <= 12 else 2)
    for panel in ax.flat[len(groups):]:
        panel.set_visible(False)
    for panel in ax[-1]:
        panel.set_xlabel("time (s)")
    for k in range(len(groups) % cols or cols, cols):     # a hidden last-row panel
        ax[-2, k].xaxis.set_tick_params(labelbottom=True)
        ax[-2, k].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return fig


#: the columns the vehicle figures need
PATH_COLUMNS = ("time", "x", "y", "z", "x_ref", "y_ref", "z_ref")
ROTORS = tuple(f"rotor_speed_{i}" for i in range(1, 5))


def can_draw_path(result):
    """The columns the path figures need that ``result`` lacks (empty: it can)."""
    names = set(result.dtype.names or ())
    return [c for c in PATH_COLUMNS if c not in names]


def _vehicle_runs(results):
    return {k: r for k, r in results.items() if not can_draw_path(r)}


def _draw_path(panel, results):
    """The 3-D path of each run against the reference of the first, on ``panel``."""
    drawn = _vehicle_runs(results)
    first = next(iter(drawn.values()), None)
    if first is not None:
        panel.plot(first["x_ref"], first["y_ref"], first["z_ref"], color="k", lw=1.6,
                   alpha=0.35, label="reference")
    for i, (label, r) in enumerate(drawn.items()):
        panel.plot(r["x"], r["y"], r["z"], lw=0.9, label=label,
                   ls=STYLES[i % len(STYLES)])
    panel.set_xlabel("x (m)")
    panel.set_ylabel("y (m)")
    panel.set_zlabel("z (m)")
    panel.legend(loc="upper left", fontsize="small")


def _draw_position_error(panel, results):
    """|p - p_ref| of each run against time on ``panel``, on a log scale."""
    values = []
    drawn = _vehicle_runs(results)
    for i, (label, r) in enumerate(drawn.items()):
        e = np.sqrt(sum((r[a] - r[f"{a}_ref"]) ** 2 for a in "xyz"))
        panel.plot(r["time"], e, lw=0.9, label=label, **_run_style(i, len(drawn)))
        values.append(e)
    _abs_log(panel, values)
    panel.set_ylabel("|p - p_ref| (m)")
    panel.set_xlabel("time (s)")
    panel.grid(True, alpha=0.3)


def _draw_rotors(panel, results, rotors, bounds):
    """The speeds of ``rotors`` of each run that records them, with the bounds
    (low, high; None: not drawn) as dashed lines."""
    drawn = {k: r for k, r in results.items() if set(rotors) <= set(r.dtype.names)}
    for i, (label, r) in enumerate(drawn.items()):
        for rotor in rotors:
            name = label if len(rotors) == 1 else f"{label}: rotor {rotor[-1]}"
            panel.plot(r["time"], r[rotor], lw=0.8, label=name,
                       **_run_style(i * len(rotors) + int(rotor[-1]) - 1,
                                    len(drawn) * len(rotors)))
    for bound, text in zip(bounds, ("min", "max")):
        if bound is not None:
            panel.axhline(bound, color="k", ls="--", lw=0.9, label=f"speed {text}")
    panel.set_ylabel("rotor speed (rad/s)" if len(rotors) > 1
                     else f"rotor {rotors[0][-1]} (rad/s)")
    panel.grid(True, alpha=0.3)


def path_figure(results, title=""):
    """The 3-D path of each run ({label: result}) against the reference of the first."""
    fig = plt.figure(figsize=(8, 7), constrained_layout=True)
    _draw_path(fig.add_subplot(projection="3d"), results)
    if title:
        fig.suptitle(title)
    return fig


def position_error_figure(results, title=""):
    """|p - p_ref| of each run against time, on a log scale."""
    fig, panel = plt.subplots(figsize=(10, 4.5), constrained_layout=True)
    _draw_position_error(panel, results)
    _legend_beside(panel)
    if title:
        fig.suptitle(title)
    return fig


def rotor_speed_figure(results, title="", bounds=(None, None)):
    """Each rotor's speed (one panel per rotor) of each run that records it, with
    the bounds (low, high; None: not drawn) as dashed lines."""
    fig, ax = plt.subplots(4, 1, figsize=(10, 9), sharex=True, constrained_layout=True)
    for panel, rotor in zip(ax, ROTORS):
        _draw_rotors(panel, results, (rotor,), bounds)
    ax[-1].set_xlabel("time (s)")
    _figure_legend(fig, ax[0])
    if title:
        fig.suptitle(title)
    return fig


def vehicle_figure(result, title="", bounds=(None, None)):
    """One vehicle run: its 3-D path against the reference, |p - p_ref| on a log
    scale, and its four rotor speeds with the bounds (None: not drawn)."""
    fig = plt.figure(figsize=(14, 8), constrained_layout=True)
    grid = fig.add_gridspec(2, 2)
    runs = {"vehicle": result}
    _draw_path(fig.add_subplot(grid[:, 0], projection="3d"), runs)
    _draw_position_error(fig.add_subplot(grid[0, 1]), runs)
    rotors = fig.add_subplot(grid[1, 1])
    _draw_rotors(rotors, runs, ROTORS, bounds)
    rotors.set_xlabel("time (s)")
    _legend_beside(rotors)
    if title:
        fig.suptitle(title)
    return fig


def save(fig, path):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
