"""Build every FMU with pythonfmu, complete its model description, validate it.

Shared code plan (pythonfmu issue #228: in one process the first import of a module
name wins, so two FMUs bundling different ``astftsmc`` versions would silently share
one): each FMU bundles the equation modules as a package named by a hash of the
equations' and its own script's content, ``_astftsmc_<hash>``, and its script as
``<script>_<hash>_model.py``, whose ``astftsmc`` imports are rewritten to that
package; pythonfmu runs ``<script>_<hash>.py`` (:data:`ENTRY`), which imports the
model class from it (pythonfmu 0.7.0 runs that file again at each instantiation and
keeps what each run defines). So no two kinds of FMU share a module: not even identical equations, since a
package imported from one FMU's folder would look for the submodules another FMU needs
in that folder, which hosts such as ``fmpy.simulate_fmu`` delete after the run.
Instances of one FMU share its modules, which are the same code.

Compiled kernels: the C99 sources ``astftsmc/csrc/`` are compiled once per build
(astftsmc.compiled.compile_library, the system ``cc`` or $CC) and the library is added
to every FMU as ``binaries/<platform>/astftsmc_kernels_<source hash>.<ext>``, beside
pythonfmu's binary, for the platform built on. The sources travel in the bundled core
too (so its hash covers them, and the FMU knows the library's name). Without a
compiler the FMUs are built without the library and run their Python kernels.

Native FMUs (fmus/native.py): with ``native_dir``, each model that has one is also
built as a native FMI 2.0 FMU (a C wrapper around the same kernels, no Python) from
the same instantiated slave and completed XML; ``python build_fmus.py`` writes them to
build/fmus-native/ unless ``--no-native``, and skips them (one line, exit 0) without
a C compiler. With ``fmi3_dir`` each is also built as a native FMI 3.0 FMU (the same
C wrapper under an FMI 3.0 one, fmus/native/fmi3_model.c), into build/fmus-fmi3/
unless ``--no-fmi3``; a model without a native twin gets its FMI 3.0 FMU from
pythonfmu3 there instead (fmus/pythonfmu3_build.py), where pythonfmu3 imports.
"""

import argparse
import atexit
import contextlib
import hashlib
import importlib.util
import os
import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

from fmpy.validation import validate_fmu
from pythonfmu.builder import FmuBuilder

import astftsmc
from astftsmc import compiled
from astftsmc.fmu_support import UNITS
from astftsmc.third_party import VehicleExtraMissing, import_vehicle_extra

from . import native, pythonfmu3_build
from .documentation import index_html
from .model_description import complete

HERE = Path(__file__).resolve().parent
CORE_DIR = Path(astftsmc.__file__).resolve().parent
DEFAULT_OUTPUT = HERE.parent / "build" / "fmus"

#: model name -> FMU script in fmus/
FMUS = {
    "QuadrotorAttitude": "quadrotor_attitude.py",
    "ASTFTSMC": "astftsmc_controller.py",
    "Disturbance": "disturbance.py",
    "AttitudeReference": "attitude_reference.py",
    "ASTSMC": "astsmc_controller.py",
    "ASTNTSMC": "astntsmc_controller.py",
    "CascadedPID": "pid_controller.py",
    "QuaternionAttitude": "quaternion_plant.py",
    "PlantInDegrees": "examples/plant_in_degrees.py",
    "Mixer": "mixer.py",
    "PositionLoop": "position_loop.py",
    "Trajectory": "trajectory.py",
    "Multirotor": "multirotor.py",
    "Wind": "wind.py",
}

#: Third-party FMUs (fmus/thirdparty/): our code adapts the ports, their maths are
#: imported from the host's site-packages at run time (the vehicle extra), so they
#: are built only where that imports (:func:`vehicle_extra_problem`).
THIRD_PARTY_FMUS = {
    "RotorPyMultirotor": "thirdparty/rotorpy_multirotor.py",
    "SE3Control": "thirdparty/se3_control.py",
    "Mellinger": "thirdparty/mellinger.py",
}
#: the vehicle extra's packages, as imported
VEHICLE_EXTRA = ("rotorpy", "drone_models", "drone_controllers")

#: The modules an FMU needs at run time: pure Python on ``math``, no numpy.
CORE_MODULES = ("__init__.py", "sig.py", "dynamics.py", "observer.py", "control.py",
                "signals.py", "paper.py", "integrate.py", "fmu_support.py",
                "fmu_controller.py", "baselines.py", "rigid_body.py", "step_kernels.py",
                "compiled.py", "pythonfmu_exit.py",
                "vehicles.py", "multirotor.py", "mixer.py", "flatness.py", "trajectories.py",
                "wind.py") + tuple(f"csrc/{s}" for s in compiled.SOURCES)
