"""Tuning: one component's parameters of a scenario chosen by Optuna's TPE sampler
to minimise a cost of the run, each trial a campaign run on the campaign's Dask path.

The method (docs/tuning.md):

- the parameters are ``NAME=LOW:HIGH[:log]`` items, NAME a parameter of the component
  or an fnmatch glob over its Real parameters (``K1_*0``: each match its own
  parameter of the study); a bare NAME spans a tenth to ten times the scenario's
  value on a log scale;
- the cost is a metric of :data:`studies.campaign.METRICS` (``ise``, ``iae``, ``mse``:
  the time integrals and the mean of :func:`studies.metrics.control_metrics`, mean
  of the three angles) or ``MODULE:FUNCTION`` / ``FILE.py:FUNCTION``, called on the
  run's port-named rows and returning a number; a failed run or a non-finite cost
  is a failed trial, never the end of the study;
- the sampler is TPE (multivariate, constant liar with several workers), seeded from
  ``--seed`` and the number of trials the study already has, so a resumed study does
  not draw its first trials again;
- the study lives in an Optuna journal file (``study.journal``): append-only, one JSON
  line per operation, written as each trial is asked and told, so a study stopped at
  any point keeps every trial told; ``--resume`` continues it up to ``--budget``
  trials in all. A journal, not SQLite: no database engine or lock-up when a run is
  killed mid-write (a truncated last line is dropped), and it is readable text.

Results in the output folder: ``trials.parquet`` (one row per trial: its number, the
parameters, cost, state, status, error, wall time, worker), ``best.toml`` (the best
parameters as a ``[variants.NAME-tuned]`` table to paste into the scenario),
``history.png`` and ``importance.png``.
"""

import fnmatch
import importlib
import importlib.util
import math
import tomllib
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from .campaign import CampaignError, METRICS, connect, execute, execute_batch

#: The cost names of the command line, and the metric of studies.campaign.METRICS
#: each one is.
COSTS = {"ise": "ISE_int", "iae": "IAE_int", "mse": "MSE"}
JOURNAL, TRIALS, BEST = "study.journal", "trials.parquet", "best.toml"
STUDY_NAME = "tune"


class TuneError(CampaignError):
    """A study that cannot run: one line naming what is at fault."""


@dataclass(frozen=True)
class Range:
    low: float
    high: float
    log: bool = False


@dataclass
class Tuning:
    """What a study tunes and how it scores a run (everything a trial needs)."""
    scenario: Path
    fmu_dir: Path
    variant: str | None
    component: str
    ranges: dict              # variable -> Range
    cost: str                 # as given
    experiment: dict          # stop_time, step overrides
    base_values: dict         # the component's values in the scenario (or variant)
    fmu: Path
    time_limit: float | None = None

    def settings(self):
        """What a resumed study must have in common with this one."""
        return {"scenario": str(self.scenario), "variant": self.variant,
                "component": self.component, "cost": self.cost,
                "experiment": self.experiment,
                "ranges": {k: [r.low, r.high, r.log] for k, r in self.ranges.items()}}

    def label(self):
        return self.variant or self.fmu.stem


# -- the parameters and the cost -----------------------------------------------------

def _real_parameters(md):
    return [v.name for v in md.modelVariables
            if v.causality == "parameter" and v.type == "Real"]


def _start(md, component_values, name):
    if name in component_values:
        return component_values[name]
    v = next(v for v in md.modelVariables if v.name == name)
    return float(v.start) if v.start is not None else None


def parse_ranges(text, component, md, values, where):
    """{variable: Range} of ``--parameters`` text (module docstring); TuneError
    naming the component and the variable for any mistake."""
    known = _real_parameters(md)
    ranges = {}
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        name, eq, spec = (s.strip() for s in item.partition("="))
        matches = [v for v in known if fnmatch.fnmatchcase(v, name)]
        if not matches:
            kind = next((v for v in md.modelVariables if v.name == name), None)
            why = (f"{name!r} is a {kind.causality} {kind.type}, not a Real parameter"
                   if kind is not None else f"has no Real parameter {name!r} (its "
                   f"parameters: {', '.join(known)})")
            raise TuneError(f"{where} --parameters {name}: {md.modelName} (component "
                            f"{component}) {why}")
        for var in matches:
            ranges[var] = _range(var, spec if eq else None, _start(md, values, var),
                                 f"{where} --parameters {component}.{var}:")
    if not ranges:
        raise TuneError(f"{where} --parameters: no parameter given")
    return ranges


