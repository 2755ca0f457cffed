"""TOML scenario files -> :class:`orchestrator.system.System`.

    name = "case2"
    connections = [                    # top-level keys precede the first [table]
      "plant -> controller",           # every output of plant to the same-named input
      "controller.u_phi -> plant.u_phi",
      { from = "a.y", to = "b.u", factor = 1.0, offset = 0.0 },   # u = factor y + offset
    ]
    [experiment]                       # start_time, stop_time and step may be left
    start_time = 0.0                   # out when the FMUs' default experiments give
    stop_time = 20.0                   # them (one FMU: its own; several: those that
    step = 1e-3                        # declare one must agree); base step in s
    algorithm = "gauss-seidel"         # or "jacobi"
    # order = ["plant", "controller"]  # Gauss-Seidel order, overriding the derived one
    # feedthrough = false              # exchange without resolving direct feedthrough
    # algebraic_loops = "solve"        # or "refuse" (default): loops solved by Newton
    # loop_tolerance = 1e-10           # |residual| <= tol max(1, |value|)
    # loop_iterations = 50             # Newton's cap (and the fallback's)
    # step_control = { tolerance = 1e-6, min_step = 1e-6, max_step = 0.1 }
                                       # step doubling from step (FMU states needed)
    # fmus = "native"                  # FMU folder: "python" build/fmus (default),
                                       # "native" build/fmus-native (no Python needed),
                                       # "fmi3" build/fmus-fmi3 (native, FMI 3.0); an
                                       # FMU without such a build: build/fmus
    [components.plant]
    fmu = "QuadrotorAttitude.fmu"      # relative to this file, else to the FMU folder
    step_multiple = 1                  # steps every k base steps
    # kind = "me"                      # "cs" | "me" (default: co-simulation if the
                                       # FMU has it, else model exchange); an ME
                                       # component's solver (orchestrator.model_exchange):
    # solver = "cvode"                 # or "euler"
    # rtol = 1e-5                      # CVODE's relative tolerance
    # atol = 1e-8                      # absolute (default: rtol x each nominal)
    # max_step = 0.01                  # default (stop - start) / 50; Euler's sub-step
    [components.plant.parameters]      # parameters and start values, set before init
    theta0 = 0.1
    [inputs]                           # unconnected inputs from a table:
    plant = "inputs/plant_torques.csv" # FMPy's input format (time, then the
                                       # component's inputs by name), as fmpy
                                       # simulate --input-file applies it
    [recording]
    variables = ["plant.phi", "controller.u_*"]  # default: every output; a name, or a
                                       # glob (fnmatch) over the outputs' names
    interval = 10                      # a row every 10th base point and the last
                                       # (default 1: every point)
    [variants.ASTSMC]                  # for comparisons (compare, reproduce)
    component = "controller"           # the component it replaces
    fmu = "ASTSMC.fmu"                 # another FMU: its parameters replace the base's
    parameters = { eps = 1.0 }         # (without fmu: merged over the base's)
    [variants.Both]                    # or several components and their connections:
    remove = ["plant", "controller"]   # these leave, with their connections, input
                                       # tables and recorded names (unless one of
                                       # that name comes in)
    connections = ["plant -> controller", "controller -> plant"]  # added to those left
    # order = [...]                    # needed if [experiment] order is given and
                                       # the components change
    [variants.Both.components.plant]   # these come in (new names, or removed ones in
    fmu = "QuaternionAttitude.fmu"     # their place), as [components.*] tables
    [variants.Both.components.controller]
    fmu = "CascadedPID.fmu"

Values may be of every FMI type: numbers, booleans, strings, and an Enumeration's
item by name ("Fast") or by value; each is checked against the variable's type, its
declared min/max and items. An FMI 3.0 co-simulation FMU is a component like any
other (Float64, Int32, Boolean and String variables; what else it has is refused by
name); so is an FMI 2.0 or 3.0 model-exchange FMU (``kind``, solver settings
refused on a co-simulation component). Every mistake is reported as a :class:`ScenarioError` naming the file and the
key.
"""

import functools
import logging
import math
import tomllib
import zipfile
from datetime import date, datetime, time
from pathlib import Path

import fmpy

from .errors import ScenarioError  # noqa: F401  (re-exported: scenario.ScenarioError)
from .fmitypes import CANONICAL_TYPE, FLOAT32_MAX, FMI3_TYPES, INTEGER_RANGE, feeds
from .system import (ALGORITHMS, KINDS, LOOP_POLICIES, SOLVER_SETTINGS, SOLVERS, Component,
                     Connection, Experiment, StepControl, System, Variant, component_kind)
from .timegrid import StepGrid

log = logging.getLogger("orchestrator")
DEFAULT_FMU_DIR = Path(__file__).resolve().parent.parent / "build" / "fmus"
#: [experiment] fmus = ... -> the folder FMUs are looked up in when the caller names
#: none but the default (a --fmu-dir of another folder wins)
FMU_BUILDS = {"python": DEFAULT_FMU_DIR,
              "native": DEFAULT_FMU_DIR.parent / "fmus-native",
              "fmi3": DEFAULT_FMU_DIR.parent / "fmus-fmi3"}
#: a default build folder -> the one an FMU it lacks is taken from: the FMUs without a
#: native twin (the third-party ones, the Wind, PlantInDegrees) come from the pythonfmu
#: build, said on the log, so that `fmus = "native"` or "fmi3" runs every scenario
#: (a --fmu-dir of another folder has no fallback)
FALLBACK_BUILDS = {FMU_BUILDS["native"].resolve(): FMU_BUILDS["python"],
                   FMU_BUILDS["fmi3"].resolve(): FMU_BUILDS["python"]}
