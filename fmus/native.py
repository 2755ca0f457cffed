"""Native FMUs: the same models as FMI 2.0 co-simulation FMUs that need no Python.

A pythonfmu FMU runs only where a CPython is loaded in the host process; most FMI
tools are C or C++ hosts. Each native FMU is the same model built a second way:

- its binary is one generic C wrapper of the FMI 2.0 API (``fmus/native/fmi2_model.c``)
  around the compiled kernels of ``astftsmc/csrc/`` (the ones the pythonfmu FMUs call
  through ctypes), plus a table ``model_table.c`` generated here from the pythonfmu
  slave's declarations: every variable with its value reference, type, causality and
  start value, the kernel, and how the kernel's output vector maps to the outputs;
- its modelDescription.xml is the pythonfmu twin's completed XML with only the GUID,
  ``generationTool``, ``needsExecutionTool="false"``, ``canGetAndSetFMUstate`` and
  ``canSerializeFMUstate="true"`` changed and the C sources listed (same variables,
  units, causalities, variabilities, start values, dependencies, default experiment);
- it carries its C sources and ``sources/buildDescription.xml``, so ``fmpy compile``
  (or any FMI 2.0 source-FMU importer) builds it for another platform.

The String parameter ``kernel`` exists here too: "compiled" and "python" are both
accepted and both run the C kernels (the Python kernels, which they reproduce bit for
bit, are not in a native FMU); anything else is refused as the pythonfmu FMU refuses
it. ``PlantInDegrees`` (an example with a Python-only step) has no native build, nor
has ``Wind``; the native ``Trajectory`` refuses ``kind = "minsnap"`` (its QP solver,
trajectories.MinSnap, is Python only) and runs every other kind.

FMI 3.0 (``fmi_version=3``, build/fmus-fmi3/): the same table and the same FMI 2.0
wrapper, compiled with its functions prefixed (``nm2_fmi2...``: fmi2_prefixed.c,
fmi2_prefix.h), under ``fmus/native/fmi3_model.c``, which implements the FMI 3.0
co-simulation API on top of them (Float64, Int32, Boolean, String; FMU state and its
serialization; logging). Its modelDescription.xml is the FMI 2.0 one as FMI 3.0
(:func:`fmus.model_description.to_fmi3`), with an instantiation token of its own.
So any model kind the FMI 2.0 wrapper learns is an FMI 3.0 FMU too.
"""

import atexit
import hashlib
import shutil
import subprocess
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
from fmpy.validation import validate_fmu

from astftsmc import compiled
from astftsmc.step_kernels import ASTNTSMC_LAW, LAWS, PID_LAW

from .model_description import to_fmi3

HERE = Path(__file__).resolve().parent
WRAPPER = HERE / "native"
DEFAULT_NATIVE_OUTPUT = HERE.parent / "build" / "fmus-native"
#: The FMI 2.0 headers FMPy ships (fmpy/c-code).
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
WRAPPER_FILES = ("native_model.h", "nm_instance.h", "pyformat.h", "pyformat.c",
                 "fmi2_model.c", "vehicle_models.c")
DEFAULT_FMI3_OUTPUT = HERE.parent / "build" / "fmus-fmi3"
#: The FMI 3.0 build's extra headers (FMPy's) and wrapper files; it compiles
#: fmi2_prefixed.c (which includes fmi2_model.c) instead of fmi2_model.c
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
FMI3_WRAPPER = ("fmi2_prefix.h", "fmi2_prefixed.c", "fmi3_model.c")

#: model -> kind (native_model.h nm_kind) of every model with a native build
(PLANT, QUATERNION, CONTROLLER, DISTURBANCE, REFERENCE, MULTIROTOR, MIXER, POSITION_LOOP,
 TRAJECTORY) = range(9)
KIND_NAMES = ("NM_PLANT", "NM_QUATERNION", "NM_CONTROLLER", "NM_DISTURBANCE",
              "NM_REFERENCE", "NM_MULTIROTOR", "NM_MIXER", "NM_POSITION_LOOP",
              "NM_TRAJECTORY")
