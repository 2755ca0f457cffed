"""C FMUs of our own with ports of every FMI type, compiled in the test run with the
system compiler against the FMI headers FMPy ships (like tests/fmus/c/foreign.c):

- ``Types`` (FMI 2.0, tests/fmus/c/types.c): one input and output of each of Real,
  Integer, Enumeration, Boolean and String, parameters with min/max, an Enumeration
  with items, a String parameter, and a terminate request at a chosen time;
- ``Counter3`` (FMI 3.0, tests/fmus/c/fmi3.c): Float64, Int32 and Boolean ports.

The model descriptions are written here; :func:`types_reference` computes what the
Types FMU does, independently of the orchestrator, for the tests to compare with."""

import subprocess
import zipfile
from pathlib import Path

import fmpy

import needs

C_SOURCES = Path(__file__).resolve().parent / "fmus" / "c"
HEADERS = Path(fmpy.__file__).resolve().parent / "c-code"
MODES = {"Off": 1, "Slow": 2, "Fast": 3}

#: (name, type, causality, variability, value reference, start, extra attributes)
TYPES_VARIABLES = [
    ("x", "Real", "input", "continuous", 0, "0.0", {}),
    ("y", "Real", "output", "continuous", 1, None, {}),
    ("integral", "Real", "output", "continuous", 2, None, {}),
    ("gain", "Real", "parameter", "fixed", 3, "2.0", {"min": "-10", "max": "10"}),
    ("offset", "Real", "parameter", "fixed", 4, "0.0", {}),
    ("stop_at", "Real", "parameter", "fixed", 5, "1e300", {}),
    ("count_in", "Integer", "input", "discrete", 0, "1", {}),
    ("count", "Integer", "output", "discrete", 1, None, {}),
    ("limit", "Integer", "parameter", "fixed", 2, "100", {"min": "0", "max": "1000"}),
    ("mode_in", "Enumeration", "input", "discrete", 3, "2", {"declaredType": "Mode"}),
    ("mode", "Enumeration", "output", "discrete", 4, None, {"declaredType": "Mode"}),
    ("initial_mode", "Enumeration", "parameter", "fixed", 5, "1",
     {"declaredType": "Mode"}),
    ("flag_in", "Boolean", "input", "discrete", 0, "false", {}),
    ("flag", "Boolean", "output", "discrete", 1, None, {}),
    ("stop_completes", "Boolean", "parameter", "fixed", 2, "true", {}),
    ("text_in", "String", "input", "discrete", 0, "", {}),
    ("text", "String", "output", "discrete", 1, None, {}),
    ("label", "String", "parameter", "fixed", 2, "Set me!", {}),
]
#: same-instant dependencies of the outputs, as types.c computes them
TYPES_DEPENDS = {"y": ["x"], "integral": [], "count": [], "mode": [],
                 "flag": ["flag_in"], "text": ["text_in"]}


def _xml(text):
    return (text.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            .replace(">", "&gt;"))


def types_model_description(guid="{7e9e5000-0000-4000-8000-000000000001}",
                            default_experiment=None, enumerations=True,
                            variable_step=True):
    """modelDescription.xml of the Types FMU; ``default_experiment``: its
    DefaultExperiment attributes ({"stopTime": "2.0", "stepSize": "0.1"});
    ``enumerations=False`` leaves out the Enumeration variables (for libcosim 0.0.6,
    which aborts on an SSP with an Enumeration connector); ``variable_step=False``
    declares canHandleVariableCommunicationStepSize false (FMPy then keeps to its
    output grid, without steps to an input table's events)."""
    rows, index = [], {}
    variables = [v for v in TYPES_VARIABLES if enumerations or v[1] != "Enumeration"]
    for i, (name, kind, causality, variability, vr, start, extra) in enumerate(
            variables, start=1):
        index[name] = i
        initial = ' initial="calculated"' if causality == "output" else ""
        attrs = "".join(f' {k}="{_xml(v)}"' for k, v in extra.items())
        if start is not None:
            attrs += f' start="{_xml(start)}"'
        rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" '
                    f'causality="{causality}" variability="{variability}"{initial}>'
                    f'<{kind}{attrs}/></ScalarVariable>')
    outputs = [(index[o], " ".join(str(index[d]) for d in deps))
               for o, deps in TYPES_DEPENDS.items() if o in index]
    unknowns = "".join(f'<Unknown index="{i}" dependencies="{d}"/>' for i, d in outputs)
    initial = "".join(f'<Unknown index="{i}"/>' for i, _ in outputs)
    items = "".join(f'<Item name="{n}" value="{v}"/>' for n, v in MODES.items())
    types = (f'<TypeDefinitions><SimpleType name="Mode"><Enumeration>{items}'
             f'</Enumeration></SimpleType></TypeDefinitions>' if enumerations else "")
    experiment = ""
    if default_experiment:
        experiment = "<DefaultExperiment " + " ".join(
            f'{k}="{v}"' for k, v in default_experiment.items()) + "/>"
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription '
            f'fmiVersion="2.0" modelName="Types" guid="{guid}" '
            f'generationTool="a C toolchain" variableNamingConvention="flat">'
            f'<CoSimulation modelIdentifier="Types" '
            f'canHandleVariableCommunicationStepSize="{str(variable_step).lower()}"/>'
            f'{types}{experiment}'
            f'<ModelVariables>{"".join(rows)}</ModelVariables>'
            f'<ModelStructure><Outputs>{unknowns}</Outputs>'
            f'<InitialUnknowns>{initial}</InitialUnknowns></ModelStructure>'
            f'</fmiModelDescription>')