#: more base steps than this is refused (a row each: 1e9 rows is a 1 TB CSV)
MAX_STEPS = 10**9
INT32 = (-2**31, 2**31 - 1)


# -- the types a TOML value may have ----------------------------------------------------

def kind_of(value):
    """How a TOML (or --set) value is called in messages: 'a string ("1e-3")'."""
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, (int, float)):
        return f"a number ({value!r})"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"a string ({shown!r})"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, (datetime, date, time)):
        return "a date/time"
    return f"a {type(value).__name__}"


def is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def finite(value):
    """True for a number that is finite as a double (huge integers are not)."""
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _number(value, where, key):
    if not is_number(value):
        raise ScenarioError(f"{where} {key} must be a number, not {kind_of(value)}")
    if not finite(value):
        raise ScenarioError(f"{where} {key} = {value!r} is not a finite number")
    return float(value)


def _string(value, where, key):
    if not isinstance(value, str):
        raise ScenarioError(f"{where} {key} must be a string, not {kind_of(value)}")
    return value


def _bool(value, where, key):
    if not isinstance(value, bool):
        raise ScenarioError(f"{where} {key} must be true or false (a TOML boolean), "
                            f"not {kind_of(value)}")
    return value


def _table(value, where, key):
    if not isinstance(value, dict):
        raise ScenarioError(f"{where} {key} must be a table, not {kind_of(value)}")
    return value


def _strings(value, where, key):
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise ScenarioError(f"{where} {key} must be an array of strings, not "
                            f"{kind_of(value)}")
    return tuple(value)


def _name(name, where):
    if (not name or "." in name or "->" in name or name != name.strip()
            or not name.isprintable()):
        raise ScenarioError(f"{where}: component name {name!r} must be non-empty, "
                            "without '.', '->', surrounding spaces or control characters")
    return name


def _key(name):
    """A TOML key as a message shows it: as written, or quoted when it holds a
    character (a newline) that would break the message's one line."""
    return name if name.isprintable() else repr(name)


def _label(label, source):
    """A [variants.NAME]'s name: it goes into one-line messages, result file names
    and --variant, so no control characters and no surrounding spaces."""
    if not label or label != label.strip() or not label.isprintable():
        raise ScenarioError(f"{source}: [variants]: variant name {label!r} must be "
                            "non-empty, without surrounding spaces or control characters")
    return label


def _parameters(value, where):
    """A [parameters] table: scalar values only, numbers finite."""
    values = dict(_table(value, where, "parameters"))
    for var, v in values.items():
        if not isinstance(v, (bool, int, float, str)):
            raise ScenarioError(f"{where} parameters.{var} must be a boolean, number or "
                                f"string, not {kind_of(v)}")
        if is_number(v) and not finite(v):
            raise ScenarioError(f"{where} parameters.{var} = {v!r} is not a finite number")
    return values


# -- FMUs ------------------------------------------------------------------------------

def _xml_root(data):
    from lxml import etree
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False,
                             huge_tree=False)
    return etree.fromstring(data, parser)


@functools.lru_cache(maxsize=128)
def _checked_description(path, mtime_ns, size):
    """(model description, None) or (None, why not usable) for the FMU file."""
    from .archive import ArchiveError, check_archive
    from .slave import model_description
    try:
        names = check_archive(path)
    except ArchiveError as e:
        return None, str(e).removeprefix(f"{path}: ")
    if "modelDescription.xml" not in names:
        return None, "not an FMU: the archive has no modelDescription.xml"
    try:
        with zipfile.ZipFile(path) as z:
            root = _xml_root(z.read("modelDescription.xml"))
    except Exception as e:  # noqa: BLE001 - any unreadable description is the FMU's
        return None, f"unreadable modelDescription.xml: {' '.join(str(e).split())}"
    version = root.get("fmiVersion")
    supported = "this master runs FMI 2.0 and 3.0 co-simulation and model-exchange FMUs"
    if version != "2.0" and not (version or "").startswith("3."):
        name = {"1.0": "FMI 1.0"}.get(version, f"FMI {version}" if version else
                                       "of no FMI version")
        return None, (f"is an {name} FMU; {supported}"
                      if version else "declares no fmiVersion")
    if root.find("CoSimulation") is None and root.find("ModelExchange") is None:
        return None, "declares neither co-simulation nor model exchange"
    try:
        md = model_description(path)
    except Exception as e:  # noqa: BLE001 - any unreadable FMU is the user's to fix
        return None, f"invalid modelDescription.xml: {' '.join(str(e).split())}"
    fmi3 = version.startswith("3.")
    if fmi3:
        why = _fmi3_unsupported(md)
        if why:
            return None, why
    interface = md.coSimulation or md.modelExchange
    binary = (f"binaries/{fmpy.platform_tuple if fmi3 else fmpy.platform}/"
              f"{interface.modelIdentifier}{fmpy.sharedLibraryExtension}")
    if binary not in names:
        have = sorted({n.split("/")[1] for n in names
                       if n.startswith("binaries/") and n.count("/") >= 2 and
                       not n.endswith("/")})
        return None, (f"has no binary for this platform ({binary} is missing; it has "
                      f"{', '.join(have) or 'no binaries'})")
    return md, None


