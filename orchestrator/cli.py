"""Command line front end: ``python -m orchestrator`` (console script ``astftsmc``).

- ``run SCENARIO`` co-simulates a scenario file (or one of its ``--variant``) and
  writes the result CSV (readable by ``fmpy.util.read_csv``), a metadata file beside
  it, and optionally a figure; a closed-loop result's metrics are printed, beside the
  paper's Tables 2 and 3 where the run covers the paper's windows.
- the front ends in :data:`FRONT_ENDS` add their own sub-commands (the quadrotor
  study's ``reference``, ``compare``, ``reproduce`` and ``campaign``: ``studies.commands``;
  ``tune``: ``studies.tune_command``)
  and what ``run`` prints and draws of a result. They are imported when the command
  line is built, never by the engine's modules.
- ``describe FILE`` prints an FMU's ports and parameters, or a scenario's components,
  connections and variants; ``doc FMU`` writes out and opens its embedded page.
- ``export-ssp`` writes a scenario as an SSP archive.

User mistakes end in one line on stderr and exit status 1 (2 for bad options);
an FMU failing mid-run still writes the rows before it. ``--debug`` adds the
Python traceback. What each bad input gives is tabulated in docs/robustness.md.
"""

import argparse
import importlib
import math
import signal
import sys
import traceback
from pathlib import Path

from .progress import RunProgress
from .recording import ResultFile

#: Modules that add sub-commands to this command line (``add_commands(sub)``) and may
#: report a result of ``run`` (``report_run(...)``): imported by :func:`build_parser`
#: and by ``run``, so the engine's modules never import a study.
FRONT_ENDS = ("studies.commands", "studies.tune_command")


def front_ends():
    return [importlib.import_module(name) for name in FRONT_ENDS]


_DEBUG = [False]


def _fail(message):
    """One line on stderr (after the traceback, with --debug); exit status 1."""
    if _DEBUG[0] and sys.exc_info()[0] is not None:
        traceback.print_exc()
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    return 1


def _finite(text):
    """argparse type: a finite float (``inf``, ``nan`` and ``1e999`` refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _positive(text):
    """argparse type: a finite float > 0."""
    value = _finite(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number")
    return value


def _report(rows, name, plot, title, controller=None, units=None, changed=()):
    """What the front ends print and draw of a result of ``run`` (the first front
    end with a ``report_run`` does it); without one, only the result is written."""
    for module in front_ends():
        if hasattr(module, "report_run"):
            return module.report_run(rows, name, plot, title, controller, units, changed)
    if plot:
        return _fail(f"--plot {plot}: no front end that draws figures is installed")
    return 0


def _units(system):
    """{"component.variable": unit} of every variable of the system's FMUs."""
    from .scenario import _model_description
    units = {}
    for n, c in system.components.items():
        for v in _model_description(c.fmu, n).modelVariables:
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None
                              and getattr(v.declaredType, "unit", None) else None)
            units[f"{n}.{v.name}"] = unit or ""
    return units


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


def _check_plot(plot, protect, *outputs):
    """Refuse (OutputError) a figure path that is a folder, one of the result files,
    or a protected file (the scenario, an FMU)."""
    from .recording import OutputError, _same, output_paths
    if not plot:
        return
    others = list(protect)
    for out in outputs:
        others += [(p, "an output of this run") for p in output_paths(out)]
    for other, what in others:
        if _same(plot, other):
            raise OutputError(f"--plot {plot}: is {what}; give the figure its own name")
    if Path(plot).is_dir():
        raise OutputError(f"--plot {plot}: is a folder, not a file")


def _minimum_csv_bytes(system, out):
    """The least the result CSV takes: its rows times its columns at 4 bytes each
    (a Parquet file is compressed: no least size)."""
    from .scenario import _model_description, recorded
    from .timegrid import StepGrid
    if Path(out).suffix.lower() == ".parquet":
        return 0
    exp = system.experiment
    n, every = StepGrid.of(exp.start_time, exp.stop_time, exp.step).n_steps, \
        system.record_interval
    rows = n // every + 1 + (n % every != 0)        # and the last point
    descriptions = {n: _model_description(c.fmu, n) for n, c in system.components.items()}
    return rows * (1 + len(recorded(system, descriptions))) * 4


