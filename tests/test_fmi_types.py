"""Every FMI 2.0 type end to end, with a C FMU of our own (tests/fmus/c/types.c): Real,
Integer, Enumeration, Boolean and String as parameters, start values, connections and
recorded columns, in Gauss-Seidel and Jacobi, with and without feedthrough, each run
against an independent computation (tests/typed_fmus.TypesModel); the CSV they are
written to; start values checked against min/max and an Enumeration's items; a
terminate request keeping the row of the step it completed; libcosim agreeing with
our feedthrough = false record in every column."""

import zipfile

import pytest
from lxml import etree

import needs
import typed_fmus
from orchestrator import ssp
from orchestrator.api import apply_overrides, run
from orchestrator.master import Master
from orchestrator.recording import read_csv
from orchestrator.scenario import ScenarioError, check, load
from orchestrator.system import Component, Connection, Experiment, System

from independent import orchestrator_cli

OUTPUTS = ("y", "integral", "count", "mode", "flag", "text")


@pytest.fixture(scope="module")
def types_fmu(tmp_path_factory):
    needs.program("cc", "gcc")
    return typed_fmus.build_types(tmp_path_factory.mktemp("types"))


@pytest.fixture(scope="module")
def no_enum_fmu(tmp_path_factory):
    """The Types FMU without its Enumeration variables (libcosim 0.0.6 aborts on an
    SSP with an Enumeration connector: "Don't know how to handle Enumeration type")."""
    needs.program("cc", "gcc")
    return typed_fmus.build_types(tmp_path_factory.mktemp("noenum"), name="NoEnum",
                                  enumerations=False)


A_VALUES = {"label": "A", "gain": 3.0, "offset": 0.5, "initial_mode": "Fast", "x": 1.5,
            "count_in": 2, "flag_in": True, "mode_in": "Slow", "text_in": "in \"q\", x"}
B_VALUES = {"label": "B", "limit": 7}
C_VALUES = {"label": "C", "initial_mode": 2, "gain": -1.0}
#: (source, output, target, input): every type, Enumeration into Integer (a.mode ->
#: c.count_in), and a feedthrough chain a.y -> b.x, b.y -> c.x
CHAIN = [("a", "y", "b", "x"), ("a", "count", "b", "count_in"), ("a", "flag", "b", "flag_in"),
         ("a", "mode", "b", "mode_in"), ("a", "text", "b", "text_in"),
         ("a", "mode", "c", "count_in"), ("b", "y", "c", "x")]


def types_system(fmu, algorithm="gauss-seidel", feedthrough=True, stop_time=0.02,
                 values=(A_VALUES, B_VALUES, C_VALUES), chain=CHAIN):
    names = "abc"[:len(values)]
    return System(
        "types", {n: Component(n, fmu, dict(v)) for n, v in zip(names, values)},
        [Connection(*c) for c in chain],
        Experiment(stop_time=stop_time, step=1e-3, algorithm=algorithm,
                   feedthrough=feedthrough), source="<test>")


def reference(values, chain, n, algorithm, feedthrough, order="abc"):
    """The chain computed with TypesModel (typed_fmus.simulate_chain)."""
    modes = typed_fmus.MODES
    models = {}
    for name, v in zip(order, values):
        v = {k: modes.get(x, x) if k in ("initial_mode", "mode_in") else x
             for k, x in v.items()}
        models[name] = typed_fmus.TypesModel(**v)
    return typed_fmus.simulate_chain(models, chain, n, algorithm, feedthrough)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("feedthrough", [True, False])