def _fmi3_unsupported(md):
    """Why an FMI 3.0 co-simulation FMU cannot run here (None: it can): clocks,
    array ports or parameters, ports and parameters of a type other than those of
    :data:`~orchestrator.fmitypes.FMI3_TYPES`, and structural parameters, each kind
    with every variable of it named; event mode and early return are never used (the
    master instantiates without them, and an FMU asking for either stops the run
    saying so)."""
    found = []
    clocks = [v.name for v in md.modelVariables if v.type == "Clock" or v.clocks]
    if clocks:
        found.append("clocks (" + ", ".join(clocks) + ")")
    arrays = [v.name for v in md.modelVariables if v.dimensions
              and v.causality in ("input", "output", "parameter")]
    if arrays:
        found.append("arrays (" + ", ".join(arrays) + "): the master's buses, "
                     "connections and recorded columns hold scalars only")
    structural = [v.name for v in md.modelVariables
                  if v.causality == "structuralParameter"]
    if structural:
        found.append("structural parameters (" + ", ".join(structural) + ")")
    typed = [f"{v.name} ({v.type})" for v in md.modelVariables
             if v.causality in ("input", "output", "parameter")
             and v.type not in FMI3_TYPES and v.type != "Clock" and not v.dimensions]
    if typed:
        found.append("variables of types other than " + ", ".join(FMI3_TYPES) + ": "
                     + ", ".join(typed))
    if not found:
        return None
    return "is an FMI 3.0 FMU with what this master does not support: " + \
        "; ".join(found)


def _model_description(path, where):
    """The FMU's model description, or ScenarioError naming ``where`` and why the FMU
    cannot run here: not a safe zip, FMI 1.0 or 3.0, model exchange only, no binary
    for this platform."""
    try:
        st = Path(path).stat()
    except OSError as e:
        raise ScenarioError(f"{where}: cannot read {path}: {e.strerror}") from None
    md, why = _checked_description(str(path), st.st_mtime_ns, st.st_size)
    if md is None:
        raise ScenarioError(f"{where}: {path}: {why}")
    return md


def _find_fmu(name, scenario_dir, fmu_dir, where):
    _string(name, where, "fmu")
    if not name or "\x00" in name:
        raise ScenarioError(f"{where} fmu must be a file name, not {name!r}")
    for base in (scenario_dir, Path(fmu_dir)):
        candidate = (base / name).resolve()
        if candidate.is_file():
            return candidate
    fallback = FALLBACK_BUILDS.get(Path(fmu_dir).resolve())
    if fallback is not None and (fallback / name).is_file():
        log.info("%s: %s has no build in %s: using %s", where, name, fmu_dir, fallback)
        return (fallback / name).resolve()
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
        raise ScenarioError(f"{source}: connections must be an array, not "
                            f"{kind_of(entries)}")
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
            left, right = _string(entry["from"], where, "from"), _string(entry["to"],
                                                                         where, "to")
            factor = _number(entry.get("factor", 1.0), where, "factor")
            offset = _number(entry.get("offset", 0.0), where, "offset")
            transform = "factor" in entry or "offset" in entry
        else:
            raise ScenarioError(f"{where}: expected 'a.y -> b.u' or a table, not "
                                f"{kind_of(entry)}")
        (sc, sv), (tc, tv) = _endpoint(left, where), _endpoint(right, where)
        if (sv is None) != (tv is None):
            raise ScenarioError(f"{where}: connect component to component or variable "
                                f"to variable, not {left.strip()!r} to {right.strip()!r}")
        if sv == "" or tv == "":
            raise ScenarioError(f"{where}: {left.strip()!r} -> {right.strip()!r} names "
                                "no variable after the '.'")
        parsed.append((where, sc, sv, tc, tv, factor, offset, transform))
    return parsed


def read_toml(path):
    """The TOML table of the file at ``path``, or ScenarioError saying why not."""
    path = Path(path)
    source = str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(f"{source}: no such scenario file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{source}: is a folder, not a scenario file") from None
    except OSError as e:
        raise ScenarioError(f"{source}: cannot read the scenario: {e.strerror}") from None
    if raw[:4] == b"PK\x03\x04" or path.suffix.lower() == ".fmu":
        raise ScenarioError(f"{source}: is a zip archive (an FMU or SSP?), not a TOML scenario "
                            "file: write a scenario that names it (see "
                            "scenarios/case2.toml)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{source}: not a UTF-8 text file (byte {e.start}); a "
                            "scenario is TOML") from None
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise ScenarioError(f"{source}: not valid TOML: nested too deeply") from None
    except ValueError as e:      # TOMLDecodeError, and dates TOML cannot have
        raise ScenarioError(f"{source}: not valid TOML: {e}") from None


def load(path, fmu_dir=DEFAULT_FMU_DIR) -> System:
    """Read and check a scenario file; returns the System the master runs."""
    path = Path(path)
    source = str(path)
    data = read_toml(path)
    known = {"name", "description", "experiment", "components", "connections",
             "recording", "variants", "inputs"}
    if set(data) - known:
        raise ScenarioError(f"{source}: unknown keys {sorted(set(data) - known)}")
    name = _string(data.get("name", path.stem), f"{source}:", "name")
    _string(data.get("description", ""), f"{source}:", "description")

    experiment_where = f"{source}: [experiment]"
    times, experiment, fmu_dir = _experiment(
        _table(data.get("experiment", {}), f"{source}:", "[experiment]"),
        experiment_where, fmu_dir)

    components = {}
    descriptions = {}
    for name_, spec in _table(data.get("components", {}), f"{source}:",
                              "[components]").items():
        components[name_], descriptions[name_] = _component(
            name_, spec, f"{source}: [components.{_key(name_)}]", path.parent, fmu_dir)
    if not components:
        raise ScenarioError(f"{source}: no [components.*]")
    times = {**default_experiment(descriptions, components, experiment_where,
                                  [k for k in ("start_time", "stop_time", "step")
                                   if k not in times]), **times}
    experiment = Experiment(start_time=times.get("start_time", 0.0),
                            stop_time=times["stop_time"], step=times["step"],
                            **experiment)
    inputs = _input_tables(data.get("inputs", {}), source, path.parent, components)

    connections = _connections(data.get("connections", []), source, components,
                               descriptions)
    variants = {_label(label, source): _variant(
                    label, spec, f"{source}: [variants.{label}]", path.parent, fmu_dir,
                    components, descriptions, experiment.order)
                for label, spec in _table(data.get("variants", {}), f"{source}:",
                                          "[variants]").items()}

    recording = _table(data.get("recording", {}), f"{source}:", "[recording]")
    if set(recording) - {"variables", "interval"}:
        raise ScenarioError(f"{source}: [recording] unknown keys "
                            f"{sorted(set(recording) - {'variables', 'interval'})}")
    record = recording.get("variables")
    interval = recording.get("interval", 1)         # check() refuses a bad one
    system = System(name=name, components=components,
                    connections=connections, experiment=experiment,
                    record=(_strings(record, f"{source}: [recording]", "variables")
                            if record is not None else None), source=source,
                    variants=variants, inputs=inputs, record_interval=interval)
    check(system, descriptions)
    check_variants(system)
    return system


