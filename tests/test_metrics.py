"""Every metric name has one definition (issue 24, item 4): each metric of
studies.metrics.DEFINITIONS computed from its formula on signals whose values are
known in closed form, and every place that prints or draws a metric name (run and
reference, compare, the campaign summary and figures; reproduce's report in
tests/test_study.py) using those names and definitions."""

import io
import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from studies.metrics import (DEFINITIONS, NAMED_METRICS, NOT_SETTLED, PAPER_FOUR,
                             control_metrics, label, paper_metrics)

ROOT = Path(__file__).resolve().parent.parent
AXES = ("phi", "theta", "psi")
A, B, TAU = 0.3, 2.0, 0.5          # sine amplitude (rad), torque amplitude, decay (s)


def known_signal(h=1e-3, T=4.0):
    """phi: e = A sin(2 pi t), u = B cos(2 pi t) (whole periods, 1/h samples each);
    theta: e = 0.1 exp(-t / TAU); psi: e = 0.02 (never within 0.01 rad)."""
    t = np.arange(int(round(T / h)) + 1) * h
    names = ("time",) + AXES + tuple(f"{a}_ref" for a in AXES) \
        + tuple(f"u_{a}" for a in AXES)
    r = np.zeros(len(t), dtype=[(n, float) for n in names])
    r["time"] = t
    r["phi"] = A * np.sin(2 * np.pi * t)
    r["theta"] = 0.1 * np.exp(-t / TAU)
    r["psi"] = 0.02
    r["u_phi"] = B * np.cos(2 * np.pi * t)
    return r


def analytic_phi(h=1e-3, T=4.0):
    """The closed forms of every metric of phi's e = A sin(2 pi t), u = B cos(2 pi t)
    over 0..T (T whole periods, n = 1/h samples per period)."""
    n, periods = round(1 / h), T
    samples = round(T / h) + 1
    return {
        "ISE_sum": A ** 2 * periods * n / 2,          # sum of sin^2 over whole periods
        # sum_{k<n/2} sin(2 pi k / n) = cot(pi / n): twice per period
        "IAE_sum": A * periods * 2 / math.tan(math.pi / n),
        "MSE": A ** 2 * periods * n / 2 / samples,
        "EV": A ** 2 * periods * n / 2 / samples,     # the mean is 0 over whole periods
        "ISE_int": A ** 2 * T / 2,                    # the trapezoid is exact here
        "IAE_int": A * T * 2 / math.pi,
        "peak": A,
        "effort": B ** 2 * T / 2,
        "chattering": 4 * B * periods / T,            # total variation 4 B per period
    }


def test_each_metric_is_its_formula_on_a_known_signal():
    m = control_metrics(known_signal())
    assert set(m) == set(DEFINITIONS)                # one name, one definition
    exact = analytic_phi()
    for name in ("ISE_sum", "IAE_sum", "MSE", "EV", "ISE_int", "peak", "effort",
                 "chattering"):
        assert m[name][0][0] == pytest.approx(exact[name], rel=1e-12), name
    # on |sin| (kinks at samples) the trapezoid is low by its leading error term,
    # h^2/12 of the integral of |e''|: a relative (2 pi h)^2 / 12 = 3.3e-6; what is
    # left is O(h^4), measured 2e-12 relative; bound 1e-10
    trapezoid = exact["IAE_int"] * (1 - (2 * math.pi * 1e-3) ** 2 / 12)
    assert m["IAE_int"][0][0] == pytest.approx(trapezoid, rel=1e-10)
    # phi: |A sin 2 pi t| <= 0.01 within asin(0.01 / A) / (2 pi) of the end (t = 4 s,
    # a zero of the sine) only: it settles at the first sample in that last stretch
    last = 4.0 - math.asin(0.01 / A) / (2 * math.pi)
    assert m["settling"][0][0] == pytest.approx(math.ceil(last / 1e-3) * 1e-3, abs=1e-12)
    # theta: 0.1 exp(-t/TAU) <= 0.01 from t = TAU ln 10 on, the next sample
    assert m["settling"][0][1] == pytest.approx(math.ceil(TAU * math.log(10) / 1e-3) * 1e-3,
                                                abs=1e-12)
    assert math.isnan(m["settling"][0][2])            # psi never settles
    assert math.isnan(m["settling"][1])               # nor the mean over the angles
    # the sums and the integrals are different quantities: ISE_int = h ISE_sum here
    assert m["ISE_int"][0][0] == pytest.approx(1e-3 * m["ISE_sum"][0][0], rel=1e-12)


def test_paper_metrics_are_the_same_definitions_and_say_their_sample_time():
    r = known_signal(h=2e-3)
    p, c = paper_metrics(r), control_metrics(r)
    for name in PAPER_FOUR:
        assert p[name][0] == pytest.approx(c[name][0], rel=1e-13)
    assert p["sample_time"] == pytest.approx(2e-3, rel=1e-12)


def _case2_like(h):
    """20 s of Case 2's columns at sample time h: every angle off by A sin(2 pi t)."""
    t = np.arange(int(round(20 / h)) + 1) * h
    names = ("time",) + AXES + tuple(f"{a}_ref" for a in AXES)
    r = np.zeros(len(t), dtype=[(n, float) for n in names])
    r["time"] = t
    for a in AXES:
        r[a] = A * np.sin(2 * np.pi * t)
    return r


