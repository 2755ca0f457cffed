"""TOML scenario files -> :class:`orchestrator.system.System`.

    name = "case2"
    connections = [                    # top-level keys precede the first [table]
      "plant -> controller",           # every output of plant to the same-named input
      "controller.u_phi -> plant.u_phi",
      { from = "a.y", to = "b.u", factor = 1.0, offset = 0.0 },   # u = factor y + offset
    ]
    [experiment]
    start_time = 0.0
    stop_time = 20.0
    step = 1e-3                        # base communication step (s)
    algorithm = "gauss-seidel"         # or "jacobi"
    # order = ["plant", "controller"]  # Gauss-Seidel order, overriding the derived one
    # feedthrough = false              # exchange without resolving direct feedthrough
    [components.plant]
    fmu = "QuadrotorAttitude.fmu"      # relative to this file, else to the FMU folder
    step_multiple = 1                  # steps every k base steps
    [components.plant.parameters]      # parameters and start values, set before init
    theta0 = 0.1
    [recording]
    variables = ["plant.phi"]          # default: every output of every component
    [variants.ASTSMC]                  # for comparisons (compare, reproduce)
    component = "controller"           # the component it replaces
    fmu = "ASTSMC.fmu"                 # another FMU: its parameters replace the base's
    parameters = { eps = 1.0 }         # (without fmu: merged over the base's)

Every mistake is reported as a :class:`ScenarioError` naming the file and the key.
"""

import logging
import tomllib
from pathlib import Path

from fmpy import read_model_description

from astftsmc.integrate import StepGrid

from .system import ALGORITHMS, Component, Connection, Experiment, System, Variant

log = logging.getLogger("orchestrator")
DEFAULT_FMU_DIR = Path(__file__).resolve().parent.parent / "build" / "fmus"


class ScenarioError(ValueError):
    """A scenario that cannot run, with the file and the key at fault."""


def _model_description(path, where):
    try:
        return read_model_description(str(path))
    except Exception as e:  # noqa: BLE001 - any unreadable FMU is the user's to fix
        raise ScenarioError(f"{where}: cannot read {path}: {e}") from None


def _find_fmu(name, scenario_dir, fmu_dir, where):
    for base in (scenario_dir, Path(fmu_dir)):
        candidate = (base / name).resolve()
        if candidate.is_file():
            return candidate
    raise ScenarioError(f"{where}: FMU {name!r} not found next to the scenario nor in "
                        f"{fmu_dir} (run 'python build_fmus.py' to build ours)")


def _endpoint(text, where):
    comp, dot, var = text.strip().partition(".")
    if not comp:
        raise ScenarioError(f"{where}: {text!r} is not 'component.variable'")
    return comp, (var if dot else None)


def _parse_connections(entries, source):
    """[(where, source, source_var or None, target, target_var or None, factor, offset,
    transform declared)]"""
    parsed = []
    if not isinstance(entries, list):
        raise ScenarioError(f"{source}: 'connections' must be a list")
    for i, entry in enumerate(entries):
        where = f"{source}: connections[{i}]"
        factor, offset, transform = 1.0, 0.0, False
        if isinstance(entry, str):
            left, arrow, right = entry.partition("->")
            if not arrow:
                raise ScenarioError(f"{where}: {entry!r} has no '->'")
        elif isinstance(entry, dict):
            unknown = set(entry) - {"from", "to", "factor", "offset"}
            if unknown or "from" not in entry or "to" not in entry:
                raise ScenarioError(f"{where}: a table needs 'from' and 'to' (and may "
                                    f"have 'factor', 'offset'); got {sorted(entry)}")
            left, right = entry["from"], entry["to"]
            factor, offset = float(entry.get("factor", 1.0)), float(entry.get("offset", 0.0))
            transform = "factor" in entry or "offset" in entry
        else:
            raise ScenarioError(f"{where}: expected 'a.y -> b.u' or a table")
        (sc, sv), (tc, tv) = _endpoint(left, where), _endpoint(right, where)
        if (sv is None) != (tv is None):
            raise ScenarioError(f"{where}: connect component to component or variable "
                                f"to variable, not {left.strip()!r} to {right.strip()!r}")
        parsed.append((where, sc, sv, tc, tv, factor, offset, transform))
    return parsed


