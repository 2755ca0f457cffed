"""Command line front end: ``python -m orchestrator`` (console script ``astftsmc``).

``reference CASE`` runs the monolithic reference simulation of one of the paper's
cases and writes the result CSV (readable by ``fmpy.util.read_csv``), a metadata file
beside it, the paper's metrics against Tables 2/3, and optionally a figure.
"""

import argparse
import json
import platform
import sys
from pathlib import Path

from astftsmc import __version__
from astftsmc.paper import CASES, PAPER_TABLES

from .metrics import AXES, paper_metrics


def _versions():
    import fmpy
    import numpy
    import pythonfmu
    return {"astftsmc-fmi": __version__, "python": platform.python_version(),
            "numpy": numpy.__version__, "fmpy": fmpy.__version__,
            "pythonfmu": pythonfmu.__version__}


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


def cmd_reference(args):
    from fmpy.util import write_csv

    from astftsmc.reference_sim import simulate

    case = CASES[args.case]
    try:
        result = simulate(case, step=args.step, output_interval=args.output_interval,
                          stop_time=args.stop_time)
    except (ValueError, FloatingPointError) as e:
        print(f"error: {args.case}: {e}", file=sys.stderr)
        return 1
    out = Path(args.output_file or f"results/{case.name}_reference.csv")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_csv(str(out), result)
    meta = {"case": case.name, "simulator": "monolithic RK4 reference",
            "step": args.step, "output_interval": args.output_interval,
            "stop_time": float(result["time"][-1]), "case_settings": repr(case),
            "versions": _versions()}
    out.with_suffix(".json").write_text(json.dumps(meta, indent=2))
    print(f"wrote {out} ({len(result)} rows) and {out.with_suffix('.json')}")
    _print_metrics(result, case.name, sys.stdout)
    if args.plot:
        from .plots import save_closed_loop_figure
        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        save_closed_loop_figure(result, args.plot,
                                f"{case.name}: ASTFTSMC, monolithic reference")
        print(f"wrote {args.plot}")
    return 0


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
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    return args.run(args)