def _stop_on_signals():
    """The master's signal handling (SIGINT/SIGTERM stop the run at the next
    communication point), where it exists; else a stand-in that does nothing."""
    from contextlib import nullcontext
    from . import master
    handler = getattr(master, "stop_on_signals", None)
    if handler is None:
        stand_in = nullcontext()
        stand_in.exit_status = None
        return nullcontext(stand_in)
    return handler()


#: ``run`` keeps this much of a result's rows in memory for its report (metrics and
#: figure), the first rows; every row goes to the result file as the run goes
REPORT_BYTES = 16 * 1024 * 1024


def _metadata(args, scenario, scenario_id, values, result):
    """The JSON beside a result of ``run``."""
    text = scenario.read_text(encoding="utf-8", errors="replace") \
        if scenario.suffix == ".toml" else None
    return {"scenario": scenario_id, "scenario_text": text, "variant": args.variant,
            "overrides": dict(stop_time=args.stop_time, step=args.step,
                              algorithm=args.algorithm, set=values),
            "order": list(result.order), "wall_time_s": result.wall_time,
            "recorded": "one row at the start time and one per communication point "
                        "(every interval-th and the last, with [recording] interval), "
                        "read after the exchange of that point",
            "error": None if result.error is None else str(result.error),
            "terminated": result.terminated,
            "real_time": result.real_time,
            "step_control": result.step_control}


def cmd_run(args):
    from .api import apply_overrides, load_system
    from .master import AlgebraicLoopError, Master
    from .recording import OutputError, WriteConflict, check_output, check_provenance
    from .scenario import ScenarioError

    values = {}
    for item in args.set or ():
        key, eq, text = item.partition("=")
        if not eq or not key.strip():
            return _fail(f"--set {item}: expected component.variable=value")
        values[key.strip()] = _value(text)
    try:
        loaded = load_system(args.scenario, args.fmu_dir, args.step)
    except ScenarioError as e:
        return _fail(str(e))
    with loaded:
        system = loaded
        if args.variant:
            try:
                system = loaded.with_variant(args.variant)
            except KeyError as e:
                return _fail(f"--variant {args.variant}: {str(e).strip(chr(34) + chr(39))}")
        return _run_loaded(args, system, values, apply_overrides, Master,
                           AlgebraicLoopError, OutputError, WriteConflict, check_output,
                           check_provenance, ScenarioError)


def _protected(scenario, system):
    """[(path, what it is)] of the files a run's output must not overwrite."""
    protect = [(scenario, "the scenario")]
    protect += [(c.fmu, f"the FMU of component {n}") for n, c in system.components.items()]
    protect += [(v.fmu, f"the FMU of variant {label}")
                for label, v in system.variants.items() if v.fmu is not None]
    protect += [(c.fmu, f"the FMU of variant {label}'s component {n}")
                for label, v in system.variants.items() for n, c in v.components.items()]
    return protect


