"""The quadrotor study's sub-commands of ``python -m orchestrator`` (added by
:data:`orchestrator.cli.FRONT_ENDS`) and what ``run`` prints and draws of a
closed-loop result.

- ``reference CASE`` runs the monolithic reference simulation of one of the paper's
  cases, with the outputs of ``run``.
- ``compare`` and ``reproduce`` run campaigns (the paper's study) on Dask workers,
  with progress on stderr.
"""

import math
import sys
import time
from pathlib import Path

from astftsmc.paper import CASES, PAPER_TABLES
from orchestrator.cli import FMU_DIR_HELP, _check_plot, _fail, _finite
from orchestrator.progress import RunProgress
from orchestrator.recording import numeric, unqualified, write

from .metrics import AXES, DEFINITIONS, PAPER_FOUR, PAPER_SUM_HORIZON, paper_comparison


def _span(t0, t1):
    return f"{t0:g}-{t1:g} s"


def _sample_time(ts):
    """The spacing of the samples a metric is over, in ms ("2 ms"), as measured on
    the rows (:func:`studies.metrics.paper_metrics`), never assumed."""
    return "n/a" if math.isnan(ts) else f"{ts * 1e3:.6g} ms"


def _print_metrics(result, case_name, out, controller="ASTFTSMC", changed=()):
    """The paper's four metrics of a closed-loop result, beside the paper's Table 2 or
    3 only where the run covers the window the paper's value is taken over (see
    :func:`studies.metrics.paper_comparison`)."""
    case = CASES.get(case_name)
    paper = PAPER_TABLES.get((case_name, controller))
    c = paper_comparison(result, case.stop_time if case else None)
    table = {("case1", "ASTFTSMC"): "Table 2", ("case1", "ASTNTSMC"): "Table 2",
             ("case2", "ASTFTSMC"): "Table 3", ("case2", "ASTNTSMC"): "Table 3"}.get(
                 (case_name, controller), "the paper")
    mean_window, sums = c["mean_window"], c["sums"]
    print(f"tracking metrics, mean of {', '.join(AXES)} "
          f"(MSE, EV over {_span(*mean_window)}, {c['mean']['samples']} rows; ISE_sum, "
          f"IAE_sum as the paper's sums over {sums['samples']} samples, "
          f"Ts = {_sample_time(sums['sample_time'])}, {_span(*c['sum_window'])}):",
          file=out)
    for name in PAPER_FOUR:
        means = name in ("MSE", "EV")
        value = (c["mean"] if means else sums)[name][1]
        line = f"  {name:7s} {value:11.4e}"
        if paper and c["mean_covered" if means else "sums_covered"]:
            line += f"   paper {paper[name]:11.4e}   ratio {value / paper[name]:6.3f}"
        print(line, file=out)
    if not paper:
        return
    if not (c["mean_covered"] and c["sums_covered"]):
        which = ("MSE and EV" if c["sums_covered"] else
                 "ISE_sum and IAE_sum" if c["mean_covered"] else "any metric")
        print(f"not compared with {table} for {which}: the paper's MSE and EV are "
              f"over {_span(0, case.stop_time)} (the case's horizon), its ISE and IAE "
              f"over {_span(0, PAPER_SUM_HORIZON)} at 1 ms; this run covers "
              f"{_span(*c['span'])}"
              + (f" ({c['why']})" if c["why"] else "") + ".", file=out)
    if controller == "ASTNTSMC":
        print("note: our ASTNTSMC is the literature form with gains from a stated rule "
              "(the paper's own law is not published): its row is a different "
              "controller's.", file=out)
    if changed:
        print(f"note: {', '.join(changed)} changed from the scenario's; the paper's "
              f"values are for its own settings.", file=out)