def _range(var, spec, nominal, at):
    if spec is None:            # a decade either side of the scenario's value
        if not (isinstance(nominal, (int, float)) and nominal > 0):
            raise TuneError(f"{at} its value {nominal!r} is not positive: give a range, "
                            f"{var}=LOW:HIGH[:log]")
        return Range(nominal / 10.0, nominal * 10.0, True)
    parts = spec.split(":")
    log = len(parts) == 3 and parts[2] == "log"
    if len(parts) not in (2, 3) or (len(parts) == 3 and not log):
        raise TuneError(f"{at} expected LOW:HIGH or LOW:HIGH:log, not {spec!r}")
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise TuneError(f"{at} {spec!r}: LOW and HIGH must be numbers") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise TuneError(f"{at} {spec!r}: needs finite LOW < HIGH")
    if log and low <= 0:
        raise TuneError(f"{at} {spec!r}: a log range needs LOW > 0")
    return Range(low, high, log)


def cost_function(cost, where):
    """The picklable ``measure(rows) -> {"cost": value}`` of a cost name."""
    metric = COSTS.get(cost, cost)
    if metric in METRICS:
        return partial(_metric_cost, metric)
    if ":" not in cost:
        raise TuneError(f"{where} --cost {cost}: not one of {', '.join(COSTS)}, a metric "
                        f"({', '.join(METRICS)}) or MODULE:FUNCTION")
    _load_function(cost, where)             # refused here, not on every worker
    return partial(_custom_cost, cost)


def _load_function(ref, where=""):
    module, _, name = ref.rpartition(":")
    try:
        if module.endswith(".py"):
            spec = importlib.util.spec_from_file_location(Path(module).stem, module)
            if spec is None or not Path(module).is_file():
                raise ImportError(f"no file {module}")
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
        else:
            mod = importlib.import_module(module)
    except Exception as e:  # noqa: BLE001 - the user's module: any error is theirs
        raise TuneError(f"{where} --cost {ref}: cannot import {module}: "
                        f"{type(e).__name__}: {e}") from None
    function = getattr(mod, name, None)
    if not callable(function):
        raise TuneError(f"{where} --cost {ref}: {module} has no function {name!r}")
    return function


def _metric_cost(metric, rows):
    from .campaign import _metrics
    value = _metrics(rows).get(metric)
    return {"cost": math.nan if value is None else float(value)}


def _custom_cost(ref, rows):
    return {"cost": float(_load_function(ref)(rows))}


def load_tuning(scenario, component, parameters, cost, fmu_dir=None, variant=None,
                stop_time=None, step=None):
    """A checked :class:`Tuning` (TuneError, one line, for any mistake)."""
    from orchestrator.api import apply_overrides
    from orchestrator.scenario import DEFAULT_FMU_DIR, ScenarioError, _model_description
    from orchestrator.scenario import load
    where = f"{scenario}:"
    fmu_dir = Path(fmu_dir or DEFAULT_FMU_DIR)
    try:
        system = load(scenario, fmu_dir)
        if variant:
            system = system.with_variant(variant)
        experiment = {k: v for k, v in (("stop_time", stop_time), ("step", step))
                      if v is not None}
        apply_overrides(system, **experiment)
    except (ScenarioError, KeyError) as e:
        raise TuneError(str(e).strip("'\"")) from None
    if component not in system.components:
        raise TuneError(f"{where} --component {component}: no such component "
                        f"(components: {', '.join(system.components)})")
    c = system.components[component]
    md = _model_description(c.fmu, component)
    ranges = parse_ranges(parameters, component, md, c.values, where)
    cost_function(cost, where)          # a wrong cost refused before any run
    return Tuning(Path(scenario).resolve(), fmu_dir, variant, component, ranges, cost,
                  experiment, dict(c.values), c.fmu)


# -- the study -----------------------------------------------------------------------

def _sampler(seed, n_trials, parallel):
    """TPE seeded from the study's seed and the trials it has: a resumed study goes
    on from where it was instead of drawing its first points again."""
    import optuna
    state = int(np.random.SeedSequence([seed, n_trials]).generate_state(1)[0])
    return optuna.samplers.TPESampler(seed=state, multivariate=True,
                                      constant_liar=parallel)


