"""FMI 3.0 builds, with pythonfmu3, of the pythonfmu models that have no native twin
(fmus/native.py): the same class declarations, run by pythonfmu3's binary.

The model's script and equations package are staged as for its FMI 2.0 build
(fmus.build.stage), then: the package and the script get their own module names
(``<name>_fmi3``: the FMI 2.0 twin's hash is the same, and in one process the first
import of a module name wins, so an FMI 2.0 build run first would lend the FMI 3.0
one its pythonfmu classes); their ``pythonfmu`` imports are rewritten to
:mod:`fmus.pythonfmu_on_fmi3`, bundled in the package; pythonfmu3 runs an entry
script whose class subclasses the model class and ``Fmi3Slave`` (its builder finds
the class that way) and maps FMI 3.0's ``setup_experiment(start_time)`` onto ours.
The model description is the FMI 2.0 twin's completed one converted
(fmus.model_description.to_fmi3: the same variables, value references, units,
starts, dependencies) with pythonfmu3's instantiation token, and without FMU state:
pythonfmu3 0.3.4 saves only the variables' values, not the state our slaves keep, so
``canGetAndSetFMUState`` and ``canSerializeFMUState`` are false. The compiled kernels
come from the FMI 2.0 twin, at the same place in the archive.
"""

import re
import shutil
import zipfile
from pathlib import Path

from .model_description import to_fmi3

HERE = Path(__file__).resolve().parent
SHIM = HERE / "pythonfmu_on_fmi3.py"
_PYTHONFMU_IMPORT = re.compile(r"^(\s*from\s+)pythonfmu(?:\.\w+)?(\s+import\b)", re.M)
_STATE_FLAGS = (b'canGetAndSetFMUState="true"', b'canSerializeFMUState="true"')

ENTRY = '''"""pythonfmu3's entry point of {model} (written by fmus/pythonfmu3_build.py)."""
from pythonfmu3 import Fmi3Slave
from {module} import {model} as _Model


class {model}(_Model, Fmi3Slave):
    def setup_experiment(self, start_time):
        _Model.setup_experiment(self, start_time, None, None)
'''


def available():
    """None if pythonfmu3 imports here, else why not (one line)."""
    try:
        import pythonfmu3.builder  # noqa: F401
    except ImportError as e:
        return f"pythonfmu3 does not import ({e})"
    return None


def restage(work: Path, model: str, staged: Path, staged_core: Path, core_name: str,
            staged_model: Path):
    """Turn fmus.build.stage's FMI 2.0 staging in ``work`` into pythonfmu3's: the
    package and the script under their ``_fmi3`` names, importing the shim for
    pythonfmu, and the entry script; returns (entry, package folder, script)."""
    new_name = core_name + "_fmi3"
    own_name = re.compile(rf"\b{core_name}\b")
    staged.unlink()
    core = staged_core.rename(staged_core.with_name(new_name))
    shutil.copy2(SHIM, core / SHIM.name)
    module = staged_model.with_name(staged_model.stem + "_fmi3.py")
    for source, target in [(f, f) for f in core.glob("*.py")] + [(staged_model, module)]:
        text = own_name.sub(new_name, source.read_text())
        target.write_text(_PYTHONFMU_IMPORT.sub(
            rf"\g<1>{new_name}.{SHIM.stem}\g<2>", text))
    staged_model.unlink()
    entry = work / f"{model}.py"
    entry.write_text(ENTRY.format(model=model, module=module.stem))
    return entry, core, module


def package(entry: Path, core: Path, module: Path, output_dir: Path) -> Path:
    """pythonfmu3's FMU of the restaged model in ``output_dir``."""
    from pythonfmu3.builder import FmuBuilder
    return FmuBuilder.build_FMU(entry, dest=output_dir, project_files=[core, module])


def archive_changes(fmi2_fmu: Path, fmu: Path):
    """(replaced, added) archive entries that finish pythonfmu3's ``fmu``: the FMI 2.0
    twin's model description converted, and its compiled kernels."""
    with zipfile.ZipFile(fmi2_fmu) as z:
        completed = z.read("modelDescription.xml")
        kernels = {n: z.read(n) for n in z.namelist()
                   if n.startswith("binaries/") and "astftsmc_kernels_" in n}
    with zipfile.ZipFile(fmu) as z:
        token = re.search(rb'instantiationToken="([^"]+)"',
                          z.read("modelDescription.xml")).group(1).decode()
    xml = to_fmi3(completed, token)
    for flag in _STATE_FLAGS:
        xml = xml.replace(flag, flag.replace(b"true", b"false"))
    xml = xml.replace(b'generationTool="', b'generationTool="PythonFMU3 with ', 1)
    return {"modelDescription.xml": xml}, kernels
