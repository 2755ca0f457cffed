"""Build every FMU with pythonfmu, complete its model description, validate it.

Shared code plan (pythonfmu issue #228: in one process the first import of a module
name wins, so two FMUs bundling different ``astftsmc`` versions would silently share
one): each FMU bundles the equation modules as a package named by a hash of the
equations' and its own script's content, ``_astftsmc_<hash>``, and its script as
``<script>_<hash>.py``; the script's ``astftsmc`` imports are rewritten to that
package. So no two kinds of FMU share a module: not even identical equations, since a
package imported from one FMU's folder would look for the submodules another FMU needs
in that folder, which hosts such as ``fmpy.simulate_fmu`` delete after the run.
Instances of one FMU share its modules, which are the same code.
"""

import argparse
import hashlib
import importlib.util
import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

from fmpy.validation import validate_fmu
from pythonfmu.builder import FmuBuilder

import astftsmc
from astftsmc.fmu_support import UNITS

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
}

#: The modules an FMU needs at run time: pure Python on ``math``, no numpy.
CORE_MODULES = ("__init__.py", "sig.py", "dynamics.py", "observer.py", "control.py",
                "signals.py", "paper.py", "integrate.py", "fmu_support.py",
                "fmu_controller.py", "baselines.py", "rigid_body.py")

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


def stage(script: Path, work: Path, core_dir: Path = CORE_DIR):
    """Copy the core under its hashed name and the rewritten script into ``work``."""
    core_name = core_package_name(script, core_dir)
    staged_core = work / core_name
    staged_core.mkdir()
    for module in CORE_MODULES:
        shutil.copy2(core_dir / module, staged_core / module)
    text = _IMPORT.sub(lambda m: m.group(1) + core_name, script.read_text())
    staged = work / f"{script.stem}_{_digest(text)}.py"
    staged.write_text(text)
    return staged, staged_core, core_name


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


def _replace_model_description(fmu: Path, xml: bytes):
    with zipfile.ZipFile(fmu) as src:
        entries = [(info, src.read(info)) for info in src.infolist()]
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as dst:
        for info, data in entries:
            if info.filename == "modelDescription.xml":
                data = xml
            dst.writestr(info.filename, data, zipfile.ZIP_DEFLATED)


def build_fmu(model: str, output_dir: Path = DEFAULT_OUTPUT,
              core_dir: Path = CORE_DIR, script: Path | None = None) -> Path:
    """Build, complete and validate one FMU; returns its path. Raises BuildError.

    ``core_dir`` is the equations package to bundle (another version of it, in tests);
    ``script`` an FMU script other than ours (test FMUs), whose class is ``model``.
    """
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    fmu = output_dir / f"{model}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"build_{model}_") as tmp:
        work = Path(tmp)
        staged, staged_core, core_name = stage(Path(script or HERE / FMUS[model]), work,
                                               core_dir)
        _forget(staged.stem, core_name)
        slave = _instantiate(staged, model)
        docs = work / "documentation"
        docs.mkdir()
        (docs / "index.html").write_text(index_html(
            model, type(slave).description, list(slave.vars.values()), slave.declared,
            core_name))
        try:
            FmuBuilder.build_FMU(staged, dest=fmu, project_files=[staged_core],
                                 documentation_folder=docs)
        finally:
            _forget(staged.stem, core_name)
        with zipfile.ZipFile(fmu) as z:
            xml = z.read("modelDescription.xml")
        starts = {v.name: v.getter() for v in slave.vars.values()
                  if v.causality.name in ("parameter", "input")}
        _replace_model_description(fmu, complete(xml, slave.declared, UNITS,
                                                 astftsmc.__version__, starts))
    problems = validate_fmu(str(fmu))
    if problems:
        raise BuildError(f"{fmu}: fmpy validation failed:\n  " + "\n  ".join(problems))
    return fmu


def build_all(output_dir: Path = DEFAULT_OUTPUT, models=tuple(FMUS)) -> list:
    return [build_fmu(m, output_dir) for m in models]


def make_parser():
    parser = argparse.ArgumentParser(
        prog="build_fmus.py",
        description="Build the project's FMUs with pythonfmu, add units and "
                    "dependencies to their model descriptions and validate each with "
                    "FMPy. Exits non-zero if any FMU fails to build or validate.")
    parser.add_argument("-o", "--output-dir", type=Path, default=DEFAULT_OUTPUT,
                        help=f"folder for the .fmu files (default: {DEFAULT_OUTPUT})")
    parser.add_argument("models", nargs="*", metavar="MODEL", choices=[[]] + list(FMUS),
                        help=f"build only these ({', '.join(FMUS)}); default all")
    return parser


def build_from_args(args):
    """Build what ``args`` asks for; 0 if everything built and validated."""
    failed = 0
    for model in args.models or FMUS:
        try:
            fmu = build_fmu(model, args.output_dir)
        except BuildError as e:
            print(f"error: {e}", file=sys.stderr)
            failed += 1
        else:
            print(f"built and validated {fmu}")
    if failed:
        print(f"error: {failed} FMU(s) failed", file=sys.stderr)
    return 1 if failed else 0


def main(argv=None):
    return build_from_args(make_parser().parse_args(argv))
