"""FMI 2.0 model-exchange C FMUs of our own (tests/fmus/c/me.c), compiled in the test
run with the system compiler against FMPy's FMI headers, as tests/typed_fmus.py does
for the co-simulation ones; their modelDescription.xml is written here.

- ``BouncingBall``: a state event (event indicator h) at every bounce;
- ``VanDerPol``: two states, no events;
- ``Decay``: x' = -k x + u, model exchange and co-simulation in one FMU;
- ``Staircase``: time events (nextEventTime) every ``period``, x' = y, a step
  event (completedIntegratorStep) once x >= reset_at, and a request to terminate
  once n reaches stop_n.
"""

from pathlib import Path

from typed_fmus import C_SOURCES, compile_library, pack

#: model -> [(name, type, causality, variability, value reference, start, derivative
#: of (the state's name) or None)]
VARIABLES = {
    "BouncingBall": [
        ("h", "Real", "output", "continuous", 0, "1.0", None),
        ("v", "Real", "output", "continuous", 1, "0.0", None),
        ("der(h)", "Real", "local", "continuous", 2, None, "h"),
        ("der(v)", "Real", "local", "continuous", 3, None, "v"),
        ("g", "Real", "parameter", "fixed", 4, "9.81", None),
        ("e", "Real", "parameter", "tunable", 5, "0.7", None),
        ("v_min", "Real", "parameter", "fixed", 6, "0.0", None),
        ("last_bounce", "Real", "output", "discrete", 7, None, None),
        ("bounces", "Integer", "output", "discrete", 0, None, None)],
    "VanDerPol": [
        ("x0", "Real", "output", "continuous", 0, "2.0", None),
        ("x1", "Real", "output", "continuous", 1, "0.0", None),
        ("der(x0)", "Real", "local", "continuous", 2, None, "x0"),
        ("der(x1)", "Real", "local", "continuous", 3, None, "x1"),
        ("mu", "Real", "parameter", "fixed", 4, "1.0", None)],
    "Decay": [
        ("x", "Real", "output", "continuous", 0, "1.0", None),
        ("der(x)", "Real", "local", "continuous", 1, None, "x"),
        ("u", "Real", "input", "continuous", 2, "0.0", None),
        ("k", "Real", "parameter", "fixed", 3, "2.0", None)],
    "Staircase": [
        ("x", "Real", "output", "continuous", 0, "0.0", None),
        ("der(x)", "Real", "local", "continuous", 1, None, "x"),
        ("y", "Real", "output", "discrete", 2, None, None),
        ("period", "Real", "parameter", "fixed", 3, "0.25", None),
        ("height", "Real", "parameter", "fixed", 4, "1.0", None),
        ("reset_at", "Real", "parameter", "fixed", 5, "1e300", None),
        ("n", "Integer", "output", "discrete", 0, None, None),
        ("resets", "Integer", "output", "discrete", 1, None, None),
        ("stop_n", "Integer", "parameter", "fixed", 2, "1073741824", None)],
}
EVENT_INDICATORS = {"BouncingBall": 1, "VanDerPol": 0, "Decay": 0, "Staircase": 0}
COMPLETED_STEP = {"Staircase"}        # completedIntegratorStepNotNeeded false
BOTH_KINDS = {"Decay"}                # co-simulation too


def model_description(model):
    rows, index = [], {}
    for i, (name, kind, causality, variability, vr, start, of) in enumerate(
            VARIABLES[model], start=1):
        index[name] = i
        attrs = f' start="{start}"' if start is not None else ""
        if of is not None:
            attrs += f' derivative="{index[of]}"'
        initial = ""
        if causality in ("output", "local"):
            initial = ' initial="exact"' if start is not None else ' initial="calculated"'
        rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" '
                    f'causality="{causality}" variability="{variability}"{initial}>'
                    f'<{kind}{attrs}/></ScalarVariable>')
    variables = VARIABLES[model]
    # every output is a state or a discrete variable: none depends on an input
    outputs = "".join(f'<Unknown index="{index[v[0]]}" dependencies=""/>'
                      for v in variables if v[2] == "output")
    derivatives = "".join(f'<Unknown index="{index[v[0]]}"/>' for v in variables
                          if v[6] is not None)
    initial = "".join(f'<Unknown index="{index[v[0]]}"/>' for v in variables
                      if (v[2] == "output" and v[5] is None) or v[6] is not None)
    not_needed = str(model not in COMPLETED_STEP).lower()
    cs = (f'<CoSimulation modelIdentifier="{model}" '
          f'canHandleVariableCommunicationStepSize="true"/>' if model in BOTH_KINDS else "")
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" '
            f'modelName="{model}" guid="{{0e000000-0000-4000-8000-00000000000{len(model) % 10}}}" '
            f'generationTool="a C toolchain" numberOfEventIndicators="{EVENT_INDICATORS[model]}">'
            f'<ModelExchange modelIdentifier="{model}" '
            f'completedIntegratorStepNotNeeded="{not_needed}"/>{cs}'
            f'<ModelVariables>{"".join(rows)}</ModelVariables>'
            f'<ModelStructure><Outputs>{outputs}</Outputs>'
            f'<Derivatives>{derivatives}</Derivatives>'
            f'<InitialUnknowns>{initial}</InitialUnknowns></ModelStructure>'
            f'</fmiModelDescription>')


