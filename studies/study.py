"""Campaigns: many runs of scenario variants, in parallel processes on Dask.

All pythonfmu FMUs of a process share one interpreter and its GIL, so parallel runs
need processes: a local Dask cluster of single-threaded worker processes (or, with
``workers=1``, this process). Each run's rows come back to the caller.

:func:`reproduce` is the paper's simulation section as one campaign: the
experiments, the metrics against Tables 2 and 3, the figures 3 to 7, written as a
Markdown report with PNG figures.
"""

import json
import os
import platform
import subprocess
import time
from collections import Counter
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from orchestrator.api import run
from .metrics import (AXES, DEFINITIONS, PAPER_FOUR, format_metric,
                      label as metric_label, PAPER_SUM_HORIZON, PAPER_TS, control_metrics,
                      paper_comparison, paper_metrics)
from orchestrator.recording import unqualified, versions
from orchestrator.scenario import DEFAULT_FMU_DIR, load

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: a scenario, optionally one of its variants."""
    scenario: str
    variant: str | None = None
    label: str = ""
    overrides: dict = field(default_factory=dict)


@dataclass
class Outcome:
    spec: RunSpec
    rows: object          # port-named structured array (see recording.unqualified)
    error: str | None
    wall_time: float


def run_spec(spec: RunSpec, fmu_dir=DEFAULT_FMU_DIR) -> Outcome:
    """Run one spec here (also what each Dask worker executes)."""
    system = load(spec.scenario, fmu_dir)
    if spec.variant:
        system = system.with_variant(spec.variant)
    result = run(system, **spec.overrides)
    return Outcome(spec, unqualified(result.rows), None if result.error is None
                   else str(result.error), result.wall_time)


def run_campaign(specs, fmu_dir=DEFAULT_FMU_DIR, workers=2, progress=None,
                 announce=None, scheduler=None):
    """Outcomes of all specs, in their order; ``workers`` processes (1: this one), or
    the workers of the Dask cluster at ``scheduler``.

    ``progress(done, total, outcome)`` is called as each run finishes (in the order
    they finish); ``announce(text)`` once with the Dask dashboard's address, when a
    cluster serves one."""
    specs = list(specs)
    for spec in specs:      # a mistake is reported here, before any worker starts
        system = load(spec.scenario, fmu_dir)
        if spec.variant:
            system.with_variant(spec.variant)
    progress = progress or (lambda done, total, outcome: None)
    if workers <= 1 and not scheduler:
        outcomes = []
        for spec in specs:
            outcomes.append(run_spec(spec, fmu_dir))
            progress(len(outcomes), len(specs), outcomes[-1])
        return outcomes
    from .campaign import CampaignError, connect
    from .dask_runs import BatchRunner, NoWorkers, announce_dashboard
    outcomes = [None] * len(specs)

    def emit(item):
        k, outcome = item
        outcomes[k] = outcome
        progress(sum(o is not None for o in outcomes), len(specs), outcome)

    def gave_none(task, why):         # the outcome of a run that returned none
        return task[0], Outcome(task[1], None, why, float("nan"))
    cluster = connect(scheduler, workers, lambda client: announce_dashboard(
        client, announce))
    try:
        BatchRunner(cluster, partial(run_specs, fmu_dir=str(fmu_dir)), emit, gave_none,
                    gave_none, announce or (lambda text: None)).run(
            [task] for task in enumerate(specs))
    except NoWorkers as e:
        raise CampaignError(str(e)) from None
    finally:
        cluster.close()
    return outcomes


def run_specs(batch, fmu_dir=DEFAULT_FMU_DIR):
    """[(k, outcome)] of a batch of (k, spec) (one Dask task)."""
    return [(k, run_spec(spec, fmu_dir)) for k, spec in batch]


# -- the paper's simulation section --------------------------------------------------

#: (scenario, variant, label) of every experiment of comparison (a), as the paper
#: gives it (the paper's gains, ASTNTSMC tuned to the paper's rows of it)
EXPERIMENTS = (
    ("robustness", None, "ASTFTSMC"),
    ("robustness", "ASTFTSMC-no-feedback", "ASTFTSMC, observer not fed back"),
    ("robustness", "ASTSMC", "ASTSMC"),
    ("robustness", "CascadedPID", "cascaded PID"),
    ("case1", None, "ASTFTSMC"),
    ("case1", "ASTNTSMC", "ASTNTSMC"),
    ("case1", "CascadedPID", "cascaded PID"),
    ("case2", None, "ASTFTSMC"),
    ("case2", "ASTNTSMC", "ASTNTSMC"),
    ("case2", "CascadedPID", "cascaded PID"),
)
#: Comparison (b), equal tuning budget: every controller with the gains ``tune``
#: found with the same budget on the same cost (studies.equal_budget, which
#: regenerates the scenarios' [variants.*-tuned] tables)
EQUAL_BUDGET_EXPERIMENTS = tuple(
    (s, f"{label.replace('cascaded PID', 'CascadedPID')}-tuned", label)
    for s, labels in (("robustness", ("ASTFTSMC", "ASTSMC", "cascaded PID")),
                      ("case1", ("ASTFTSMC", "ASTNTSMC", "cascaded PID")),
                      ("case2", ("ASTFTSMC", "ASTNTSMC", "cascaded PID")))
    for label in labels)
COMPARISON_EXPERIMENTS = {"paper": EXPERIMENTS, "equal": EQUAL_BUDGET_EXPERIMENTS}
#: The scenarios, longest run first (the workers finish together)
_LONGEST_FIRST = ("robustness", "case1", "case2")

#: The logging of the paper's sums (ISE/MSE ~ 12,000: 12 s at 1 ms,
#: docs/mathematics.md section 5).
PAPER_HORIZON = PAPER_SUM_HORIZON
ROOT = Path(__file__).resolve().parent.parent


def git_commit(root=ROOT):
    """"git <commit>" of the checkout this code runs from (", with uncommitted
    changes" if tracked files differ from it), or "not a git checkout"."""
    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True,
                              text=True, timeout=20)
    try:
        top = git("rev-parse", "--show-toplevel")
        if top.returncode or Path(top.stdout.strip()).resolve() != Path(root).resolve():
            return "not a git checkout"
        commit = git("rev-parse", "HEAD").stdout.strip()
        dirty = git("status", "--porcelain", "--untracked-files=no").stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "not a git checkout"
    if not commit:
        return "not a git checkout"
    return f"git {commit}" + (", with uncommitted changes" if dirty else "")