@pytest.mark.parametrize("h", [1e-3, 2e-3])
def test_run_prints_the_defined_names_and_the_real_sample_time(h):
    from studies.commands import _print_metrics
    out = io.StringIO()
    _print_metrics(_case2_like(h), "case2", out)
    text = out.getvalue()
    assert f"Ts = {h * 1e3:g} ms" in text
    printed = {line.split()[0]: float(line.split()[1]) for line in text.splitlines()
               if line.startswith("  ")}
    assert tuple(printed) == PAPER_FOUR
    n = round(1 / h)
    # the sums over 0-12 s (12 whole periods), the means over 0-20 s
    assert printed["ISE_sum"] == pytest.approx(A ** 2 * 12 * n / 2, rel=1e-4)
    assert printed["IAE_sum"] == pytest.approx(A * 12 * 2 / math.tan(math.pi / n),
                                               rel=1e-4)
    assert printed["MSE"] == pytest.approx(A ** 2 * 20 * n / 2 / (20 * n + 1), rel=1e-4)
    # the paper's sums are at 1 ms: a 2 ms run is not compared with them
    line = next(x for x in text.splitlines() if x.startswith("  ISE_sum"))
    assert ("paper" in line) == (h == 1e-3)


def test_compare_table_uses_the_defined_names_and_spells_not_settled():
    from studies.commands import _compare_table
    from studies.study import Outcome, RunSpec
    table, _ = _compare_table([Outcome(RunSpec("s.toml", None, "X"), known_signal(),
                                       None, 1.0)], after=None)
    header = [c.strip() for c in table[0].strip("|").split("|")][1:]
    assert header == list(DEFINITIONS) + list(NAMED_METRICS)
    cells = dict(zip(header, (c.strip() for c in table[2].strip("|").split("|")[1:])))
    assert cells["settling"] == NOT_SETTLED
    exact = control_metrics(known_signal())
    assert float(cells["ISE_int"]) == pytest.approx(exact["ISE_int"][1], rel=1e-3)


def _campaign_table():
    import pyarrow as pa
    # variant A: 3 runs, one of which never settles; a failed run
    return pa.table({"index": [0, 1, 2, 3], "variant": ["A", "A", "A", "A"],
                     "status": ["ok", "ok", "ok", "failed"],
                     "error": [None, None, None, "boom"],
                     "settling": [1.0, 2.0, math.nan, math.nan],
                     "IAE_int": [0.5, 0.25, 1.0, math.nan]})


def test_campaign_summary_and_figures_say_over_which_runs_each_statistic_is():
    from studies.campaign_report import figures, summary
    campaign = SimpleNamespace(metrics=("settling", "IAE_int"), parameters=[],
                               variants={"A": None}, path=Path("c.toml"))
    lines = summary(_campaign_table(), campaign)
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    row = dict(zip(head, cells))
    # median of (1, 2, never): 2, over the 3 runs that did not fail, 2 of them settled
    assert row["settling median"] == "2 (2 of 3 settled)"
    assert row["settling worst"] == NOT_SETTLED
    assert row["IAE_int median"] == "0.5" and row["IAE_int worst"] == "1 (run 2)"
    fig = figures(_campaign_table(), campaign)["distributions.png"]
    settling, iae = fig.axes
    assert settling.get_ylabel() == label("settling") == "settling (s)"
    assert iae.get_ylabel() == "IAE_int (rad s)"
    assert [t.get_text() for t in settling.get_xticklabels()] == ["A\n2 of 3 settled"]
    assert [t.get_text() for t in iae.get_xticklabels()] == ["A"]


def test_no_metric_is_named_without_saying_sum_or_integral():
    """The bare names "ISE" and "IAE" (which meant a sum in one table and an integral
    in another) are used as no metric's key or column in the code that prints or
    draws metrics; the paper's tables are under ISE_sum and IAE_sum."""
    bare = re.compile(r"""["'](ISE|IAE)["']|\b(ISE|IAE) \((sum|integral)\)""")
    files = sorted((ROOT / "studies").glob("*.py")) + [ROOT / "astftsmc" / "paper.py",
                                                       ROOT / "bench" / "run.py"]
    found = [f"{f.name}:{n}" for f in files
             for n, line in enumerate(f.read_text().splitlines(), 1) if bare.search(line)]
    assert not found, found
    from astftsmc.paper import PAPER_TABLES
    assert all(set(row) == set(PAPER_FOUR) for row in PAPER_TABLES.values())


def test_campaign_parameter_axes_have_units_and_few_ticks(fmu_dir):
    """metrics_vs_parameters.png: each parameter axis says its unit (from the FMU's
    model description) and has a few ticks without an offset (Jyy's ran together)."""
    import pyarrow as pa

    from studies.campaign_report import figures
    from studies import plots
    jyy = [0.0596, 0.0612, 0.0634, 0.0659]      # inertia values 4 digits apart
    table = pa.table({"index": [0, 1, 2, 3], "variant": ["A"] * 4, "status": ["ok"] * 4,
                      "error": [None] * 4, "plant.Jyy": jyy,
                      "IAE_int": [0.5, 0.25, 1.0, 0.7]})
    campaign = SimpleNamespace(metrics=("IAE_int",), parameters=["plant.Jyy"],
                               variants={"A": None}, path=Path("c.toml"),
                               scenario=ROOT / "scenarios" / "robustness.toml",
                               fmu_dir=fmu_dir)
    fig = figures(table, campaign)["metrics_vs_parameters.png"]
    try:
        panel = fig.axes[0]
        assert panel.get_xlabel() == "plant.Jyy (kg.m2)"
        assert panel.get_ylabel() == "IAE_int (rad s)"
        fig.canvas.draw()
        low, high = panel.get_xlim()
        ticks = [t for t in panel.get_xticklabels()          # those in view
                 if t.get_text() and low <= t.get_position()[0] <= high]
        assert 2 <= len(ticks) <= 5 and panel.xaxis.get_offset_text().get_text() == ""
    finally:
        plots.plt.close("all")