NATIVE_MODELS = {"QuadrotorAttitude": PLANT, "ASTFTSMC": CONTROLLER,
                 "Disturbance": DISTURBANCE, "AttitudeReference": REFERENCE,
                 "ASTSMC": CONTROLLER, "ASTNTSMC": CONTROLLER,
                 "CascadedPID": CONTROLLER, "QuaternionAttitude": QUATERNION,
                 "Multirotor": MULTIROTOR, "Mixer": MIXER, "PositionLoop": POSITION_LOOP,
                 "Trajectory": TRAJECTORY}
#: the kinds whose String parameter ``vehicle`` loads a set (astftsmc.vehicles)
PRESET_KINDS = (MULTIROTOR, MIXER, POSITION_LOOP)
_TYPES = {"Real": "NM_REAL", "Integer": "NM_INTEGER", "Boolean": "NM_BOOLEAN",
          "String": "NM_STRING"}
_CAUSALITIES = {"parameter": "NM_PARAMETER", "input": "NM_INPUT", "output": "NM_OUTPUT",
                "local": "NM_LOCAL"}
#: The native_model.h limits the table must fit.
MAX_VARIABLES, MAX_STRINGS, MAX_OUTPUTS = 160, 4, 24


class NativeBuildError(Exception):
    """A native FMU could not be generated, compiled or validated."""


def _c_string(text):
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _c_double(value):
    text = repr(float(value))
    if text in ("inf", "-inf", "nan"):
        raise NativeBuildError(f"start value {text} has no C99 literal here")
    return text


def native_guid(python_xml: bytes, fmi_version: int = 2) -> str:
    """A GUID of its own, derived from the twin's (same build, same GUID); the FMI
    3.0 build's instantiation token another one."""
    twin = ET.fromstring(python_xml).get("guid")
    which = "native" if fmi_version == 2 else "native FMI 3.0"
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_OID, f"astftsmc-fmi {which} {twin}")) + "}"


def native_description(python_xml: bytes, sources, fmi_version: int = 2) -> bytes:
    """The twin's completed modelDescription.xml made the native FMU's (FMI 2.0 in
    form: the FMI 3.0 build's table is generated from it, with its token as GUID)."""
    root = ET.fromstring(python_xml)
    root.set("guid", native_guid(python_xml, fmi_version))
    root.set("generationTool", f"astftsmc-fmi native FMI {fmi_version}.0 C wrapper "
                               "(fmus/native.py), from the declarations of "
                               + root.get("generationTool", ""))
    cs = root.find("CoSimulation")
    cs.set("needsExecutionTool", "false")
    cs.set("canGetAndSetFMUstate", "true")
    cs.set("canSerializeFMUstate", "true")
    for old in cs.findall("SourceFiles"):
        cs.remove(old)
    files = ET.SubElement(cs, "SourceFiles")
    for name in sources:
        if name.endswith(".c"):
            ET.SubElement(files, "File", name=name)
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _transform_code(slave, law, transform):
    """native_model.h nm_transform of a controller's state output, checked against the
    slave's own function at a test value."""
    if transform is None:
        return "NM_STATE"
    gains = slave.freeze()[0]
    if law == ASTNTSMC_LAW:
        code, expected = "NM_TWICE_EPS", 2.0 * gains.eps * 0.75
    else:
        code, expected = "NM_SUPER_TWISTING_GAIN", 2.0 * gains.rho1 * gains.eps * 0.75
    if transform(0.75, gains) != expected:
        raise NativeBuildError(f"{type(slave).__name__}: a state output's transform is "
                               f"not {code}; fmus/native/fmi2_model.c needs to know it")
    return code


