"""Campaigns: one scenario varied over parameter grids and random draws, crossed with
variants, each run's metrics one row of a Parquet table, the runs on Dask workers.

The file format is in docs/campaigns.md; in short::

    scenario = "../robustness.toml"          # relative to the campaign file
    variants = ["ASTFTSMC", "ASTSMC", "CascadedPID"]
    metrics = ["MSE", "IAE_int", "peak"]
    samples = 100                             # Monte Carlo draws
    seed = 1
    time_limit = 120.0                        # s of wall clock per run
    [experiment]
    stop_time = 12.0
    [grid]
    "controller.lam" = [4.0, 8.0]
    [random]
    "plant.Jxx" = { uniform = [-0.3, 0.3], relative = true }

Run ``index`` is sample ``s``, grid point ``g`` and variant ``v`` with
``index = (s * n_grid + g) * n_variants + v``: the first runs cover every variant (for
``--limit``), and the draws of sample ``s`` depend on the seed, ``s`` and the
parameter's name only, so every variant and grid point of a sample meets the same
draws, whatever the worker count or order of execution.

Results in ``--output DIR``: ``parts/part-*.parquet`` written as runs finish (a
campaign stopped half-way keeps them and ``--resume`` runs only the missing indices),
merged into ``results.parquet`` at the end; ``campaign.toml`` (the file it was made
from), ``summary.md`` and the figures; with ``--traces`` ``traces/run-INDEX.parquet``,
every recorded output of each run.
"""

import math
import os
import socket
import time
import tomllib
import zlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from statistics import NormalDist

import numpy as np

from orchestrator.scenario import ScenarioError

from .metrics import DEFINITIONS, NAMED_METRICS

#: The metrics a campaign may ask for (studies.metrics.DEFINITIONS, mean of the
#: three angles, then studies.metrics.NAMED_METRICS); larger is worse for each of
#: them. A run without the columns a metric needs has nan for it.
METRICS = tuple(DEFINITIONS) + tuple(NAMED_METRICS)
#: More runs than this need --yes (or --limit): a typo in a grid should not start a
#: week of computing.
CONFIRM_ABOVE = 10_000
#: The part files are written at least this often (s) and every this many rows.
PART_SECONDS, PART_ROWS = 5.0, 200
BASE = "base"       # the variant label of the scenario as written


class CampaignError(ValueError):
    """A campaign that cannot run: one line naming the file and the key."""


@dataclass(frozen=True)
class Distribution:
    kind: str                 # "uniform", "normal", "truncated_normal"
    args: tuple
    relative: bool = False

    def draw(self, rng):
        if self.kind == "uniform":
            return float(rng.uniform(*self.args))
        if self.kind == "normal":
            return float(rng.normal(*self.args))
        mean, sigma, low, high = self.args      # inverse CDF: one draw, no rejection
        d = NormalDist(mean, sigma)
        a, b = d.cdf(low), d.cdf(high)
        u = a + (b - a) * float(rng.uniform())
        return min(max(d.inv_cdf(min(max(u, 1e-300), 1 - 1e-16)), low), high)


@dataclass
class Campaign:
    path: Path
    text: str
    scenario: Path
    fmu_dir: Path
    variants: dict            # label -> scenario variant name (None: the scenario's own)
    grid: dict                # "comp.var" -> (values, relative)
    random: dict              # "comp.var" -> Distribution
    samples: int
    seed: int
    metrics: tuple
    experiment: dict          # stop_time, step overrides
    time_limit: float | None
    nominal: dict = field(default_factory=dict)    # label -> {"comp.var": value}

    @property
    def n_grid(self):
        return math.prod(len(v) for v, _ in self.grid.values())

    @property
    def n_runs(self):
        return self.samples * self.n_grid * len(self.variants)

    @property
    def parameters(self):
        return list(self.grid) + list(self.random)

    def run(self, index):
        """(variant label, sample, {"comp.var": value}) of run ``index``."""
        labels = list(self.variants)
        rest, v = divmod(index, len(labels))
        sample, g = divmod(rest, self.n_grid)
        label = labels[v]
        values = {}
        for name, (points, relative) in self.grid.items():
            g, k = divmod(g, len(points))
            values[name] = self._value(label, name, points[k], relative)
        for name, dist in self.random.items():
            values[name] = self._value(label, name, dist.draw(draws(self.seed, sample,
                                                                    name)), dist.relative)
        return label, sample, values

    def _value(self, label, name, x, relative):
        return self.nominal[label][name] * (1.0 + x) if relative else x