def build_me_fmus(out):
    """{model: FMU} of every model of me.c (one -DMODEL_ each), built in ``out``."""
    paths = {}
    for model in VARIABLES:
        lib = compile_library(C_SOURCES / "me.c", out, model,
                              defines=[f"MODEL_{model.upper()}"])
        paths[model] = pack(Path(out) / f"{model}.fmu", model_description(model), lib,
                            model)
    return paths


# -- FMI 3.0: the bouncing ball of tests/fmus/c/me3.c ------------------------------------

#: (name, type, causality, variability, value reference, start, derivative of)
BALL3_VARIABLES = [
    ("time", "Float64", "independent", "continuous", 0, None, None),
    ("h", "Float64", "output", "continuous", 1, "1.0", None),
    ("der(h)", "Float64", "local", "continuous", 2, None, 1),
    ("v", "Float64", "output", "continuous", 3, "0.0", None),
    ("der(v)", "Float64", "local", "continuous", 4, None, 3),
    ("g", "Float64", "parameter", "fixed", 5, "9.81", None),
    ("e", "Float64", "parameter", "tunable", 6, "0.7", None),
    ("v_min", "Float64", "parameter", "fixed", 7, "0.0", None),
    ("last_bounce", "Float64", "output", "discrete", 8, None, None),
    ("bounces", "Int32", "output", "discrete", 9, None, None),
]


def ball3_model_description():
    rows = []
    for name, kind, causality, variability, vr, start, of in BALL3_VARIABLES:
        attrs = f' start="{start}"' if start is not None else ""
        if of is not None:
            attrs += f' derivative="{of}"'
        if causality in ("output", "local"):
            attrs += ' initial="exact"' if start is not None else ' initial="calculated"'
        rows.append(f'<{kind} name="{name}" valueReference="{vr}" causality="{causality}" '
                    f'variability="{variability}"{attrs}/>')
    outputs = [v for v in BALL3_VARIABLES if v[2] == "output"]
    structure = "".join(f'<Output valueReference="{v[4]}" dependencies=""/>'
                        for v in outputs)
    structure += '<ContinuousStateDerivative valueReference="2"/>' \
                 '<ContinuousStateDerivative valueReference="4"/>'
    structure += "".join(f'<InitialUnknown valueReference="{v[4]}"/>'
                         for v in BALL3_VARIABLES if v[6] is not None
                         or (v[2] == "output" and v[5] is None))
    structure += '<EventIndicator valueReference="1"/>'
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription '
            f'fmiVersion="3.0" modelName="BouncingBall3" '
            f'instantiationToken="{{3e9e5000-0000-4000-8000-0000000000b3}}" '
            f'generationTool="a C toolchain">'
            f'<ModelExchange modelIdentifier="BouncingBall3" '
            f'needsCompletedIntegratorStep="false"/>'
            f'<ModelVariables>{"".join(rows)}</ModelVariables>'
            f'<ModelStructure>{structure}</ModelStructure>'
            f'</fmiModelDescription>')


def build_ball3(out):
    """The FMI 3.0 ME ball at out/BouncingBall3.fmu."""
    import fmpy
    lib = compile_library(C_SOURCES / "me3.c", out, "BouncingBall3")
    return pack(Path(out) / "BouncingBall3.fmu", ball3_model_description(), lib,
                "BouncingBall3", platform=fmpy.platform_tuple)