def model_table(model: str, slave, xml: bytes) -> str:
    """model_table.c of ``model``: its variables from the completed ``xml`` (start
    values as the host sees them), the output mapping and law from ``slave``."""
    root = ET.fromstring(xml)
    kind = NATIVE_MODELS[model]
    variables = root.find("ModelVariables").findall("ScalarVariable")
    if len(variables) > MAX_VARIABLES:
        raise NativeBuildError(f"{model}: {len(variables)} variables, the wrapper holds "
                               f"{MAX_VARIABLES}")
    rows, strings, n_outputs = [], 0, 0
    for i, v in enumerate(variables):
        name, vr = v.get("name"), int(v.get("valueReference"))
        if vr != i or slave.vars[vr].name != name:
            raise NativeBuildError(f"{model}: value references are not 0, 1, 2 ... in "
                                   f"declaration order ({name} has {vr})")
        typed = next(iter(v))
        start = typed.get("start")
        real, integer, text, slot = "0.0", "0", "NULL", -1
        if typed.tag == "Real" and start is not None:
            real = _c_double(float(start))
        elif typed.tag == "Integer" and start is not None:
            integer = str(int(start))
        elif typed.tag == "Boolean" and start is not None:
            integer = "1" if start in ("true", "1") else "0"
        elif typed.tag == "String":
            text, slot = _c_string(start or ""), strings
            strings += 1
        out = -1
        if v.get("causality") == "output":
            if vr not in slave._vector_index:
                raise NativeBuildError(f"{model}: output {name} is not in the output "
                                       "vector; the native wrapper computes no other")
            out = slave._vector_index[vr]
            n_outputs = max(n_outputs, out + 1)
        rows.append(f"    {{{_c_string(name)}, {_TYPES[typed.tag]}, "
                    f"{_CAUSALITIES[v.get('causality', 'local')]}, {real}, {integer}, "
                    f"{text}, {slot}, {out}}},")
    if strings > MAX_STRINGS or n_outputs > MAX_OUTPUTS:
        raise NativeBuildError(f"{model}: too many strings or outputs for the wrapper")
    law, sliding, gains, start_gains, state_outputs = -1, 0, (), None, ()
    if kind == CONTROLLER:
        law = slave.law_id
        sliding = 1 if slave.sliding_variable else 0
        gains = LAWS[law][0]._fields
        if law != PID_LAW:
            prefix = "alpha" if law == ASTNTSMC_LAW else "K1"
            start_gains = tuple(f"{prefix}_{ax}0" for ax in ("phi", "theta", "psi"))
        state_outputs = tuple((index, _transform_code(slave, law, transform))
                              for index, transform in slave._state_outputs)
    elif kind == MULTIROTOR:
        from astftsmc.multirotor import PARAMETERS
        gains = PARAMETERS        # the flat parameter vector's variables, in order
    lines = ["/* Generated by fmus/native.py from the declarations of the pythonfmu "
             f"FMU {model}: do not edit. */",
             '#include <stddef.h>', '#include "native_model.h"', "",
             "static const nm_variable VARIABLES[] = {", *rows, "};"]
    if gains:
        lines += ["static const char *const GAINS[] = {"
                  + ", ".join(map(_c_string, gains)) + "};"]
    if start_gains:
        lines += ["static const char *const START_GAINS[] = {"
                  + ", ".join(map(_c_string, start_gains)) + "};"]
    if state_outputs:
        lines += ["static const nm_state_output STATE_OUTPUTS[] = {"
                  + ", ".join(f"{{{i}, {t}}}" for i, t in state_outputs) + "};"]
    presets = _presets(model, variables, slave._vehicle_names) \
        if kind in PRESET_KINDS else None
    if presets:
        lines += presets[1]
    lines += ["", "const nm_model NM_MODEL = {",
              f"    {_c_string(model)}, {_c_string(root.get('guid'))},",
              f"    {KIND_NAMES[kind]},",
              f"    {len(variables)}, VARIABLES, {n_outputs},",
              f"    {law}, {sliding}, {len(gains)}, {'GAINS' if gains else 'NULL'},",
              f"    {'START_GAINS' if start_gains else 'NULL'},",
              f"    {len(state_outputs)}, {'STATE_OUTPUTS' if state_outputs else 'NULL'},",
              f"    {presets[0] if presets else '-1, 0, 0, NULL, NULL'}",
              "};", ""]
    return "\n".join(lines)