def draws(seed, sample, name):
    """The random generator of one parameter of one sample: a function of the
    campaign's seed, the sample number and the parameter's name only."""
    return np.random.default_rng([seed, sample, zlib.crc32(name.encode())])


# -- reading a campaign file ---------------------------------------------------------

@dataclass(frozen=True)
class Spaced:
    """The points of a ``linear`` or ``log`` grid, each computed when a run needs it,
    bit for bit as numpy's linspace and geomspace compute it: a grid of 1e9 points
    costs nothing until its runs run."""
    kind: str                 # "linear" or "log"
    start: float
    stop: float
    n: int

    def __len__(self):
        return self.n

    def __getitem__(self, k):
        k = k + self.n if k < 0 else k
        if not 0 <= k < self.n:
            raise IndexError(k)
        if self.kind == "linear":
            return _linspace_at(self.start, self.stop, self.n, k)
        if k in (0, self.n - 1):            # geomspace sets its ends exactly
            return self.start if k == 0 else self.stop
        sign = math.copysign(1.0, self.start)
        exponent = _linspace_at(math.log10(self.start / sign),
                                math.log10(self.stop / sign), self.n, k)
        return float(np.power(10.0, exponent)) * sign

    def __iter__(self):
        return (self[k] for k in range(self.n))


def _linspace_at(start, stop, n, k):
    """np.linspace(start, stop, n)[k], with the same floating-point operations."""
    if n == 1:
        return 0.0 * (stop - start) + start
    if k == n - 1:
        return stop
    delta = stop - start
    step = delta / (n - 1)
    return (k / (n - 1)) * delta + start if step == 0 else k * step + start


def _number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _leaves(table, where, is_leaf, prefix=""):
    """{"comp.var": spec} of a [grid] or [random] table; dotted keys written without
    quotes (plant.Jxx = ...) arrive as nested tables and are joined again."""
    out = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and not is_leaf(value):
            if not value:
                raise CampaignError(f"{where} {name}: an empty table")
            out.update(_leaves(value, where, is_leaf, name + "."))
        else:
            out[name] = value
    return out


GRID_KINDS = ("values", "linear", "log")
#: A normal draw's mean +- this many sigmas must be finite (a draw beyond has
#: probability 1e-23).
SIGMAS = 10
RANDOM_KINDS = ("uniform", "normal", "truncated_normal")


def _grid(name, spec, where):
    at = f"{where} [grid] {name}:"
    relative = False
    if isinstance(spec, dict):
        unknown = set(spec) - set(GRID_KINDS) - {"relative"}
        kinds = [k for k in GRID_KINDS if k in spec]
        if unknown or len(kinds) != 1:
            raise CampaignError(f"{at} expected a list, or a table with one of "
                                f"{', '.join(GRID_KINDS)} (and relative)")
        relative = spec.get("relative", False)
        if not isinstance(relative, bool):
            raise CampaignError(f"{at} relative must be true or false")
        kind, arg = kinds[0], spec[kinds[0]]
        if kind != "values":
            if not (isinstance(arg, list) and len(arg) == 3 and _number(arg[0])
                    and _number(arg[1]) and isinstance(arg[2], int)
                    and not isinstance(arg[2], bool)):
                raise CampaignError(f"{at} {kind} = [start, stop, count] with a whole "
                                    f"count")
            start, stop, n = arg
            if n < 1:
                raise CampaignError(f"{at} an empty grid ({kind} count {n})")
            if kind == "log" and (start <= 0 or stop <= 0):
                raise CampaignError(f"{at} log needs start and stop > 0")
            if not math.isfinite(float(stop) - float(start)):
                raise CampaignError(f"{at} {kind} from {start:g} to {stop:g}: the span "
                                    f"is not a finite number")
            return Spaced(kind, float(start), float(stop), n), relative
        spec = arg
    if not isinstance(spec, list):
        raise CampaignError(f"{at} expected a list of values")
    if not spec:
        raise CampaignError(f"{at} an empty grid")
    for x in spec:
        if not (isinstance(x, (bool, int, str)) or _number(x)):
            raise CampaignError(f"{at} {x!r} is not a finite number, a boolean or text")
        if relative and not _number(x):
            raise CampaignError(f"{at} a relative grid needs numbers, not {x!r}")
    return tuple(spec), relative


