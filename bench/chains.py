"""The chains of figure C: a source and three feedthrough gains, as FMUs of two kinds.

- native: ``bench/fmus/chain.c`` compiled with the system C compiler (``cc``) against
  FMPy's FMI 2.0 headers (``fmpy/c-code``), as ``tests/test_foreign_fmus.py`` does;
- pythonfmu: ``bench/fmus/chain_source.py`` and ``chain_gain.py`` built with the
  project's ``fmus.build.build_fmu``.

:func:`build_in_subprocess` builds either in a fresh interpreter: a process that has
loaded a pythonfmu FMU imports ``pythonfmu`` from that FMU's resources folder (the
FMU put it on ``sys.path``), a copy without the binaries ``FmuBuilder`` packs.

:func:`chain_system` couples either kind as source -> gain1 -> gain2 -> gain3 in an
:class:`orchestrator.system.System`, which our master runs and
:func:`orchestrator.ssp.export` writes for libcosim and FMPy's SSP runner.
"""

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
from fmpy.validation import validate_fmu

from orchestrator.system import Component, Connection, Experiment, System

HERE = Path(__file__).resolve().parent / "fmus"
C_SOURCE = HERE / "chain.c"
HEADERS = Path(fmpy.__file__).resolve().parent / "c-code"
GAINS = (0.5, 2.0, 1.5)          # k of gain1..gain3 (bound as SSP parameters)

#: model -> [(name, causality, value reference, start)], as chain.c numbers them
C_VARIABLES = {
    "NativeSource": [("y", "output", 0, None), ("amplitude", "parameter", 1, "1.0"),
                     ("omega", "parameter", 2, "1.0")],
    "NativeGain": [("u", "input", 0, "0.0"), ("y", "output", 1, None),
                   ("k", "parameter", 2, "2.0")],
}
C_FLAGS = {"NativeSource": "-DMODEL_SOURCE", "NativeGain": "-DMODEL_GAIN"}
PY_MODELS = {"ChainSource": "chain_source.py", "ChainGain": "chain_gain.py"}


class ChainBuildError(RuntimeError):
    """A chain FMU could not be compiled, built or validated."""


def _c_model_description(model):
    rows, index = [], {}
    for i, (name, causality, vr, start) in enumerate(C_VARIABLES[model], start=1):
        index[name] = i
        variability = "fixed" if causality == "parameter" else "continuous"
        initial = ' initial="calculated"' if causality == "output" else ""
        start_attr = f' start="{start}"' if start is not None else ""
        rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" '
                    f'causality="{causality}" variability="{variability}"{initial}>'
                    f'<Real{start_attr}/></ScalarVariable>')
    deps = str(index["u"]) if "u" in index else ""
    unknown = f'<Unknown index="{index["y"]}" dependencies="{deps}"/>'
    guid = "{be4c0000-0000-4000-8000-%012d}" % len(model)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="{guid}" '
            f'generationTool="cc (bench/fmus/chain.c)" variableNamingConvention="flat">'
            f'<CoSimulation modelIdentifier="{model}" '
            f'canHandleVariableCommunicationStepSize="true"/>'
            f'<ModelVariables>{"".join(rows)}</ModelVariables>'
            f'<ModelStructure><Outputs>{unknown}</Outputs>'
            f'<InitialUnknowns>{unknown}</InitialUnknowns></ModelStructure>'
            f'</fmiModelDescription>')


def build_native(out_dir) -> dict:
    """Compile chain.c into NativeSource.fmu and NativeGain.fmu in ``out_dir``;
    returns {"source": path, "gain": path}."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise ChainBuildError("no C compiler (cc) on this machine")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for model, flag in C_FLAGS.items():
        lib = out / f"{model}.so"
        p = subprocess.run([cc, "-shared", "-fPIC", "-O2", flag, f"-I{HEADERS}", "-o",
                            str(lib), str(C_SOURCE), "-lm"], capture_output=True, text=True)
        if p.returncode:
            raise ChainBuildError(f"{cc} {C_SOURCE} ({model}): {p.stderr.strip()}")
        fmu = out / f"{model}.fmu"
        with zipfile.ZipFile(fmu, "w") as z:
            z.writestr("modelDescription.xml", _c_model_description(model))
            z.write(lib, f"binaries/linux64/{model}.so")
        problems = validate_fmu(str(fmu))
        if problems:
            raise ChainBuildError(f"{fmu}: " + "; ".join(problems))
        paths["source" if "Source" in model else "gain"] = fmu
    return paths


def build_pythonfmu(out_dir) -> dict:
    """Build ChainSource.fmu and ChainGain.fmu in ``out_dir`` with the project's
    builder; returns {"source": path, "gain": path}."""
    from fmus.build import BuildError, build_fmu
    paths = {}
    for model, script in PY_MODELS.items():
        try:
            fmu = build_fmu(model, Path(out_dir), script=HERE / script)
        except BuildError as e:
            raise ChainBuildError(str(e)) from None
        paths["source" if "Source" in model else "gain"] = fmu
    return paths


def chain_system(fmus: dict, name, steps, step=1e-3, algorithm="gauss-seidel",
                 feedthrough=True) -> System:
    """source -> gain1 -> gain2 -> gain3 at ``step`` for ``steps`` steps."""
    components = {"source": Component("source", Path(fmus["source"]))}
    connections = []
    previous = "source"
    for i, k in enumerate(GAINS, start=1):
        gain = f"gain{i}"
        components[gain] = Component(gain, Path(fmus["gain"]), {"k": k})
        connections.append(Connection(previous, "y", gain, "u"))
        previous = gain
    return System(name=name, components=components, connections=connections,
                  experiment=Experiment(stop_time=steps * step, step=step,
                                        algorithm=algorithm, feedthrough=feedthrough),
                  source=f"<bench {name}>")


BUILDERS = {"native": build_native, "pythonfmu": build_pythonfmu}


def build_in_subprocess(kind, out_dir) -> dict:
    """``BUILDERS[kind](out_dir)`` in a fresh interpreter (see the module docstring)."""
    p = subprocess.run([sys.executable, str(Path(__file__).resolve()), kind, str(out_dir)],
                       capture_output=True, text=True)
    if p.returncode:
        raise ChainBuildError(f"building the {kind} chain: "
                              + (p.stderr.strip().splitlines() or ["no message"])[-1])
    return {k: Path(v) for k, v in json.loads(p.stdout.strip().splitlines()[-1]).items()}


if __name__ == "__main__":      # python bench/chains.py native|pythonfmu OUT_DIR
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    try:
        built = BUILDERS[sys.argv[1]](sys.argv[2])
    except ChainBuildError as e:
        sys.exit(f"error: {e}")
    print(json.dumps({k: str(v) for k, v in built.items()}))