def report_run(rows, name, plot, title, controller="ASTFTSMC", units=None, changed=()):
    """Metrics and figure of a result. A closed-loop result with port-named columns
    (the angles and their references) gets the paper's metrics and the closed-loop
    figure (a vehicle's, with positions and their references too: its path, position
    error and rotor speeds in ``plot``, the closed-loop figure beside it with
    "-attitude" added to the name); any other result with ``plot`` gets every
    recorded output against time, and a note saying why. Columns may be
    "component.variable" or port names."""
    try:
        ports, why = unqualified(rows), None
    except ValueError as e:
        ports, why = None, str(e)
    needed = ("time",) + AXES + tuple(f"{a}_ref" for a in AXES)
    missing = [] if ports is None else [c for c in needed if c not in ports.dtype.names]
    closed_loop = ports is not None and not missing
    if closed_loop and len(rows) >= 2:
        _print_metrics(ports, name, sys.stdout, controller, changed)
    if not plot:
        return 0
    if len(rows) < 2:
        return _fail(f"--plot {plot}: the run has {len(rows)} row; a figure needs two "
                     "(nothing written)")
    from . import plots  # matplotlib only for what draws: run starts faster
    Path(plot).parent.mkdir(parents=True, exist_ok=True)
    try:
        if closed_loop and not plots.can_draw_path(ports):
            path = Path(plot)
            attitude = path.with_name(f"{path.stem}-attitude{path.suffix}")
            plots.save(plots.vehicle_figure(ports, title), plot)
            plots.save_closed_loop_figure(ports, attitude, title)
            print(f"wrote {attitude} (attitude)")
        elif closed_loop:
            plots.save_closed_loop_figure(ports, plot, title)
        else:
            reason = why or ("the closed-loop figure needs the columns "
                             + ", ".join(missing))
            plots.save(plots.outputs_figure(numeric(rows), title, units), plot)
            print(f"note: {plot} shows every recorded output against time, one panel "
                  f"per component and unit: {reason}")
    except (KeyError, ValueError) as e:
        return _fail(f"{plot}: cannot plot this result: {e}")
    print(f"wrote {plot}")
    return 0


def cmd_reference(args):
    from astftsmc.reference_sim import simulate
    from orchestrator.recording import OutputError, check_output

    case = CASES[args.case]
    out = args.output_file or f"results/{case.name}_reference.csv"
    try:
        check_output(out)
        _check_plot(args.plot, (), out)
    except OutputError as e:
        return _fail(str(e))
    try:
        stop = case.stop_time if args.stop_time is None else args.stop_time
        result = simulate(case, step=args.step, output_interval=args.output_interval,
                          stop_time=args.stop_time,
                          progress=RunProgress(0.0, stop, f"reference {case.name}"))
    except (ValueError, FloatingPointError) as e:
        return _fail(f"{args.case}: {e}")
    try:
        out, meta = write(out, result, {"case": case.name, "simulator": "monolithic RK4 reference",
                       "step": args.step, "output_interval": args.output_interval,
                       "stop_time": float(result["time"][-1]),
                       "case_settings": repr(case)})
    except OutputError as e:
        return _fail(str(e))
    print(f"wrote {out} ({len(result)} rows) and {meta}")
    return report_run(result, case.name, args.plot,
                   f"{case.name}: ASTFTSMC, monolithic reference")


def cmd_plateau(args):
    """The plateau of the ASTFTSMC error explained on a monolithic reference run
    (studies/plateau.py, docs/mathematics.md section 8): per angle the measured and
    predicted level and end, and the figure."""
    from astftsmc.reference_sim import COLUMNS, simulate
    from orchestrator.recording import OutputError, check_output, read_csv

    from . import plateau, plots
    case = CASES[args.case]
    plot = args.plot or f"results/plateau-{case.name}.png"
    try:
        check_output(plot)
        if args.result:
            result = read_csv(args.result)
            lacking = [c for c in COLUMNS if c not in result.dtype.names]
            if lacking:
                return _fail(f"{args.result}: not a result of `reference`: no column "
                             f"{lacking[0]}")
        else:
            stop = args.stop_time or case.stop_time
            result = simulate(case, stop_time=stop, progress=RunProgress(
                0.0, stop, f"reference {case.name}"))
    except (OutputError, OSError, ValueError, FloatingPointError) as e:
        return _fail(f"{args.result or args.case}: {e}")
    print(f"{case.name}: |s| held at mu = {case.gains.mu:g} by the adaptation (eq. 10) "
          f"while w drains (eqs. 9, 11); plateau = the last stretch with |s| >= "
          f"{plateau.ON_MU:g} mu")
    for ax, p in plateau.measured(result, case).items():
        print(f"  {ax:5s} " + ("no plateau" if p is None else
              f"|e| {p['level']:.4g} rad (predicted {p['level_pred']:.4g}) from "
              f"{p['t0']:.3g} s; |w| at Km mu^rho1 at {p['t_floor']:.3g} s (predicted "
              f"{p['end_pred']:.3g} s); |s| leaves mu at {p['t_end']:.3g} s"))
    Path(plot).parent.mkdir(parents=True, exist_ok=True)
    plots.save(plateau.figure(result, case), plot)
    print(f"wrote {plot}")
    return 0


