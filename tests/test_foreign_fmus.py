"""FMUs that are not ours: small C FMUs compiled here with the system compiler and
FMPy's FMI 2.0 headers, with Integer and Boolean ports, direct feedthrough and a
request to terminate; each result against an independent computation."""

from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from fmpy.validation import validate_fmu
from orchestrator.api import run
from orchestrator.system import Component, Connection, Experiment, System

from independent import orchestrator_cli
from typed_fmus import C_SOURCES, compile_library, pack

SOURCE = C_SOURCES / "foreign.c"

VARIABLES = {
    "Gain": [("u", "Real", "input", 0, "0"), ("y", "Real", "output", 1, None),
             ("k", "Real", "parameter", 2, "2.0"), ("offset", "Real", "parameter", 3, "0.0")],
    "Counter": [("inc", "Integer", "input", 0, "1"), ("n", "Integer", "output", 1, None),
                ("enable", "Boolean", "input", 0, "true"),
                ("odd", "Boolean", "output", 1, None)],
    "Stopper": [("t", "Real", "output", 0, None), ("stop_at", "Real", "parameter", 1, "0.5")],
}
#: same-instant dependencies, as the C code computes them
DEPENDS = {"Gain": {"y": ["u"]}, "Counter": {"n": [], "odd": []}, "Stopper": {"t": []}}


def model_description(model):
    rows, index = [], {}
    for i, (name, kind, causality, vr, start) in enumerate(VARIABLES[model], start=1):
        index[name] = i
        variability = "continuous" if kind == "Real" and causality != "parameter" else (
            "fixed" if causality == "parameter" else "discrete")
        initial = ' initial="calculated"' if causality == "output" else ""
        start_attr = f' start="{start}"' if start is not None else ""
        rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" '
                    f'causality="{causality}" variability="{variability}"{initial}>'
                    f'<{kind}{start_attr}/></ScalarVariable>')
    outputs = [(index[o], " ".join(str(index[d]) for d in deps))
               for o, deps in DEPENDS[model].items()]
    unknowns = "".join(f'<Unknown index="{i}" dependencies="{d}"/>' for i, d in outputs)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" '
            f'modelName="{model}" guid="{{c0ffee00-0000-4000-8000-00000000000{len(model)}}}" '
            f'generationTool="a C toolchain">'
            f'<CoSimulation modelIdentifier="{model}" canHandleVariableCommunicationStepSize="true"/>'
            f'<ModelVariables>{"".join(rows)}</ModelVariables>'
            f'<ModelStructure><Outputs>{unknowns}</Outputs>'
            f'<InitialUnknowns>{unknowns}</InitialUnknowns></ModelStructure>'
            f'</fmiModelDescription>')


def build_c_fmus(out):
    """{model: FMU} of every model of foreign.c (one -DMODEL_ each), built in ``out``
    and validated."""
    paths = {}
    for model in VARIABLES:
        lib = compile_library(SOURCE, out, model, defines=[f"MODEL_{model.upper()}"])
        fmu = pack(Path(out) / f"{model}.fmu", model_description(model), lib, model)
        assert validate_fmu(str(fmu)) == [], model
        paths[model] = fmu
    return paths


@pytest.fixture(scope="module")
def c_fmus(tmp_path_factory):
    return build_c_fmus(tmp_path_factory.mktemp("c_fmus"))


def test_direct_feedthrough_in_a_gauss_seidel_chain_is_read_in_the_same_step(
        c_fmus, fmu_paths):
    """reference -> gain1 -> gain2: y2 = 3 (2 phi_ref + 1) at every row, the same
    instant, under both algorithms (the exchange resolves feedthrough), and the
    order puts the gains after their sources."""
    for algorithm in ("gauss-seidel", "jacobi"):
        system = System(
            name="chain", source="<test>",
            components={"gain2": Component("gain2", c_fmus["Gain"], {"k": 3.0}),
                        "gain1": Component("gain1", c_fmus["Gain"], {"offset": 1.0}),
                        "ref": Component("ref", fmu_paths["AttitudeReference"])},
            connections=[Connection("ref", "phi_ref", "gain1", "u"),
                         Connection("gain1", "y", "gain2", "u")],
            experiment=Experiment(stop_time=0.05, step=1e-3, algorithm=algorithm))
        r = run(system)
        assert r.error is None and r.order == ("ref", "gain1", "gain2")
        t = r.rows["time"]
        phi_ref = 0.1 * np.cos(t)                     # the reference's defaults
        assert r.rows["gain1.y"] == pytest.approx(2 * phi_ref + 1, abs=1e-15)
        assert r.rows["gain2.y"] == pytest.approx(3 * (2 * phi_ref + 1), abs=1e-14)


def test_integer_and_boolean_ports(c_fmus):
    """a counts 1 per step; b adds a.n on the steps where a.odd (Jacobi: the values
    of the step's start), computed here independently."""
    system = System(
        name="counters", source="<test>",
        components={"a": Component("a", c_fmus["Counter"]),
                    "b": Component("b", c_fmus["Counter"])},
        connections=[Connection("a", "n", "b", "inc"), Connection("a", "odd", "b", "enable")],
        experiment=Experiment(stop_time=0.02, step=1e-3, algorithm="jacobi"))
    r = run(system)
    assert r.error is None
    a_n, b_n = [0], [0]
    for k in range(20):
        b_n.append(b_n[-1] + (a_n[-1] if a_n[-1] % 2 else 0))
        a_n.append(a_n[-1] + 1)
    assert list(r.rows["a.n"]) == a_n and list(r.rows["b.n"]) == b_n
    assert list(r.rows["b.odd"]) == [float(n % 2) for n in b_n]


def test_an_fmu_that_asks_to_terminate_stops_the_run_cleanly(c_fmus, tmp_path):
    scenario = tmp_path / "stop.toml"
    scenario.write_text(f'''
[experiment]
stop_time = 1.0
step = 0.001
[components.stopper]
fmu = "{c_fmus["Stopper"]}"
parameters = {{ stop_at = 0.0105 }}
''')
    r = run(scenario)
    assert r.error is None
    assert r.terminated.startswith("stopper asked to terminate at t=0.01 s")
    assert "stop_at=0.0105 reached" in r.terminated
    assert len(r.rows) == 11 and r.rows["time"][-1] == 0.01
    assert np.all(r.rows["stopper.t"] == r.rows["time"])     # its own clock agrees
    out = tmp_path / "stop.csv"
    p = orchestrator_cli("run", str(scenario), "--output-file", str(out))
    assert p.returncode == 0, p.stderr
    assert "note: stopper asked to terminate at t=0.01 s" in p.stdout
    assert len(read_csv(str(out))) == 11
