"""Command line front end: ``python -m orchestrator`` (console script ``astftsmc``).

- ``run SCENARIO`` co-simulates a scenario file and writes the result CSV (readable
  by ``fmpy.util.read_csv``), a metadata file beside it, and optionally a figure.
- ``describe SCENARIO`` prints its components, ports and connections.
- ``reference CASE`` runs the monolithic reference simulation of one of the paper's
  cases, with the same outputs.

User mistakes end in one line on stderr and exit status 1 (2 for bad options);
an FMU failing mid-run still writes the rows before it.
"""

import argparse
import signal
import sys
import time
from pathlib import Path

from astftsmc.paper import CASES, PAPER_TABLES

from .metrics import AXES, paper_metrics
from .recording import unqualified, write


def _print_metrics(result, case_name, out):
    full = paper_metrics(result)
    paper_style = paper_metrics(result, horizon=12.0, sample_time=1e-3)
    print(f"tracking metrics, mean of {', '.join(AXES)} "
          f"(MSE, EV over all {full['samples']} rows; ISE, IAE as the paper's sums over "
          f"{paper_style['samples']} samples, Ts = 1 ms, 0-12 s):", file=out)
    paper = PAPER_TABLES.get((case_name, "ASTFTSMC"))
    for name in ("MSE", "EV", "ISE", "IAE"):
        value = (full if name in ("MSE", "EV") else paper_style)[name][1]
        line = f"  {name:4s} {value:11.4e}"
        if paper:
            line += f"   paper {paper[name]:11.4e}   ratio {value / paper[name]:6.3f}"
        print(line, file=out)


def _fail(message):
    print(f"error: {message}", file=sys.stderr)
    return 1


def _report(result, name, plot, title):
    """Metrics and figure of a closed-loop result with port-named columns."""
    if not {"phi", "phi_ref"} <= set(result.dtype.names) or len(result) < 2:
        return 0
    _print_metrics(result, name, sys.stdout)
    if plot:
        from .plots import save_closed_loop_figure
        Path(plot).parent.mkdir(parents=True, exist_ok=True)
        try:
            save_closed_loop_figure(result, plot, title)
        except (KeyError, ValueError) as e:
            return _fail(f"{plot}: cannot plot this result: {e}")
        print(f"wrote {plot}")
    return 0


def cmd_reference(args):
    from astftsmc.reference_sim import simulate

    case = CASES[args.case]
    try:
        result = simulate(case, step=args.step, output_interval=args.output_interval,
                          stop_time=args.stop_time)
    except (ValueError, FloatingPointError) as e:
        return _fail(f"{args.case}: {e}")
    out, meta = write(args.output_file or f"results/{case.name}_reference.csv", result,
                      {"case": case.name, "simulator": "monolithic RK4 reference",
                       "step": args.step, "output_interval": args.output_interval,
                       "stop_time": float(result["time"][-1]),
                       "case_settings": repr(case)})
    print(f"wrote {out} ({len(result)} rows) and {meta}")
    return _report(result, case.name, args.plot,
                   f"{case.name}: ASTFTSMC, monolithic reference")


def _value(text):
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _progress():
    """A progress bar on stderr, for terminals and runs longer than two seconds."""
    if not sys.stderr.isatty():
        return None
    started = time.perf_counter()

    def show(k, n):
        if k % 200 and k != n:
            return
        elapsed = time.perf_counter() - started
        if elapsed < 2.0:
            return
        width = 40
        done = int(width * k / n)
        eta = elapsed * (n - k) / max(k, 1)
        sys.stderr.write(f"\r[{'#' * done}{'.' * (width - done)}] {100 * k / n:5.1f} % "
                         f"{elapsed:6.1f} s, {eta:5.1f} s left")
        if k == n:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def cmd_run(args):
    from .api import run
    from .master import AlgebraicLoopError
    from .scenario import ScenarioError

    values = {}
    for item in args.set or ():
        key, eq, text = item.partition("=")
        if not eq:
            return _fail(f"--set {item}: expected component.variable=value")
        values[key.strip()] = _value(text)
    try:
        result = run(args.scenario, fmu_dir=args.fmu_dir, progress=_progress(),
                     stop_time=args.stop_time, step=args.step,
                     algorithm=args.algorithm, values=values)
    except (ScenarioError, AlgebraicLoopError) as e:
        return _fail(str(e))
    name = Path(args.scenario).stem
    rows = result.rows
    out = args.output_file or f"results/{name}.csv"
    if rows is not None:
        out, meta = write(out, rows, {
            "scenario": str(Path(args.scenario).resolve()),
            "scenario_text": (Path(args.scenario).read_text()
                              if Path(args.scenario).suffix == ".toml" else None),
            "overrides": dict(stop_time=args.stop_time, step=args.step,
                              algorithm=args.algorithm, set=values),
            "order": list(result.order), "wall_time_s": result.wall_time,
            "recorded": "one row at the start time and one per communication point, "
                        "read after the exchange of that point",
            "error": None if result.error is None else str(result.error),
            "terminated": result.terminated})
        print(f"wrote {out} ({len(rows)} rows, {result.wall_time:.1f} s, order "
              f"{' -> '.join(result.order)}) and {meta}")
    if result.error is not None:
        return _fail(str(result.error))
    if result.terminated:
        print(f"note: {result.terminated}; the run ended there")
    try:
        ports = unqualified(rows)
    except ValueError:
        return 0
    return _report(ports, name, args.plot, f"{name}: co-simulation")


