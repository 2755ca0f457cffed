"""The paper's simulation section reproduced (issue: baselines and comparative study):
the claims of Figs. 4 and 6 and Tables 2 and 3, the report, and the compare command.
One reproduce campaign (19 co-simulations on 2 Dask worker processes: comparison (a)
as the paper gives it, (b) every controller tuned with the same budget) feeds every
test here."""


import numpy as np
import pytest

from astftsmc.paper import PAPER_TABLES
from studies.metrics import control_metrics
from studies.study import SCENARIOS, reproduce

from independent import orchestrator_cli

AXES = ("phi", "theta", "psi")


@pytest.fixture(scope="module")
def study(tmp_path_factory, fmu_dir):
    out = tmp_path_factory.mktemp("reproduce")
    return out, reproduce(out, fmu_dir, workers=2)


def mean(study, case, label, name, paper_style=False):
    table = study[1]["paper_style" if paper_style else "metrics"]
    return table[case][label][name][1]


def test_every_run_completed_the_horizon(study):
    for case, runs in study[1]["outcomes"].items():
        for label, o in runs.items():
            assert o.error is None, (case, label, o.error)
            assert o.rows["time"][-1] == (30.0 if case == "robustness" else 20.0)


@pytest.mark.parametrize("case, ours, theirs", [("case1", "ASTFTSMC", "ASTNTSMC"),
                                                ("case2", "ASTFTSMC", "ASTNTSMC"),
                                                ("robustness", "ASTFTSMC", "ASTSMC")])
def test_the_proposed_controller_wins_on_all_four_paper_metrics(study, case, ours,
                                                                theirs):
    for name in ("MSE", "EV"):
        assert mean(study, case, ours, name) < mean(study, case, theirs, name), name
    for name in ("ISE_sum", "IAE_sum"):
        assert mean(study, case, ours, name, True) < mean(study, case, theirs, name, True)


def test_fig6_proposed_torque_chatters_less_than_astntsmc_in_case1(study):
    assert mean(study, "case1", "ASTFTSMC", "chattering") < \
        mean(study, "case1", "ASTNTSMC", "chattering")


def test_fig4_K1_rises_after_20s_only_without_observer_feedback(study):
    runs = study[1]["outcomes"]["robustness"]
    for label, rises in (("ASTFTSMC, observer not fed back", True), ("ASTFTSMC", False)):
        r = runs[label].rows
        t = r["time"]
        for ax in AXES:
            before = np.mean(r[f"K1_{ax}"][(t >= 10) & (t < 20)])
            after = np.mean(r[f"K1_{ax}"][t >= 20])
            if rises:
                assert after > 1.5 * before, (label, ax, before, after)
            else:        # fed back: the observer cancels the 0.5 disturbance
                assert np.max(r[f"K1_{ax}"][t >= 20]) < 0.8 + 0.05, (label, ax)


def test_case2_mse_and_ev_within_a_factor_1_5_of_table_3(study):
    for name in ("MSE", "EV"):
        ratio = mean(study, "case2", "ASTFTSMC", name) / \
            PAPER_TABLES[("case2", "ASTFTSMC")][name]
        assert 1 / 1.5 < ratio < 1.5, (name, ratio)


def test_report_has_tables_figures_claims_and_time(study):
    out, result = study
    text = (out / "report.md").read_text()
    for needle in ("## Table 2", "## Table 3", "| ASTFTSMC | MSE | 9.98e-05 |",
                   "logging step", "## Settings and assumptions", "literature form",
                   "of wall time", "Fig. 4", "## Against the paper: Case 1 beside Case 2",
                   "| claim | whose | (a) as the paper gives it | (b) equal tuning budget |"):
        assert needle in text, needle
    versions = next(line for line in text.splitlines() if line.startswith("Versions:"))
    assert "; git " in versions or "; not a git checkout" in versions
    assert "**not settled** as a settling time" in text
    assert "uses each run's full horizon instead" in text    # beside Tables 2 and 3
    assert "sums over the 12001 samples at 1 ms of 0-12 s" in text
    for n in (3, 4, 5, 6, 7):
        png = next(out.glob(f"fig{n}_*.png"))
        assert png.stat().st_size > 30_000 and f"]({png.name})" in text
    assert result["wall_time"] > 0