def _distribution(name, spec, where):
    at = f"{where} [random] {name}:"
    if not isinstance(spec, dict):
        raise CampaignError(f"{at} expected a table with one of {', '.join(RANDOM_KINDS)}")
    kinds = [k for k in RANDOM_KINDS if k in spec]
    unknown = set(spec) - set(RANDOM_KINDS) - {"relative"}
    if unknown or len(kinds) != 1:
        raise CampaignError(f"{at} expected one of {', '.join(RANDOM_KINDS)} (and "
                            f"relative)" + (f", not {', '.join(sorted(unknown))}"
                                            if unknown else ""))
    kind = kinds[0]
    args, size = spec[kind], {"uniform": 2, "normal": 2, "truncated_normal": 4}[kind]
    form = {"uniform": "[low, high]", "normal": "[mean, sigma]",
            "truncated_normal": "[mean, sigma, low, high]"}[kind]
    if not (isinstance(args, list) and len(args) == size and all(map(_number, args))):
        raise CampaignError(f"{at} {kind} = {form}, finite numbers")
    relative = spec.get("relative", False)
    if not isinstance(relative, bool):
        raise CampaignError(f"{at} relative must be true or false")
    if kind == "uniform" and not args[0] < args[1]:
        raise CampaignError(f"{at} uniform needs low < high, not {args}")
    if kind == "uniform" and not math.isfinite(float(args[1]) - float(args[0])):
        raise CampaignError(f"{at} uniform from {args[0]:g} to {args[1]:g}: the width "
                            f"is not a finite number")
    if kind != "uniform" and not args[1] > 0:
        raise CampaignError(f"{at} sigma must be positive, not {args[1]!r}")
    if kind != "uniform" and not all(math.isfinite(float(args[0]) + z * float(args[1]))
                                     for z in (-SIGMAS, SIGMAS)):
        raise CampaignError(f"{at} mean {args[0]:g} +- {SIGMAS} sigma ({args[1]:g}) is "
                            f"not a finite number: draws would overflow")
    if kind == "truncated_normal":
        mean, sigma, low, high = args
        if not low < high:
            raise CampaignError(f"{at} truncated_normal needs low < high")
        d = NormalDist(mean, sigma)
        if d.cdf(high) - d.cdf(low) < 1e-12:
            raise CampaignError(f"{at} [low, high] holds no probability of "
                                f"N({mean}, {sigma})")
    return Distribution(kind, tuple(float(a) for a in args), relative)


KEYS = {"scenario", "variants", "metrics", "samples", "seed", "time_limit", "experiment",
        "grid", "random", "fmu_dir"}