def test_every_type_end_to_end_against_an_independent_computation(
        types_fmu, algorithm, feedthrough):
    system = types_system(types_fmu, algorithm, feedthrough)
    check(system)
    master = Master(system)
    r = master.run()
    assert r.error is None and r.terminated is None
    assert master.loop_used == "python"        # String (and Boolean) ports
    kinds = {name: r.rows.dtype[name].kind for name in r.rows.dtype.names}
    assert kinds["a.y"] == "f" and kinds["a.count"] == "i" and kinds["a.mode"] == "i"
    assert kinds["a.flag"] == "b" and kinds["a.text"] == "O"
    t, rows = reference((A_VALUES, B_VALUES, C_VALUES), CHAIN, 20, algorithm,
                        feedthrough)
    typed_fmus.assert_rows(r.rows, t, rows)
    # the values reached the FMUs: the String parameter with its quotes and comma,
    # the Enumeration's start value by item name, the limit on b's count
    assert r.rows["a.text"][0] == 'A|in "q", x' and r.rows["b.text"][-1] == 'B|A|in "q", x'
    assert r.rows["a.mode"][0] == 3 and max(r.rows["b.count"]) == 7


def test_a_type_mismatch_is_refused_and_enumeration_feeds_integer(types_fmu, tmp_path):
    ok = types_system(types_fmu, chain=[("a", "mode", "b", "count_in")])
    check(ok)                            # Enumeration -> Integer: the standard's mapping
    for chain, words in [
            ([("a", "count", "b", "mode_in")], "an Integer need not be one of"),
            ([("a", "y", "b", "count_in")], "a.y is Real but b.count_in is Integer"),
            ([("a", "text", "b", "x")], "a.text is String but b.x is Real"),
            ([("a", "flag", "b", "count_in")], "is Boolean but b.count_in is Integer")]:
        with pytest.raises(ScenarioError, match=words):
            check(types_system(types_fmu, chain=chain))
    transformed = types_system(types_fmu, chain=[])
    transformed.connections.append(Connection("a", "count", "b", "count_in", 2.0, 0.0, True))
    with pytest.raises(ScenarioError, match="a factor/offset needs Real variables"):
        check(transformed)


def test_start_values_are_checked_against_min_max_and_items(types_fmu, tmp_path):
    base = types_system(types_fmu, chain=[])
    for values, words in [
            ({"gain": 20.0}, r"gain = 20.0 is above its maximum 10.0 \(min -10.0, max 10.0\)"),
            ({"gain": -10.5}, r"gain = -10.5 is below its minimum -10.0"),
            ({"limit": -1}, r"limit = -1 is below its minimum 0 \(min 0, max 1000\)"),
            ({"initial_mode": "Medium"},
             r"initial_mode = 'Medium' is not an item of its Enumeration "
             r"\(Off = 1, Slow = 2, Fast = 3\)"),
            ({"initial_mode": 4}, r"initial_mode = 4 is not the value of an item"),
            ({"mode_in": 0}, r"mode_in = 0 is not the value of an item"),
            ({"initial_mode": 2.0}, r"initial_mode is Enumeration, not a number"),
            ({"label": 3}, r"label is String, not a number"),
            ({"stop_completes": 1}, r"stop_completes is Boolean, not a number")]:
        with pytest.raises(ScenarioError, match=words):
            apply_overrides(base, values={f"a.{k}": v for k, v in values.items()})
    # the limits themselves are allowed, and an item by name or by value
    apply_overrides(base, values={"a.gain": 10.0, "b.gain": -10, "a.limit": 0,
                                  "a.initial_mode": "Off", "b.initial_mode": 3})
    scenario = tmp_path / "bad.toml"
    scenario.write_text(f'''
[experiment]
stop_time = 0.01
step = 0.001
[components.a]
fmu = "{types_fmu}"
parameters = {{ gain = 11.0 }}
''')
    with pytest.raises(ScenarioError, match=r"\[components.a.parameters\] gain = 11.0 is "
                                            "above its maximum 10.0"):
        load(scenario)
    p = orchestrator_cli("run", str(scenario), "--output-file", str(tmp_path / "o.csv"))
    assert p.returncode == 1 and "above its maximum 10.0" in p.stderr
    scenario.write_text(scenario.read_text().replace("gain = 11.0", "gain = 1.0"))
    p = orchestrator_cli("run", str(scenario),
                         "--set", "a.initial_mode=Medium", "--output-file",
                         str(tmp_path / "o.csv"))
    assert p.returncode == 1 and "'Medium' is not an item" in p.stderr