#: [experiment] keys
EXPERIMENT_KEYS = {"start_time", "stop_time", "step", "algorithm", "order", "feedthrough",
                   "fmus", "algebraic_loops", "loop_tolerance", "loop_iterations",
                   "step_control"}


def _experiment(exp, where, fmu_dir):
    """(the times given, the other Experiment fields, the FMU folder) of an
    [experiment] table; check() tests the values further."""
    unknown = set(exp) - EXPERIMENT_KEYS
    if unknown:
        raise ScenarioError(f"{where} unknown keys {sorted(unknown)}")
    build = _string(exp.get("fmus", "python"), where, "fmus")
    if build not in FMU_BUILDS:
        raise ScenarioError(f"{where} fmus must be one of "
                            f"{', '.join(map(repr, FMU_BUILDS))}, not {build!r}")
    if fmu_dir is None or Path(fmu_dir).resolve() == DEFAULT_FMU_DIR:
        fmu_dir = FMU_BUILDS[build]
    times = {key: _number(exp[key], where, key)
             for key in ("start_time", "stop_time", "step") if key in exp}
    experiment = dict(
        algorithm=_string(exp.get("algorithm", "gauss-seidel"), where, "algorithm"),
        order=_strings(exp["order"], where, "order") if "order" in exp else None,
        feedthrough=_bool(exp.get("feedthrough", True), where, "feedthrough"),
        algebraic_loops=_string(exp.get("algebraic_loops", "refuse"), where,
                                "algebraic_loops"))
    if "loop_tolerance" in exp:
        experiment["loop_tolerance"] = _number(exp["loop_tolerance"], where,
                                               "loop_tolerance")
    if "loop_iterations" in exp:
        experiment["loop_iterations"] = exp["loop_iterations"]
    if "step_control" in exp:
        control = _table(exp["step_control"], where, "step_control")
        unknown = set(control) - {"tolerance", "min_step", "max_step"}
        if unknown:
            raise ScenarioError(f"{where} step_control: unknown keys {sorted(unknown)}")
        experiment["step_control"] = StepControl(**{
            key: _number(value, f"{where} step_control", key)
            for key, value in control.items()})
    return times, experiment, fmu_dir


def _check_solver_settings(exp, where):
    """The algebraic-loop (orchestrator.loops) and step-control
    (orchestrator.algorithm.step_control) settings of an Experiment."""
    if exp.algebraic_loops not in LOOP_POLICIES:
        raise ScenarioError(f"{where} algebraic_loops must be one of "
                            f"{', '.join(map(repr, LOOP_POLICIES))}, not "
                            f"{exp.algebraic_loops!r}")
    _number(exp.loop_tolerance, where, "loop_tolerance")
    if not exp.loop_tolerance > 0:
        raise ScenarioError(f"{where} loop_tolerance must be > 0, not "
                            f"{exp.loop_tolerance!r}")
    n = exp.loop_iterations
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 10**6:
        raise ScenarioError(f"{where} loop_iterations must be a whole number from 1 "
                            f"to 1000000, not {kind_of(n)}")
    control = exp.step_control
    if control is not None and not (
            control.tolerance > 0 and 0 < control.min_step <= control.max_step):
        raise ScenarioError(f"{where} step_control needs tolerance > 0 and 0 < "
                            f"min_step <= max_step (tolerance={control.tolerance!r}, "
                            f"min_step={control.min_step!r}, "
                            f"max_step={control.max_step!r})")


def check_variants(system):
    """check() each variant in place; a fault is named after the variant."""
    for label in system.variants:
        try:
            variant = system.with_variant(label)
            if system.record and not variant.record:
                raise ScenarioError(f"{system.source}: [recording] variables name only "
                                    "components the variant removes")
            check(variant)
        except ScenarioError as e:
            text = str(e).removeprefix(f"{system.source}: ")
            raise ScenarioError(f"{system.source}: with [variants.{label}] in place: "
                                f"{text}") from None


def _component(name, spec, where, folder, fmu_dir):
    """(Component, its model description) of a [components.NAME] table."""
    _name(name, where)
    if not isinstance(spec, dict) or "fmu" not in spec:
        raise ScenarioError(f"{where} must be a table with 'fmu', not "
                            f"{kind_of(spec)}" if not isinstance(spec, dict) else
                            f"{where} needs 'fmu'")
    unknown = set(spec) - {"fmu", "parameters", "step_multiple", "kind",
                           *SOLVER_SETTINGS}
    if unknown:
        raise ScenarioError(f"{where} unknown keys {sorted(unknown)}")
    fmu = _find_fmu(spec["fmu"], folder, fmu_dir, where)
    multiple = spec.get("step_multiple", 1)
    if not isinstance(multiple, int) or isinstance(multiple, bool) or \
            not 1 <= multiple <= MAX_STEPS:
        raise ScenarioError(f"{where} step_multiple must be a whole number >= 1, not "
                            f"{kind_of(multiple)}")
    md = _model_description(fmu, where)
    comp = Component(name, fmu, _parameters(spec.get("parameters", {}), where), multiple,
                     kind=spec.get("kind"),
                     solver={k: spec[k] for k in SOLVER_SETTINGS if k in spec})
    check_kind(where, comp, md)
    return comp, md


