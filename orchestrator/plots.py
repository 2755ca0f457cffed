"""Figures of a closed-loop result, like the paper's Figs. 3 to 7: attitude against
reference, tracking errors, control torques, adaptive gains, disturbances and their
estimates. Works on any result whose columns are named as the FMU ports."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

AXES = ("phi", "theta", "psi")
SYMBOL = {"phi": r"$\phi$", "theta": r"$\theta$", "psi": r"$\psi$"}


def closed_loop_figure(result, title=""):
    names = result.dtype.names
    t = result["time"]
    fig, ax = plt.subplots(3, 2, figsize=(12, 10), sharex=True, constrained_layout=True)
    colors = dict(zip(AXES, ("tab:blue", "tab:orange", "tab:green")))
    for a in AXES:
        c = colors[a]
        ax[0, 0].plot(t, result[a], color=c, label=SYMBOL[a])
        ax[0, 0].plot(t, result[f"{a}_ref"], color=c, ls="--", lw=1,
                      label=SYMBOL[a] + " reference")
        ax[0, 1].plot(t, result[a] - result[f"{a}_ref"], color=c, label=SYMBOL[a])
        ax[1, 0].plot(t, result[f"u_{a}"], color=c, lw=0.8, label=f"$u$ {SYMBOL[a]}")
        ax[1, 1].plot(t, result[f"K1_{a}"], color=c, label=f"$K_1$ {SYMBOL[a]}")
        for row, k in ((2, 1), (2, 2)):
            panel = ax[row, k - 1]
            if f"d{k}_{a}" in names:
                panel.plot(t, result[f"d{k}_{a}"], color=c, lw=1, ls="--",
                           label=f"$d_{k}$ {SYMBOL[a]}")
            if f"d{k}_hat_{a}" in names:
                panel.plot(t, result[f"d{k}_hat_{a}"], color=c, lw=0.8,
                           label=rf"$\hat d_{k}$ {SYMBOL[a]}")
    labels = [("attitude and reference", "angle (rad)"), ("tracking error", "e (rad)"),
              ("control torque", "U (N m)"), ("adaptive gain", "$K_1$ (-)"),
              ("mismatched disturbance and estimate", "$d_1$ (rad/s)"),
              ("matched disturbance and estimate", r"$d_2$ (rad/s$^2$)")]
    for panel, (name, unit) in zip(ax.flat, labels):
        panel.set_title(name)
        panel.set_ylabel(unit)
        panel.grid(True, alpha=0.3)
        panel.legend(fontsize=7, ncol=3, loc="best")
    for panel in ax[-1]:
        panel.set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return fig


def save_closed_loop_figure(result, path, title=""):
    fig = closed_loop_figure(result, title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def overlay_figure(results, quantity, title="", reference=True, t_range=None):
    """One panel per axis overlaying several runs ({label: result}) of one quantity:
    "angle" (with the reference dashed), "error", "torque" or "gain" (K1)."""
    column, unit = {"angle": ("{ax}", "angle (rad)"), "error": (None, "e (rad)"),
                    "torque": ("u_{ax}", "U (N m)"), "gain": ("K1_{ax}", "$K_1$ (-)"),
                    }[quantity]
    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True, constrained_layout=True)
    for panel, a in zip(ax, AXES):
        drawn_reference = False
        for label, r in results.items():
            t = r["time"]
            mask = slice(None) if t_range is None else (t >= t_range[0]) & (t <= t_range[1])
            if quantity == "error":
                y = r[a] - r[f"{a}_ref"]
            elif column.format(ax=a) in r.dtype.names:
                y = r[column.format(ax=a)]
            else:
                continue
            panel.plot(t[mask], y[mask], lw=0.9, label=label)
            if quantity == "angle" and reference and not drawn_reference:
                panel.plot(t[mask], r[f"{a}_ref"][mask], "k--", lw=0.8, label="reference")
                drawn_reference = True
        panel.set_ylabel(f"{SYMBOL[a]}: {unit}")
        panel.grid(True, alpha=0.3)
        panel.legend(fontsize=8, loc="best")
    ax[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return fig


def save(fig, path):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