def _presets(model, variables, names):
    """(the nm_model preset fields, the C lines of their tables) of the vehicle sets
    (astftsmc.multirotor.vehicle_values of each astftsmc.vehicles set), restricted to
    the constants ``names`` the slave declared with DeclaredSlave.declare_vehicle (all
    of them for the Multirotor, the allocation's for the Mixer, the mass for the
    PositionLoop)."""
    from astftsmc.multirotor import vehicle_values
    from astftsmc.vehicles import VEHICLES
    index = {v.get("name"): i for i, v in enumerate(variables)}
    if "vehicle" not in index:
        raise NativeBuildError(f"{model}: no String parameter vehicle for its presets")
    rows, n = [], None
    for name in VEHICLES:
        values = {k: v for k, v in vehicle_values(name).items() if k in names}
        n = len(values)
        for key, value in values.items():
            if isinstance(value, str):
                rows.append(f"    {{{index[key]}, 0.0, {_c_string(value)}}},")
            else:
                rows.append(f"    {{{index[key]}, {_c_double(float(value))}, NULL}},")
    lines = ["static const char *const PRESET_NAMES[] = {"
             + ", ".join(map(_c_string, VEHICLES)) + "};",
             "static const nm_preset_value PRESET_VALUES[] = {", *rows, "};"]
    return f"{index['vehicle']}, {len(VEHICLES)}, {n}, PRESET_NAMES, PRESET_VALUES", lines


def compiled_sources(sources) -> list:
    """The names of the C files to compile among ``sources``: all but fmi2_model.c
    where fmi2_prefixed.c includes it (the FMI 3.0 build)."""
    names = [name for name in sources if name.endswith(".c")]
    if "fmi2_prefixed.c" in names:
        names.remove("fmi2_model.c")
    return names


def build_description(model_identifier: str, sources) -> bytes:
    """sources/buildDescription.xml (the FMI 3.0 schema FMPy's ``compile`` reads)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model_identifier)
    files = ET.SubElement(config, "SourceFileSet", language="C99")
    for name in compiled_sources(sources):
        ET.SubElement(files, "SourceFile", name=name)
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def source_files(table: str, fmi_version: int = 2) -> dict:
    """name -> bytes of everything in the FMU's sources/ (flat)."""
    files = {}
    c_code = Path(fmpy.__file__).resolve().parent / "c-code"
    extra = (FMI3_HEADERS, FMI3_WRAPPER) if fmi_version == 3 else ((), ())
    for name in FMI_HEADERS + extra[0]:
        files[name] = (c_code / name).read_bytes()
    for name in compiled.SOURCES:
        files[name] = (compiled.CSRC / name).read_bytes()
    for name in WRAPPER_FILES + extra[1]:
        files[name] = (WRAPPER / name).read_bytes()
    files["model_table.c"] = table.encode()
    return files


#: the model's own source; every other C file of an FMU is the same for every model
TABLE = "model_table.c"
_OBJECTS = {}       # (compiler, digest of the shared sources) -> folder of their objects


def compile_binary(sources_dir: Path, out: Path, cc=None) -> Path:
    """Compile the FMU's sources (:func:`compiled_sources`) into the shared library
    ``out`` with the system compiler (or ``cc``/$CC), with the kernels' flags (no
    contraction, no fast-math: the results stay bit-identical to the Python
    kernels). Only the model's table differs between models: the other files are
    compiled once per process (and set of sources) and linked with it, which saves
    about 3.5 s of CPU per FMU after the first (a builder process builds several).
    Raises compiled.CompilerError."""
    import os
    import shlex
    cc = cc or os.environ.get("CC") or "cc"
    command = shlex.split(cc)
    if not command or shutil.which(command[0]) is None:
        raise compiled.CompilerError(f"no C compiler {cc!r} on PATH (set CC to one)")
    out.parent.mkdir(parents=True, exist_ok=True)
    names = compiled_sources(p.name for p in Path(sources_dir).iterdir())
    objects = _shared_objects(command, cc, Path(sources_dir),
                              sorted(n for n in names if n != TABLE))
    _run_compiler(command + list(compiled.CFLAGS) + [
        f"-I{sources_dir}", "-o", str(out), *objects, str(Path(sources_dir) / TABLE),
        "-lm"], cc)
    return out