def test_the_csv_keeps_each_type_and_reads_back(types_fmu, tmp_path):
    """Integers and Enumerations as integers, Booleans as 1 and 0, Strings quoted
    (RFC 4180); our read_csv gives each column its type back, and FMPy's read_csv
    (0.3.32 reads every field as a number) reads a result without String columns."""
    from fmpy.util import read_csv as fmpy_read_csv
    scenario = tmp_path / "types.toml"
    scenario.write_text(f'''
connections = ["a.text -> b.text_in", "a.count -> b.count_in", "a.flag -> b.flag_in",
               "a.mode -> b.mode_in"]
[experiment]
stop_time = 0.005
step = 0.001
[components.a]
fmu = "{types_fmu}"
parameters = {{ label = 'say "hi", all', initial_mode = "Slow", x = 0.1 }}
[components.b]
fmu = "{types_fmu}"
''')
    out = tmp_path / "types.csv"
    p = orchestrator_cli("run", str(scenario), "--output-file", str(out))
    assert p.returncode == 0, p.stderr
    lines = out.read_text().splitlines()
    header = [h.strip('"') for h in lines[0].split(",")]
    assert header[:7] == ["time", "a.y", "a.integral", "a.count", "a.mode", "a.flag",
                          "a.text"]
    assert lines[2].startswith('0.001,0.2,0.0001,1,3,1,"say ""hi"", all|",')
    ours = run(load(scenario), stop_time=0.005).rows
    back = read_csv(out)
    assert back.dtype.names == ours.dtype.names
    for name in ours.dtype.names:
        assert back[name].tolist() == ours[name].tolist(), name
        assert back[name].dtype == ours[name].dtype, name
    import json
    columns = json.loads(out.with_suffix(".json").read_text())["columns"]
    assert columns["a.count"] == "Integer" and columns["a.flag"] == "Boolean"
    assert columns["a.text"] == "String" and columns["a.y"] == "Real"
    # without the String columns, FMPy's reader reads the same numbers
    numbers = tmp_path / "numbers.toml"
    numbers.write_text(scenario.read_text() + '[recording]\nvariables = ["a.y", "a.count", '
                       '"a.mode", "a.flag", "b.count"]\n')
    out2 = tmp_path / "numbers.csv"
    p = orchestrator_cli("run", str(numbers),
                         "--output-file", str(out2))
    assert p.returncode == 0, p.stderr
    theirs = fmpy_read_csv(str(out2))
    for name in ("a.y", "a.count", "a.mode", "a.flag", "b.count"):
        assert theirs[name].tolist() == [float(v) for v in ours[name].tolist()], name


# -- terminate requests -----------------------------------------------------------------

@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("feedthrough", [True, False])
def test_a_terminate_request_keeps_the_completed_row(types_fmu, algorithm, feedthrough):
    """a completes the step to t = 9 ms and asks to terminate (fmi2Discard,
    fmi2Terminated, fmi2LastSuccessfulTime = 9 ms): the row of 9 ms is kept, with
    every component's values of that point (b steps after a in Gauss-Seidel), and
    the message names 9 ms. Both loops alike."""
    values = ({**A_VALUES, "stop_at": 0.009}, B_VALUES, C_VALUES)
    system = types_system(types_fmu, algorithm, feedthrough, stop_time=0.05,
                          values=values)
    results = []
    for compiled_loop in (False, True):
        results.append(Master(system, compiled_loop=compiled_loop).run())
    for r in results:
        assert r.error is None
        assert r.terminated.startswith("a asked to terminate at t=0.009 s: stop_at=0.009 "
                                       "reached")
        t, rows = reference(values, CHAIN, 9, algorithm, feedthrough)
        typed_fmus.assert_rows(r.rows, t, rows)