def check_kind(where, comp, md):
    """Refuse, in one line naming ``where``, a ``kind`` the FMU does not offer and
    solver settings that are not those of a model-exchange component
    (:mod:`orchestrator.model_exchange`)."""
    if comp.kind is not None and comp.kind not in KINDS:
        raise ScenarioError(f"{where} kind must be one of "
                            f"{', '.join(map(repr, KINDS))}, not "
                            f"{kind_of(comp.kind)}")
    kind = component_kind(comp, md)
    offered = md.modelExchange if kind == "me" else md.coSimulation
    if offered is None:
        raise ScenarioError(f"{where} kind = {kind!r}: {comp.fmu.name} is not a "
                            f"{'model-exchange' if kind == 'me' else 'co-simulation'} FMU")
    if comp.solver and kind != "me":
        raise ScenarioError(f"{where} {', '.join(sorted(comp.solver))}: solver settings "
                            "apply to a model-exchange component (kind = 'me'); this "
                            "one is co-simulation")
    solver = comp.solver.get("solver", "cvode")
    if solver not in SOLVERS:
        raise ScenarioError(f"{where} solver must be one of "
                            f"{', '.join(map(repr, SOLVERS))}, not "
                            f"{kind_of(solver)}")
    for key in ("rtol", "atol", "max_step"):
        value = comp.solver.get(key)
        if value is not None and not (is_number(value) and finite(value) and value > 0):
            raise ScenarioError(f"{where} {key} must be a finite number > 0, not "
                                f"{kind_of(value)}")


def _connections(entries, source, components, descriptions):
    """The Connections of a ``connections`` array among ``components``; ``source``
    names the file (and the table) in messages."""
    connections = []
    for where, sc, sv, tc, tv, factor, offset, transform in _parse_connections(
            entries, source):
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
    return connections


#: the keys of each form of [variants.NAME]
_ONE_COMPONENT = {"component", "fmu", "parameters"}
_SEVERAL = {"remove", "components", "connections", "order"}


def _variant(label, spec, where, folder, fmu_dir, components, descriptions, order):
    """The Variant of a [variants.NAME] table: one component in its place
    (``component``), or several removed, added and connected (``remove``,
    ``components``, ``connections``, ``order``)."""
    if not isinstance(spec, dict):
        raise ScenarioError(f"{where} must be a table, not {kind_of(spec)}")
    if set(spec) & _SEVERAL:
        if set(spec) & _ONE_COMPONENT:
            raise ScenarioError(
                f"{where} mixes the two forms of a variant: {sorted(set(spec) & _ONE_COMPONENT)}"
                f" (one component in its place) with {sorted(set(spec) & _SEVERAL)} "
                "(components removed and added): use one")
        return _several_components(label, spec, where, folder, fmu_dir, components,
                                   descriptions, order)
    if not isinstance(spec.get("component"), str) or spec["component"] not in components:
        raise ScenarioError(f"{where} needs 'component', one of {list(components)} (or "
                            "'remove', 'components' and 'connections' to replace several)")
    unknown = set(spec) - _ONE_COMPONENT
    if unknown:
        raise ScenarioError(f"{where} unknown keys {sorted(unknown)}")
    fmu = _find_fmu(spec["fmu"], folder, fmu_dir, where) if "fmu" in spec else None
    if fmu is not None:
        _model_description(fmu, where)
    return Variant(label, spec["component"], fmu,
                   _parameters(spec.get("parameters", {}), where))


def _several_components(label, spec, where, folder, fmu_dir, components, descriptions,
                        order):
    """The second form of a variant (:class:`~orchestrator.system.Variant`)."""
    remove = _strings(spec.get("remove", []), where, "remove")
    for name in remove:
        if name not in components:
            raise ScenarioError(f"{where} remove: no component {name!r} in the scenario "
                                f"(its components: {', '.join(components)})")
        if remove.count(name) > 1:
            raise ScenarioError(f"{where} remove: {name!r} is named twice")
    incoming, in_descriptions = {}, {}
    for name, sub in _table(spec.get("components", {}), where, "components").items():
        if name in components and name not in remove:
            raise ScenarioError(f"{where}.components.{_key(name)}: the scenario already "
                                f"has a component {name!r}: add it to remove to replace it")
        incoming[name], in_descriptions[name] = _component(
            name, sub, f"{where}.components.{_key(name)}", folder, fmu_dir)
    if not remove and not incoming and "connections" not in spec:
        raise ScenarioError(f"{where} changes nothing: give remove, components or "
                            "connections")
    left = {n: c for n, c in components.items() if n not in remove} | incoming
    if not left:
        raise ScenarioError(f"{where} removes every component and adds none")
    if "order" in spec:
        order = _strings(spec["order"], where, "order")
    elif order is not None and set(left) != set(components):
        raise ScenarioError(f"{where} changes the components, so it needs its own "
                            f"order (the scenario's [experiment] order is {list(order)})")
    known = {n: d for n, d in descriptions.items() if n not in remove} | in_descriptions
    added = _connections(spec.get("connections", []), where, left, known)
    return Variant(label, remove=remove, components=incoming, connections=tuple(added),
                   order=order)


#: [experiment] key -> the FMI DefaultExperiment attribute that may supply it
DEFAULT_EXPERIMENT = {"start_time": "startTime", "stop_time": "stopTime",
                      "step": "stepSize"}