def test_report_tables_use_the_defined_metric_names(study):
    """reproduce's tables name each metric as studies.metrics.DEFINITIONS does (the
    paper's ISE and IAE as ISE_sum and IAE_sum), each cell is its definition's value
    of the run, and a settling time that never came is "not settled"."""
    from studies.metrics import DEFINITIONS, NOT_SETTLED, PAPER_FOUR, label
    out, result = study
    lines = (out / "report.md").read_text().splitlines()
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines
            if line.startswith("| ") and not line.startswith("|---")]
    # Tables 2 and 3: controller, metric, paper, then ours and the ratio in (a), (b)
    paper_rows = [r for r in rows if len(r) == 7 and r[1] != "metric"]
    assert {r[1] for r in paper_rows} == set(PAPER_FOUR)
    header = next(r for r in rows if r[:3] == ["comparison", "experiment", "controller"])
    assert header[3:] == [label(n) for n in DEFINITIONS]
    metrics = {"paper": result["metrics"], "equal": result["equal_budget"]["metrics"]}
    every = [r for r in rows if len(r) == len(header) and r is not header
             and r[0] in metrics]
    assert len(every) == sum(len(g) for c in metrics.values() for g in c.values())
    for r in every:
        m = metrics[r[0]][r[1]][r[2]]
        for name, cell in zip(DEFINITIONS, r[3:]):
            if cell == NOT_SETTLED:
                assert name == "settling" and np.isnan(m[name][1])
            else:
                assert float(cell) == pytest.approx(m[name][1], rel=5e-4), (r[:2], name)


def test_control_metrics_by_hand():
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    r = np.zeros(5, dtype=[(n, float) for n in ("time", "phi", "theta", "psi", "phi_ref",
                                                  "theta_ref", "psi_ref", "u_phi",
                                                  "u_theta", "u_psi")])
    r["time"] = t
    r["phi"] = [0.2, 0.05, 0.0, 0.005, 0.0]
    r["u_phi"] = [1.0, -1.0, 1.0, 1.0, 0.0]
    m = control_metrics(r, band=0.01)
    assert m["peak"][0][0] == 0.2
    assert m["settling"][0][0] == 1.0          # last |e| > 0.01 at t = 0.5
    assert m["settling"][0][1] == 0.0          # never outside the band
    assert m["ISE_int"][0][0] == pytest.approx(0.5 * (0.04 / 2 + 0.0025 + 0 + 0.000025))
    assert m["IAE_int"][0][0] == pytest.approx(0.5 * (0.2 / 2 + 0.05 + 0 + 0.005))
    assert m["ISE_sum"][0][0] == pytest.approx(0.04 + 0.0025 + 0.000025)
    assert m["chattering"][0][0] == pytest.approx((2 + 2 + 0 + 1) / 2.0)
    assert m["effort"][0][0] == pytest.approx(0.5 * (0.5 + 1 + 1 + 1 + 0))
    sub = control_metrics(r, start=1.0)
    assert sub["peak"][0][0] == 0.005


def test_compare_command_writes_table_and_figures(tmp_path, fmu_dir):
    p = orchestrator_cli("compare",
                         str(SCENARIOS / "case1.toml"), "--controllers",
                         "ASTFTSMC,ASTNTSMC,CascadedPID", "--stop-time", "0.3",
                         "--workers", "1", "--fmu-dir", str(fmu_dir), "--output-dir",
                         str(tmp_path))
    assert p.returncode == 0, p.stderr
    table = (tmp_path / "metrics.md").read_text()
    for label in ("ASTFTSMC", "ASTNTSMC", "CascadedPID"):
        assert f"| {label} |" in table
    for name in ("angle", "error", "torque"):
        assert (tmp_path / f"{name}.png").stat().st_size > 20_000
    bad = orchestrator_cli("compare",
                           str(SCENARIOS / "case1.toml"), "--controllers", "LQR",
                           "--fmu-dir", str(fmu_dir))
    assert bad.returncode == 1 and "no controller 'LQR'" in bad.stderr
    assert "Traceback" not in bad.stderr
    # progress when piped: one plain line per finished run
    assert "1/3 runs done, ~" in p.stderr and "3/3 runs done, all in" in p.stderr