def cmd_export_ssp(args):
    from . import ssp
    from .api import load_system
    from .scenario import ScenarioError

    try:
        path = ssp.export(load_system(args.scenario, args.fmu_dir), args.output)
    except ScenarioError as e:
        return _fail(str(e))
    print(f"wrote {path} (validated against the SSP 1.0 schema)")
    return 0


def cmd_describe(args):
    from .api import load_system
    from .scenario import ScenarioError

    try:
        system = load_system(args.scenario, args.fmu_dir)
    except ScenarioError as e:
        return _fail(str(e))
    from fmpy import read_model_description
    exp = system.experiment
    print(f"{system.name} ({system.source})")
    print(f"experiment: {exp.start_time:g} to {exp.stop_time:g} s, step {exp.step:g} s, "
          f"{exp.algorithm}" + (f", order {list(exp.order)}" if exp.order else ""))
    for name, comp in system.components.items():
        md = read_model_description(str(comp.fmu))
        rate = f", every {comp.step_multiple} steps" if comp.step_multiple > 1 else ""
        print(f"\n{name}: {md.modelName} ({comp.fmu}){rate}")
        for causality in ("input", "output"):
            ports = [v for v in md.modelVariables if v.causality == causality]
            if ports:
                print(f"  {causality}s: " + ", ".join(
                    f"{v.name}" + (f" [{v.unit}]" if v.unit else "") for v in ports))
        for var, value in comp.values.items():
            print(f"  set {var} = {value!r}")
    print("\nconnections:")
    for c in system.connections:
        print(f"  {c}")
    return 0


def cmd_reproduce(args):
    from .scenario import ScenarioError
    from .study import reproduce

    try:
        result = reproduce(args.output_dir, args.fmu_dir, args.workers)
    except (ScenarioError, KeyError, ValueError) as e:
        return _fail(str(e).strip("'\""))
    out = Path(args.output_dir)
    print(f"wrote {out / 'report.md'} and its figures ({result['wall_time']:.0f} s)")
    for text, holds in result["claims"]:
        print(f"  {'holds' if holds else 'DOES NOT HOLD'}: {text}")
    return 0


def cmd_compare(args):
    from . import plots
    from .metrics import control_metrics
    from .scenario import ScenarioError, load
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
        outcomes = run_campaign(specs, args.fmu_dir, args.workers)
    except (ScenarioError, ValueError, KeyError) as e:
        return _fail(f"{args.scenario}: {e}")
    out = Path(args.output_dir or f"results/compare-{system.name}")
    out.mkdir(parents=True, exist_ok=True)
    names = ("MSE", "EV", "ISE", "IAE", "ISE_sum", "IAE_sum", "peak", "settling",
             "effort", "chattering")
    table = ["| controller | " + " | ".join(names) + " |",
             "|---|" + "---|" * len(names)]
    for o in outcomes:
        if o.error:
            print(f"error: {o.spec.label}: {o.error}", file=sys.stderr)
        m = control_metrics(o.rows)
        table.append(f"| {o.spec.label} | " + " | ".join(
            f"{m[n][1]:.4g}" if n in m else "n/a" for n in names) + " |")
    (out / "metrics.md").write_text("\n".join(table) + "\n")
    print("\n".join(table))
    rows = {o.spec.label: o.rows for o in outcomes}
    for quantity in ("angle", "error", "torque"):
        plots.save(plots.overlay_figure(rows, quantity, f"{system.name}: {quantity}"),
                   out / f"{quantity}.png")
    print(f"wrote {out}/metrics.md and angle.png, error.png, torque.png")
    return 1 if any(o.error for o in outcomes) else 0


