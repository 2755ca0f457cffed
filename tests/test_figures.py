"""Every figure, rendered and read back as matplotlib objects (titles, axis labels,
legend entries, scales) and as a non-empty PNG: ``run --plot`` of Case 2, the
reproduce figures 3 to 7, the compare figures and the fallback figure of a result
the closed-loop figure does not know. Short runs and synthetic results only: no
20-s co-simulation here."""

from pathlib import Path

import matplotlib
import numpy as np
import pytest
from fmpy.util import read_csv

matplotlib.use("Agg")

from studies import plots  # noqa: E402
from orchestrator.recording import unqualified  # noqa: E402
from studies.study import EXPERIMENTS, paper_figures  # noqa: E402

from independent import orchestrator_cli  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
AXES = ("phi", "theta", "psi")
PNG = b"\x89PNG\r\n\x1a\n"


def run_cli(*args):
    return orchestrator_cli(*args, cwd=ROOT)


def synthetic(duration=3.0, dt=0.01, d1=True, label_seed=0):
    """A result shaped like a closed-loop run's port-named rows: theta and psi share
    a reference and converge alike, as in the paper's cases."""
    t = np.arange(0.0, duration + dt / 2, dt)
    names = ["time"] + [f"{p}{a}" for p in ("", "d", "u_", "K1_", "K2_", "s_", "d2_",
                                            "d2_hat_") for a in AXES]
    names += [f"{a}_ref" for a in AXES]
    if d1:
        names += [f"{p}{a}" for p in ("d1_", "d1_hat_") for a in AXES]
    r = np.zeros(len(t), dtype=[(n, float) for n in names])
    r["time"] = t
    decay = np.exp(-(3.0 + label_seed) * t)
    for k, a in enumerate(AXES):
        ref = 0.1 * (np.cos(t) if a == "phi" else np.sin(t))
        r[f"{a}_ref"] = ref
        r[a] = ref + (0.1 if a != "phi" else -0.1) * decay + 1e-4 * np.sin(40 * t)
        r[f"u_{a}"] = 0.4 * decay + 0.01 * np.sin(t + k)
        r[f"K1_{a}"] = 0.8 + 5 * decay
        r[f"d2_{a}"] = 0.05 * np.cos(t)
        r[f"d2_hat_{a}"] = 0.05 * np.cos(t) * (1 - decay)
        if d1:
            r[f"d1_{a}"] = 0.05 * np.sin(t)
            r[f"d1_hat_{a}"] = 0.05 * np.sin(t) * (1 - decay)
    return r


def texts(fig):
    """Every title, axis label, legend entry and annotation of a figure, one string."""
    out = [fig._suptitle.get_text() if fig._suptitle else ""]
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()]
        legend = ax.get_legend()
        if legend is not None:
            out += [t.get_text() for t in legend.get_texts()]
        out += [t.get_text() for t in ax.texts]
    return "\n".join(out)


def legend_entries(ax):
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def figure_legend(fig):
    """The entries of the figure's one legend (overlays: the runs, below the panels)."""
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    return [t.get_text() for t in fig.legends[0].get_texts()]