ASSUMPTIONS = (
    "Initial rates x2(0) = 0; observer states z10 = x1(0), z20 = x2(0), the rest 0; "
    "super-twisting w(0) = 0 (docs/mathematics.md, sections 2-3).",
    "Robustness test: horizon 30 s, initial angles (1, 0.5, 1), observer gains as in "
    "Case 1 (docs/mathematics.md, section 5).",
    "ASTSMC's linear surface gain c = q (the paper gives none).",
    "ASTNTSMC in the standard literature form (the original authors' exact law was not "
    "available): p/q = 5/3; beta, mu, Km and eps tuned by `tune` to the paper's own "
    "Table 2 and 3 rows of it (MSE and EV, astftsmc.paper.ASTNTSMC_TUNED), never "
    "against the proposed controller; om1, l1, eta and alpha(0) are the case's "
    "ASTFTSMC ones. The rule before (astftsmc.paper.astntsmc_rule_settings) scored 4 to "
    "8 times the paper's errors.",
    "Cascaded PID: angle P, rate PI with reference feed-forward, torque J a per axis; "
    "critically damped at the ASTFTSMC surface's q (astftsmc.baselines.pid_gains).",
    "MSE and EV are means over all samples of the run at 1 ms (20 s for Cases 1 and "
    "2); ISE_sum and IAE_sum, like the paper's ISE and IAE, are sums over the "
    "samples of the first 12 s at 1 ms, since the paper's ISE/MSE ~ 12,000 in every "
    "row.",
    "Every experiment is a co-simulation of the FMUs: Gauss-Seidel at 1 ms, RK4 at "
    "1e-4 s inside the plant and the controller, the controller ramping its inputs "
    "over each step (input_interpolation = 1). The paper used MATLAB/Simulink with "
    "unstated solver settings.",
)


def paper_figures(rows):
    """The paper's Figs. 3 to 7 from {scenario: {label: port-named rows}} (the labels
    of :data:`EXPERIMENTS`): {file name: matplotlib figure}."""
    figures = {}
    for scenario, group in rows.items():
        figures.update(scenario_figures(scenario, group))
    return figures