class _Progress:
    """Progress on stderr: a tqdm bar once a run finishes on a terminal, else plain
    lines; ``announce`` prints a line either way, above the bar if there is one."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.started = time.perf_counter()
        self.bar = None

    def announce(self, text):
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)


class _StudyProgress(_Progress):
    """Progress of compare and reproduce: a tqdm bar on a terminal; otherwise (piped,
    a log file) one plain line per finished run, "3/10 runs done, ~12 s left"."""

    def __call__(self, done, total, outcome):
        elapsed = time.perf_counter() - self.started
        what = f"{outcome.spec.label}" + (
            f" ({Path(outcome.spec.scenario).stem})" if outcome.spec.scenario else "")
        failed = " FAILED" if outcome.error else ""
        if self.stream.isatty():
            if self.bar is None:
                from tqdm import tqdm
                self.bar = tqdm(total=total, unit="run", file=self.stream,
                                desc="runs", dynamic_ncols=True)
            self.bar.set_postfix_str(f"last: {what}{failed}", refresh=False)
            self.bar.update(1)
            if done == total:
                self.bar.close()
            return
        if done < total:
            left = elapsed / done * (total - done)
            tail = f"~{left:.0f} s left"
        else:
            tail = f"all in {elapsed:.0f} s"
        print(f"{done}/{total} runs done, {tail} ({what}{failed}: "
              f"{outcome.wall_time:.1f} s)", file=self.stream, flush=True)


def cmd_reproduce(args):
    from orchestrator.scenario import ScenarioError

    from .paper_report import COMPARISONS
    from .study import reproduce

    try:
        progress = _StudyProgress()
        result = reproduce(args.output_dir, args.fmu_dir, args.workers, progress,
                           progress.announce, args.scheduler)
    except (ScenarioError, KeyError, ValueError) as e:    # CampaignError is one
        return _fail(str(e).strip("'\""))
    out = Path(args.output_dir)
    print(f"wrote {out / 'report.md'} and its figures ({result['wall_time']:.0f} s)")
    # each claim in both comparisons: (a) as the paper gives it, (b) equal budget
    for text, _, holds in result["claims_by_comparison"]:
        verdicts = ", ".join(f"{COMPARISONS[k][:3]} {'holds' if ok else 'DOES NOT HOLD'}"
                             for k, ok in holds.items())
        print(f"  {verdicts}: {text}")
    return 0


def cmd_compare(args):
    from orchestrator.scenario import ScenarioError, load

    from .study import RunSpec, run_campaign

    try:
        system = load(args.scenario, args.fmu_dir)
    except ScenarioError as e:
        return _fail(str(e))
    base = {c.name: c for c in system.components.values()}
    labels = [x.strip() for x in args.controllers.split(",") if x.strip()]
    specs = []
    for label in labels:
        if label in system.variants:
            specs.append(RunSpec(str(args.scenario), label, label))
        elif any(c.fmu.stem == label for c in base.values()):
            specs.append(RunSpec(str(args.scenario), None, label))
        else:
            return _fail(f"{args.scenario}: no controller {label!r}: the scenario's own "
                         f"FMUs are {', '.join(c.fmu.stem for c in base.values())}, its "
                         f"variants {', '.join(system.variants) or 'none'}")
    overrides = {k: v for k, v in dict(stop_time=args.stop_time).items() if v}
    specs = [RunSpec(s.scenario, s.variant, s.label, overrides) for s in specs]
    try:
        progress = _StudyProgress()
        outcomes = run_campaign(specs, args.fmu_dir, args.workers, progress,
                                progress.announce, args.scheduler)
    except (ScenarioError, ValueError, KeyError) as e:
        return _fail(f"{args.scenario}: {e}")
    out = Path(args.output_dir or f"results/compare-{system.name}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        return _fail(f"{out}: cannot make the output folder: {e.strerror or e}")
    table, usable = _compare_table(outcomes, args.after)
    window = "the whole run" if args.after is None else f"t >= {args.after:g} s"
    table = [f"Each metric over {window} of each run; the attitude ones the mean of "
             f"the three angles (docs/metrics.md defines every one).", ""] + table
    (out / "metrics.md").write_text("\n".join(table) + "\n")
    print("\n".join(table))
    if usable:
        written = _compare_figures(usable, system, out)
        print(f"wrote {out}/metrics.md and {', '.join(written)}")
    else:
        print(f"wrote {out}/metrics.md (no run gave rows to plot)")
    return 1 if any(o.error for o in outcomes) else 0


#: compare's columns: the attitude metrics (control_metrics) of runs that record
#: the angles and their references, then those of NAMED_METRICS
_ATTITUDE_METRICS = tuple(DEFINITIONS)


def _compare_table(outcomes, after):
    """(the lines of metrics.md, {label: rows} of the runs that gave rows). Each
    metric over t >= ``after`` (or the whole run), as the line above the table says;
    n/a where a run lacks the columns it needs, "not settled" for a settling time
    that never came."""
    from . import plots
    from .metrics import NAMED_METRICS, control_metrics, format_metric, named_metrics
    names = _ATTITUDE_METRICS + tuple(NAMED_METRICS)
    table = ["| controller | " + " | ".join(names) + " |",
             "|---|" + "---|" * len(names)]
    usable = {}
    for o in outcomes:
        if o.error:
            print(f"error: {o.spec.label}: {' '.join(str(o.error).split())}",
                  file=sys.stderr)
        if o.rows is None or len(o.rows) < 2:
            table.append(f"| {o.spec.label} | " + " | ".join("failed" for _ in names)
                         + " |")
            continue
        usable[o.spec.label] = o.rows
        m = {} if plots.can_draw_closed_loop(o.rows) else \
            {k: v[1] for k, v in control_metrics(o.rows, start=after).items()}
        m.update(named_metrics(o.rows, start=after))
        table.append(f"| {o.spec.label} | " + " | ".join(
            format_metric(n, m.get(n)) for n in names) + " |")
    return table, usable


def _compare_figures(usable, system, out):
    """The figures of the runs ({label: rows}) that have the columns of each: the
    attitude overlays, and the 3-D path, position error and rotor speeds (with the
    bounds rotor_speed_min/max the scenario declares). The file names written."""
    from . import plots
    written = []
    attitude = {k: r for k, r in usable.items() if not plots.can_draw_closed_loop(r)}
    figures = [(name, lambda q=quantity, t=title, m=more: plots.overlay_figure(
        attitude, q, f"{system.name}: {t}", **m)) for name, quantity, title, more in (
            ("angle", "angle", "attitude and reference", {}),
            ("error", "abs_error", "|tracking error|, log scale", {}),
            ("torque", "torque", "control torques", {"steady_after": 2.0}))] \
        if attitude else []
    if any(not plots.can_draw_path(r) for r in usable.values()):
        bounds = declared_bounds(system, "rotor_speed")
        figures += [("path", lambda: plots.path_figure(usable, f"{system.name}: path")),
                    ("position_error", lambda: plots.position_error_figure(
                        usable, f"{system.name}: position error")),
                    ("rotor_speeds", lambda: plots.rotor_speed_figure(
                        usable, f"{system.name}: rotor speeds", bounds))]
    for name, draw in figures:
        plots.save(draw(), out / f"{name}.png")
        written.append(f"{name}.png")
    return written


def declared_bounds(system, name):
    """(low, high) of the parameters ``name``_min and ``name``_max: the values the
    scenario sets on any component, else the start values of the first FMU that
    declares them; None where neither has one."""
    from fmpy import read_model_description
    found = {}
    for end in ("min", "max"):
        key = f"{name}_{end}"
        for c in system.components.values():
            if key in c.values:
                found[end] = float(c.values[key])
                break
    for c in system.components.values():
        if len(found) == 2:
            break
        described = read_model_description(str(c.fmu)).modelVariables
        starts = {v.name: v.start for v in described}
        for end in ("min", "max"):
            if end not in found and starts.get(f"{name}_{end}") is not None:
                found[end] = float(starts[f"{name}_{end}"])
    return found.get("min"), found.get("max")


SCHEDULER_HELP = ("run on the workers of an existing Dask cluster (e.g. "
                  "tcp://10.0.0.5:8786) instead of local worker processes")


def _add_where_to_run(parser):
    """--workers, --scheduler and --fmu-dir: where a study's runs run, and on what."""
    parser.add_argument("--workers", type=int, default=2,
                        help="local worker processes, one thread each (default 2; 1: "
                             "in this process)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help=SCHEDULER_HELP)
    parser.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)