def compile_library(source, out, name, defines=()):
    cc = needs.program("cc", "gcc")
    lib = Path(out) / f"{name}.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O1", *(f"-D{d}" for d in defines),
                    f"-I{HEADERS}", "-o", str(lib), str(source)], check=True)
    return lib


def pack(path, model_description, library, identifier, platform="linux64"):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", model_description)
        z.write(library, f"binaries/{platform}/{identifier}.so")
    return Path(path)


def build_types(out, name="Types", **options):
    """The Types FMU at out/<name>.fmu (compiled once per folder)."""
    out = Path(out)
    lib = out / "Types.so"
    if not lib.is_file():
        compile_library(C_SOURCES / "types.c", out, "Types")
    return pack(out / f"{name}.fmu", types_model_description(**options), lib, "Types")


# -- what the Types FMU computes, independently of the orchestrator ------------------

class TypesModel:
    """types.c in Python: the state and outputs of one instance."""

    def __init__(self, **values):
        p = dict(gain=2.0, offset=0.0, stop_at=1e300, limit=100, initial_mode=1,
                 stop_completes=True, label="Set me!")
        p.update(values)
        self.p = p
        self.x, self.count_in, self.mode_in, self.flag_in, self.text_in = \
            values.get("x", 0.0), values.get("count_in", 1), values.get("mode_in", 2), \
            values.get("flag_in", False), values.get("text_in", "")
        self.integral, self.count, self.mode = 0.0, 0, p["initial_mode"]

    def outputs(self):
        p = self.p
        return {"y": p["gain"] * self.x + p["offset"], "integral": self.integral,
                "count": self.count, "mode": self.mode,
                "flag": bool(self.flag_in) != bool(self.count % 2),
                "text": f"{p['label']}|{self.text_in}"}

    def step(self, h):
        self.integral += self.x * h
        self.count = min(self.count + self.count_in, self.p["limit"])
        self.mode = (self.mode - 1 + self.mode_in - 1) % 3 + 1

    def set(self, name, value):
        setattr(self, name, value)


# -- FMI 3.0 -------------------------------------------------------------------------

#: (name, type, causality, variability, value reference, start, extra attributes)
COUNTER3_VARIABLES = [
    ("time", "Float64", "independent", "continuous", 0, None, {}),
    ("u", "Float64", "input", "continuous", 1, "0.0", {}),
    ("y", "Float64", "output", "continuous", 2, None, {}),
    ("integral", "Float64", "output", "continuous", 3, None, {}),
    ("k", "Float64", "parameter", "fixed", 4, "2.0", {"min": "-5", "max": "5"}),
    ("stop_at", "Float64", "parameter", "fixed", 5, "1e300", {}),
    ("n_in", "Int32", "input", "discrete", 6, "1", {}),
    ("n", "Int32", "output", "discrete", 7, None, {}),
    ("b_in", "Boolean", "input", "discrete", 8, "false", {}),
    ("b", "Boolean", "output", "discrete", 9, None, {}),
    ("label", "String", "parameter", "fixed", 10, "three", {}),
    ("text", "String", "output", "discrete", 11, None, {}),
    ("event_at", "Float64", "parameter", "fixed", 12, "1e300", {}),
]
COUNTER3_DEPENDS = {"y": ["u"], "integral": [], "n": [], "b": ["b_in"], "text": []}