def _run_loaded(args, loaded, values, apply_overrides, Master, AlgebraicLoopError,
                OutputError, WriteConflict, check_output, check_provenance,
                ScenarioError):
    scenario = Path(args.scenario)
    name = scenario.stem
    scenario_id = str(scenario.resolve())
    default_output = args.output_file is None
    # an SSP's default result has its own name: the README's `run results/case2.ssp`
    # follows `run scenarios/case2.toml`, whose result is results/case2.csv
    kind = f"-{scenario.suffix.lower()[1:]}" if scenario.suffix.lower() in (
        ".ssp", ".ssd") else ""
    stem = f"{name}{kind}-{args.variant}" if args.variant else name + kind
    out = args.output_file or f"results/{stem}.csv"
    try:
        system = apply_overrides(loaded, args.stop_time, args.step, args.algorithm,
                                 values)
        protect = _protected(scenario, system)
        check_output(out, protect, _minimum_csv_bytes(system, out))
        _check_plot(args.plot, protect, out)
        if default_output and not args.force:
            check_provenance(out, scenario_id)
    except (ScenarioError, OutputError) as e:
        return _fail(str(e))
    from .leftovers import clean
    clean([Path(out).parent])         # what killed runs left there and in $TMPDIR
    with _stop_on_signals() as stop:
        try:
            with ResultFile(out) as sink:
                exp = system.experiment
                master = Master(system, sinks=[sink],
                                progress=RunProgress(exp.start_time, exp.stop_time),
                                keep_bytes=REPORT_BYTES,
                                real_time=getattr(args, "real_time", None))
                result = master.run()
                if sink.failure is not None:        # the run stopped where it failed
                    return _fail(f"{sink.failure} (the run stopped at t="
                                 f"{master.time:.9g} s)")
                if not result.n_rows:
                    reason = result.error or "the run stopped before its first row"
                    return _fail(f"{reason} (no result written: the run has no rows)")
                out, meta = sink.commit(_metadata(args, scenario, scenario_id, values,
                                                  result),
                                        replace_other=not default_output or args.force)
        except (ScenarioError, AlgebraicLoopError) as e:
            return _fail(str(e))
        except WriteConflict as e:
            return _fail(str(e))
        except OutputError as e:
            return _fail(f"{e} (the run itself ended"
                         + (f" with: {result.error})" if result.error else " fine)"))
        print(f"wrote {out} ({result.n_rows} rows, {result.wall_time:.1f} s, order "
              f"{' -> '.join(result.order)}) and {meta}")
        if master.pacer is not None:
            print(master.pacer.summary(), file=sys.stderr)
    if result.error is not None:
        code = _fail(str(result.error))
        return getattr(stop, "exit_status", None) or code
    if result.terminated:
        print(f"note: {result.terminated}; the run ended there")
    controller = system.components.get("controller")
    controller = controller.fmu.stem if controller is not None else None
    changed = [f"--set {k}" for k in values]
    if args.step is not None:
        changed.append("--step")
    if args.algorithm is not None:
        changed.append("--algorithm")
    rows = result.rows
    if len(rows) < result.n_rows:
        print(f"note: what follows is of the first {len(rows)} rows (to t="
              f"{rows['time'][-1]:.9g} s), those kept in memory; every row is in {out}")
    return _report(rows, name, args.plot, f"{name}"
                   + (f" [variant {args.variant}]" if args.variant else "")
                   + ": co-simulation", controller, _units(system), changed)


def cmd_export_ssp(args):
    from . import ssp
    from .api import load_system
    from .scenario import ScenarioError

    from .recording import _same
    if Path(args.output).is_dir():
        return _fail(f"-o {args.output}: is a folder, not a file")
    if _same(args.output, args.scenario):
        return _fail(f"-o {args.output}: is the scenario; refusing to overwrite it")
    try:
        with load_system(args.scenario, _export_fmu_dir(args)) as system:
            if args.fmi == "3":
                _only_fmi3(system)
            path = ssp.export(system, args.output, args.ssp_version)
    except ScenarioError as e:
        return _fail(str(e))
    except OSError as e:
        return _fail(f"{args.output}: cannot write: {e.strerror or e}")
    print(f"wrote {path} (SSP {args.ssp_version}, validated against its schemas)")
    return 0


def _export_fmu_dir(args):
    """export-ssp's FMU folder: --fmu-dir, else with ``--fmi 3`` the FMI 3.0 builds
    (build/fmus-fmi3, the scenario key fmus = "fmi3"), else the default."""
    from .scenario import DEFAULT_FMU_DIR, FMU_BUILDS
    if args.fmi == "3" and Path(args.fmu_dir).resolve() == DEFAULT_FMU_DIR:
        return FMU_BUILDS["fmi3"]
    return args.fmu_dir


def _only_fmi3(system):
    """``--fmi 3``: refuse, naming them, the components whose FMU is not FMI 3.0."""
    from .scenario import ScenarioError
    from .slave import model_description
    older = [f"{name} ({c.fmu.name}, FMI {model_description(c.fmu).fmiVersion})"
             for name, c in system.components.items()
             if not (model_description(c.fmu).fmiVersion or "").startswith("3.")]
    if older:
        raise ScenarioError(f"{system.source}: --fmi 3: not FMI 3.0 FMUs: "
                            f"{', '.join(older)}")


def cmd_describe(args):
    from .api import load_system
    from .scenario import ScenarioError

    if Path(args.scenario).suffix.lower() == ".fmu":
        return _describe_fmu(args.scenario)
    try:
        system = load_system(args.scenario, args.fmu_dir)
    except ScenarioError as e:
        return _fail(str(e))
    with system:
        return _describe(system)


def _table(rows, indent="    "):
    """Rows of cells as aligned columns (the last column unpadded)."""
    if not rows:
        return []
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]) - 1)]
    return [indent + "  ".join(c.ljust(w) for c, w in zip(r, widths)) + "  " + r[-1]
            for r in rows]