def load(path, fmu_dir=DEFAULT_FMU_DIR) -> System:
    """Read and check a scenario file; returns the System the master runs."""
    path = Path(path)
    source = str(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"{source}: no such scenario file") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{source}: not valid TOML: {e}") from None
    known = {"name", "description", "experiment", "components", "connections",
             "recording", "variants"}
    if set(data) - known:
        raise ScenarioError(f"{source}: unknown keys {sorted(set(data) - known)}")

    exp = dict(data.get("experiment", {}))
    unknown = set(exp) - {"start_time", "stop_time", "step", "algorithm", "order",
                          "feedthrough"}
    if unknown:
        raise ScenarioError(f"{source}: [experiment] unknown keys {sorted(unknown)}")
    try:
        experiment = Experiment(start_time=float(exp.get("start_time", 0.0)),
                                stop_time=float(exp["stop_time"]),
                                step=float(exp["step"]),
                                algorithm=str(exp.get("algorithm", "gauss-seidel")),
                                order=tuple(exp["order"]) if "order" in exp else None,
                                feedthrough=bool(exp.get("feedthrough", True)))
    except KeyError as e:
        raise ScenarioError(f"{source}: [experiment] needs {e.args[0]!r}") from None

    components = {}
    descriptions = {}
    for name, spec in data.get("components", {}).items():
        where = f"{source}: [components.{name}]"
        if not isinstance(spec, dict) or "fmu" not in spec:
            raise ScenarioError(f"{where} needs 'fmu'")
        unknown = set(spec) - {"fmu", "parameters", "step_multiple"}
        if unknown:
            raise ScenarioError(f"{where} unknown keys {sorted(unknown)}")
        fmu = _find_fmu(spec["fmu"], path.parent, fmu_dir, where)
        multiple = spec.get("step_multiple", 1)
        if not isinstance(multiple, int) or multiple < 1:
            raise ScenarioError(f"{where} step_multiple must be a whole number >= 1")
        components[name] = Component(name, fmu, dict(spec.get("parameters", {})),
                                     multiple)
        descriptions[name] = _model_description(fmu, where)
    if not components:
        raise ScenarioError(f"{source}: no [components.*]")

    connections = []
    for where, sc, sv, tc, tv, factor, offset, transform in _parse_connections(
            data.get("connections", []), source):
        for comp in (sc, tc):
            if comp not in components:
                raise ScenarioError(f"{where}: no component {comp!r}")
        if sv is None:      # component to component: match names
            outs = [v.name for v in descriptions[sc].modelVariables
                    if v.causality == "output"]
            ins = {v.name for v in descriptions[tc].modelVariables
                   if v.causality == "input"}
            matched = [n for n in outs if n in ins]
            if not matched:
                raise ScenarioError(f"{where}: no output of {sc} has the name of an "
                                    f"input of {tc}")
            connections += [Connection(sc, n, tc, n, factor, offset, transform)
                            for n in matched]
        else:
            connections.append(Connection(sc, sv, tc, tv, factor, offset, transform))

    variants = {}
    for label, spec in data.get("variants", {}).items():
        where = f"{source}: [variants.{label}]"
        if not isinstance(spec, dict) or spec.get("component") not in components:
            raise ScenarioError(f"{where} needs 'component', one of {list(components)}")
        unknown = set(spec) - {"component", "fmu", "parameters"}
        if unknown:
            raise ScenarioError(f"{where} unknown keys {sorted(unknown)}")
        fmu = _find_fmu(spec["fmu"], path.parent, fmu_dir, where) if "fmu" in spec else None
        variants[label] = Variant(label, spec["component"], fmu,
                                  dict(spec.get("parameters", {})))

    record = data.get("recording", {}).get("variables")
    system = System(name=str(data.get("name", path.stem)), components=components,
                    connections=connections, experiment=experiment,
                    record=tuple(record) if record is not None else None, source=source,
                    variants=variants)
    check(system, descriptions)
    for label in variants:
        check(system.with_variant(label))
    return system


def _unit(variable):
    if variable.unit is not None:
        return variable.unit
    return variable.declaredType.unit if variable.declaredType is not None else None


def _unit_definition(md, name):
    """(SI base-unit exponents, factor, offset) of a unit, or None if not defined."""
    for u in md.unitDefinitions:
        if u.name == name and u.baseUnit is not None:
            b = u.baseUnit
            exps = tuple(getattr(b, k, 0) or 0 for k in
                         ("kg", "m", "s", "A", "K", "mol", "cd", "rad"))
            return exps, b.factor or 1.0, b.offset or 0.0
    return None