CORE_MODULES += ("third_party.py",)     # the third-party FMUs' shared ports

#: build_fmu's default: compile the kernels of ``core_dir`` (once per process and
#: source hash), or build without them if there is no compiler.
AUTO = "auto"

_IMPORT = re.compile(r"^(\s*(?:from|import)\s+)astftsmc\b", re.MULTILINE)


class BuildError(Exception):
    """An FMU could not be built or did not validate."""


def _digest(*texts):
    h = hashlib.sha256()
    for text in texts:
        h.update(text.encode())
        h.update(b"\0")
    return h.hexdigest()[:12]


def core_package_name(script: Path, core_dir: Path = CORE_DIR):
    """``_astftsmc_<hash>``: the bundled package's name, a hash of the equations'
    content and of the FMU script that uses them."""
    return "_astftsmc_" + _digest(script.read_text(),
                                  *(m + (core_dir / m).read_text() for m in CORE_MODULES))


#: The script pythonfmu runs (slavemodule.txt names it): the model class comes from the
#: rewritten FMU script beside it. Why, in its docstring: each re-run of a script that
#: defines the class left a class, its functions and a list behind (about 20 kB per
#: instantiation of our FMUs); a re-run of this one leaves a list of five (about 1 kB).
ENTRY = '''"""pythonfmu's entry point of {model} (written by fmus/build.py): the model is
{module}.py, beside this file.

pythonfmu 0.7.0's binary runs this file again at every instantiation, in this
module's namespace with fresh locals; it keeps, for good, a list of the MRO of each
class it finds there, and releases one reference to this module's namespace that it
does not own. So this file defines no class (it binds the one imported once), and
keeps one more reference to its namespace each time it runs.
"""
from {module} import {model}  # noqa: F401

globals().setdefault("_held_by_each_run", []).append(globals())
'''


def stage(script: Path, work: Path, model: str, core_dir: Path = CORE_DIR):
    """Copy the core under its hashed name, the rewritten script (the module of the
    class ``model``) and the entry script pythonfmu runs (:data:`ENTRY`) into
    ``work``: (entry, core folder, core name, model module)."""
    core_name = core_package_name(script, core_dir)
    staged_core = work / core_name
    staged_core.mkdir()
    (staged_core / "csrc").mkdir()
    for module in CORE_MODULES:
        shutil.copy2(core_dir / module, staged_core / module)
    text = _IMPORT.sub(lambda m: m.group(1) + core_name, script.read_text())
    name = f"{script.stem}_{_digest(text)}"
    staged_model = work / f"{name}_model.py"
    staged_model.write_text(text)
    staged = work / f"{name}.py"
    staged.write_text(ENTRY.format(model=model, module=staged_model.stem))
    return staged, staged_core, core_name, staged_model


def _forget(*names):
    """Drop staged modules from this process: their folder is about to be deleted, and
    a host loading the FMU here later must import them from the FMU itself."""
    for name in list(sys.modules):
        if name.split(".")[0] in names:
            del sys.modules[name]


def _instantiate(staged: Path, model: str):
    sys.path.insert(0, str(staged.parent))
    try:
        spec = importlib.util.spec_from_file_location(staged.stem, staged)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(staged.parent))
    return getattr(module, model)(instance_name="build", resources=str(staged.parent))


def _rewrite_zip(fmu: Path, replace=None, add=None, bytecode=False):
    """Rewrite the archive with some entries' content replaced and others added;
    ``bytecode``: with :func:`_bytecode` of its Python modules."""
    replace, add = dict(replace or {}), dict(add or {})
    with zipfile.ZipFile(fmu) as src:
        entries = [(info.filename, src.read(info)) for info in src.infolist()]
    if bytecode:
        final = {name: replace.get(name, data) for name, data in entries}
        final.update(add)
        add.update(_bytecode(final.items()))
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as dst:
        for name, data in entries:
            if name not in add:
                dst.writestr(name, replace.get(name, data), zipfile.ZIP_DEFLATED)
        for name, data in add.items():
            dst.writestr(name, data, zipfile.ZIP_DEFLATED)


