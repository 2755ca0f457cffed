"""The Python front end: ``run(scenario, **overrides) -> RunResult``."""

from dataclasses import replace
from pathlib import Path

from .leftovers import clean
from .master import Master, RunResult
from .scenario import (ALGORITHMS, DEFAULT_FMU_DIR, ScenarioError, _model_description,
                       check, check_value, finite, is_number, kind_of, load)
from .system import System


def _override_number(value, name, source):
    if not is_number(value):
        raise ScenarioError(f"{source}: {name} must be a number, not {kind_of(value)}")
    if not finite(value):
        raise ScenarioError(f"{source}: {name} = {value!r} is not a finite number")
    return float(value)


def apply_overrides(system: System, stop_time=None, step=None, algorithm=None,
                    values=None, feedthrough=None) -> System:
    """A copy of ``system`` with the experiment and ``{"comp.var": value}`` changed.

    Each override is checked as the loaders check a file: times finite numbers, the
    algorithm one of ours, feedthrough a bool, each value of the variable's type (and
    finite); a mistake is a ScenarioError naming the override."""
    src = system.source
    exp = {}
    if stop_time is not None:
        exp["stop_time"] = _override_number(stop_time, "--stop-time", src)
    if step is not None:
        exp["step"] = _override_number(step, "--step", src)
    if algorithm is not None:
        if algorithm not in ALGORITHMS:
            raise ScenarioError(f"{src}: --algorithm {algorithm!r} is not one of "
                                f"{', '.join(ALGORITHMS)}")
        exp["algorithm"] = algorithm
    if feedthrough is not None:
        if not isinstance(feedthrough, bool):
            raise ScenarioError(f"{src}: feedthrough must be True or False, not "
                                f"{kind_of(feedthrough)}")
        exp["feedthrough"] = feedthrough
    system = system.with_experiment(**exp) if exp else system
    if values:
        components = dict(system.components)
        for key, value in values.items():
            comp, dot, var = str(key).partition(".")
            if not dot or comp not in components:
                raise ScenarioError(f"{src}: --set {key}: no component "
                                    f"{comp!r} (components: {', '.join(components)})")
            c = components[comp]
            md = _model_description(c.fmu, f"{src}: --set {key}")
            check_value(f"{src}: --set {key}:", c.fmu.name,
                        next((v for v in md.modelVariables if v.name == var), None),
                        var, value)
            components[comp] = replace(c, values={**c.values, var: value})
        system = replace(system, components=components)
    if exp or values:
        check(system)
    return system


def load_system(path, fmu_dir=DEFAULT_FMU_DIR, step=None) -> System:
    """A scenario file (.toml), an SSP archive (.ssp) or a SystemStructure.ssd.

    Close the System when done (``with load_system(p) as system:``): for an SSP that
    removes the private folder its FMUs were unpacked into."""
    path = Path(path)
    if path.suffix.lower() in (".ssp", ".ssd"):
        from . import ssp
        return ssp.load(path, step=step)
    return load(path, fmu_dir)


def run(scenario, fmu_dir=DEFAULT_FMU_DIR, progress=None, stop_time=None, step=None,
        algorithm=None, values=None, feedthrough=None, sinks=(),
        keep_bytes=None) -> RunResult:
    """Run a scenario (.toml), an SSP (.ssp, .ssd) or a System, with overrides.

    ``RunResult.rows`` holds every row (``keep_bytes``: only the first so many
    bytes of them); ``sinks`` (e.g. :class:`orchestrator.recording.ResultFile`) see
    every row as the run goes, a chunk at a time (:class:`~orchestrator.master.Master`).

    Raises ScenarioError (or AlgebraicLoopError) for a system that cannot run; an FMU
    failing during the run is reported in ``RunResult.error`` with the rows so far.
    A file loaded here is closed here (an SSP's unpacked folder removed) on every
    path; a System passed in stays the caller's to close. The first run of a process
    removes what killed runs left in $TMPDIR (orchestrator.leftovers)."""
    clean()
    if isinstance(scenario, System):
        system = apply_overrides(scenario, stop_time, step, algorithm, values,
                                 feedthrough)
        return Master(system, progress=progress, sinks=sinks, keep_bytes=keep_bytes).run()
    with load_system(scenario, fmu_dir, step) as loaded:
        system = apply_overrides(loaded, stop_time, step, algorithm, values, feedthrough)
        return Master(system, progress=progress, sinks=sinks, keep_bytes=keep_bytes).run()