def _check_types_and_units(src, c, out, inp, out_md, in_md):
    """Refuse a connection of different types or units (unless it declares a
    factor/offset); warn when a unit is missing on one side."""
    if out.type != inp.type:
        raise ScenarioError(f"{src}: connection {c}: {c.source}.{c.source_variable} is "
                            f"{out.type} but {c.target}.{c.target_variable} is {inp.type}")
    if out.type != "Real":
        if c.transform:
            raise ScenarioError(f"{src}: connection {c}: a factor/offset needs Real "
                                f"variables, not {out.type}")
        return
    u_out, u_in = _unit(out), _unit(inp)
    if u_out is None or u_in is None:
        if u_out != u_in:
            missing = (f"{c.source}.{c.source_variable}" if u_out is None
                       else f"{c.target}.{c.target_variable}")
            log.warning("%s: connection %s: %s declares no unit (the other end is in "
                        "%s)", src, c, missing, u_in or u_out)
        return
    same = u_out == u_in or (
        _unit_definition(out_md, u_out) is not None
        and _unit_definition(out_md, u_out) == _unit_definition(in_md, u_in))
    if not same and not c.transform:
        raise ScenarioError(f"{src}: connection {c}: {c.source}.{c.source_variable} is "
                            f"in {u_out} but {c.target}.{c.target_variable} is in {u_in}; "
                            "declare the conversion as a factor/offset")


def check(system: System, descriptions=None):
    """Raise ScenarioError for anything the master could not run."""
    src = system.source
    descriptions = descriptions or {
        n: _model_description(c.fmu, f"{src}: [components.{n}]")
        for n, c in system.components.items()}
    variables = {n: {v.name: v for v in md.modelVariables}
                 for n, md in descriptions.items()}
    exp = system.experiment
    if exp.algorithm not in ALGORITHMS:
        raise ScenarioError(f"{src}: [experiment] algorithm {exp.algorithm!r} is not one "
                            f"of {', '.join(ALGORITHMS)}")
    if not exp.step > 0 or not exp.stop_time > exp.start_time:
        raise ScenarioError(f"{src}: [experiment] needs step > 0 and stop_time > "
                            f"start_time (step={exp.step!r}, start_time="
                            f"{exp.start_time!r}, stop_time={exp.stop_time!r})")
    try:
        StepGrid.of(exp.start_time, exp.stop_time, exp.step)
    except ValueError as e:
        raise ScenarioError(f"{src}: [experiment] {e}") from None
    if exp.order is not None and sorted(exp.order) != sorted(system.components):
        raise ScenarioError(f"{src}: [experiment] order {list(exp.order)} must name every "
                            f"component once: {list(system.components)}")
    for name, comp in system.components.items():
        for var, value in comp.values.items():
            v = variables[name].get(var)
            if v is None:
                raise ScenarioError(f"{src}: [components.{name}.parameters] {comp.fmu.name} "
                                    f"has no variable {var!r}")
            settable = v.causality in ("parameter", "input") or v.initial in ("exact",
                                                                              "approx")
            if not settable or v.variability == "constant":
                raise ScenarioError(f"{src}: [components.{name}.parameters] {var} is "
                                    f"{v.causality}, not a parameter or start value")
            kinds = dict(Real=(int, float), Integer=(int,), Boolean=(bool,), String=(str,))
            ok = isinstance(value, kinds.get(v.type, ())) and \
                not (v.type != "Boolean" and isinstance(value, bool))
            if not ok:
                raise ScenarioError(f"{src}: [components.{name}.parameters] {var} is "
                                    f"{v.type}, not {value!r}")
    targets = {}
    for c in system.connections:
        for comp, var, causality in ((c.source, c.source_variable, "output"),
                                     (c.target, c.target_variable, "input")):
            if comp not in variables:
                raise ScenarioError(f"{src}: connection {c}: no component {comp!r}")
            v = variables[comp].get(var)
            if v is None:
                raise ScenarioError(f"{src}: connection {c}: {comp} has no variable {var!r}")
            if v.causality != causality:
                raise ScenarioError(f"{src}: connection {c}: {comp}.{var} is "
                                    f"{v.causality}, must be {causality}")
        _check_types_and_units(src, c, variables[c.source][c.source_variable],
                               variables[c.target][c.target_variable],
                               descriptions[c.source], descriptions[c.target])
        key = (c.target, c.target_variable)
        if key in targets:
            raise ScenarioError(f"{src}: {c.target}.{c.target_variable} is connected "
                                f"twice ({targets[key]} and {c})")
        targets[key] = c
    for item in system.record or ():
        comp, var = _endpoint(item, f"{src}: [recording]")
        if comp not in variables or var not in variables[comp]:
            raise ScenarioError(f"{src}: [recording] no variable {item!r}")