def _bytecode(entries):
    """{archive name: CPython bytecode} of the archive's modules under resources/, in
    their __pycache__ folders as this Python names them. Checked-hash pycs (PEP 552):
    valid whatever times the unpacked files get, checked against the source they sit
    beside, ignored by another Python version. A host unpacks an FMU into a fresh
    folder in each process, where compiling the modules again cost about 0.2 s for
    Case 2's four FMUs (a CLI command, a campaign worker)."""
    import py_compile
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        source, cfile = Path(tmp) / "module.py", Path(tmp) / "module.pyc"
        for name, data in entries:
            if not (name.startswith("resources/") and name.endswith(".py")):
                continue
            source.write_bytes(data)
            py_compile.compile(str(source), cfile=str(cfile), dfile=name, doraise=True,
                               invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
            out[importlib.util.cache_from_source(name)] = cfile.read_bytes()
    return out


_KERNEL_LIBRARIES = {}     # source hash -> compiled library (or the CompilerError)


def kernel_library(core_dir: Path = CORE_DIR) -> Path:
    """The compiled kernels of ``core_dir``/csrc, compiled once per process into a
    temporary folder; raises compiled.CompilerError."""
    digest = compiled.source_hash(Path(core_dir) / "csrc")
    if digest not in _KERNEL_LIBRARIES:
        out = tempfile.mkdtemp(prefix="astftsmc_kernels_")
        atexit.register(shutil.rmtree, out, True)
        try:
            _KERNEL_LIBRARIES[digest] = compiled.compile_library(
                out, csrc=Path(core_dir) / "csrc")
        except compiled.CompilerError as e:
            _KERNEL_LIBRARIES[digest] = e
    result = _KERNEL_LIBRARIES[digest]
    if isinstance(result, Exception):
        raise result
    return result


def _reproduces_python(library: Path, core_name: str) -> bool:
    """Whether the compiled kernels give the bundled core's Python kernels' results
    (step_kernels.disagreements); if not (an equation changed on one side only), the
    library is left out and the FMU runs the Python kernels, with a printed warning."""
    kernels = importlib.import_module(f"{core_name}.step_kernels")
    binding = importlib.import_module(f"{core_name}.compiled")
    try:
        differ = kernels.disagreements(binding.load(library))
    except binding.KernelUnavailable as e:
        differ = [str(e)]
    if differ:
        print(f"warning: the compiled kernels at {library} do not reproduce the Python "
              f"kernels bundled as {core_name} ({', '.join(differ)}): left out",
              file=sys.stderr)
    return not differ


def build_fmu(model: str, output_dir: Path = DEFAULT_OUTPUT,
              core_dir: Path = CORE_DIR, script: Path | None = None,
              library=AUTO, native_dir: Path | None = None,
              fmi3_dir: Path | None = None) -> Path:
    """Build, complete and validate one FMU; returns its path. Raises BuildError.

    ``core_dir`` is the equations package to bundle (another version of it, in tests);
    ``script`` an FMU script other than ours (test FMUs), whose class is ``model``;
    ``library`` the compiled kernels to bundle: AUTO (compiled from ``core_dir``, or
    none without a compiler), a path, or None (none: the FMU runs Python kernels);
    ``native_dir`` where to write the model's native FMU too (fmus/native.py; models
    without one are skipped; raises compiled.CompilerError or
    native.NativeBuildError); ``fmi3_dir`` the same for its native FMI 3.0 FMU.
    """
    if library == AUTO:
        try:
            library = kernel_library(core_dir)
        except compiled.CompilerError:
            library = None
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    fmu = output_dir / f"{model}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"build_{model}_") as tmp:
        work = Path(tmp)
        staged, staged_core, core_name, staged_model = stage(
            Path(script or HERE / {**FMUS, **THIRD_PARTY_FMUS}[model]), work, model,
            core_dir)
        _forget(staged.stem, staged_model.stem, core_name)
        slave = _instantiate(staged, model)
        if library is not None and not _reproduces_python(library, core_name):
            library = None
        docs = work / "documentation"
        docs.mkdir()
        (docs / "index.html").write_text(index_html(
            model, type(slave).description, list(slave.vars.values()), slave.declared,
            core_name))
        try:
            FmuBuilder.build_FMU(staged, dest=fmu,
                                 project_files=[staged_core, staged_model],
                                 documentation_folder=docs)
        finally:
            _forget(staged.stem, staged_model.stem, core_name)
        with zipfile.ZipFile(fmu) as z:
            xml = z.read("modelDescription.xml")
        starts = {v.name: v.getter() for v in slave.vars.values()
                  if v.causality.name in ("parameter", "input")}
        add = {}
        if library is not None:
            library = Path(library)
            add[f"binaries/{compiled.platform_folder()}/{library.name}"] = \
                library.read_bytes()
        completed = complete(xml, slave.declared, UNITS,
                             astftsmc.__version__, starts)
        _rewrite_zip(fmu, replace={"modelDescription.xml": completed}, add=add,
                     bytecode=True)
        for version, folder in ((2, native_dir), (3, fmi3_dir)):
            if folder is not None and model in native.NATIVE_MODELS and script is None:
                native.build_native_fmu(model, slave, completed, index_html(
                    model, type(slave).description, list(slave.vars.values()),
                    slave.declared, core_name, native=True, fmi_version=version),
                    folder, fmi_version=version)
    problems = validate_fmu(str(fmu))
    if problems:
        raise BuildError(f"{fmu}: fmpy validation failed:\n  " + "\n  ".join(problems))
    if fmi3_dir is not None and fmi3_with_pythonfmu3(model) and script is None:
        _build_pythonfmu3(model, fmu, Path(fmi3_dir))
    return fmu


def _build_pythonfmu3(model, fmi2_fmu, output_dir):
    """``model``'s FMI 3.0 FMU built with pythonfmu3 (fmus/pythonfmu3_build.py) from
    the same script and its FMI 2.0 build ``fmi2_fmu``, validated."""
    output_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"build3_{model}_") as tmp:
        work = Path(tmp)
        staged = stage(HERE / {**FMUS, **THIRD_PARTY_FMUS}[model], work, model)
        entry, core, module = pythonfmu3_build.restage(work, model, *staged)
        _forget(entry.stem, module.stem, core.name)
        try:
            fmu = pythonfmu3_build.package(entry, core, module, output_dir)
        finally:
            _forget(entry.stem, module.stem, core.name)
    replace, add = pythonfmu3_build.archive_changes(fmi2_fmu, fmu)
    _rewrite_zip(fmu, replace=replace, add=add)
    problems = validate_fmu(str(fmu))
    if problems:
        raise BuildError(f"{fmu}: fmpy validation failed:\n  " + "\n  ".join(problems))