def add_commands(sub):
    """Add reference, compare and reproduce to the sub-command parsers ``sub``."""
    ref = sub.add_parser(
        "reference", help="run the monolithic reference simulation of a paper case",
        description="Run one of the paper's cases as one ODE (plant, observer, "
                    "controller, signals) with fixed-step RK4, write the result CSV and "
                    "metadata, print the paper's metrics, optionally plot.")
    ref.add_argument("case", choices=sorted(CASES), help="the paper's experiment")
    ref.add_argument("--stop-time", type=_finite, default=None,
                     help="end of the simulation in s (default: the case's)")
    ref.add_argument("--step", type=_finite, default=1e-4,
                     help="RK4 step in s (default: 1e-4)")
    ref.add_argument("--output-interval", type=_finite, default=1e-3,
                     help="interval between recorded rows in s, a whole multiple of "
                          "the step (default: 1e-3)")
    ref.add_argument("--output-file", help="result CSV (default: "
                                           "results/<case>_reference.csv)")
    ref.add_argument("--plot", metavar="FILE", help="write the closed-loop figure (PNG)")
    ref.set_defaults(run=cmd_reference)

    plat = sub.add_parser(
        "plateau", help="explain the plateau of the ASTFTSMC error on the reference",
        description="Run the monolithic reference of a paper case (or read a result "
                    "of `reference`), find the plateau of the tracking error, print "
                    "its level and end beside their predictions (docs/mathematics.md "
                    "section 8) and draw |e|, |s|, |w| and K1 per angle.")
    plat.add_argument("case", choices=sorted(CASES), help="the paper's experiment")
    plat.add_argument("--result", metavar="CSV",
                      help="a result CSV of `reference CASE` instead of running it")
    plat.add_argument("--stop-time", type=_finite, default=None,
                      help="end of the reference run in s (default: the case's)")
    plat.add_argument("--plot", metavar="FILE",
                      help="the figure (default: results/plateau-<case>.png)")
    plat.set_defaults(run=cmd_plateau)

    compare = sub.add_parser("compare", help="run a scenario with several controllers",
                             description="Run the same experiment with each controller "
                                         "(the scenario's own, or its [variants.*]) and "
                                         "write one metrics table and overlaid figures.")
    compare.add_argument("scenario", help="scenario file (.toml)")
    compare.add_argument("--controllers", required=True,
                         help="comma-separated: the scenario's controller FMU name "
                              "(e.g. ASTFTSMC) and/or variant labels")
    compare.add_argument("--stop-time", type=_finite, help="override the stop time (s)")
    compare.add_argument("--after", type=_finite, default=None, metavar="T",
                         help="every metric over t >= T only (s; after the transient)")
    compare.add_argument("--output-dir", help="folder of metrics.md and the figures "
                                              "(default: results/compare-<scenario>)")
    _add_where_to_run(compare)
    compare.set_defaults(run=cmd_compare)

    repro = sub.add_parser("reproduce", help="the paper's simulation section: every "
                                             "experiment, tables, figures, report",
                           description="Run the robustness test, Case 1 and Case 2 with "
                                       "ASTFTSMC and the baselines on Dask worker "
                                       "processes; write report.md with Tables 2 and 3 "
                                       "side by side with the paper, figures 3 to 7, "
                                       "the settings and the assumptions.")
    repro.add_argument("--output-dir", default="results/reproduce",
                       help="folder of report.md, summary.json and the figures "
                            "(default: results/reproduce)")
    _add_where_to_run(repro)
    repro.set_defaults(run=cmd_reproduce)
    add_campaign_command(sub)