def default_experiment(descriptions, components, where, missing):
    """{key: value} for the [experiment] keys in ``missing`` that the FMUs' default
    experiments supply: one FMU's own, or the value every FMU that declares it
    agrees on; refused (ScenarioError) if they disagree, naming them, or if none
    declares a key that has no default of ours (stop_time, step)."""
    found = {}
    for key in missing:
        declared = {}
        for name, md in descriptions.items():
            d = md.defaultExperiment
            text = getattr(d, DEFAULT_EXPERIMENT[key], None) if d is not None else None
            if text is None:
                continue
            try:
                value = float(text)
            except (TypeError, ValueError):
                raise ScenarioError(f"{where} {key}: {components[name].fmu.name} "
                                    f"declares {DEFAULT_EXPERIMENT[key]}={text!r}, not "
                                    "a number") from None
            declared[name] = value
        if len(set(declared.values())) > 1:
            listed = ", ".join(f"{n} ({components[n].fmu.name}): {v!r}"
                               for n, v in declared.items())
            raise ScenarioError(f"{where} needs {key!r}: the FMUs' default experiments "
                                f"disagree on {DEFAULT_EXPERIMENT[key]} ({listed})")
        if declared:
            found[key] = next(iter(declared.values()))
            if not finite(found[key]):
                raise ScenarioError(f"{where} {key}: the FMUs' default experiment gives "
                                    f"{found[key]!r}, not a finite number")
        elif key != "start_time":
            raise ScenarioError(f"{where} needs {key!r} (no FMU declares a default "
                                f"experiment with {DEFAULT_EXPERIMENT[key]})")
    return found


def read_input_table(path, where):
    """A CSV in FMPy's input format (a time column first, one column per input by
    name, as ``fmpy simulate --input-file`` takes) as a structured array of
    float64; ScenarioError naming the file and what is wrong."""
    from fmpy.util import read_csv
    import numpy as np
    try:
        signals = read_csv(str(path))
    except FileNotFoundError:
        raise ScenarioError(f"{where}: no input table {str(path)!r}") from None
    except (OSError, ValueError, IndexError, TypeError) as e:
        raise ScenarioError(f"{where}: {path}: not a table of numbers in FMPy's input "
                            f"format (a time column, then one column per input): "
                            f"{' '.join(str(e).split())}") from None
    names = signals.dtype.names
    if len(names) < 2 or len(signals) < 1:
        raise ScenarioError(f"{where}: {path}: needs a time column, one column per "
                            "input and at least one row")
    for name in names:
        if signals.dtype[name].shape:
            raise ScenarioError(f"{where}: {path}: column {name!r} holds arrays")
        if not np.all(np.isfinite(signals[name])):
            raise ScenarioError(f"{where}: {path}: column {name!r} has a value that is "
                                "not a finite number")
    t = signals[names[0]]
    if np.any(np.diff(t) < 0):
        i = int(np.flatnonzero(np.diff(t) < 0)[0])
        raise ScenarioError(f"{where}: {path}: the time column {names[0]!r} goes back "
                            f"from {float(t[i])!r} to {float(t[i + 1])!r} (line {i + 3})")
    return signals


def _input_tables(spec, source, folder, components):
    """[inputs] COMPONENT = "table.csv": the component's unconnected inputs from a
    CSV in FMPy's input format, relative to the scenario."""
    from .system import InputTable
    tables = []
    for comp, file in _table(spec, f"{source}:", "[inputs]").items():
        where = f"{source}: [inputs] {comp}"
        if comp not in components:
            raise ScenarioError(f"{where}: no component {comp!r} (components: "
                                f"{', '.join(components)})")
        file = _string(file, where, "")
        if not file or "\x00" in file:
            raise ScenarioError(f"{where} must name a CSV file, not {file!r}")
        path = (folder / file).resolve()
        tables.append(InputTable(comp, path, read_input_table(path, where)))
    return tuple(tables)


def _check_inputs(system, variables):
    """Each input table names inputs of its component, none connected, of a type a
    table can give (not String), with values in their min/max (and items)."""
    import numpy as np
    src = system.source
    connected = {(c.target, c.target_variable): c for c in system.connections}
    seen = {}
    for table in system.inputs:
        where = f"{src}: [inputs] {table.component}: {Path(table.source).name}"
        if table.component not in variables:
            raise ScenarioError(f"{where}: no component {table.component!r}")
        for var in table.variables:
            v = variables[table.component].get(var)
            if v is None or v.causality != "input":
                what = "no variable" if v is None else f"{v.causality} {var!r}, not an input"
                raise ScenarioError(f"{where}: column {var!r}: {table.component} has "
                                    + (f"no input {var!r}" if v is None else what))
            key = (table.component, var)
            if key in connected:
                raise ScenarioError(f"{where}: column {var!r}: {table.component}.{var} "
                                    f"is connected ({connected[key]}); a table drives "
                                    "unconnected inputs only")
            if key in seen:
                raise ScenarioError(f"{where}: {table.component}.{var} is in two input "
                                    "tables")
            seen[key] = table
            kind = CANONICAL_TYPE.get(v.type)
            if kind not in ("Real", "Integer", "Enumeration", "Boolean"):
                raise ScenarioError(f"{where}: column {var!r}: {table.component}.{var} "
                                    f"is {v.type}; a table of numbers drives Real, "
                                    "Integer, Enumeration and Boolean inputs")
            column = table.signals[var]
            if kind in ("Integer", "Enumeration", "Boolean"):
                column = np.trunc(column)            # as FMPy casts them
            if kind == "Boolean":
                continue
            for value in {float(np.min(column)), float(np.max(column))} | (
                    set(np.unique(column).tolist()) if kind == "Enumeration" else set()):
                typed = value if kind == "Real" else int(value)
                check_value(f"{where}: column", Path(table.source).name, v, var, typed)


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