def load_campaign(path, fmu_dir=None):
    """Read and check a campaign file against its scenario and FMUs (CampaignError,
    one line, for any mistake): nothing is run."""
    from orchestrator.scenario import DEFAULT_FMU_DIR, load

    path = Path(path)
    where = f"{path}:"
    text, data = _read(path)
    unknown = sorted(set(data) - KEYS)
    if unknown:
        raise CampaignError(f"{where} unknown key {unknown[0]!r} (known: "
                            f"{', '.join(sorted(KEYS))})")
    if not isinstance(data.get("scenario"), str):
        raise CampaignError(f"{where} scenario = \"FILE.toml\" is missing")
    scenario = (path.parent / data["scenario"]).resolve()
    fmu_dir = Path(fmu_dir or DEFAULT_FMU_DIR)
    try:
        system = load(scenario, fmu_dir)
    except ScenarioError as e:
        raise CampaignError(f"{where} scenario: {e}") from None
    samples, seed, time_limit, metrics, experiment = _settings(data, where)
    variants = _variants(data, system, scenario, where)
    grid, random = _ranges(data, where)
    campaign = Campaign(path, text, scenario, fmu_dir, variants, grid, random, samples,
                        seed, tuple(metrics), dict(experiment), time_limit)
    for label, variant in variants.items():
        _check_variant(campaign, system.with_variant(variant) if variant else system,
                       label, variant, where)
    return campaign