class CampaignProgress(_Progress):
    """Progress of a campaign on stderr: runs done, failed, rate, time left; a tqdm
    bar on a terminal, else one plain line per 5 % of the runs."""

    def __init__(self, total, stream=None):
        super().__init__(stream)
        self.total = total
        self.done = self.failed = self.shown = 0

    def begin(self, total):
        self.total, self.started = total, time.perf_counter()

    def __call__(self, row):
        self.done += 1
        self.failed += row["status"] != "ok"
        if self.stream.isatty():
            if self.bar is None:
                from tqdm import tqdm
                self.bar = tqdm(total=self.total, unit="run", file=self.stream,
                                desc="runs", dynamic_ncols=True)
            self.bar.set_postfix_str(f"{self.failed} failed", refresh=False)
            self.bar.update(1)
            if self.done == self.total:
                self.bar.close()
            return
        twentieths = self.done * 20 // max(self.total, 1)
        if twentieths > self.shown or self.done == self.total:
            self.shown = twentieths
            elapsed = time.perf_counter() - self.started
            rate = self.done / elapsed if elapsed > 0 else math.inf
            left = (self.total - self.done) / rate if rate > 0 else math.inf
            print(f"{self.done}/{self.total} runs ({100 * self.done / self.total:.0f} %),"
                  f" {self.failed} failed, {rate:.2f} runs/s, "
                  + (f"~{left:.0f} s left" if self.done < self.total
                     else f"all in {elapsed:.0f} s"), file=self.stream, flush=True)


