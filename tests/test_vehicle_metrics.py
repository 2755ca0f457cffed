"""compare's metrics of named columns (studies.metrics.NAMED_METRICS) on signals
whose values are known in closed form, and the vehicle figures (studies.plots): no
FMU is run."""

import numpy as np
import pytest

from studies import plots
from studies.metrics import named_metrics

ROTORS = tuple(f"rotor_speed_{i}" for i in range(1, 5))
COLUMNS = ("time", "x", "y", "z", "x_ref", "y_ref", "z_ref", "phi", "theta", "psi",
           "phi_ref", "theta_ref", "psi_ref", "saturation") + ROTORS


def vehicle_rows(dt=0.01, stop=3.0):
    """A vehicle's rows: off its reference by (0.3, 0.4, 0) m after 1 s (by 10 m
    before: a transient), its angles off theirs by (0.02, 0, 0) rad, saturated on
    [1, 1.5) s, its rotors at 2, 2, 2 and 4 rad/s."""
    t = np.arange(round(stop / dt) + 1) * dt
    r = np.zeros(len(t), dtype=[(n, float) for n in COLUMNS])
    r["time"] = t
    r["x_ref"] = np.cos(t)
    r["y_ref"] = np.sin(t)
    r["z_ref"] = 1.0
    r["x"] = r["x_ref"] + np.where(t < 1.0, 10.0, 0.3)
    r["y"] = r["y_ref"] + np.where(t < 1.0, 0.0, 0.4)
    r["z"] = 1.0
    r["phi_ref"] = 0.1 * np.sin(t)
    r["phi"] = r["phi_ref"] + 0.02
    r["saturation"] = np.where((t >= 1.0 - 1e-9) & (t < 1.5 - 1e-9), 0.3, 0.0)
    for name, w in zip(ROTORS, (2.0, 2.0, 2.0, 4.0)):
        r[name] = w
    return r


def test_named_metrics_are_their_closed_forms():
    """After the transient: position RMS |(0.3, 0.4, 0)| = 0.5 m, attitude RMS 0.02
    rad, saturated 0.5 s, rotor energy (3 x 2^3 + 4^3) x 2 s = 176; the whole run
    counts the transient (position RMS sqrt((100 x 1 + 0.25 x 2) / 3) over rows)."""
    rows = vehicle_rows()
    m = named_metrics(rows, start=1.0)
    assert m["position_rms"] == pytest.approx(0.5, rel=1e-14)
    assert m["attitude_rms"] == pytest.approx(0.02, rel=1e-12)
    assert m["saturated_time"] == pytest.approx(0.5, rel=1e-12)
    assert m["rotor_energy"] == pytest.approx(176.0, rel=1e-12)
    whole = named_metrics(rows)
    n_before = np.count_nonzero(rows["time"] < 1.0)
    expected = np.sqrt((100.0 * n_before + 0.25 * (len(rows) - n_before)) / len(rows))
    assert whole["position_rms"] == pytest.approx(expected, rel=1e-14)
    assert whole["rotor_energy"] == pytest.approx(264.0, rel=1e-12)


def test_a_metric_whose_columns_are_not_recorded_is_none():
    """A run without the mixer's saturation or the attitude references (RotorPy's
    SE3 in the place of the position loop, attitude controller and mixer) has no
    such metric, and the others as before."""
    rows = vehicle_rows()
    kept = [n for n in rows.dtype.names if n not in ("saturation", "phi_ref")]
    m = named_metrics(rows[kept], start=1.0)
    assert m["saturated_time"] is None and m["attitude_rms"] is None
    assert m["position_rms"] == pytest.approx(0.5, rel=1e-14)


def test_vehicle_figures(tmp_path):
    """The 3-D path (reference and each run), the position error on a log scale
    and the rotor speeds with their bounds as dashed lines, one panel per rotor."""
    runs = {"ASTFTSMC": vehicle_rows(), "SE3": vehicle_rows()}
    assert plots.can_draw_path(runs["SE3"]) == []
    try:
        fig = plots.path_figure(runs, "circle: path")
        assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == \
            ["reference", "ASTFTSMC", "SE3"]
        plots.save(fig, tmp_path / "path.png")
        fig = plots.position_error_figure(runs)
        assert fig.axes[0].get_yscale() == "log"
        line = fig.axes[0].get_lines()[0]
        assert np.allclose(line.get_ydata()[-1], 0.5)
        plots.save(fig, tmp_path / "error.png")
        fig = plots.rotor_speed_figure(runs, bounds=(0.0, 1500.0))
        assert len(fig.axes) == 4
        dashed = [ln.get_ydata()[0] for ln in fig.axes[3].get_lines()
                  if ln.get_ls() == "--" and ln.get_label().startswith("speed")]
        assert dashed == [0.0, 1500.0]
        plots.save(fig, tmp_path / "rotors.png")
    finally:
        plots.plt.close("all")
    for name in ("path", "error", "rotors"):
        assert (tmp_path / f"{name}.png").stat().st_size > 20_000


def test_vehicle_figure_of_one_run(tmp_path):
    """run --plot's figure of a vehicle: the 3-D path, the position error (log) and
    the four rotor speeds in one panel, with the bounds when given."""
    try:
        fig = plots.vehicle_figure(vehicle_rows(), "circle", bounds=(None, 1500.0))
        three_d, error, rotors = fig.axes
        assert three_d.name == "3d" and error.get_yscale() == "log"
        labels = [ln.get_label() for ln in rotors.get_lines()]
        assert labels == [f"vehicle: rotor {i}" for i in range(1, 5)] + ["speed max"]
        plots.save(fig, tmp_path / "vehicle.png")
    finally:
        plots.plt.close("all")
    assert (tmp_path / "vehicle.png").stat().st_size > 20_000


def test_compare_table_has_each_metric_where_its_columns_are():
    """compare's metrics.md: with --after 1, the named metrics are their closed
    forms (position RMS 0.5 m, 0.5 s saturated); a run without the attitude
    references and the mixer (SE3's) shows n/a for the attitude metrics and the
    saturated time and still has its position RMS."""
    from studies.commands import _ATTITUDE_METRICS, _compare_table
    from studies.study import Outcome, RunSpec
    rows = vehicle_rows()
    se3 = rows[[n for n in rows.dtype.names
                if n not in ("phi_ref", "theta_ref", "psi_ref", "saturation")]]
    outcomes = [Outcome(RunSpec("s.toml", None, "ASTFTSMC"), rows, None, 1.0),
                Outcome(RunSpec("s.toml", "SE3", "SE3"), se3, None, 1.0)]
    table, usable = _compare_table(outcomes, after=1.0)
    header = [c.strip() for c in table[0].strip("|").split("|")]
    cells = {line.split("|")[1].strip(): dict(zip(header, (c.strip() for c in
             line.strip("|").split("|")))) for line in table[2:]}
    assert list(usable) == ["ASTFTSMC", "SE3"]
    assert cells["ASTFTSMC"]["position_rms"] == "0.5"
    assert cells["ASTFTSMC"]["saturated_time"] == "0.5"
    assert cells["ASTFTSMC"]["MSE"] == f"{0.02 ** 2 / 3:.4g}"    # phi off by 0.02 only
    assert cells["SE3"]["position_rms"] == "0.5"
    assert all(cells["SE3"][m] == "n/a" for m in _ATTITUDE_METRICS
               + ("attitude_rms", "saturated_time"))