def open_study(tuning, out, seed, resume, parallel):
    """The Optuna study in ``out``/study.journal: new, or the one there with
    ``resume`` (its settings must be this tuning's)."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    out = Path(out)
    journal = out / JOURNAL
    if journal.exists() and not resume:
        raise TuneError(f"{out}: holds a study already ({JOURNAL}): --resume continues "
                        f"it, or give another --output")
    if resume and not journal.exists():
        raise TuneError(f"{out}: no study to resume (no {JOURNAL})")
    out.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(str(journal)))
    if resume:
        study = optuna.load_study(study_name=STUDY_NAME, storage=storage)
        theirs = study.user_attrs.get("settings")
        ours = _jsonable(tuning.settings())
        for key in ours:
            if theirs is None or theirs.get(key) != ours[key]:
                raise TuneError(f"{out}: the study there has another {key} "
                                f"({None if theirs is None else theirs.get(key)!r}, here "
                                f"{ours[key]!r}): resume it with its own settings")
        _abandon_running(study)
    else:
        study = optuna.create_study(study_name=STUDY_NAME, storage=storage,
                                    direction="minimize")
        study.set_user_attr("settings", _jsonable(tuning.settings()))
        study.set_user_attr("seed", seed)
    study.sampler = _sampler(seed, len(study.trials), parallel)
    return study


def _jsonable(x):
    import json
    return json.loads(json.dumps(x))


def _abandon_running(study):
    """Trials asked but never told (the study was stopped): failed, marked
    interrupted, and not counted against the budget."""
    from optuna.trial import TrialState
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study._storage.set_trial_user_attr(t._trial_id, "status", "interrupted")
        study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)


def counted(study):
    """The trials that count against the budget: every one told a result."""
    return [t for t in study.trials if t.state.is_finished()
            and t.user_attrs.get("status") != "interrupted"]


def _distributions(tuning):
    from optuna.distributions import FloatDistribution
    return {k: FloatDistribution(r.low, r.high, log=r.log) for k, r in tuning.ranges.items()}


def _task(tuning, trial, measure):
    """The campaign run of a trial (studies.campaign.execute's task)."""
    values = {f"{tuning.component}.{k}": v for k, v in trial.params.items()}
    return (trial.number, str(tuning.scenario), str(tuning.fmu_dir), tuning.label(),
            tuning.variant, values, tuning.experiment, ("cost",), tuning.time_limit,
            None, measure)


def _tell(study, trial, row):
    """The run's row as the trial's result: its cost, or a failed trial."""
    from optuna.trial import TrialState
    for key in ("status", "error", "wall_time", "worker"):
        value = row.get(key)
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        study._storage.set_trial_user_attr(trial._trial_id, key, value)
    cost = row.get("cost", math.nan)
    if row["status"] == "ok" and math.isfinite(cost):
        study.tell(trial, cost)
    else:
        if row["status"] == "ok":
            study._storage.set_trial_user_attr(trial._trial_id, "error",
                                               f"the cost is {cost!r}")
        study.tell(trial, state=TrialState.FAIL)


def tune(tuning, out, budget, seed=0, workers=2, scheduler=None, resume=False,
         progress=None, announce=print, command=None):
    """Run the study in ``out`` up to ``budget`` counted trials; returns the study.
    ``progress(study, row)`` as each trial is told. Ctrl-C keeps every trial told;
    ``command`` goes into best.toml as the way to make the study again."""
    parallel = workers > 1 or bool(scheduler)
    study = open_study(tuning, out, seed, resume, parallel)
    todo = budget - len(counted(study))
    announce(f"{tuning.scenario.name}: tuning {tuning.component} "
             f"({', '.join(tuning.ranges)}) on --cost {tuning.cost}, {todo} trials "
             f"({len(counted(study))} already done) on "
             + (f"--scheduler {scheduler}" if scheduler else
                f"{workers} local worker processes" if parallel else "this process"))
    measure = cost_function(tuning.cost, f"{tuning.scenario}:")
    distributions = _distributions(tuning)
    progress = progress or (lambda study, row: None)
    try:
        if todo <= 0:
            pass
        elif not parallel:
            _in_process(study, tuning, measure, distributions, todo, progress)
        else:
            _on_dask(study, tuning, measure, distributions, todo, progress, workers,
                     scheduler, announce)
    finally:
        write_results(study, tuning, out, command)
    return study


def _in_process(study, tuning, measure, distributions, todo, progress):
    from orchestrator.master import stop_on_signals
    with stop_on_signals() as stop:
        for _ in range(todo):
            trial = study.ask(distributions)
            row = execute(_task(tuning, trial, measure))
            if stop.received is not None:       # cut short: not a result
                raise KeyboardInterrupt
            _tell(study, trial, row)
            progress(study, row)


def _on_dask(study, tuning, measure, distributions, todo, progress, workers, scheduler,
             announce):
    """Trials on the campaign's Dask path: one trial per task and as many in flight as
    there are worker threads, so each trial is asked after every result in (TPE with
    a constant liar for those still running)."""
    from .dask_runs import BatchRunner, NoWorkers, announce_dashboard
    cluster = connect(scheduler, workers, lambda c: announce_dashboard(c, announce))
    asked = {}

    def trials():
        for _ in range(todo):
            trial = study.ask(distributions)
            asked[trial.number] = trial
            yield [_task(tuning, trial, measure)]

    def emit(row):
        _tell(study, asked.pop(row["index"]), row)
        progress(study, row)

    def gave_none(task, why, status="failed"):
        return {"index": task[0], "status": status, "error": why, "cost": math.nan}
    try:
        runner = BatchRunner(cluster, execute_batch, emit,
                             partial(gave_none, status="lost"), gave_none, announce,
                             window=max(1, cluster.threads()))
        runner.run(trials())
    except NoWorkers as e:
        raise TuneError(f"{e} (--resume runs the rest)") from None
    finally:
        cluster.close()


# -- results -------------------------------------------------------------------------

def trials_table(study, tuning):
    """One row per trial: number, the parameters, cost, state, status, error, wall
    time (s) and worker."""
    import pyarrow as pa
    columns = {"number": [], **{k: [] for k in tuning.ranges}, "cost": [], "state": [],
               "status": [], "error": [], "wall_time": [], "worker": []}
    for t in study.trials:
        columns["number"].append(t.number)
        for k in tuning.ranges:
            columns[k].append(t.params.get(k, math.nan))
        columns["cost"].append(t.value if t.value is not None else math.nan)
        columns["state"].append(t.state.name)
        for key in ("status", "error", "worker"):
            columns[key].append(t.user_attrs.get(key))
        wall = t.user_attrs.get("wall_time")
        columns["wall_time"].append(math.nan if wall is None else wall)
    types = {"number": pa.int64(), "state": pa.string(), "status": pa.string(),
             "error": pa.string(), "worker": pa.string()}
    return pa.table({k: pa.array(v, type=types.get(k, pa.float64()))
                     for k, v in columns.items()})


def best_snippet(study, tuning, command=None):
    """The best trial's parameters as a ``[variants.NAME-tuned]`` TOML table: the
    scenario's (or the variant's) values of the component with the tuned ones over
    them."""
    best = study.best_trial
    name = f"{tuning.label()}-tuned"
    values = {**tuning.base_values, **best.params}
    lines = [f"# best of {len(counted(study))} trials on --cost {tuning.cost}: "
             f"{best.value:.6g} (trial {best.number})"]
    if command:
        lines.append(f"# {command}")
    lines += [f"[variants.{name}]", f'component = "{tuning.component}"',
              f'fmu = "{tuning.fmu.name}"', f"[variants.{name}.parameters]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    text = "\n".join(lines) + "\n"
    tomllib.loads(text)                 # what we write reads back
    return text


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_results(study, tuning, out, command=None):
    """trials.parquet, best.toml and the figures of the study so far."""
    import pyarrow.parquet as pq
    from . import plots
    out = Path(out)
    pq.write_table(trials_table(study, tuning), out / (TRIALS + ".tmp"))
    (out / (TRIALS + ".tmp")).replace(out / TRIALS)
    if not any(t.value is not None for t in study.trials):
        return
    (out / BEST).write_text(best_snippet(study, tuning, command))
    for name, fig in study_figures(study, tuning).items():
        plots.save(fig, out / name)


def study_figures(study, tuning):
    """history.png (each trial's cost and the best so far) and importance.png
    (Optuna's PED-ANOVA importance of each parameter, when two trials or more
    completed)."""
    import matplotlib.pyplot as plt
    import optuna
    done = [t for t in study.trials if t.value is not None]
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    x = [t.number for t in done]
    y = np.array([t.value for t in done])
    ax.plot(x, y, "o", ms=4, label="trial")
    ax.step(x, np.minimum.accumulate(y), where="post", label="best so far")
    if np.all(y > 0):
        ax.set_yscale("log")
    ax.set(xlabel="trial", ylabel=f"cost ({tuning.cost})",
           title=f"{tuning.scenario.stem}: tuning {tuning.label()}.{tuning.component}")
    ax.legend()
    figures = {"history.png": fig}
    if len(done) >= 2 and len(tuning.ranges) >= 1:
        try:
            importance = optuna.importance.get_param_importances(study)
        except (RuntimeError, ValueError):   # too few distinct trials to tell
            return figures
        fig, ax = plt.subplots(figsize=(7, 1 + 0.4 * len(importance)),
                               layout="constrained")
        names = list(importance)[::-1]
        ax.barh(names, [importance[n] for n in names])
        ax.set(xlabel="importance (PED-ANOVA, sums to 1)",
               title=f"{tuning.scenario.stem}: which parameter sets the cost")
        figures["importance.png"] = fig
    return figures
