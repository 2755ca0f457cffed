"""The ``tune`` sub-command (a front end of orchestrator.cli, see its FRONT_ENDS):
``python -m orchestrator tune SCENARIO --component NAME --parameters SPEC --cost COST
--budget N``; the method is in :mod:`studies.tune` and docs/tuning.md."""

import math
import shlex
import sys
from pathlib import Path


def _fail(message):
    from orchestrator.cli import _fail
    return _fail(message)


def cmd_tune(args):
    from .campaign import CampaignError
    from .tune import load_tuning, tune
    if args.budget < 1:
        return _fail(f"--budget {args.budget}: must be at least 1")
    if args.workers < 1:
        return _fail(f"--workers {args.workers}: must be at least 1")
    out = Path(args.output or f"results/tune-{Path(args.scenario).stem}-"
               f"{args.variant or args.component}")
    try:
        tuning = load_tuning(args.scenario, args.component, args.parameters, args.cost,
                             args.fmu_dir, args.variant, args.stop_time, args.step)
        study = tune(tuning, out, args.budget, args.seed, args.workers, args.scheduler,
                     args.resume, _progress(args.budget), announce=_say,
                     command=_command(args, out))
    except CampaignError as e:      # TuneError, or a --scheduler that cannot be reached
        return _fail(str(e))
    done = [t for t in study.trials if t.value is not None]
    if not done:
        return _fail(f"{out}: no trial gave a cost (trials.parquet says why)")
    best = study.best_trial
    # counted from 1, as the progress lines above count (trials.parquet's index is 0-based)
    print(f"best of {len(study.trials)} trials: cost {best.value:.6g} (trial "
          f"{best.number + 1}): " + ", ".join(f"{k} = {v:.6g}" for k, v in best.params.items()))
    print(f"results in {out}: trials.parquet, best.toml ([variants.{tuning.label()}-tuned]),"
          f" history.png, importance.png")
    return 0


def _command(args, out):
    """The command that makes this study again (in best.toml)."""
    words = ["python -m orchestrator tune", args.scenario, "--component", args.component]
    for flag, value in (("--variant", args.variant), ("--parameters", args.parameters),
                        ("--cost", args.cost), ("--budget", args.budget),
                        ("--seed", args.seed), ("--stop-time", args.stop_time),
                        ("--step", args.step), ("--output", out)):
        if value is not None:
            words += [flag, str(value)]
    return " ".join(shlex.quote(w) if i else w for i, w in enumerate(words))


def _say(text):
    print(text, file=sys.stderr, flush=True)


def _progress(budget):
    """One line on stderr per trial told: its cost and the best so far."""
    def show(study, row):
        costs = [t.value for t in study.trials if t.value is not None]
        cost = row.get("cost", math.nan)
        what = f"cost {cost:.4g}" if row["status"] == "ok" and math.isfinite(cost) \
            else f"{row['status']}: {row.get('error')}"
        best = f", best {min(costs):.4g}" if costs else ""
        _say(f"trial {row['index'] + 1} of {budget}: {what}{best}")
    return show


def add_commands(sub):
    """Add ``tune`` to the sub-command parsers ``sub``."""
    from .commands import _add_where_to_run
    tune = sub.add_parser(
        "tune", help="tune a component's parameters of a scenario (Optuna TPE)",
        description="Choose a component's parameters to minimise a cost of the run, "
                    "with Optuna's seeded TPE sampler; each trial is a campaign run on "
                    "Dask workers. Writes trials.parquet, best.toml (a [variants."
                    "NAME-tuned] table), history.png and importance.png; the study's "
                    "journal lets --resume continue it. Method: docs/tuning.md.")
    tune.add_argument("scenario", help="scenario file (.toml)")
    tune.add_argument("--component", required=True, help="the component tuned")
    tune.add_argument("--variant", metavar="NAME",
                      help="tune the scenario with its [variants.NAME] in place")
    tune.add_argument("--parameters", required=True, metavar="SPEC",
                      help="comma-separated NAME=LOW:HIGH[:log], NAME a Real parameter "
                           "of the component or an fnmatch glob over them (K1_*0); a "
                           "bare NAME spans 0.1 to 10 times its value, log scale")
    tune.add_argument("--cost", default="ise",
                      help="ise, iae, mse (time integrals and mean square of the "
                           "tracking error, mean of the three angles), a campaign "
                           "metric name, or MODULE:FUNCTION / FILE.py:FUNCTION taking "
                           "the run's rows (default ise)")
    tune.add_argument("--budget", type=int, required=True,
                      help="trials in the study in all (with --resume: up to this many)")
    tune.add_argument("--seed", type=int, default=0, help="the sampler's seed (default 0)")
    tune.add_argument("--stop-time", type=float, help="override the stop time (s)")
    tune.add_argument("--step", type=float, help="override the base step (s)")
    tune.add_argument("--output", metavar="DIR", help="the study's folder (default "
                      "results/tune-<scenario>-<variant or component>)")
    tune.add_argument("--resume", action="store_true",
                      help="continue the study in --output up to --budget trials")
    _add_where_to_run(tune)
    tune.set_defaults(run=cmd_tune)