def enumeration_items(v):
    """{item name: value} of an Enumeration variable (empty if none declared)."""
    declared = v.declaredType
    return {i.name: int(i.value) for i in (declared.items if declared else ())}


def _check_types_and_units(src, c, out, inp, out_md, in_md):
    """Refuse a connection of types that do not feed one another (the same type, or
    a lossless widening: :func:`orchestrator.fmitypes.feeds`) or of different units
    (unless it declares a factor/offset); warn when a unit is missing on one side. An
    Enumeration output may feed an Integer input (its value is an FMI Integer), not
    the reverse (an Integer need not be an item); two Enumerations must have the
    same items."""
    source, target = f"{c.source}.{c.source_variable}", f"{c.target}.{c.target_variable}"
    kind_out = CANONICAL_TYPE.get(out.type, out.type)
    kind_in = CANONICAL_TYPE.get(inp.type, inp.type)
    if kind_out == "Enumeration" and kind_in == "Enumeration":
        a, b = enumeration_items(out), enumeration_items(inp)
        if a != b:
            raise ScenarioError(f"{src}: connection {c}: {source} and {target} are "
                                f"Enumerations with different items ({a} and {b})")
    elif not feeds(out.type, inp.type):
        hint = (" (an Integer need not be one of the Enumeration's items: only an "
                "Enumeration may feed an Integer)" if kind_in == "Enumeration" and
                kind_out == "Integer" else "")
        raise ScenarioError(f"{src}: connection {c}: {source} is {out.type} but "
                            f"{target} is {inp.type}{hint}")
    if kind_out not in ("Real", "Float32") or kind_in not in ("Real", "Float32"):
        if c.transform:
            raise ScenarioError(f"{src}: connection {c}: a factor/offset needs Real "
                                f"variables (Float64, Float32), not {out.type}")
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


def _bound(v, key, kind):
    """The variable's min or max (its own, else its declared type's), or None."""
    text = getattr(v, key, None)
    if text is None and v.declaredType is not None:
        text = getattr(v.declaredType, key, None)
    if text is None:
        return None
    try:
        if kind in ("Real", "Float32"):
            return float(text)
        try:                    # exact for 64-bit bounds, which a double rounds
            return int(text)
        except ValueError:
            return int(float(text))
    except (TypeError, ValueError, OverflowError):
        return None


def check_value(where, fmu_name, v, var, value):
    """Refuse a value for model variable ``v`` (None: no such variable) that the FMU
    cannot take: not settable, of another type, not finite, out of Integer range,
    outside its declared min/max, not one of an Enumeration's items (given by name
    or by value). Each refusal names the value and the bound or the items."""
    if v is None:
        raise ScenarioError(f"{where} {fmu_name} has no variable {var!r}")
    settable = v.causality in ("parameter", "input") or v.initial in ("exact", "approx")
    if not settable or v.variability == "constant":
        raise ScenarioError(f"{where} {var} is {v.causality}, not a parameter or start "
                            "value")
    kind = CANONICAL_TYPE.get(v.type)
    kinds = dict(Real=(int, float), Float32=(int, float), Enumeration=(int, str),
                 Boolean=(bool,), String=(str,), Binary=(bytes,),
                 **dict.fromkeys(INTEGER_RANGE, (int,)))
    ok = isinstance(value, kinds.get(kind, ())) and \
        not (kind != "Boolean" and isinstance(value, bool))
    if not ok:
        raise ScenarioError(f"{where} {var} is {v.type}, not {kind_of(value)}")
    if kind in ("Real", "Float32") and not finite(value):
        raise ScenarioError(f"{where} {var} = {value!r} is not a finite number")
    if kind == "Float32" and abs(value) > FLOAT32_MAX:
        raise ScenarioError(f"{where} {var} = {value!r} is outside the range of a "
                            "Float32")
    if kind in ("Integer", "Enumeration") and isinstance(value, int) and \
            not INT32[0] <= value <= INT32[1]:
        raise ScenarioError(f"{where} {var} = {value!r} is outside the 32-bit range of "
                            "an FMI Integer")
    if kind in INTEGER_RANGE and not INTEGER_RANGE[kind][0] <= value <= \
            INTEGER_RANGE[kind][1]:
        low, high = INTEGER_RANGE[kind]
        raise ScenarioError(f"{where} {var} = {value!r} is outside the range of an "
                            f"{v.type} ({low} to {high})")
    if kind == "String" and "\x00" in value:
        raise ScenarioError(f"{where} {var} must not contain a NUL character")
    if kind == "Enumeration":
        items = enumeration_items(v)
        shown = ", ".join(f"{n} = {i}" for n, i in items.items())
        if isinstance(value, str):
            if value not in items:
                raise ScenarioError(f"{where} {var} = {value!r} is not an item of its "
                                    f"Enumeration ({shown or 'no items declared'})")
            value = items[value]
        elif items and value not in items.values():
            raise ScenarioError(f"{where} {var} = {value!r} is not the value of an item "
                                f"of its Enumeration ({shown})")
    if kind not in ("Boolean", "String", "Binary"):
        low, high = _bound(v, "min", kind), _bound(v, "max", kind)
        declared = ", ".join(f"{k} {b!r}" for k, b in (("min", low), ("max", high))
                             if b is not None)
        if low is not None and value < low:
            raise ScenarioError(f"{where} {var} = {value!r} is below its minimum "
                                f"{low!r} ({declared})")
        if high is not None and value > high:
            raise ScenarioError(f"{where} {var} = {value!r} is above its maximum "
                                f"{high!r} ({declared})")