def _unit(v):
    unit = v.unit or (getattr(v.declaredType, "unit", None) if v.declaredType else None)
    return unit or "-"


def _describe_fmu(path):
    """Every port and parameter of one FMU with unit, start value and description."""
    import zipfile

    from fmpy import read_model_description
    try:
        md = read_model_description(str(path))
    except FileNotFoundError:
        return _fail(f"{path}: no such file")
    except Exception as e:  # noqa: BLE001 - fmpy raises anything for a broken FMU
        return _fail(f"{path}: not a readable FMU: {e}")
    kinds = [k for k, x in (("co-simulation", md.coSimulation),
                            ("model exchange", md.modelExchange)) if x is not None]
    print(f"{md.modelName} ({path}): FMI {md.fmiVersion} {', '.join(kinds)}, "
          f"generated by {md.generationTool or 'an unnamed tool'}")
    if md.description:
        print(f"  {md.description}")
    exp = md.defaultExperiment
    if exp is not None:
        print("  default experiment: " + ", ".join(
            f"{k} {getattr(exp, a)}" for k, a in (("start", "startTime"),
                                                  ("stop", "stopTime"),
                                                  ("step", "stepSize"))
            if getattr(exp, a) is not None))
    deps = {u.variable.name: [d.name for d in u.dependencies] if u.dependencies
            is not None else None for u in md.outputs}
    for causality, title in (("input", "inputs"), ("output", "outputs"),
                             ("parameter", "parameters"),
                             ("calculatedParameter", "calculated parameters")):
        ports = [v for v in md.modelVariables if v.causality == causality]
        if not ports:
            continue
        head = ["name", "type", "unit"]
        head += ["same-instant inputs"] if causality == "output" else ["start"]
        rows = [head + ["description"]]
        for v in ports:
            row = [v.name, v.type, _unit(v)]
            if causality == "output":
                d = deps.get(v.name)
                row.append("none (a state)" if d == [] else
                           "all (undeclared)" if d is None else
                           f"{len(d)} inputs" if len(d) > 4 else ",".join(d))
            else:
                row.append("-" if v.start is None else str(v.start))
            rows.append(row + [v.description or ""])
        print(f"\n  {title} ({len(ports)}):")
        print("\n".join(_table(rows)))
    try:
        with zipfile.ZipFile(path) as z:
            docs = [n for n in z.namelist() if n.startswith("documentation/")]
    except (zipfile.BadZipFile, OSError):
        docs = []
    if "documentation/index.html" in docs:
        print(f"\ndocumentation: documentation/index.html inside {path} (every port, "
              f"what a host needs); `doc {path}` writes it out and opens it")
    else:
        print(f"\ndocumentation: none embedded in {path}")
    return 0


def _describe(system):
    from fmpy import read_model_description

    from .system import SOLVER_SETTINGS, component_kind
    exp = system.experiment
    print(f"{system.name} ({system.source})")
    print(f"experiment: {exp.start_time:g} to {exp.stop_time:g} s, step {exp.step:g} s, "
          f"{exp.algorithm}" + (f", order {list(exp.order)}" if exp.order else ""))
    for name, comp in system.components.items():
        md = read_model_description(str(comp.fmu))
        rate = f", every {comp.step_multiple} steps" if comp.step_multiple > 1 else ""
        if component_kind(comp, md) == "me":
            settings = {**SOLVER_SETTINGS, **comp.solver}
            rate += ", model exchange (" + ", ".join(
                f"{k} {v}" for k, v in settings.items() if v is not None) + ")"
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
    if system.variants:
        print("\nvariants (run one with `run SCENARIO --variant NAME`):")
        for label, v in system.variants.items():
            if v.replaces_several:
                _describe_several(label, v)
                continue
            fmu = f"{v.fmu.name}" if v.fmu is not None else "its own FMU"
            print(f"  {label}: component {v.component} -> {fmu}")
            for var, value in v.values.items():
                print(f"    set {var} = {value!r}")
    print("\nparameters of an FMU with units, start values and descriptions: "
          "`describe FMU.fmu`")
    return 0



def _describe_several(label, v):
    """A variant that removes and adds components, as `describe` lists it."""
    print(f"  {label}: removes {', '.join(v.remove) or 'no component'}; adds "
          + (", ".join(f"{n} ({c.fmu.name})" for n, c in v.components.items())
             or "no component"))
    for n, c in v.components.items():
        for var, value in c.values.items():
            print(f"    {n}: set {var} = {value!r}")
    for c in v.connections:
        print(f"    connects {c}")
    if v.order is not None:
        print(f"    order {', '.join(v.order)}")