def _shared_objects(command, cc, sources_dir: Path, names) -> list:
    """The object files of ``names`` (every C file but the table), compiled once per
    process for their content and every header beside them."""
    digest = hashlib.sha256()
    for path in sorted(sources_dir.iterdir()):
        if path.name != TABLE and path.suffix in (".c", ".h"):
            digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    key = (cc, digest.hexdigest())
    if key not in _OBJECTS:
        folder = Path(tempfile.mkdtemp(prefix="native_objects_"))
        atexit.register(shutil.rmtree, folder, True)
        _run_compiler(command + list(compiled.CFLAGS) + [
            "-c", f"-I{sources_dir.resolve()}",
            *(str((sources_dir / n).resolve()) for n in names)], cc, cwd=folder)
        _OBJECTS[key] = [str(folder / (Path(n).stem + ".o")) for n in names]
    return _OBJECTS[key]


def _run_compiler(args, cc, cwd=None):
    proc = subprocess.run(args, capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        first = (proc.stderr.strip() or proc.stdout.strip()).splitlines()
        raise compiled.CompilerError(f"{cc!r} failed (exit {proc.returncode}): "
                                     f"{first[0] if first else 'no message'}")


def binaries_folder(fmi_version: int = 2) -> str:
    """binaries/ subfolder of this platform: FMI 2.0's (linux64 ...) or FMI 3.0's
    platform tuple (x86_64-linux ...)."""
    return compiled.platform_folder() if fmi_version == 2 else fmpy.platform_tuple


def build_native_fmu(model: str, slave, python_xml: bytes, documentation: str,
                     output_dir: Path = DEFAULT_NATIVE_OUTPUT, cc=None,
                     fmi_version: int = 2) -> Path:
    """Write ``output_dir``/``model``.fmu, FMI ``fmi_version`` (2 or 3), from the
    pythonfmu twin's completed XML and its instantiated slave; validate it. Raises
    compiled.CompilerError (no or a failing compiler) or NativeBuildError."""
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    fmu = output_dir / f"{model}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"native_{model}_") as tmp:
        xml = native_description(python_xml, list(source_files("", fmi_version)),
                                 fmi_version)
        identifier = ET.fromstring(xml).find("CoSimulation").get("modelIdentifier")
        sources = source_files(model_table(model, slave, xml), fmi_version)
        if fmi_version == 3:
            try:
                xml = to_fmi3(xml, ET.fromstring(xml).get("guid"))
            except ValueError as e:
                raise NativeBuildError(f"{model}: {e}") from None
        src = Path(tmp) / "sources"
        src.mkdir()
        for name, data in sources.items():
            (src / name).write_bytes(data)
        folder = binaries_folder(fmi_version)
        binary = compile_binary(src, Path(tmp) / "binaries" / folder
                                / f"{identifier}{compiled.library_suffix()}", cc)
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            z.writestr(f"binaries/{folder}/{binary.name}", binary.read_bytes())
            for name, data in sources.items():
                z.writestr(f"sources/{name}", data)
            z.writestr("sources/buildDescription.xml",
                       build_description(identifier, sources))
            z.writestr("documentation/index.html", documentation)
    problems = validate_fmu(str(fmu))
    if problems:
        raise NativeBuildError(f"{fmu}: fmpy validation failed:\n  "
                               + "\n  ".join(problems))
    return fmu