def test_a_terminate_request_without_the_step_keeps_the_rows_before(types_fmu):
    """The step that would reach stop_at is not taken (stop_completes = false): the
    FMU reached 8 ms, the run ends there, the message says so."""
    values = ({**A_VALUES, "stop_at": 0.009, "stop_completes": False}, B_VALUES)
    for algorithm in ("gauss-seidel", "jacobi"):
        system = types_system(types_fmu, algorithm, stop_time=0.05, values=values,
                              chain=CHAIN[:5])
        r = run(system)
        assert r.error is None and r.terminated.startswith("a asked to terminate at "
                                                           "t=0.008 s")
        t, rows = reference(values, CHAIN[:5], 8, algorithm, True, order="ab")
        typed_fmus.assert_rows(r.rows, t, rows)


def test_the_terminated_run_agrees_with_fmpy(types_fmu):
    """One FMU alone: FMPy keeps the row of the time the FMU reached; so do we."""
    from fmpy import simulate_fmu
    start = {"stop_at": 0.007, "x": 0.25, "gain": 4.0, "label": "z"}
    theirs = simulate_fmu(str(types_fmu), stop_time=0.05, output_interval=1e-3,
                          start_values=start)
    system = System("one", {"t": Component("t", types_fmu, start)}, [],
                    Experiment(stop_time=0.05, step=1e-3), source="<test>")
    ours = run(system)
    assert ours.terminated.startswith("t asked to terminate at t=0.007 s")
    assert len(ours.rows) == len(theirs) == 8 and theirs["time"][-1] == 0.007
    for name in ("time", "y", "integral", "count", "mode", "flag"):
        column = "time" if name == "time" else f"t.{name}"
        assert ours.rows[column].tolist() == theirs[name].tolist(), name


def test_the_command_line_names_the_time_reached(types_fmu, tmp_path):
    scenario = tmp_path / "stop.toml"
    scenario.write_text(f'''
[experiment]
stop_time = 1.0
step = 0.001
[components.t]
fmu = "{types_fmu}"
parameters = {{ stop_at = 0.009 }}
''')
    out = tmp_path / "stop.csv"
    p = orchestrator_cli("run", str(scenario), "--output-file", str(out))
    assert p.returncode == 0, p.stderr
    assert "note: t asked to terminate at t=0.009 s" in p.stdout
    rows = read_csv(out)
    assert len(rows) == 10 and rows["time"][-1] == 0.009 and rows["t.count"][-1] == 9


# -- SSP: every type out and back --------------------------------------------------------

def test_the_ssp_export_declares_every_type_and_runs_bit_identically(types_fmu, tmp_path):
    system = types_system(types_fmu)
    path = ssp.export(system, tmp_path / "types.ssp")
    with zipfile.ZipFile(path) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    ssp.validate(root)
    ns = ssp.NS
    items = {i.get("name"): i.get("value") for i in
             root.findall("ssd:Enumerations/ssc:Enumeration[@name='Mode']/ssc:Item", ns)}
    assert items == {"Off": "1", "Slow": "2", "Fast": "3"}
    a = root.find(".//ssd:Component[@name='a']", ns)
    assert a.find("ssd:Connectors/ssd:Connector[@name='mode']/ssc:Enumeration",
                  ns).get("name") == "Mode"
    assert a.find("ssd:Connectors/ssd:Connector[@name='text']/ssc:String", ns) is not None
    p = {e.get("name"): e[0] for e in a.findall(".//ssv:Parameter", ns)}
    assert etree.QName(p["initial_mode"]).localname == "Enumeration"
    assert p["initial_mode"].get("value") == "Fast" and p["initial_mode"].get("name") == "Mode"
    assert p["label"].get("value") == "A" and p["count_in"].get("value") == "2"
    c = root.find(".//ssd:Component[@name='c']", ns)
    assert c.find(".//ssv:Parameter[@name='initial_mode']/ssv:Enumeration",
                  ns).get("value") == "Slow"            # 2 written as its item's name
    # one parameter set, one name, for the whole system
    assert {s.get("name") for s in root.findall(".//ssv:ParameterSet", ns)} == \
        {ssp.PARAMETER_SET}
    with ssp.load(path) as back:
        assert back.components["a"].values == A_VALUES
        assert back.components["c"].values == {**C_VALUES, "initial_mode": "Slow"}
        for algorithm in ("gauss-seidel", "jacobi"):
            mine = run(system, algorithm=algorithm).rows
            theirs = run(back, algorithm=algorithm).rows
            assert mine.dtype == theirs.dtype
            for name in mine.dtype.names:
                assert mine[name].tolist() == theirs[name].tolist(), name