def scenario_figures(scenario, rows):
    """The paper's figures of one scenario ("robustness": Figs. 3 and 4, "case1": 5
    and 6, "case2": 7) from {label: port-named rows}: {file name: figure}."""
    from astftsmc.paper import ROBUSTNESS

    from . import plots
    if scenario == "robustness":
        steps = [(t_k, f"$d_2$ amplitude {a_k:g}")
                 for t_k, a_k in ROBUSTNESS.d2[0].schedule]
        return {
            "fig3_robustness_tracking.png": plots.tracking_figure(
                rows, "Fig. 3: robustness test, attitude and |tracking error| "
                "(grey bars: the disturbance amplitude steps)", events=steps),
            "fig4_robustness_K1.png": plots.overlay_figure(
                {k: v for k, v in rows.items() if k.startswith("ASTFTSMC")},
                "gain", "Fig. 4: robustness test, adaptive gain K1 of ASTFTSMC",
                events=steps)}
    if scenario == "case1":
        return {
            "fig5_case1_tracking.png": plots.tracking_figure(
                rows, "Fig. 5: Case 1, attitude and |tracking error|"),
            "fig6_case1_torques.png": plots.overlay_figure(
                {k: v for k, v in rows.items() if k != "cascaded PID"}, "torque",
                "Fig. 6: Case 1, control signals", steady_after=2.0)}
    if scenario == "case2":
        return {
            "fig7_case2_tracking.png": plots.tracking_figure(
                rows, "Fig. 7: Case 2 (mismatched disturbance), attitude and "
                "|tracking error|")}
    return {}


def _matched_estimate_errors(rows, after=2.0):
    """Per axis after ``after`` s: max |d2_hat - d2| and max |d2_hat - (d2 + d2_hold)|
    (the lumped matched disturbance the co-simulated observer estimates), and their
    RMS."""
    late = rows["time"] >= after
    out = {"d2": {}, "lumped": {}, "d2_rms": {}, "lumped_rms": {}}
    for ax in AXES:
        to_d2 = (rows[f"d2_hat_{ax}"] - rows[f"d2_{ax}"])[late]
        to_lumped = to_d2 - rows[f"d2_hold_{ax}"][late]
        out["d2"][ax], out["lumped"][ax] = float(np.max(np.abs(to_d2))), \
            float(np.max(np.abs(to_lumped)))
        out["d2_rms"][ax] = float(np.sqrt(np.mean(to_d2 ** 2)))
        out["lumped_rms"][ax] = float(np.sqrt(np.mean(to_lumped ** 2)))
    return out


def reproduce(out_dir, fmu_dir=DEFAULT_FMU_DIR, workers=2, progress=None,
              announce=None, scheduler=None):
    """Run every experiment of both comparisons, write ``out_dir``/report.md with
    figures; returns a dict with the outcomes, metrics, claims and the wall time of
    comparison (a) at the top, comparison (b)'s outcomes and metrics under
    "equal_budget" and [(claim, whose, {comparison: holds})] under
    "claims_by_comparison".
    ``progress`` and ``announce`` as for :func:`run_campaign`."""
    from . import paper_report
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    runs, drawn = _run_comparisons(out, fmu_dir, workers, progress, announce, scheduler)
    wall = time.perf_counter() - started
    scores = {key: score(group) for key, group in runs.items()}
    claims = paper_report.check_claims(scores)
    k1 = _k1(runs["paper"]["robustness"])
    estimates = _matched_estimate_errors(runs["paper"]["case2"]["ASTFTSMC"].rows)
    failed = [o for group in runs.values() for by_label in group.values()
              for o in by_label.values() if o.error]
    text = _report(runs, scores, claims, k1, estimates, drawn, wall, workers, failed)
    (out / "report.md").write_text(text)
    summary = {"wall_time_s": wall, "workers": workers,
               "claims": {t: h for t, _, h in claims}, "scores": scores, "K1": k1,
               "failed": [f"{o.spec.label}: {o.error}" for o in failed]}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return {"outcomes": runs["paper"], "metrics": scores["paper"]["metrics"],
            "paper_style": scores["paper"]["paper_style"],
            "equal_budget": {"outcomes": runs["equal"], **scores["equal"]},
            "matched_estimates": estimates, "wall_time": wall,
            # (claim, holds in (a)), as the command line prints them; every
            # comparison's verdicts in "claims_by_comparison"
            "claims": [(t, h["paper"]) for t, _, h in claims],
            "claims_by_comparison": claims, "K1": k1}


