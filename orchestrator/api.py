"""The Python front end: ``run(scenario, **overrides) -> RunResult``."""

from dataclasses import replace
from pathlib import Path

from .master import Master, RunResult
from .scenario import DEFAULT_FMU_DIR, ScenarioError, check, load
from .system import System


def apply_overrides(system: System, stop_time=None, step=None, algorithm=None,
                    values=None, feedthrough=None) -> System:
    """A copy of ``system`` with the experiment and ``{"comp.var": value}`` changed."""
    exp = {k: v for k, v in dict(stop_time=stop_time, step=step, algorithm=algorithm,
                                 feedthrough=feedthrough).items() if v is not None}
    system = system.with_experiment(**exp) if exp else system
    if values:
        components = dict(system.components)
        for key, value in values.items():
            comp, dot, var = key.partition(".")
            if not dot or comp not in components:
                raise ScenarioError(f"{system.source}: --set {key}: no component "
                                    f"{comp!r} (components: {', '.join(components)})")
            c = components[comp]
            components[comp] = replace(c, values={**c.values, var: value})
        system = replace(system, components=components)
    if exp or values:
        check(system)
    return system


def load_system(path, fmu_dir=DEFAULT_FMU_DIR, step=None) -> System:
    """A scenario file (.toml), an SSP archive (.ssp) or a SystemStructure.ssd."""
    path = Path(path)
    if path.suffix.lower() in (".ssp", ".ssd"):
        from . import ssp
        return ssp.load(path, step=step)
    return load(path, fmu_dir)


def run(scenario, fmu_dir=DEFAULT_FMU_DIR, progress=None, stop_time=None, step=None,
        algorithm=None, values=None, feedthrough=None) -> RunResult:
    """Run a scenario (.toml), an SSP (.ssp, .ssd) or a System, with overrides.

    Raises ScenarioError (or AlgebraicLoopError) for a system that cannot run; an FMU
    failing during the run is reported in ``RunResult.error`` with the rows so far."""
    system = scenario if isinstance(scenario, System) else load_system(scenario, fmu_dir,
                                                                       step)
    system = apply_overrides(system, stop_time, step, algorithm, values, feedthrough)
    return Master(system, progress=progress).run()