def build_parser():
    parser = argparse.ArgumentParser(
        prog="python -m orchestrator",
        description="Simulate the ASTFTSMC quadrotor attitude loop.")
    sub = parser.add_subparsers(dest="command", required=True)
    ref = sub.add_parser(
        "reference", help="run the monolithic reference simulation of a paper case",
        description="Run one of the paper's cases as one ODE (plant, observer, "
                    "controller, signals) with fixed-step RK4, write the result CSV and "
                    "metadata, print the paper's metrics, optionally plot.")
    ref.add_argument("case", choices=sorted(CASES), help="the paper's experiment")
    ref.add_argument("--stop-time", type=float, default=None,
                     help="end of the simulation in s (default: the case's)")
    ref.add_argument("--step", type=float, default=1e-4,
                     help="RK4 step in s (default: 1e-4)")
    ref.add_argument("--output-interval", type=float, default=1e-3,
                     help="interval between recorded rows in s, a whole multiple of "
                          "the step (default: 1e-3)")
    ref.add_argument("--output-file", help="result CSV (default: "
                                           "results/<case>_reference.csv)")
    ref.add_argument("--plot", metavar="FILE", help="write the closed-loop figure (PNG)")
    ref.set_defaults(run=cmd_reference)

    run = sub.add_parser("run", help="co-simulate a scenario file or an SSP",
                         description="Co-simulate a scenario (.toml) or an SSP (.ssp, or "
                                     "a SystemStructure.ssd in its folder) with the "
                                     "fixed-step master; write the result CSV and "
                                     "metadata JSON.")
    run.add_argument("scenario", help="scenario file (.toml, .ssp, .ssd)")
    run.add_argument("--stop-time", type=float, help="override the stop time (s)")
    run.add_argument("--step", "--output-interval", dest="step", type=float,
                     help="override the base communication step (s)")
    run.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                     help="override the master algorithm")
    run.add_argument("--set", action="append", metavar="COMP.VAR=VALUE",
                     help="set a parameter or start value (repeatable)")
    run.add_argument("--output-file", help="result CSV (default: results/<scenario>.csv)")
    run.add_argument("--plot", metavar="FILE", help="write the closed-loop figure (PNG)")
    run.add_argument("--fmu-dir", default=None, help="where to look for FMUs not next "
                                                     "to the scenario (default: build/fmus)")
    run.set_defaults(run=cmd_run)

    compare = sub.add_parser("compare", help="run a scenario with several controllers",
                             description="Run the same experiment with each controller "
                                         "(the scenario's own, or its [variants.*]) and "
                                         "write one metrics table and overlaid figures.")
    compare.add_argument("scenario", help="scenario file (.toml)")
    compare.add_argument("--controllers", required=True,
                         help="comma-separated: the scenario's controller FMU name "
                              "(e.g. ASTFTSMC) and/or variant labels")
    compare.add_argument("--stop-time", type=float, help="override the stop time (s)")
    compare.add_argument("--output-dir", help="default: results/compare-<scenario>")
    compare.add_argument("--workers", type=int, default=2,
                         help="parallel worker processes (default 2; 1: in process)")
    compare.add_argument("--fmu-dir", default=None)
    compare.set_defaults(run=cmd_compare)

    repro = sub.add_parser("reproduce", help="the paper's simulation section: every "
                                             "experiment, tables, figures, report",
                           description="Run the robustness test, Case 1 and Case 2 with "
                                       "ASTFTSMC and the baselines on Dask worker "
                                       "processes; write report.md with Tables 2 and 3 "
                                       "side by side with the paper, figures 3 to 7, "
                                       "the settings and the assumptions.")
    repro.add_argument("--output-dir", default="results/reproduce")
    repro.add_argument("--workers", type=int, default=2,
                       help="parallel worker processes (default 2; 1: in process)")
    repro.add_argument("--fmu-dir", default=None)
    repro.set_defaults(run=cmd_reproduce)

    export = sub.add_parser("export-ssp", help="write a scenario as an SSP archive",
                            description="Write SystemStructure.ssd (validated against the "
                                        "SSP 1.0 schema) and the FMUs as an .ssp file.")
    export.add_argument("scenario", help="scenario file (.toml, .ssp, .ssd)")
    export.add_argument("-o", "--output", required=True, help="the .ssp file to write")
    export.add_argument("--fmu-dir", default=None)
    export.set_defaults(run=cmd_export_ssp)

    describe = sub.add_parser("describe", help="print a scenario's components, ports "
                                                "and connections")
    describe.add_argument("scenario", help="scenario file (.toml, .ssp, .ssd)")
    describe.add_argument("--fmu-dir", default=None)
    describe.set_defaults(run=cmd_describe)
    return parser


def main(argv=None):
    if hasattr(signal, "SIGPIPE"):      # `... | head` ends quietly, as Unix tools do
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    args = build_parser().parse_args(argv)
    if getattr(args, "fmu_dir", None) is None:
        from .scenario import DEFAULT_FMU_DIR
        args.fmu_dir = DEFAULT_FMU_DIR
    return args.run(args)
