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


def _dashboard(client):
    """The address of the cluster's Dask dashboard, or None if none is served."""
    import importlib.util
    link = client.dashboard_link if "dashboard" in (
        client.scheduler_info().get("services") or {}) else None
    if not link:
        return None
    if importlib.util.find_spec("bokeh") is None:
        link += " (its pages need bokeh, which is not installed: pip install bokeh)"
    return link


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
    from .dask_runs import BatchRunner, NoWorkers
    outcomes = [None] * len(specs)

    def emit(item):
        k, outcome = item
        outcomes[k] = outcome
        progress(sum(o is not None for o in outcomes), len(specs), outcome)

    def gave_none(task, why):         # the outcome of a run that returned none
        return task[0], Outcome(task[1], None, why, float("nan"))
    cluster = connect(scheduler, workers, lambda client: _announce_dashboard(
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


def _announce_dashboard(client, announce):
    link = _dashboard(client)
    if link and announce:
        announce(f"Dask dashboard: {link}")


# -- the paper's simulation section --------------------------------------------------

#: (scenario, variant, label) of every experiment, longest first for the workers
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
    "available): p/q = 5/3; beta gives the terminal surface the ASTFTSMC surface's "
    "error rate at 0.1 rad (astftsmc.baselines.astntsmc_beta); adaptation and alpha(0) "
    "are the case's ASTFTSMC ones. Chosen before any comparison was run.",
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


def _fmt(x):
    return "n/a" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.4g}"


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
    """Run every experiment, write ``out_dir``/report.md with figures; returns a dict
    with the outcomes, metrics and the wall time. ``progress`` and ``announce`` as
    for :func:`run_campaign`."""
    from astftsmc.paper import CASES, PAPER_TABLES

    from . import plots

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    specs = [RunSpec(str(SCENARIOS / f"{s}.toml"), v, label) for s, v, label in EXPERIMENTS]
    scenario_of = {(spec.scenario, spec.label): s
                   for spec, (s, _, _) in zip(specs, EXPERIMENTS)}
    waiting = Counter(scenario_of.values())
    finished, drawn = {}, []

    def run_finished(done, total, outcome):
        # A scenario's figures are drawn as soon as its last run is in, here, while
        # the workers run the rest: drawing is about a fifth of the CPU reproduce needs
        scenario = scenario_of[outcome.spec.scenario, outcome.spec.label]
        finished.setdefault(scenario, {})[outcome.spec.label] = outcome.rows
        waiting[scenario] -= 1
        if not waiting[scenario]:
            labels = [label for s, _, label in EXPERIMENTS if s == scenario]
            for name, fig in scenario_figures(scenario, {label: finished[scenario][label]
                                                         for label in labels}).items():
                drawn.append(plots.save(fig, out / name).name)
        if progress:
            progress(done, total, outcome)
    outcomes = run_campaign(specs, fmu_dir, workers, run_finished, announce, scheduler)
    wall = time.perf_counter() - started
    failed = [o for o in outcomes if o.error]
    runs = {}
    for (scenario, _, label), o in zip(EXPERIMENTS, outcomes):
        runs.setdefault(scenario, {})[label] = o
    metrics = {s: {label: control_metrics(o.rows) for label, o in group.items()}
               for s, group in runs.items()}
    paper_style = {s: {label: paper_metrics(o.rows, PAPER_HORIZON, PAPER_TS)
                       for label, o in group.items()} for s, group in runs.items()}

    k1 = {}
    for label in ("ASTFTSMC", "ASTFTSMC, observer not fed back"):
        r = runs["robustness"][label].rows
        t = r["time"]
        k1[label] = {ax: (float(np.mean(r[f"K1_{ax}"][(t >= 10) & (t < 20)])),
                          float(np.mean(r[f"K1_{ax}"][t >= 20])),
                          float(np.max(r[f"K1_{ax}"][t >= 20]))) for ax in AXES}

    estimates = _matched_estimate_errors(runs["case2"]["ASTFTSMC"].rows)

    lines = [
        "# The paper's simulation section, reproduced",
        "",
        f"`python -m orchestrator reproduce` ran {len(outcomes)} co-simulations on "
        f"{workers} worker processes (Dask) and drew the figures in **{wall:.0f} s** "
        f"of wall time on a "
        f"{os.cpu_count()}-core machine ({platform.platform()}).",
        "",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in versions().items())
        + f"; {git_commit()}.",
        "",
    ]
    if failed:
        lines += ["**Runs that failed:** " + "; ".join(f"{o.spec.scenario} "
                                                        f"{o.spec.label}: {o.error}"
                                                        for o in failed), ""]
    for case, table in (("case1", "Table 2"), ("case2", "Table 3")):
        lines += [f"## {table}: {case.replace('case', 'Case ')}, mean of the three angles",
                  "",
                  f"MSE and EV are means over each run's 0-{CASES[case].stop_time:g} s "
                  f"(every 1 ms row); ISE_sum and IAE_sum are, as the paper's ISE and IAE, sums over the "
                  f"{int(round(PAPER_HORIZON / PAPER_TS)) + 1} samples at 1 ms of "
                  f"0-{PAPER_HORIZON:g} s (see the ISE/MSE lines below). The table "
                  f"\"All metrics, every run\" uses each run's full horizon instead, so "
                  f"its ISE_sum and IAE_sum are not these. A run that does not cover "
                  f"a metric's window shows n/a in the paper's columns.",
                  "",
                  "| controller | metric | paper | ours | ours / paper |",
                  "|---|---|---|---|---|"]
        for label in runs[case]:
            paper = PAPER_TABLES.get((case, label))
            cover = paper_comparison(runs[case][label].rows, CASES[case].stop_time)
            for name in PAPER_FOUR:
                ours = (metrics[case][label][name][1] if name in ("MSE", "EV")
                        else paper_style[case][label][name][1])
                covered = cover["mean_covered" if name in ("MSE", "EV")
                                else "sums_covered"]
                p = paper[name] if paper and covered else None
                lines.append(f"| {label} | {name} | {_fmt(p)} | {_fmt(ours)} | "
                             f"{_fmt(ours / p) if p else 'n/a'} |")
        lines.append("")
        for label in runs[case]:
            paper = PAPER_TABLES.get((case, label))
            if paper:
                n = paper["ISE_sum"] / paper["MSE"]
                lines.append(f"- {label}: the paper's ISE/MSE = {n:.0f} samples, i.e. "
                             f"a logging step of {20.0 / n * 1e3:.3g} ms over 20 s or "
                             f"{12.0 / n * 1e3:.3g} ms over 12 s.")
        lines.append("")
    lines += ["## All metrics, every run", "",
              "Over each run's whole horizon (20 s for Cases 1 and 2, 30 s for the "
              "robustness test, not the 12 s of the sums in Tables 2 and 3): MSE, EV; "
              "ISE_int and IAE_int, time integrals; ISE_sum and IAE_sum, the paper's sums over 1 ms samples; "
              "peak |e|; settling time, the first time after which |e| stays below "
              "0.01 rad; control effort (integral of u^2); chattering index (total "
              "variation of u per second); docs/metrics.md defines each. Mean of the three angles. **not settled** as a "
              "settling time: |e| of at least one angle is still above 0.01 rad at the "
              "run's last sample (it has not settled into the band by the end of the "
              "run), so the mean over the angles has no value.", "",
              "| experiment | controller | " + " | ".join(metric_label(n) for n in DEFINITIONS)
              + " |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for case, group in metrics.items():
        for label, m in group.items():
            lines.append(f"| {case} | {label} | " + " | ".join(
                format_metric(k, m[k][1] if k in m else None) for k in DEFINITIONS)
                + " |")
    lines += ["", "## Figures", ""]
    for name in sorted(drawn):                  # Fig. 3 to Fig. 7
        lines += [f"![{name}]({name})", ""]
    lines += ["## The paper's claims, checked", ""]

    def beats(case, a, b, names=PAPER_FOUR):
        src = lambda lab, n: (metrics[case][lab][n][1] if n in ("MSE", "EV")  # noqa: E731
                              else paper_style[case][lab][n][1])
        return all(src(a, n) < src(b, n) for n in names)

    claims = [
        ("Case 1: ASTFTSMC beats ASTNTSMC on MSE, EV, ISE_sum and IAE_sum",
         beats("case1", "ASTFTSMC", "ASTNTSMC")),
        ("Case 2: ASTFTSMC beats ASTNTSMC on MSE, EV, ISE_sum and IAE_sum",
         beats("case2", "ASTFTSMC", "ASTNTSMC")),
        ("Robustness: ASTFTSMC beats ASTSMC on MSE, EV, ISE_sum and IAE_sum",
         beats("robustness", "ASTFTSMC", "ASTSMC")),
        ("Fig. 6: ASTFTSMC's torque chatters less than ASTNTSMC's in Case 1 "
         f"(chattering index {_fmt(metrics['case1']['ASTFTSMC']['chattering'][1])} vs "
         f"{_fmt(metrics['case1']['ASTNTSMC']['chattering'][1])} N m/s)",
         metrics["case1"]["ASTFTSMC"]["chattering"][1]
         < metrics["case1"]["ASTNTSMC"]["chattering"][1]),
    ]
    for text, holds in claims:
        lines.append(f"- {'holds' if holds else 'DOES NOT HOLD'}: {text}")
    lines += ["", "Fig. 4, K1 in the robustness test (mean over 10-20 s, mean and max "
              "after 20 s):", ""]
    for label, per_axis in k1.items():
        lines.append(f"- {label}: " + "; ".join(
            f"{ax} {a:.3g} -> {b:.3g} (max {c:.3g})" for ax, (a, b, c) in per_axis.items()))
    lines += ["", "With the observer not fed back the disturbance of 0.5 after 20 s must be "
              "rejected by the super-twisting terms alone, so K1 rises, as in the "
              "paper's Fig. 4; with it fed back the observer cancels the disturbance and "
              "K1 stays at its floor.", "",
              "## What the co-simulated observer estimates", "",
              "In Case 2 after 2 s, max |d2_hat - d2| is "
              + ", ".join(f"{ax} {_fmt(v)}" for ax, v in estimates["d2"].items())
              + " rad/s2 against a disturbance amplitude of 0.05, and |d2_hat - (d2 + "
              "d2_hold)| is " + ", ".join(f"{ax} {_fmt(v)}" for ax, v in
                                          estimates["lumped"].items())
              + " (RMS " + ", ".join(f"{_fmt(v)}" for v in estimates["lumped_rms"].values())
              + " against " + ", ".join(f"{_fmt(v)}" for v in estimates["d2_rms"].values())
              + " to d2). Inside a communication step the controller runs on while the "
              "plant holds the torque of the communication point, so channel 2 of the "
              "observer (told the commanded acceleration) sees d2 plus the held "
              "torque's acceleration error d2_hold (a controller output) and estimates "
              "their sum; the law subtracts it, which compensates the hold as well. "
              "`observer_torque = \"applied\"` makes d2_hat follow d2 (3e-4) at the "
              "price of a tracking error about 100 times larger (README, \"What the "
              "observer estimates\").", "",
              "## Where we differ from the paper", "",
              "- The ASTNTSMC numbers are ours for the literature-form law with "
              "rule-based gains; the paper's own ASTNTSMC law and gains are not "
              "published, so its rows compare a different controller. The ratio column "
              "says how far apart they are; the ranking, not the value, is the claim "
              "tested.",
              "- ISE_sum and IAE_sum depend on the paper's unstated logging; MSE and EV do not, "
              "and those are the ones held to the paper (factor 1.5).",
              f"- ASTFTSMC's Case 1 and Case 2 errors are nearly the same (MSE "
              f"{_fmt(metrics['case1']['ASTFTSMC']['MSE'][1])} and "
              f"{_fmt(metrics['case2']['ASTFTSMC']['MSE'][1])}): the observer cancels "
              f"either disturbance and the initial transient dominates. The paper's "
              f"Table 2 MSE is {_fmt(PAPER_TABLES[('case1', 'ASTFTSMC')]['MSE'])}, "
              f"its Table 3 {_fmt(PAPER_TABLES[('case2', 'ASTFTSMC')]['MSE'])}.",
              f"- The everyday cascaded PID, which the paper does not show, has MSE "
              f"{_fmt(metrics['case1']['cascaded PID']['MSE'][1])} in Case 1 and "
              f"{_fmt(metrics['case2']['cascaded PID']['MSE'][1])} in Case 2 (ASTNTSMC: "
              f"{_fmt(metrics['case1']['ASTNTSMC']['MSE'][1])}, "
              f"{_fmt(metrics['case2']['ASTNTSMC']['MSE'][1])}), with the smoothest "
              f"torque of all (chattering "
              f"{_fmt(metrics['case1']['cascaded PID']['chattering'][1])} N m/s in Case "
              f"1); the mismatched disturbance of Case 2 is where the observer pays.",
              "", "## Settings and assumptions", ""]
    lines += [f"- {a}" for a in ASSUMPTIONS]
    lines += ["", "Scenario files: " + ", ".join(f"`scenarios/{s}.toml`" for s in runs)
              + " (variants in their `[variants.*]` tables).", ""]
    (out / "report.md").write_text("\n".join(lines))
    summary = {"wall_time_s": wall, "workers": workers, "claims": {t: h for t, h in claims},
               "metrics": metrics, "paper_style": paper_style, "K1": k1,
               "failed": [f"{o.spec.label}: {o.error}" for o in failed]}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return {"outcomes": runs, "metrics": metrics, "paper_style": paper_style,
            "matched_estimates": estimates,
            "wall_time": wall, "claims": claims, "K1": k1}
