"""FMI 3.0 co-simulation FMUs as components, through FMPy's FMI 3 support: a C FMU of
our own (tests/fmus/c/fmi3.c, built here against the FMI 3.0 headers FMPy ships) with
Float64, Int32, Boolean and String variables, chained between two FMI 2.0 FMUs
(tests/fmus/c/types.c) in one scenario, against an independent computation and
against FMPy's own run; its terminate request; its parameters checked; the SSP
round trip; and what we do not support (clocks, arrays, structural parameters)
refused by name (every other FMI 3.0 type: tests/test_fmi3_types.py)."""

import zipfile

import pytest
from fmpy import simulate_fmu
from lxml import etree

import needs
import typed_fmus
from orchestrator import ssp
from orchestrator.api import apply_overrides, run
from orchestrator.master import Master
from orchestrator.scenario import ScenarioError, check, load
from orchestrator.system import Component, Connection, Experiment, System

from independent import orchestrator_cli


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    needs.program("cc", "gcc")
    out = tmp_path_factory.mktemp("fmi3")
    return {"fmi2": typed_fmus.build_types(out), "fmi3": typed_fmus.build_counter3(out),
            "out": out}


A = {"x": 1.5, "count_in": 2, "flag_in": True, "label": "A"}
C = {"k": 3.0, "label": "C3"}
#: FMI 2.0 a -> FMI 3.0 c -> FMI 2.0 b, every type both ways
CHAIN = [("a", "y", "c", "u"), ("a", "count", "c", "n_in"), ("a", "flag", "c", "b_in"),
         ("c", "y", "b", "x"), ("c", "n", "b", "count_in"), ("c", "b", "b", "flag_in"),
         ("c", "text", "b", "text_in")]


def mixed(fmus, algorithm="gauss-seidel", c_values=C, stop_time=0.02, feedthrough=True):
    return System(
        "mixed", {"a": Component("a", fmus["fmi2"], dict(A)),
                  "c": Component("c", fmus["fmi3"], dict(c_values)),
                  "b": Component("b", fmus["fmi2"])},
        [Connection(*c) for c in CHAIN],
        Experiment(stop_time=stop_time, step=1e-3, algorithm=algorithm,
                   feedthrough=feedthrough), source="<test>")


def expected(n, algorithm, feedthrough=True, c_values=C):
    models = {"a": typed_fmus.TypesModel(**A), "c": typed_fmus.Counter3Model(**c_values),
              "b": typed_fmus.TypesModel()}
    return typed_fmus.simulate_chain(models, CHAIN, n, algorithm, feedthrough)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("feedthrough", [True, False])
def test_an_fmi3_fmu_chained_with_fmi2_ones(fmus, algorithm, feedthrough):
    system = mixed(fmus, algorithm, feedthrough=feedthrough)
    check(system)
    master = Master(system)
    r = master.run()
    assert r.error is None and r.order == ("a", "c", "b")
    assert master.loop_used == "python"          # Boolean and String ports
    kinds = {n: r.rows.dtype[n].kind for n in ("c.y", "c.n", "c.b", "c.text")}
    assert kinds == {"c.y": "f", "c.n": "i", "c.b": "b", "c.text": "O"}
    t, rows = expected(20, algorithm, feedthrough)
    typed_fmus.assert_rows(r.rows, t, rows)
    assert r.rows["b.text"][-1] == "Set me!|C3"


def test_the_fmi3_fmu_alone_agrees_with_fmpy(fmus):
    start = {"u": 0.75, "k": -4.0, "n_in": 3, "b_in": True}
    theirs = simulate_fmu(str(fmus["fmi3"]), stop_time=0.02, output_interval=1e-3,
                          start_values=start)
    ours = run(System("alone", {"c": Component("c", fmus["fmi3"], start)}, [],
                      Experiment(stop_time=0.02, step=1e-3), source="<test>")).rows
    assert len(ours) == len(theirs) == 21
    for name in ("y", "integral", "n", "b"):
        assert ours[f"c.{name}"].tolist() == pytest.approx(theirs[name].tolist(),
                                                           rel=1e-12), name
    assert ours["c.n"].tolist() == theirs["n"].tolist()