def cmd_doc(args):
    """Write the FMU's documentation/index.html to a file and open it."""
    import webbrowser
    import zipfile

    from .recording import OutputError, check_output  # noqa: F401 - same policy
    path = Path(args.fmu)
    try:
        with zipfile.ZipFile(path) as z:
            info = z.getinfo("documentation/index.html")
            if info.file_size > 20_000_000:
                return _fail(f"{path}: documentation/index.html is "
                             f"{info.file_size} bytes; refusing to extract it")
            page = z.read(info)
    except FileNotFoundError:
        return _fail(f"{path}: no such file")
    except KeyError:
        return _fail(f"{path}: has no documentation/index.html")
    except zipfile.BadZipFile:
        return _fail(f"{path}: not an FMU (not a zip archive)")
    out = Path(args.output or f"results/doc/{path.stem}.html")
    if out.is_dir():
        return _fail(f"-o {out}: is a folder, not a file")
    if out.resolve() == path.resolve():
        return _fail(f"-o {out}: is the FMU; give the page its own name")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(page)
    print(f"wrote {out}")
    if not args.no_open:
        if webbrowser.open(out.resolve().as_uri()):
            print("opened it in the web browser")
        else:
            print("no web browser found here: open the file in one")
    return 0


FMI_HELP = ("3: the FMI 3.0 builds of our FMUs as the components (build/fmus-fmi3, "
            "written by build_fmus.py, unless --fmu-dir), every component an FMI 3.0 "
            "FMU or refused by name (default 2: the FMUs the scenario names)")
FMU_DIR_HELP = ("where to look for FMUs not next to the scenario (default: "
                "build/fmus, written by build_fmus.py)")


def program_name(argv0=None):
    """"astftsmc" when run as the console script, else "python -m orchestrator"."""
    argv0 = sys.argv[0] if argv0 is None else argv0
    return "astftsmc" if Path(argv0).stem == "astftsmc" else "python -m orchestrator"


def build_parser(prog=None):
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the Python traceback of an error")
    parser = argparse.ArgumentParser(
        prog=prog or program_name(), parents=[common],
        description="Co-simulate the ASTFTSMC quadrotor attitude loop (FMI 2.0 "
                    "co-simulation FMUs), run its monolithic reference, reproduce the "
                    "paper's comparative study, inspect FMUs and scenarios. "
                    "`SUB-COMMAND --help` for each.",
        epilog="Documentation: README.md, docs/mathematics.md (the equations), "
               "docs/ports.md (the port contract), docs/robustness.md (errors and "
               "exit statuses).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="SUB-COMMAND",
                                title="sub-commands", help="what to do (each has --help)")
    add_parser = sub.add_parser

    def with_common(*a, **k):
        return add_parser(*a, parents=[common], **k)
    sub.add_parser = with_common
    _add_run(sub)
    _add_inspection(sub)
    for module in front_ends():
        module.add_commands(sub)
    return parser


def _add_run(sub):
    """The ``run`` sub-command."""
    run = sub.add_parser("run", help="co-simulate a scenario file or an SSP",
                         description="Co-simulate a scenario (.toml) or an SSP (.ssp, or "
                                     "a SystemStructure.ssd in its folder) with the "
                                     "fixed-step master; write the result CSV and "
                                     "metadata JSON.")
    run.add_argument("scenario", help="scenario file (.toml, .ssp, .ssd)")
    run.add_argument("--variant", metavar="NAME",
                     help="run the scenario with its [variants.NAME] in place (e.g. "
                          "case2.toml's ASTNTSMC, CascadedPID, QuaternionPlant; "
                          "`describe SCENARIO` lists them); default output "
                          "results/<scenario>-<NAME>.csv")
    run.add_argument("--stop-time", type=_finite, help="override the stop time (s)")
    run.add_argument("--step", "--output-interval", dest="step", type=_finite,
                     help="override the base communication step (s)")
    run.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                     help="override the master algorithm")
    run.add_argument("--set", action="append", metavar="COMP.VAR=VALUE",
                     help="set a parameter or start value (repeatable)")
    run.add_argument("--output-file", help="result CSV, or .parquet (default: results/"
                                           "<scenario>.csv, <name>-ssp.csv of an .ssp; "
                                           "refused if another's result is there: --force)")
    run.add_argument("--force", action="store_true",
                     help="replace the default output even if another scenario file "
                          "wrote it")
    run.add_argument("--plot", metavar="FILE",
                     help="write a figure (PNG): the closed-loop figure if the angles "
                          "and references are recorded, else every recorded output "
                          "against time")
    run.add_argument("--real-time", nargs="?", const=1.0, type=_positive,
                     metavar="FACTOR",
                     help="pace every communication point to the wall clock, FACTOR "
                          "times as fast (default 1); the overruns (count, worst, "
                          "when) go to the metadata JSON and stderr")
    run.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)
    run.set_defaults(run=cmd_run)