def cmd_campaign(args):
    from . import plots  # matplotlib only for what draws: run starts faster
    from .campaign import CONFIRM_ABOVE, CampaignError, load_campaign, run_campaign
    from .campaign_report import figures, summary

    if args.workers < 1:
        return _fail(f"--workers {args.workers}: needs at least 1")
    if args.limit is not None and args.limit < 1:
        return _fail(f"--limit {args.limit}: needs at least 1")
    try:
        campaign = load_campaign(args.file, args.fmu_dir)
        n = campaign.n_runs if args.limit is None else min(args.limit, campaign.n_runs)
        if n > CONFIRM_ABOVE and not args.yes:
            return _fail(f"{args.file}: {campaign.n_runs} runs"
                         + (f" (--limit {args.limit})" if args.limit else "")
                         + f"; more than {CONFIRM_ABOVE} need --yes (or try --limit N)")
        out = Path(args.output or f"results/campaign-{Path(args.file).stem}")
        progress = CampaignProgress(n)
        lines, names = [], []

        def report(table):          # written while the folder is still locked
            lines.extend(summary(table, campaign))
            text = "\n".join([f"# Campaign {campaign.path.name}", "",
                              f"{len(table)} runs of {campaign.scenario.name} "
                              f"(seed {campaign.seed}), metrics the mean over the three "
                              f"angles; worst = largest.", ""] + lines) + "\n"
            (out / "summary.md").write_text(text, encoding="utf-8")
            for name, fig in figures(table, campaign).items():
                plots.save(fig, out / name)
                names.append(name)
        table, ran = run_campaign(campaign, out, args.scheduler, args.workers,
                                  args.resume, args.limit, args.traces, progress,
                                  progress.announce, report)
    except CampaignError as e:
        return _fail(str(e))
    except KeyboardInterrupt:
        out = Path(args.output or f"results/campaign-{Path(args.file).stem}")
        _fail(f"interrupted (SIGINT): the finished runs are in {out}; run again with "
              f"--resume to do the rest")
        return 130
    print("\n".join(lines))
    print(f"wrote {out / 'results.parquet'} ({len(table)} rows, {ran} run now), "
          f"{out / 'summary.md'}, " + ", ".join(names))
    return 1 if any(s != "ok" for s in table["status"].to_pylist()) else 0


def add_campaign_command(sub):
    camp = sub.add_parser(
        "campaign", help="run a campaign file: sweeps and Monte Carlo over a scenario",
        description="Run every run of a campaign file (docs/campaigns.md): a scenario "
                    "varied over parameter grids and random draws, crossed with "
                    "variants, on Dask workers. One row per run in "
                    "OUTPUT/results.parquet (written in parts as runs finish), a "
                    "summary table per variant and figures.")
    camp.add_argument("file", help="campaign file (.toml)")
    _add_where_to_run(camp)
    camp.add_argument("--output", metavar="DIR",
                      help="results folder (default results/campaign-<file>)")
    camp.add_argument("--resume", action="store_true",
                      help="continue the campaign in --output: run only the missing runs")
    camp.add_argument("--limit", type=int, metavar="N", help="the first N runs only")
    camp.add_argument("--traces", action="store_true",
                      help="also keep every run's recorded outputs, "
                           "OUTPUT/traces/run-INDEX.parquet")
    camp.add_argument("--yes", action="store_true",
                      help="run a campaign of more than 10000 runs")
    camp.set_defaults(run=cmd_campaign)