def fmi_value(v, value):
    """A checked value as the FMU takes it: an Enumeration item's name as its value."""
    if CANONICAL_TYPE.get(v.type) == "Enumeration" and isinstance(value, str):
        return enumeration_items(v)[value]
    return value


def _check_divides(where, multiple, grid, exp):
    """Refuse a step_multiple whose macro steps do not end at the stop time: the
    component would take no step over the last rows and its outputs would stay
    those of its last step (stale), without a word."""
    if grid.n_steps % multiple:
        stale = grid.n_steps % multiple
        rows = "row" if stale == 1 else f"{stale} rows"
        raise ScenarioError(
            f"{where} step_multiple = {multiple} does not divide the run: "
            f"{grid.n_steps} steps of {exp.step!r} s to stop_time {exp.stop_time!r} s "
            f"are not a whole number of its {multiple}-step macro steps (its outputs "
            f"would go stale for the last {rows}); make "
            f"step_multiple divide {grid.n_steps} or change the stop time")


def _is_glob(item):
    return any(c in item for c in "*?[")


def recorded(system: System, descriptions, variables=None):
    """The "component.variable" columns ``system.record`` names (None: every output),
    each glob (fnmatch over "component.variable") replaced by the outputs it
    matches, in the order of the components and their outputs, each column once.
    ``descriptions`` is {component: its model description}; ``variables``
    ({component: {name: variable}}), when given, is what an exact name must be one
    of. A glob that matches no output is a ScenarioError naming the file and the
    glob."""
    import fnmatch
    src = system.source
    every = [f"{n}.{v.name}" for n in system.components
             for v in descriptions[n].modelVariables if v.causality == "output"]
    if system.record is None:
        return tuple(every)
    columns = []
    for item in system.record:
        if not isinstance(item, str):
            raise ScenarioError(f"{src}: [recording] {item!r} is not 'component.variable'")
        if _is_glob(item):
            matched = fnmatch.filter(every, item)
            if not matched:
                raise ScenarioError(f"{src}: [recording] variables: {item!r} matches "
                                    "no output of any component")
            columns += matched
            continue
        comp, var = _endpoint(item, f"{src}: [recording]")
        if variables is not None and (comp not in variables or var not in variables[comp]):
            raise ScenarioError(f"{src}: [recording] no variable {item!r}")
        columns.append(item)
    return tuple(dict.fromkeys(columns))


def check(system: System, descriptions=None):
    """Raise ScenarioError for anything the master could not run."""
    src = system.source
    descriptions = descriptions or {
        n: _model_description(c.fmu, f"{src}: [components.{n}]")
        for n, c in system.components.items()}
    variables = {n: {v.name: v for v in md.modelVariables}
                 for n, md in descriptions.items()}
    exp = system.experiment
    where = f"{src}: [experiment]"
    for key in ("start_time", "stop_time", "step"):
        _number(getattr(exp, key), where, key)
    if not isinstance(exp.algorithm, str) or exp.algorithm not in ALGORITHMS:
        raise ScenarioError(f"{where} algorithm {exp.algorithm!r} is not one "
                            f"of {', '.join(ALGORITHMS)}")
    _bool(exp.feedthrough, where, "feedthrough")
    _check_solver_settings(exp, where)
    if not exp.step > 0 or not exp.stop_time > exp.start_time:
        raise ScenarioError(f"{where} needs step > 0 and stop_time > "
                            f"start_time (step={exp.step!r}, start_time="
                            f"{exp.start_time!r}, stop_time={exp.stop_time!r})")
    try:
        grid = StepGrid.of(exp.start_time, exp.stop_time, exp.step)
    except ValueError as e:
        raise ScenarioError(f"{where} {e}") from None
    except OverflowError:
        raise ScenarioError(f"{where} step {exp.step!r} from {exp.start_time!r} to "
                            f"{exp.stop_time!r} s: too many steps to count") from None
    if grid.n_steps > MAX_STEPS:
        raise ScenarioError(f"{where} {grid.n_steps} steps of {exp.step!r} s from "
                            f"{exp.start_time!r} to {exp.stop_time!r} s: more than "
                            f"{MAX_STEPS:.0e}")
    if exp.order is not None and (not all(isinstance(n, str) for n in exp.order) or
                                  sorted(exp.order) != sorted(system.components)):
        raise ScenarioError(f"{where} order {list(exp.order)} must name every "
                            f"component once: {list(system.components)}")
    for name, comp in system.components.items():
        if not is_number(comp.step_multiple) or not isinstance(comp.step_multiple, int) \
                or not 1 <= comp.step_multiple <= MAX_STEPS:
            raise ScenarioError(f"{src}: [components.{name}] step_multiple must be a "
                                f"whole number >= 1, not {comp.step_multiple!r}")
        _check_divides(f"{src}: [components.{name}]", comp.step_multiple, grid, exp)
        check_kind(f"{src}: [components.{name}]", comp, descriptions[name])
        for var, value in comp.values.items():
            check_value(f"{src}: [components.{name}.parameters]", comp.fmu.name,
                        variables[name].get(var), var, value)
    targets = {}
    for c in system.connections:
        for key in ("factor", "offset"):
            value = getattr(c, key)
            if not is_number(value) or not finite(value):
                raise ScenarioError(f"{src}: connection {c.source}.{c.source_variable} "
                                    f"-> {c.target}.{c.target_variable}: {key} must be "
                                    f"a finite number, not {value!r}")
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
    _check_inputs(system, variables)
    n = system.record_interval
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_STEPS:
        raise ScenarioError(f"{src}: [recording] interval must be a whole number of "
                            f"base points from 1 to {MAX_STEPS:.0e}, not {kind_of(n)}")
    recorded(system, descriptions, variables)