def _read(path):
    """(text, TOML data) of a campaign file."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CampaignError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise CampaignError(f"{path}: cannot read it: {getattr(e, 'strerror', None) or e}") \
            from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise CampaignError(f"{path}: not valid TOML: {e}") from None


def _settings(data, where):
    """samples, seed, time_limit, metrics and [experiment] of a campaign file."""
    def integer(key, default, low):
        value = data.get(key, default)
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise CampaignError(f"{where} {key} must be a whole number >= {low}, not "
                                f"{value!r}")
        return value
    samples, seed = integer("samples", 1, 1), integer("seed", 0, 0)
    time_limit = data.get("time_limit")
    if time_limit is not None and not (_number(time_limit) and time_limit > 0):
        raise CampaignError(f"{where} time_limit must be a positive number of seconds")
    metrics = data.get("metrics", ["MSE", "IAE_int", "peak"])
    if not (isinstance(metrics, list) and metrics):
        raise CampaignError(f"{where} metrics must be a non-empty list")
    for m in metrics:
        if m not in METRICS:
            raise CampaignError(f"{where} metrics: unknown metric {m!r} (known: "
                                f"{', '.join(METRICS)})")
    experiment = data.get("experiment", {})
    if not isinstance(experiment, dict) or set(experiment) - {"stop_time", "step"}:
        raise CampaignError(f"{where} [experiment] takes stop_time and step only")
    for k, v in experiment.items():
        if not (_number(v) and v > 0):
            raise CampaignError(f"{where} [experiment] {k} must be a positive number")
    return samples, seed, time_limit, metrics, experiment


def _variants(data, system, scenario, where):
    """{label: the scenario's variant name, or None for the scenario as written}."""
    labels = data.get("variants", [BASE])
    if not (isinstance(labels, list) and labels and all(isinstance(x, str) for x in labels)):
        raise CampaignError(f"{where} variants must be a non-empty list of names")
    if len(set(labels)) != len(labels):
        raise CampaignError(f"{where} variants: a name is given twice")
    own = {c.fmu.stem for c in system.components.values()}
    variants = {}
    for label in labels:
        if label in system.variants:
            variants[label] = label
        elif label == BASE or label in own:
            variants[label] = None
        else:
            raise CampaignError(
                f"{where} variants: no variant {label!r} in {scenario.name} (its "
                f"variants: {', '.join(system.variants) or 'none'}; {BASE!r} or the name "
                f"of one of its own FMUs, {', '.join(sorted(own))}, is the scenario as "
                f"written)")
    return variants


def _ranges(data, where):
    """({name: grid}, {name: Distribution}) of the [grid] and [random] tables."""
    grid_table, random_table = data.get("grid", {}), data.get("random", {})
    for key, table in (("grid", grid_table), ("random", random_table)):
        if not isinstance(table, dict):
            raise CampaignError(f"{where} [{key}] must be a table")
    grid = {n: _grid(n, s, where) for n, s in _leaves(
        grid_table, f"{where} [grid]", lambda t: bool(set(t) & set(GRID_KINDS))).items()}
    random = {n: _distribution(n, s, where) for n, s in _leaves(
        random_table, f"{where} [random]",
        lambda t: bool(set(t) & set(RANDOM_KINDS))).items()}
    both = set(grid) & set(random)
    if both:
        raise CampaignError(f"{where} {sorted(both)[0]} is both in [grid] and [random]")
    return grid, random


def _check_variant(campaign, system_v, label, variant, where):
    """Every varied name against the variant's FMUs, its nominal value noted, and
    every value a run may set, as the runs set it (each grid value: a linear or log
    grid lies between its ends; the bounds of a bounded distribution, one draw of a
    normal one), before anything runs."""
    from orchestrator.api import apply_overrides
    grid, random = campaign.grid, campaign.random
    nominal = campaign.nominal[label] = {}
    for name in campaign.parameters:
        section = "grid" if name in grid else "random"
        relative = grid[name][1] if name in grid else random[name].relative
        nominal[name] = _nominal(system_v, name, relative, label, variant,
                                 f"{where} [{section}] {name}:", campaign.scenario.name)
    checks = [("grid", n, campaign._value(label, n, x, r)) for n, (xs, r)
              in grid.items() for x in ((xs[0], xs[-1]) if isinstance(xs, Spaced)
                                        else xs)]
    checks += [("random", n, campaign._value(label, n, x, d.relative))
               for n, d in random.items() for x in _extremes(d, campaign.seed, n)]
    for section, name, value in checks:
        try:
            apply_overrides(system_v, values={name: value})
        except ScenarioError as e:
            why = str(e).split(f"--set {name}: ", 1)[-1]
            raise CampaignError(f"{where} [{section}] {name}: {why}"
                                + (f" (variant {label})" if variant else "")) from None
    try:
        apply_overrides(system_v, **campaign.experiment)
    except ScenarioError as e:
        raise CampaignError(f"{where} [experiment]: {e}") from None


def _nominal(system_v, name, relative, label, variant, at, scenario_name):
    """The value the scenario (or the variant) gives ``name``, else the FMU's start."""
    from orchestrator.scenario import _model_description
    comp, dot, var = name.partition(".")
    if not dot or comp not in system_v.components:
        raise CampaignError(f"{at} no component {comp!r} in {scenario_name} "
                            f"(components: {', '.join(system_v.components)})")
    c = system_v.components[comp]
    md = _model_description(c.fmu, at)
    v = next((x for x in md.modelVariables if x.name == var), None)
    if v is None:
        raise CampaignError(f"{at} unknown parameter: {c.fmu.name} (component "
                            f"{comp}" + (f", variant {label}" if variant else "")
                            + f") has no variable {var!r}")
    value = c.values.get(var, v.start)
    if isinstance(value, str) and var not in c.values:   # FMPy's start text
        value = {"Real": float, "Integer": int, "Enumeration": int}.get(
            v.type, str)(value)
    if relative and not (_number(value) and value != 0):
        raise CampaignError(f"{at} a relative range on {comp}.{var} = "
                            f"{value!r} (the scenario's value): relative to zero "
                            f"is zero; give absolute values")
    return value


def _extremes(dist, seed, name):
    """The values of ``dist`` that bound its draws: its bounds, or the first draw of
    an unbounded one."""
    if dist.kind == "uniform":
        return dist.args
    if dist.kind == "truncated_normal":
        return dist.args[2:]
    return (dist.draw(draws(seed, 0, name)),)


# -- one run, on a worker ------------------------------------------------------------

@lru_cache(maxsize=32)
def _system(scenario, fmu_dir, variant):
    """The loaded scenario (with the variant), once per worker process: the FMUs
    themselves are unpacked once per process by orchestrator.slave.extracted."""
    from orchestrator.scenario import load
    system = load(scenario, fmu_dir)
    return system.with_variant(variant) if variant else system


def execute(task):
    """Run one campaign run here and return its row: never raises, a failure is a row
    with status and error (also what each Dask worker executes)."""
    index, scenario, fmu_dir, label, variant, values, experiment, metrics, time_limit, \
        traces = task[:10]
    # an 11th item: the run's measure(rows) -> {name: value} (studies.tune's cost)
    measure = task[10] if len(task) > 10 else _metrics
    started = time.perf_counter()
    row = {"index": index, "variant": label, **{k: v for k, v in values.items()},
           **{m: math.nan for m in metrics}, "status": "ok", "error": None,
           "wall_time": math.nan, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        from orchestrator.api import apply_overrides
        from orchestrator.master import Master
        from orchestrator.recording import unqualified

        system = apply_overrides(_system(scenario, fmu_dir, variant), values=values,
                                 **experiment)
        master = Master(system)
        if time_limit is not None:
            def watch(k, n):        # the master stops at its next communication point
                if time.perf_counter() - started > time_limit:
                    master.stop_requested = f"wall-clock limit of {time_limit:g} s " \
                                            f"exceeded"
            master.progress = watch
        result = master.run()
        rows = result.rows
        if traces and rows is not None and len(rows):
            _write_trace(Path(traces) / f"run-{index:07d}.parquet", rows)
        if result.error is not None or result.terminated:
            text = " ".join(str(result.error or result.terminated).split())
            row["status"] = "timeout" if "wall-clock limit" in text else "failed"
            row["error"] = text
        elif rows is None or len(rows) < 2:
            row["status"], row["error"] = "failed", "the run gave fewer than two rows"
        else:
            bad = [n for n in rows.dtype.names if not np.all(np.isfinite(rows[n]))]
            if bad:
                row["status"] = "failed"
                row["error"] = f"{bad[0]} is not finite from t=" \
                    f"{rows['time'][~np.isfinite(rows[bad[0]])][0]:.9g} s"
            else:
                m = measure(unqualified(rows))
                for name in metrics:
                    row[name] = math.nan if m.get(name) is None else m[name]
    except Exception as e:  # noqa: BLE001 - a run's failure is data, never the end
        row["status"], row["error"] = "failed", f"{type(e).__name__}: " \
            + " ".join(str(e).split())
    row["wall_time"] = time.perf_counter() - started
    return row


def _metrics(rows):
    """{name: value or None} of every metric of METRICS the rows have the columns
    of (the attitude ones need the angles and their references)."""
    from .metrics import AXES, control_metrics, named_metrics
    attitude = all(c in rows.dtype.names for a in AXES for c in (a, f"{a}_ref"))
    m = {k: v[1] for k, v in control_metrics(rows).items()} if attitude else {}
    return m | named_metrics(rows)


def _write_trace(path, rows):
    import pyarrow as pa
    import pyarrow.parquet as pq
    pq.write_table(pa.table({n: rows[n] for n in rows.dtype.names}), path)


def warm(scenario, fmu_dir, variants):
    """Imports and scenario loads on a worker before the first run (client.run)."""
    import orchestrator.master  # noqa: F401
    from . import metrics  # noqa: F401
    for variant in variants:
        _system(scenario, fmu_dir, variant)
    return os.getpid()


# -- the table -----------------------------------------------------------------------

def schema(campaign):
    import pyarrow as pa

    def kind(values):
        if all(isinstance(x, bool) for x in values):
            return pa.bool_()
        if all(isinstance(x, int) and not isinstance(x, bool) for x in values):
            return pa.int64()
        if all(_number(x) for x in values):
            return pa.float64()
        return pa.string()
    fields = [("index", pa.int64()), ("variant", pa.string())]
    for name, (points, relative) in campaign.grid.items():
        spaced = relative or isinstance(points, Spaced)
        fields.append((name, pa.float64() if spaced else kind(points)))
    fields += [(name, pa.float64()) for name in campaign.random]
    fields += [(m, pa.float64()) for m in campaign.metrics]
    fields += [("status", pa.string()), ("error", pa.string()),
               ("wall_time", pa.float64()), ("worker", pa.string())]
    return pa.schema(fields)


class Results:
    """The campaign's rows in its output folder (studies.campaign_folder): parts as
    runs finish, merged at the end. Holds the folder's lock until :meth:`close`."""

    def __init__(self, out, campaign, resume):
        from .campaign_folder import CampaignFolder, FolderError, Rows
        try:
            self.folder = CampaignFolder(out, campaign.text, schema(campaign), resume)
        except FolderError as e:
            raise CampaignError(str(e)) from None
        self.rows = Rows(self.folder, PART_ROWS, PART_SECONDS)
        self.add, self.flush = self.rows.add, self.rows.flush

    def prepare(self):
        self.folder.prepare()

    def done(self):
        """The indices with a row already (from the merged table and the parts)."""
        return {i for table in self._tables() for i in table["index"].to_pylist()}

    def _tables(self):
        from .campaign_folder import FolderError
        try:
            return self.folder.tables()
        except FolderError as e:
            raise CampaignError(str(e)) from None

    def merge(self):
        """Every row so far as one table sorted by index, written to results.parquet
        (atomically), the parts removed; returns the table."""
        import pyarrow as pa
        self.flush()
        tables = self._tables()
        table = pa.concat_tables(tables) if tables else self.folder.schema.empty_table()
        table = table.sort_by("index")
        index = table["index"].to_numpy()
        keep = np.ones(len(index), bool)
        keep[1:] = index[1:] != index[:-1]          # a run recorded twice: the first
        table = table.filter(pa.array(keep)) if not keep.all() else table
        self.folder.write_table(table)
        return table

    def close(self):
        self.folder.close()


# -- running -------------------------------------------------------------------------

def tasks(campaign, indices, traces):
    for index in indices:
        label, _, values = campaign.run(index)
        yield (index, str(campaign.scenario), str(campaign.fmu_dir), label,
               campaign.variants[label], values, campaign.experiment, campaign.metrics,
               campaign.time_limit, traces)


def connect(scheduler=None, workers=2, start=None):
    """The Dask workers (:class:`studies.dask_runs.Workers`): of the cluster at
    ``scheduler``, or of a new local cluster of ``workers`` single-threaded worker
    processes. ``start(client)`` runs on each new cluster's client."""
    from .dask_runs import Workers
    try:
        return Workers(scheduler, workers, start)
    except (OSError, TimeoutError) as e:
        raise CampaignError(f"--scheduler {scheduler}: cannot connect: {e}") from None


def run_campaign(campaign, out, scheduler=None, workers=2, resume=False, limit=None,
                 traces=False, progress=None, announce=print, report=None):
    """Run every missing run of ``campaign`` (the first ``limit``), rows into ``out``;
    returns (the merged table, how many ran now). ``workers=1`` without a scheduler
    runs in this process. KeyboardInterrupt (Ctrl-C) keeps every finished row.
    ``progress(row)`` as each run finishes (``progress.begin(n)`` first, if it has
    one, with the number of runs to do); ``announce(text)`` for what it is doing;
    ``report(table)`` writes what goes with the table, while the folder is locked."""
    from orchestrator.leftovers import clean
    clean()                           # what killed runs left in $TMPDIR
    results = Results(out, campaign, resume)
    try:
        table, ran = _run_missing(campaign, results, out, scheduler, workers, resume,
                                  limit, traces, progress, announce)
        if report is not None:
            report(table)
        return table, ran
    finally:
        results.close()


def _run_missing(campaign, results, out, scheduler, workers, resume, limit, traces,
                 progress, announce):
    total = campaign.n_runs if limit is None else min(limit, campaign.n_runs)
    # the rows there are read (and checked) before anything is said or written
    done = {i for i in results.done() if i < total} if resume else set()
    where = f"--scheduler {scheduler}" if scheduler else (
        f"{workers} local worker processes" if workers > 1 else "this process")
    announce(f"{campaign.path}: {total} runs ({len(campaign.variants)} variants x "
             f"{campaign.n_grid} grid points x {campaign.samples} samples"
             + (f", the first {total}" if total < campaign.n_runs else "")
             + f") on {where}, results in {out}")
    todo = _Todo(total, done)
    results.prepare()
    trace_dir = None
    if traces:
        trace_dir = Path(out).resolve() / "traces"
        trace_dir.mkdir(exist_ok=True)
        trace_dir = str(trace_dir)
    progress = progress or (lambda row: None)
    if hasattr(progress, "begin"):      # a progress bar over the runs to do now
        progress.begin(len(todo))
    if done:
        announce(f"resuming: {total - len(todo)} of {total} runs already in {out}")
    try:
        if not todo:
            pass
        elif workers <= 1 and not scheduler:
            _in_process(campaign, todo, trace_dir, results, progress)
        else:
            _on_dask(campaign, todo, trace_dir, results, progress, scheduler, workers,
                     announce)
    finally:
        results.flush()
    return results.merge(), len(todo)


class _Todo:
    """The run indices below ``total`` not in ``done``, in order: generated as they
    are needed, so that 1e9 runs cost no memory before they run."""

    def __init__(self, total, done):
        self.total, self.done = total, done

    def __len__(self):
        return self.total - len(self.done)

    def __iter__(self):
        return (i for i in range(self.total) if i not in self.done)


def _in_process(campaign, todo, trace_dir, results, progress):
    from orchestrator.master import stop_on_signals
    with stop_on_signals() as stop:
        for task in tasks(campaign, todo, trace_dir):
            row = execute(task)
            if stop.received is not None:       # this run was cut short: not a row
                raise KeyboardInterrupt
            results.add(row)
            progress(row)


#: A Dask task carries a batch of runs: a task costs a few ms of scheduling and
#: transfer, a tenth of a short run (0.1 s simulated: about 30 ms). About
#: BATCHES_PER_WORKER tasks per worker thread keep the wait for the last batch short.
BATCHES_PER_WORKER, MAX_BATCH = 20, 32


def batch_size(runs, workers):
    """Runs per Dask task for ``runs`` runs on ``workers`` worker threads."""
    from .dask_runs import batch_size
    return batch_size(runs, workers, BATCHES_PER_WORKER, MAX_BATCH)


def execute_batch(batch):
    """The rows of several runs (one Dask task), each run as :func:`execute`."""
    return [execute(task) for task in batch]


def _batches(items, size):
    """Lists of ``size`` items of the iterator ``items`` (the last one shorter)."""
    batch = []
    for item in items:
        batch.append(item)
        if len(batch) == size:
            yield batch
            batch = []
    if batch:
        yield batch


def _on_dask(campaign, todo, trace_dir, results, progress, scheduler, workers, announce):
    from .dask_runs import BatchRunner, NoWorkers, announce_dashboard
    variants = [v or None for v in sorted({v or "" for v in campaign.variants.values()})]

    def start(client):          # imports and the scenario on every worker, first
        announce_dashboard(client, announce)
        try:
            client.run(warm, str(campaign.scenario), str(campaign.fmu_dir), variants)
        except Exception as e:  # noqa: BLE001 - a worker without our code or files
            raise CampaignError(f"the workers cannot run this campaign: "
                                f"{type(e).__name__}: {' '.join(str(e).split())}") \
                from None
    cluster = connect(scheduler, workers, start)
    emitted = 0

    def emit(row):
        nonlocal emitted
        emitted += 1
        results.add(row)
        progress(row)
    try:
        size = batch_size(len(todo), cluster.threads())
        runner = BatchRunner(cluster, execute_batch, emit,
                             lambda task, why: _failed(campaign, task, why, "lost"),
                             lambda task, why: _failed(campaign, task, why), announce,
                             timeout=None if campaign.time_limit is None
                             else 2 * campaign.time_limit + 60)
        runner.run(_batches(tasks(campaign, todo, trace_dir), size))
    except NoWorkers as e:
        raise CampaignError(f"{e}; {len(todo) - emitted} not started (--resume runs "
                            f"them)") from None
    finally:
        cluster.close()


def _failed(campaign, task, error, status="failed"):
    """The row of a run that returned no row of its own."""
    label, _, values = campaign.run(task[0])
    return {"index": task[0], "variant": label, **values,
            **{m: math.nan for m in campaign.metrics}, "status": status,
            "error": error, "wall_time": math.nan, "worker": None}