def test_compare_on_dask_workers_prints_progress_and_the_dashboard(tmp_path, fmu_dir):
    p = orchestrator_cli("compare",
                         str(SCENARIOS / "case1.toml"), "--controllers",
                         "ASTFTSMC,CascadedPID", "--stop-time", "0.1", "--workers", "2",
                         "--fmu-dir", str(fmu_dir), "--output-dir", str(tmp_path))
    assert p.returncode == 0, p.stderr
    assert "Dask dashboard: http://" in p.stderr
    assert "1/2 runs done, ~" in p.stderr and "2/2 runs done" in p.stderr


def test_report_says_what_the_co_simulated_observer_estimates(study):
    """The report's Case 2 figures of d2_hat, from the reproduce run: what
    tests/test_observer_torque.py measures on its own run of the same scenario
    (d2_hat 5 to 10 times closer to d2 + d2_hold than to d2 in RMS; max distance to
    the lumped term 4.53e-2, to d2 0.062)."""
    from test_observer_torque import LUMPED_MAX
    out, result = study
    e = result["matched_estimates"]
    for ax in AXES:
        assert e["lumped_rms"][ax] < e["d2_rms"][ax] / 4, ax
        assert e["lumped"][ax] < 1.1 * LUMPED_MAX, ax
        assert 0.05 < e["d2"][ax] < 0.07, ax        # measured 0.059 / 0.059 / 0.062
    text = (out / "report.md").read_text()
    assert "## What the co-simulated observer estimates" in text
    assert f"phi {e['lumped']['phi']:.4g}" in text


#: Tuned ASTNTSMC (astftsmc.paper.ASTNTSMC_TUNED) over the paper's rows, measured at
#: the tuning: Case 1 MSE 0.9282, EV 1.0938; Case 2 MSE 0.9920, EV 0.9921 (the rule's
#: gains before: 5.12, 3.99, 7.79, 7.88). Bounds: those +-2 % (the co-simulation is
#: deterministic here; the margin is for another platform's libm).
TUNED_ASTNTSMC_RATIOS = {("case1", "MSE"): 0.9282, ("case1", "EV"): 1.0938,
                         ("case2", "MSE"): 0.9920, ("case2", "EV"): 0.9921}


@pytest.mark.parametrize("case, name", sorted(TUNED_ASTNTSMC_RATIOS))
def test_tuned_astntsmc_scores_the_papers_rows_of_it(study, case, name):
    """Issue 24: the baseline as strong as its paper: MSE and EV within 15 % of the
    paper's Table 2 and 3 rows of ASTNTSMC, over the study's windows."""
    ratio = mean(study, case, "ASTNTSMC", name) / PAPER_TABLES[(case, "ASTNTSMC")][name]
    assert 1 / 1.15 < ratio < 1.15, ratio
    assert ratio == pytest.approx(TUNED_ASTNTSMC_RATIOS[case, name], rel=0.02)


def test_every_claim_is_checked_in_both_comparisons_as_the_report_says(study):
    """Each claim's verdict in (a) and (b), recomputed here from the runs' rows with
    control_metrics, and the report's row saying the same."""
    from studies.metrics import paper_metrics
    out, result = study
    text = (out / "report.md").read_text()
    sources = {"paper": result["outcomes"], "equal": result["equal_budget"]["outcomes"]}
    assert set(sources["equal"]) == {"robustness", "case1", "case2"}
    claims = result["claims_by_comparison"]
    assert len(claims) >= 11
    assert result["claims"] == [(t, h["paper"]) for t, _, h in claims]
    for (claim, whose, holds), (_, _, case, ours, theirs, names) in zip(
            claims, __import__("studies.paper_report").paper_report.CLAIMS):
        verdicts = []
        for key, runs in sources.items():
            def m(label, n):
                rows = runs[case][label].rows
                if n in ("ISE_sum", "IAE_sum"):  # the Tables': sums over 0-12 s at 1 ms
                    return paper_metrics(rows, 12.0, 1e-3)[n][1]
                return control_metrics(rows)[n][1]
            verdict = all(m(ours, n) < m(theirs, n) for n in names)
            assert holds[key] is verdict, (claim, key)
            verdicts.append("holds" if verdict else "DOES NOT HOLD")
        row = next(line for line in text.splitlines() if line.startswith(f"| {claim} |"))
        cells = [c.strip().split(" (")[0] for c in row.split("|")[3:5]]
        assert cells == verdicts, row
    # the paper's own four claims hold as the paper gives it (comparison (a))
    assert all(h["paper"] for _, whose, h in claims[:4])