def _add_inspection(sub):
    """``export-ssp``, ``describe`` and ``doc``."""
    export = sub.add_parser("export-ssp", help="write a scenario as an SSP archive",
                            description="Write SystemStructure.ssd (validated against the "
                                        "schemas of its SSP version) and the FMUs as an "
                                        ".ssp file.")
    export.add_argument("scenario", help="scenario file (.toml, .ssp, .ssd)")
    export.add_argument("-o", "--output", required=True, help="the .ssp file to write")
    export.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)
    export.add_argument("--ssp-version", choices=("1.0", "2.0"), default="1.0",
                        help="SSP 2.0 declares FMI 3.0 components' own types "
                             "(Float32, Int8 ... UInt64, Binary) and arrays; default "
                             "1.0, as long as libcosim and FMPy (0.3.32) read SSP 1.0 "
                             "only")
    export.add_argument("--fmi", choices=("2", "3"), default="2", help=FMI_HELP)
    export.set_defaults(run=cmd_export_ssp)

    describe = sub.add_parser(
        "describe", help="print an FMU's ports and parameters, or a scenario's "
                         "components, connections and variants",
        description="For an FMU (.fmu): every input, output and parameter with type, "
                    "unit, start value and description, the same-instant dependencies "
                    "of the outputs, and where its documentation is. For a scenario: "
                    "the experiment, each component's FMU, ports with units and the "
                    "values it sets, the connections and the variants.")
    describe.add_argument("scenario", metavar="FILE",
                          help="an FMU (.fmu) or a scenario (.toml, .ssp, .ssd)")
    describe.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)
    describe.set_defaults(run=cmd_describe)

    doc = sub.add_parser(
        "doc", help="write out an FMU's embedded documentation and open it",
        description="Write the FMU's documentation/index.html (every port, unit, start "
                    "value and dependency, what a host needs) to a file and open it in "
                    "the web browser.")
    doc.add_argument("fmu", help="the FMU (.fmu)")
    doc.add_argument("-o", "--output", metavar="FILE",
                     help="the HTML file to write (default: results/doc/<FMU>.html)")
    doc.add_argument("--no-open", action="store_true",
                     help="write the file only, do not open a browser")
    doc.set_defaults(run=cmd_doc)


class _Terminated(BaseException):
    """SIGTERM outside a run: unwinds like Ctrl-C, so every ``with`` cleans up."""


def _terminate(number, frame):
    raise _Terminated()


def main(argv=None):
    if hasattr(signal, "SIGPIPE"):      # `... | head` ends quietly, as Unix tools do
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    args = build_parser().parse_args(argv)
    _DEBUG[0] = getattr(args, "debug", False)
    if getattr(args, "fmu_dir", None) is None:
        from .scenario import DEFAULT_FMU_DIR
        args.fmu_dir = DEFAULT_FMU_DIR
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return args.run(args)
    except KeyboardInterrupt:
        _fail("interrupted (SIGINT)")
        return 128 + signal.SIGINT
    except _Terminated:
        _fail("terminated (SIGTERM)")
        return 128 + signal.SIGTERM
    except OSError as e:        # the machine's: a full disk, a limit, permissions
        if _DEBUG[0]:
            raise
        where = f"{e.filename}: " if e.filename else ""
        return _fail(f"{where}{e.strerror or e}")
    except Exception as e:  # noqa: BLE001 - a bug of ours, still one line
        if _DEBUG[0]:
            raise
        return _fail(f"internal error: {type(e).__name__}: {e} (run again with --debug "
                     "for the traceback)")
    finally:
        signal.signal(signal.SIGTERM, previous)