def test_an_fmi3_terminate_request_keeps_the_row(fmus):
    for algorithm in ("gauss-seidel", "jacobi"):
        r = run(mixed(fmus, algorithm, {**C, "stop_at": 0.007}, stop_time=0.05))
        assert r.error is None
        assert r.terminated.startswith("c asked to terminate at t=0.007 s: stop_at reached")
        t, rows = expected(7, algorithm, c_values={**C, "stop_at": 0.007})
        typed_fmus.assert_rows(r.rows, t, rows)


def test_fmi3_values_are_checked(fmus, tmp_path):
    base = mixed(fmus)
    with pytest.raises(ScenarioError, match=r"k = 6.0 is above its maximum 5.0"):
        apply_overrides(base, values={"c.k": 6.0})
    with pytest.raises(ScenarioError, match="n_in is Int32, not a number"):
        apply_overrides(base, values={"c.n_in": 1.5})
    wrong = mixed(fmus)
    wrong.connections[:] = [Connection("c", "text", "b", "x")]
    with pytest.raises(ScenarioError, match="c.text is String but b.x is Real"):
        check(wrong)
    scenario = tmp_path / "mixed.toml"
    scenario.write_text(f'''
connections = ["a.y -> c.u", "c.y -> b.x", "c.n -> b.count_in"]
[experiment]
stop_time = 0.005
step = 0.001
[components.a]
fmu = "{fmus["fmi2"]}"
[components.c]
fmu = "{fmus["fmi3"]}"
parameters = {{ k = -1.0, label = "from TOML" }}
[components.b]
fmu = "{fmus["fmi2"]}"
''')
    out = tmp_path / "mixed.csv"
    p = orchestrator_cli("run", str(scenario), "--output-file", str(out))
    assert p.returncode == 0, p.stderr
    assert '"from TOML"' in out.read_text().splitlines()[1]


def test_the_ssp_round_trip_with_an_fmi3_component(fmus, tmp_path):
    system = mixed(fmus)
    path = ssp.export(system, tmp_path / "mixed.ssp")
    with zipfile.ZipFile(path) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    ssp.validate(root)
    c = root.find(".//ssd:Component[@name='c']", ssp.NS)
    assert c.find("ssd:Connectors/ssd:Connector[@name='n']/ssc:Integer", ssp.NS) is not None
    assert c.find(".//ssv:Parameter[@name='k']/ssv:Real", ssp.NS).get("value") == "3.0"
    with ssp.load(path) as back:
        a, b = run(system).rows, run(back).rows
        assert a.dtype == b.dtype
        for name in a.dtype.names:
            assert a[name].tolist() == b[name].tolist(), name


@pytest.mark.parametrize("extra, words", [
    ('<Clock name="tick" valueReference="20" causality="input" '
     'intervalVariability="constant" intervalDecimal="0.1"/>', "clocks (tick)"),
    ('<Float64 name="v" valueReference="21" causality="parameter" variability="fixed" '
     'start="0 0 0"><Dimension start="3"/></Float64>', "arrays (v)"),
    ('<UInt64 name="w" valueReference="23" causality="structuralParameter" '
     'variability="fixed" start="3"/>', "structural parameters (w)"),
])
def test_what_we_do_not_support_of_fmi3_is_refused_by_name(fmus, tmp_path, extra, words):
    fmu = typed_fmus.build_counter3(fmus["out"], name=f"Bad{abs(hash(extra))}",
                                    extra_variables=extra)
    scenario = tmp_path / "bad.toml"
    scenario.write_text(f'[experiment]\nstop_time = 0.01\nstep = 0.001\n'
                        f'[components.c]\nfmu = "{fmu}"\n')
    with pytest.raises(ScenarioError) as info:
        load(scenario)
    text = str(info.value)
    assert "is an FMI 3.0 FMU with what this master does not support" in text, text
    assert words in text, text


def test_an_fmu_asking_for_event_handling_stops_the_run_saying_so(fmus):
    """Instantiated without event mode, an FMU that still sets eventHandlingNeeded
    cannot be served: the run stops there with the rows so far and says why."""
    r = run(mixed(fmus, c_values={**C, "event_at": 0.004}))
    assert r.terminated is None and len(r.rows) == 4
    assert str(r.error).startswith("c: fmi3DoStep at t=0.003 s returned error: the FMU "
                                   "asked for event handling (eventHandlingNeeded), but "
                                   "this master does not use FMI 3.0's event mode")