def _run_comparisons(out, fmu_dir, workers, progress, announce, scheduler):
    """{comparison: {scenario: {label: Outcome}}} of every experiment of
    :data:`COMPARISON_EXPERIMENTS`, longest first, and the names of the figures drawn
    (comparison (a)'s, each scenario's as soon as its last run is in)."""
    from . import plots
    keyed = sorted(((key, *e) for key, group in COMPARISON_EXPERIMENTS.items()
                    for e in group), key=lambda e: _LONGEST_FIRST.index(e[1]))
    specs = [RunSpec(str(SCENARIOS / f"{s}.toml"), v, label) for _, s, v, label in keyed]
    where = {(spec.scenario, spec.variant): (key, s) for spec, (key, s, _, _)
             in zip(specs, keyed)}
    waiting = Counter(where.values())
    finished, drawn = {}, []

    def run_finished(done, total, outcome):
        # a scenario's figures are drawn as soon as its last run is in, here, while
        # the workers run the rest: drawing is about a fifth of the CPU reproduce needs
        key, scenario = where[outcome.spec.scenario, outcome.spec.variant]
        finished.setdefault((key, scenario), {})[outcome.spec.label] = outcome.rows
        waiting[key, scenario] -= 1
        if key == "paper" and not waiting[key, scenario]:
            rows = {label: finished[key, scenario][label]
                    for s, _, label in EXPERIMENTS if s == scenario}
            for name, fig in scenario_figures(scenario, rows).items():
                drawn.append(plots.save(fig, out / name).name)
        if progress:
            progress(done, total, outcome)
    outcomes = run_campaign(specs, fmu_dir, workers, run_finished, announce, scheduler)
    runs = {key: {} for key in COMPARISON_EXPERIMENTS}
    for (key, scenario, _, label), o in zip(keyed, outcomes):
        runs[key].setdefault(scenario, {})[label] = o
    for key, group in COMPARISON_EXPERIMENTS.items():    # the order of the tables
        order = list(dict.fromkeys(s for s, _, _ in group))
        runs[key] = {s: {label: runs[key][s][label] for s2, _, label in group
                         if s2 == s} for s in order}
    return runs, drawn


def score(runs):
    """The metrics of {scenario: {label: Outcome}} (studies.paper_report's score)."""
    return {"metrics": {s: {label: control_metrics(o.rows) for label, o in group.items()}
                        for s, group in runs.items()},
            "paper_style": {s: {label: paper_metrics(o.rows, PAPER_HORIZON, PAPER_TS)
                                for label, o in group.items()}
                            for s, group in runs.items()}}


def _k1(robustness):
    """Per ASTFTSMC run of the robustness test and axis: K1's mean over 10-20 s, its
    mean and its max after 20 s."""
    k1 = {}
    for label in ("ASTFTSMC", "ASTFTSMC, observer not fed back"):
        r = robustness[label].rows
        t = r["time"]
        k1[label] = {ax: (float(np.mean(r[f"K1_{ax}"][(t >= 10) & (t < 20)])),
                          float(np.mean(r[f"K1_{ax}"][t >= 20])),
                          float(np.max(r[f"K1_{ax}"][t >= 20]))) for ax in AXES}
    return k1


def _report(runs, scores, claims, k1, estimates, drawn, wall, workers, failed):
    """The text of report.md."""
    from astftsmc.paper import CASES, PAPER_TABLES

    from . import paper_report as pr
    n = sum(len(g) for group in runs.values() for g in group.values())
    lines = [
        "# The paper's simulation section, reproduced", "",
        f"`python -m orchestrator reproduce` ran {n} co-simulations on "
        f"{workers} worker processes (Dask) and drew the figures in **{wall:.0f} s** "
        f"of wall time on a {os.cpu_count()}-core machine ({platform.platform()}).", "",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in versions().items())
        + f"; {git_commit()}.", "",
        "Two comparisons: **" + pr.COMPARISONS["paper"] + "** (the paper's gains for "
        "ASTFTSMC and ASTSMC, ASTNTSMC tuned to the paper's own rows of it), and **"
        + pr.COMPARISONS["equal"] + "** (every controller tuned by `tune` with the "
        "same budget on the same cost: `python -m studies.equal_budget`, "
        "docs/tuning.md).", ""]
    if failed:
        lines += ["**Runs that failed:** " + "; ".join(
            f"{o.spec.scenario} {o.spec.label}: {o.error}" for o in failed), ""]
    labels = {case: list(runs["paper"][case]) for case in ("case1", "case2")}
    lines += pr.claims_section(scores, claims)
    lines += pr.tables_section(scores, labels, {c: CASES[c].stop_time for c in labels},
                               PAPER_TABLES, PAPER_HORIZON, PAPER_TS)
    lines += pr.ratios_section(scores["paper"], PAPER_TABLES)
    lines += pr.all_metrics_section(scores)
    lines += ["## Figures", "", "Comparison (a).", ""]
    for name in sorted(drawn):                  # Fig. 3 to Fig. 7
        lines += [f"![{name}]({name})", ""]
    lines += pr.k1_section(k1) + pr.observer_section(estimates)
    lines += pr.differences_section(scores["paper"], PAPER_TABLES)
    lines += ["## Settings and assumptions", ""] + [f"- {a}" for a in ASSUMPTIONS]
    lines += ["", "Scenario files: " + ", ".join(f"`scenarios/{s}.toml`" for s in
                                                  runs["paper"])
              + " (variants in their `[variants.*]` tables).", ""]
    return "\n".join(lines)