def test_a_one_component_scenario_exports_and_runs(types_fmu, tmp_path):
    system = types_system(types_fmu, values=(A_VALUES,), chain=[])
    path = ssp.export(system, tmp_path / "one.ssp")
    with zipfile.ZipFile(path) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    ssp.validate(root)
    assert root.find(".//ssd:Connections", ssp.NS) is None
    with ssp.load(path) as back:
        assert back.connections == [] and back.components["a"].values == A_VALUES
        a, b = run(system).rows, run(back).rows
        for name in a.dtype.names:
            assert a[name].tolist() == b[name].tolist(), name


# -- libcosim: every recorded column ---------------------------------------------------

def test_libcosim_agrees_with_our_feedthrough_false_record_in_every_column(
        no_enum_fmu, tmp_path):
    """a.integral -> b.x -> (b feeds its y through) and every other type a -> b, run by
    libcosim from our SSP: libcosim reads every output after the step, before any
    input is set; so does our Jacobi with feedthrough = false, now also for the
    outputs nobody reads (b.y, b.flag, b.text are feedthrough outputs of inputs set
    at each point). Every output of both components, every row, identical."""
    lc = needs.module("libcosimpy.CosimExecution")
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    values = ({"label": "A", "gain": 3.0, "x": 1.5, "count_in": 2, "flag_in": True},
              {"label": "B", "gain": -2.0, "offset": 0.25, "limit": 30})
    chain = [("a", "integral", "b", "x"), ("a", "count", "b", "count_in"),
             ("a", "flag", "b", "flag_in"), ("a", "text", "b", "text_in")]
    system = types_system(no_enum_fmu, "jacobi", False, stop_time=0.05, values=values,
                          chain=chain)
    path = ssp.export(system, tmp_path / "chain.ssp")
    ours = run(system).rows
    log_output_level(CosimLogLevel.ERROR)
    ex = lc.CosimExecution.from_ssp_file(str(path), step_size=1_000_000)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    index = {n: ex.slave_index_from_instance_name(n) for n in "ab"}
    refs = {n: {v.name.decode(): v.reference for v in ex.slave_variables(i)}
            for n, i in index.items()}
    readers = {"Real": observer.last_real_values, "Integer": observer.last_integer_values,
               "Boolean": observer.last_boolean_values,
               "String": observer.last_string_values}
    kinds = {v[0]: v[1] for v in typed_fmus.TYPES_VARIABLES}
    columns = [c for c in ours.dtype.names if c != "time"]
    assert len(columns) == 10
    theirs = []
    for _ in range(50):
        assert ex.step(1)
        row = []
        for column in columns:
            n, var = column.split(".")
            value = readers[kinds[var]](index[n], [refs[n][var]])[0]
            row.append(value.decode() if isinstance(value, bytes) else value)
        theirs.append(row)
    for j, column in enumerate(columns):
        assert [r[j] for r in theirs] == ours[column][1:].tolist(), column
    assert len(set(ours["b.y"].tolist())) > 10          # b.y moves, and agrees


def test_a_figure_of_typed_outputs_leaves_the_strings_out(types_fmu, tmp_path):
    scenario = tmp_path / "plot.toml"
    scenario.write_text(f'''
connections = ["a.text -> b.text_in", "a.mode -> b.mode_in", "a.flag -> b.flag_in"]
[experiment]
stop_time = 0.01
step = 0.001
[components.a]
fmu = "{types_fmu}"
[components.b]
fmu = "{types_fmu}"
''')
    p = orchestrator_cli("run", str(scenario),
                         "--output-file", str(tmp_path / "o.csv"), "--plot",
                         str(tmp_path / "o.png"))
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "o.png").stat().st_size > 10_000