def counter3_model_description(extra_variables=""):
    """modelDescription.xml (FMI 3.0) of tests/fmus/c/fmi3.c; ``extra_variables``:
    more ModelVariables (to make an FMU with what we do not support)."""
    rows, vr_of = [], {}
    for name, kind, causality, variability, vr, start, extra in COUNTER3_VARIABLES:
        vr_of[name] = vr
        attrs = "".join(f' {k}="{_xml(v)}"' for k, v in extra.items())
        inner = ""
        if start is not None:
            if kind == "String":
                inner = f'<Start value="{_xml(start)}"/>'
            else:
                attrs += f' start="{_xml(start)}"'
        rows.append(f'<{kind} name="{name}" valueReference="{vr}" causality="{causality}" '
                    f'variability="{variability}"{attrs}>{inner}</{kind}>')
    outputs = "".join(
        f'<Output valueReference="{vr_of[o]}" dependencies="'
        f'{" ".join(str(vr_of[d]) for d in deps)}"/>' for o, deps in COUNTER3_DEPENDS.items())
    initial = "".join(f'<InitialUnknown valueReference="{vr_of[o]}"/>'
                      for o in COUNTER3_DEPENDS)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription '
            f'fmiVersion="3.0" modelName="Counter3" '
            f'instantiationToken="{{3e9e5000-0000-4000-8000-000000000003}}" '
            f'generationTool="a C toolchain">'
            f'<CoSimulation modelIdentifier="Counter3" '
            f'canHandleVariableCommunicationStepSize="true"/>'
            f'<ModelVariables>{"".join(rows)}{extra_variables}</ModelVariables>'
            f'<ModelStructure>{outputs}{initial}</ModelStructure>'
            f'</fmiModelDescription>')


def build_counter3(out, name="Counter3", extra_variables=""):
    """The FMI 3.0 FMU at out/<name>.fmu, compiled against FMPy's FMI 3.0 headers."""
    out = Path(out)
    lib = out / "Counter3.so"
    if not lib.is_file():
        compile_library(C_SOURCES / "fmi3.c", out, "Counter3")
    return pack(out / f"{name}.fmu", counter3_model_description(extra_variables), lib,
                "Counter3", platform=fmpy.platform_tuple)


class Counter3Model:
    """fmi3.c in Python."""

    def __init__(self, **values):
        self.p = dict(k=2.0, stop_at=1e300, label="three")
        self.p.update({k: v for k, v in values.items() if k in self.p})
        self.u, self.n_in, self.b_in = (values.get("u", 0.0), values.get("n_in", 1),
                                        values.get("b_in", False))
        self.integral, self.n = 0.0, 0

    def outputs(self):
        return {"y": self.p["k"] * self.u, "integral": self.integral, "n": self.n,
                "b": not self.b_in, "text": self.p["label"]}

    def step(self, h):
        self.integral += self.u * h
        self.n += self.n_in

    def set(self, name, value):
        setattr(self, name, value)


def simulate_chain(models, chain, n, algorithm, feedthrough, step=1e-3):
    """Rows of the models ({name: model}, in stepping order) connected by ``chain``
    ([(source, output, target, input)]), the master's exchange written out plainly:
    Gauss-Seidel sets each model's inputs from its sources' values when it steps,
    Jacobi steps all on the values of the step's start; after a step every input is
    set from the sources' new values and the row read after those sets (feedthrough
    resolved) or before them (feedthrough = false). Returns (times, rows)."""
    def set_inputs(name):
        for s, sv, t, tv in chain:
            if t == name:
                models[t].set(tv, models[s].outputs()[sv])

    def row():
        return {f"{name}.{o}": value for name, m in models.items()
                for o, value in m.outputs().items()}
    for name in models:
        set_inputs(name)
    rows = [row()]
    ticks = int(round(step * 1e9))
    t = [k * ticks / 1e9 for k in range(n + 1)]        # the master's t_k
    for k in range(n):
        h = t[k + 1] - t[k]
        if algorithm == "gauss-seidel":
            for name in models:
                set_inputs(name)
                models[name].step(h)
        else:
            for m in models.values():
                m.step(h)
        if feedthrough:
            for name in models:
                set_inputs(name)
            rows.append(row())
        else:
            rows.append(row())
            for name in models:
                set_inputs(name)
    return t, rows


def assert_rows(result, t, rows):
    """``result`` (a recorded run) has the times ``t`` and, column by column, the
    values of ``rows`` (dicts of the independent computation): floats to 1e-15
    relative, every other type exactly."""
    import numpy as np
    import pytest
    assert len(result) == len(rows)
    assert np.array_equal(result["time"], t)
    for name in rows[0]:
        expected = [r[name] for r in rows]
        got = result[name].tolist()
        if isinstance(expected[0], float):
            assert got == pytest.approx(expected, rel=1e-15, abs=1e-300), name
        else:
            assert got == expected, name