def assert_legends_clear_of_data(fig):
    """No legend box holds a data point of its panel (legends sit outside the data),
    and every legend lies wholly inside the figure (none clipped at its edge)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    for legend in fig.legends + [ax.get_legend() for ax in fig.axes
                                 if ax.get_legend() is not None]:
        box = legend.get_window_extent(renderer)
        assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 \
            and box.y1 <= page.y1, ("legend clipped", box, page,
                                    [t.get_text() for t in legend.get_texts()][:2])
    texts = [ax.title for ax in fig.axes if ax.get_title()]
    texts += [fig._suptitle] if fig._suptitle else []
    for legend in fig.legends:          # a figure's legend: beside the panels
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            assert not box.overlaps(ax.get_window_extent(renderer)), ax.get_title()
        for text in texts:
            assert not box.overlaps(text.get_window_extent(renderer)), text.get_text()
    for ax in fig.axes:                 # a panel's legend: off its title
        legend = ax.get_legend()
        if legend is not None:
            box = legend.get_window_extent(renderer)
            for text in texts:
                assert not box.overlaps(text.get_window_extent(renderer)), \
                    (text.get_text(), legend_entries(ax))
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        box = legend.get_window_extent(renderer)
        for line in ax.lines:
            xy = line.get_xydata()
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            if not len(xy):
                continue
            if ax.get_yscale() == "log":
                xy = xy[xy[:, 1] > 0]
            px = ax.transData.transform(xy)
            inside = (px[:, 0] > box.x0) & (px[:, 0] < box.x1) & \
                (px[:, 1] > box.y0) & (px[:, 1] < box.y1)
            assert not inside.any(), (ax.get_title(), line.get_label())


def assert_png(path, min_bytes=20_000):
    data = Path(path).read_bytes()
    assert data[:8] == PNG and len(data) > min_bytes, (path, len(data))


def panel(fig, title):
    found = [ax for ax in fig.axes if ax.get_title() == title]
    assert len(found) == 1, (title, [ax.get_title() for ax in fig.axes])
    return found[0]


# -- run --plot, Case 2 ---------------------------------------------------------------

def test_run_plot_of_case2_draws_every_panel(tmp_path, fmu_dir):
    out, png = tmp_path / "case2.csv", tmp_path / "case2.png"
    p = run_cli("run", "scenarios/case2.toml", "--stop-time", "2.5", "--fmu-dir",
                str(fmu_dir), "--output-file", str(out), "--plot", str(png))
    assert p.returncode == 0, p.stderr
    assert f"wrote {png}" in p.stdout
    assert_png(png, 50_000)
    # the same function on the same rows, read back as matplotlib's objects
    fig = plots.closed_loop_figure(unqualified(read_csv(str(out))), "case2")
    try:
        # theta and psi share a reference: each angle has a panel of its own
        for a in AXES:
            ax = panel(fig, f"attitude {plots.SYMBOL[a]} and reference")
            assert ax.get_ylabel() == f"{plots.SYMBOL[a]} (rad)"
            assert legend_entries(ax) == ["reference", plots.SYMBOL[a]]
        # the steady state is visible: |e| on a log scale, torques after 2 s
        abs_e = panel(fig, "|tracking error|, log scale")
        assert abs_e.get_yscale() == "log" and abs_e.get_ylabel() == "|e| (rad)"
        steady = panel(fig, "control torque after 2 s")
        assert min(line.get_xdata().min() for line in steady.lines) >= 2.0
        full = panel(fig, "control torque")
        assert np.ptp(steady.get_ylim()) < np.ptp(full.get_ylim()) / 3
        # where the three axes share a panel they differ in colour and line style
        err = panel(fig, "tracking error")
        assert len({line.get_linestyle() for line in err.lines}) == 3
        for title in ("adaptive gain", "mismatched disturbance and estimate",
                      "matched disturbance and estimate"):
            assert panel(fig, title).lines, title
        assert all(ax.get_xlabel() == "time (s)" for ax in fig.axes)
        assert "$\\hat d_1$ $\\phi$" in legend_entries(
            panel(fig, "mismatched disturbance and estimate"))
        assert_legends_clear_of_data(fig)
    finally:
        plots.plt.close(fig)


def test_closed_loop_figure_without_optional_columns_says_so(tmp_path):
    r = synthetic(d1=False)
    keep = [n for n in r.dtype.names if not n.startswith(("u_", "K1_"))]
    fig = plots.closed_loop_figure(r[keep], "no torques")
    try:
        assert "torques not recorded" in texts(fig) and "K1 not recorded" in texts(fig)
        assert "d1 not recorded" in texts(fig)
        plots.save(fig, tmp_path / "f.png")
    finally:
        plots.plt.close(fig)
    assert_png(tmp_path / "f.png")
    with pytest.raises(KeyError, match="phi_ref"):
        plots.closed_loop_figure(r[["time", "phi", "theta", "psi"]])


# -- reproduce: Figs. 3 to 7 ------------------------------------------------------------

def study_rows():
    rows = {}
    for k, (scenario, _, label) in enumerate(EXPERIMENTS):
        duration = 30.0 if scenario == "robustness" else 20.0
        rows.setdefault(scenario, {})[label] = synthetic(duration, 0.05, label_seed=k)
    return rows


def test_reproduce_figures_3_to_7(tmp_path):
    figures = paper_figures(study_rows())
    assert sorted(figures) == ["fig3_robustness_tracking.png", "fig4_robustness_K1.png",
                               "fig5_case1_tracking.png", "fig6_case1_torques.png",
                               "fig7_case2_tracking.png"]
    try:
        fig3 = figures["fig3_robustness_tracking.png"]
        assert "Fig. 3" in fig3._suptitle.get_text()
        assert [ax.get_ylabel() for ax in fig3.axes] == [
            f"{pre}{plots.SYMBOL[a]} (rad)" for a in AXES for pre in ("", "|e| ")]
        # every robustness run, the PID and the run without feedback included
        assert figure_legend(fig3) == [
            "reference", "ASTFTSMC", "ASTFTSMC, observer not fed back", "ASTSMC",
            "cascaded PID"]
        assert fig3.axes[1].get_yscale() == "log"
        assert fig3.axes[1].get_title() == \
            "|tracking error|, log scale (one range for every angle)"
        # the disturbance steps at 10 s and 20 s marked on every panel, in a style
        # no run's line has (a dotted mark looked like the dotted fourth run)
        for ax in fig3.axes:
            marks = [line for line in ax.lines
                     if line.get_color() == plots.EVENT_STYLE["color"]]
            assert [m.get_xdata()[0] for m in marks] == [10.0, 20.0], ax.get_ylabel()
            for line in ax.lines:
                if line not in marks:
                    assert (line.get_linestyle(), line.get_linewidth()) != \
                        (marks[0].get_linestyle(), marks[0].get_linewidth())
            assert [t.get_text() for t in ax.texts] == ["$d_2$ amplitude 0.1",
                                                       "$d_2$ amplitude 0.5"]
        # runs that coincide stay visible: each its own line style
        styles = [line.get_linestyle() for line in fig3.axes[1].lines
                  if line.get_label() in figure_legend(fig3)]
        assert len(set(styles)) == 4

        fig4 = figures["fig4_robustness_K1.png"]
        assert figure_legend(fig4) == ["ASTFTSMC",
                                                "ASTFTSMC, observer not fed back"]
        assert fig4.axes[0].get_ylabel() == f"{plots.SYMBOL['phi']}: $K_1$ (-)"

        fig6 = figures["fig6_case1_torques.png"]
        assert [ax.get_title() for ax in fig6.axes[:2]] == [
            "torque, whole run", "after 2 s (steady state)"]
        assert figure_legend(fig6) == ["ASTFTSMC", "ASTNTSMC"]
        full, steady = fig6.axes[0], fig6.axes[1]
        assert min(line.get_xdata().min() for line in steady.lines) >= 2.0
        assert np.ptp(steady.get_ylim()) < np.ptp(full.get_ylim()) / 3

        for name, n in (("fig3_robustness_tracking.png", "Fig. 3"),
                        ("fig5_case1_tracking.png", "Fig. 5"),
                        ("fig7_case2_tracking.png", "Fig. 7")):
            # the |e| panels of the three angles share one log range
            limits = {figures[name].axes[2 * row + 1].get_ylim() for row in range(3)}
            assert len(limits) == 1, (name, limits)
        for name, n in (("fig5_case1_tracking.png", "Fig. 5"),
                        ("fig7_case2_tracking.png", "Fig. 7")):
            fig = figures[name]
            assert n in fig._suptitle.get_text()
            assert figure_legend(fig) == ["reference", "ASTFTSMC", "ASTNTSMC",
                                                   "cascaded PID"]
            assert fig.axes[-1].get_xlabel() == "time (s)"
        for name, fig in figures.items():
            assert_legends_clear_of_data(fig)
            plots.save(fig, tmp_path / name)
            assert_png(tmp_path / name, 30_000)
    finally:
        plots.plt.close("all")


def test_compare_figures_overlay_runs(tmp_path):
    runs = {"ASTFTSMC": synthetic(), "ASTNTSMC": synthetic(label_seed=2)}
    for quantity, ylabel, more in (("angle", "angle (rad)", {}),
                                   ("abs_error", "|e| (rad)", {}),
                                   ("torque", "U (N m)", {"steady_after": 2.0})):
        fig = plots.overlay_figure(runs, quantity, f"case1: {quantity}", **more)
        try:
            assert [ax.get_ylabel() for ax in fig.axes[::len(fig.axes) // 3]] == [
                f"{plots.SYMBOL[a]}: {ylabel}" for a in AXES]
            expected = (["reference"] if quantity == "angle" else []) + list(runs)
            assert figure_legend(fig) == expected
            if quantity == "abs_error":
                assert all(ax.get_yscale() == "log" for ax in fig.axes)
            assert_legends_clear_of_data(fig)
            plots.save(fig, tmp_path / f"{quantity}.png")
        finally:
            plots.plt.close(fig)
        assert_png(tmp_path / f"{quantity}.png")
    # runs shorter than the transient: no empty "after 2 s" column
    fig = plots.overlay_figure({"a": synthetic(1.0)}, "torque", steady_after=2.0)
    assert len(fig.axes) == 3
    plots.plt.close(fig)


# -- the fallback: every recorded output ------------------------------------------------

def test_run_plot_of_unknown_columns_plots_every_output(tmp_path, fmu_dir):
    png = tmp_path / "deg.png"
    p = run_cli("run", "scenarios/examples/plant_in_degrees.toml", "--stop-time", "0.2",
                "--fmu-dir", str(fmu_dir), "--output-file", str(tmp_path / "deg.csv"),
                "--plot", str(png))
    assert p.returncode == 0, p.stderr
    assert "every recorded output against time" in p.stdout
    assert "needs the columns phi, theta, psi" in p.stdout
    assert_png(png)


def test_outputs_figure_groups_by_component_and_unit(tmp_path):
    t = np.linspace(0, 1, 101)
    r = np.zeros(len(t), dtype=[(n, float) for n in (
        "time", "plant.roll_deg", "plant.pitch_deg", "plant.roll_rate_deg_s",
        "controller.u_phi", "controller.K1_phi")])
    r["time"] = t
    for n in r.dtype.names[1:]:
        r[n] = np.sin(t * len(n))
    units = {"plant.roll_deg": "deg", "plant.pitch_deg": "deg",
             "plant.roll_rate_deg_s": "deg/s", "controller.u_phi": "N.m"}
    fig = plots.outputs_figure(r, "plant in degrees", units)
    try:
        shown = [(ax.get_title(), ax.get_ylabel(), legend_entries(ax))
                 for ax in fig.axes if ax.get_visible()]
        assert shown == [("plant", "deg", ["roll_deg", "pitch_deg"]),
                         ("plant", "deg/s", ["roll_rate_deg_s"]),
                         ("controller", "N.m", ["u_phi"]),
                         ("controller", "(no unit)", ["K1_phi"])]
        assert fig._suptitle.get_text() == "plant in degrees"
        assert_legends_clear_of_data(fig)
        plots.save(fig, tmp_path / "out.png")
    finally:
        plots.plt.close(fig)
    assert_png(tmp_path / "out.png", 10_000)
    with pytest.raises(ValueError, match="no time column"):
        plots.outputs_figure(r[["plant.roll_deg"]])