def fmi3_with_pythonfmu3(model):
    """Whether ``model``'s FMI 3.0 build is pythonfmu3's (no native twin, and
    pythonfmu3 imports here)."""
    return model not in native.NATIVE_MODELS and pythonfmu3_build.available() is None


def _build_or_error(model, output_dir, library, native_dir, fmi3_dir=None):
    try:
        return build_fmu(model, output_dir, library=library, native_dir=native_dir,
                         fmi3_dir=fmi3_dir)
    except (BuildError, native.NativeBuildError, compiled.CompilerError,
            VehicleExtraMissing) as e:
        return e


def build_each(models, output_dir: Path = DEFAULT_OUTPUT, library=AUTO, native_dir=None,
               jobs=None, fmi3_dir=None):
    """(model, its FMU's path or the BuildError, NativeBuildError or CompilerError
    that stopped it) for each model, in order. Each FMU takes about 2 s (the
    pythonfmu build, the native compile and two validations), so ``jobs`` processes
    (default: one per core) build them side by side, after the kernels are compiled
    here once for all."""
    models = list(models)
    if library == AUTO:
        try:
            library = kernel_library()
        except compiled.CompilerError:
            library = None
    jobs = min(jobs or os.cpu_count() or 1, len(models))
    if jobs <= 1:
        return [(m, _build_or_error(m, output_dir, library, native_dir, fmi3_dir))
                for m in models]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    # spawn: a fresh interpreter per builder (pythonfmu imports each FMU's script;
    # a fork would copy the threads of a host such as a pytest-xdist worker)
    with _without_fmu_resources(), ProcessPoolExecutor(
            jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        built = list(pool.map(_build_or_error, models, [output_dir] * len(models),
                              [library] * len(models), [native_dir] * len(models),
                              [fmi3_dir] * len(models)))
    return list(zip(models, built))


@contextlib.contextmanager
def _without_fmu_resources():
    """sys.path without the resources/ folders of pythonfmu FMUs, while the builders
    start: a spawned process takes its parent's sys.path, and pythonfmu's binary puts
    each FMU's resources/ (which carries a copy of the pythonfmu package, without its
    binaries) first on it at every instantiation, for good. A builder started by a
    process that ran pythonfmu FMUs then imported pythonfmu.builder from an FMU's
    copy and wrote FMUs without pythonfmu's binaries (a build after runs in one
    pytest worker)."""
    saved = list(sys.path)
    sys.path[:] = [p for p in saved if not os.path.isfile(os.path.join(p, "slavemodule.txt"))]
    try:
        yield
    finally:
        sys.path[:] = saved


def build_all(output_dir: Path = DEFAULT_OUTPUT, models=tuple(FMUS),
              library=AUTO, native_dir=None, fmi3_dir=None) -> list:
    """The paths of the built FMUs; raises the first model's error."""
    paths = []
    for _, built in build_each(models, output_dir, library, native_dir,
                               fmi3_dir=fmi3_dir):
        if isinstance(built, Exception):
            raise built
        paths.append(built)
    return paths


def make_parser():
    parser = argparse.ArgumentParser(
        prog="build_fmus.py",
        description="Build the project's FMUs with pythonfmu, add units and "
                    "dependencies to their model descriptions and validate each with "
                    "FMPy. Exits non-zero if any FMU fails to build or validate.")
    parser.add_argument("-o", "--output-dir", type=Path, default=DEFAULT_OUTPUT,
                        help=f"folder for the .fmu files (default: {DEFAULT_OUTPUT})")
    parser.add_argument("--native-dir", type=Path, default=native.DEFAULT_NATIVE_OUTPUT,
                        help="folder for the native FMI 2.0 FMUs (C, no Python; default: "
                             f"{native.DEFAULT_NATIVE_OUTPUT})")
    parser.add_argument("--no-native", action="store_true",
                        help="build only the pythonfmu FMUs (and no FMI 3.0 ones)")
    parser.add_argument("--fmi3-dir", type=Path, default=native.DEFAULT_FMI3_OUTPUT,
                        help="folder for the native FMI 3.0 FMUs (default: "
                             f"{native.DEFAULT_FMI3_OUTPUT})")
    parser.add_argument("--no-fmi3", action="store_true",
                        help="build no FMI 3.0 FMUs")
    parser.add_argument("models", nargs="*", metavar="MODEL",
                        choices=[[]] + list(FMUS) + list(THIRD_PARTY_FMUS),
                        help=f"build only these ({', '.join(FMUS)}; with the vehicle "
                             f"extra {', '.join(THIRD_PARTY_FMUS)}); default all, the "
                             "third-party ones where the vehicle extra imports")
    return parser


def vehicle_extra_problem():
    """None if the vehicle extra imports in this Python, else the one line saying
    what is missing and how to install it."""
    try:
        import_vehicle_extra("the vehicle extra", *VEHICLE_EXTRA)
    except VehicleExtraMissing as e:
        return str(e)
    return None


def models_to_build(requested):
    """(models, note): the requested models, or every FMU and, where the vehicle
    extra imports, the third-party ones; ``note`` is the line telling the user why
    they were left out (None if they were not)."""
    if requested:
        return list(requested), None
    problem = vehicle_extra_problem()
    if problem is None:
        return list(FMUS) + list(THIRD_PARTY_FMUS), None
    return list(FMUS), f"third-party FMUs ({', '.join(THIRD_PARTY_FMUS)}) skipped: {problem}"


def build_from_args(args):
    """Build what ``args`` asks for; 0 if everything built and validated."""
    failed = 0
    native_dir = None if getattr(args, "no_native", False) else \
        getattr(args, "native_dir", None)
    fmi3_dir = None if getattr(args, "no_native", False) or \
        getattr(args, "no_fmi3", False) else getattr(args, "fmi3_dir", None)
    try:
        library = kernel_library()
    except compiled.CompilerError as e:
        print(f"compiled kernels and native FMUs skipped ({e}): the FMUs will run their "
              "Python kernels")
        library = native_dir = fmi3_dir = None
    args.native_built = native_dir is not None
    args.fmi3_built = fmi3_dir is not None
    models, note = models_to_build(args.models)
    if note:
        print(note)
    if fmi3_dir is not None and pythonfmu3_build.available():
        print(f"FMI 3.0 builds of the models without a native one skipped: "
              f"{pythonfmu3_build.available()}")
    for model, fmu in build_each(models, args.output_dir, library, native_dir,
                                 fmi3_dir=fmi3_dir):
        if isinstance(fmu, Exception):
            print(f"error: {model}: {fmu}", file=sys.stderr)
            failed += 1
        else:
            print(f"built and validated {fmu}")
            for folder in (native_dir, fmi3_dir):
                if folder is not None and (model in native.NATIVE_MODELS or (
                        folder == fmi3_dir and fmi3_with_pythonfmu3(model))):
                    print(f"built and validated {Path(folder) / (model + '.fmu')}")
    if failed:
        print(f"error: {failed} FMU(s) failed", file=sys.stderr)
    return 1 if failed else 0


def main(argv=None):
    return build_from_args(make_parser().parse_args(argv))
