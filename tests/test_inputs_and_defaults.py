"""A scenario without [experiment] values the FMUs' default experiments supply, and
[inputs] tables driving unconnected inputs from a CSV in FMPy's input format, each
against FMPy's own run of the same FMU and table (``fmpy.simulate_fmu`` with
``input=``) or a plain computation."""


import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv as fmpy_read_csv

import needs
import typed_fmus
from orchestrator import ssp
from orchestrator.api import run
from orchestrator.master import Master
from orchestrator.scenario import ScenarioError, load

from independent import orchestrator_cli


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    needs.program("cc", "gcc")
    out = tmp_path_factory.mktemp("defaults")
    return {
        "plain": typed_fmus.build_types(out),
        "fixed": typed_fmus.build_types(out, name="Fixed", variable_step=False),
        "d20": typed_fmus.build_types(out, name="D20", default_experiment={
            "startTime": "0.0", "stopTime": "0.02", "stepSize": "0.002"}),
        "d20b": typed_fmus.build_types(out, name="D20b", default_experiment={
            "stopTime": "0.02", "stepSize": "0.002"}),
        "d30": typed_fmus.build_types(out, name="D30", default_experiment={
            "stopTime": "0.03", "stepSize": "0.001"}),
        "stop": typed_fmus.build_types(out, name="Stop", default_experiment={
            "stopTime": "0.04"}),
    }


def scenario(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# -- default experiments -------------------------------------------------------------

def test_one_fmu_supplies_its_own_default_experiment(fmus, tmp_path):
    path = scenario(tmp_path, f'[components.a]\nfmu = "{fmus["d20"]}"\n')
    system = load(path)
    assert (system.experiment.start_time, system.experiment.stop_time,
            system.experiment.step) == (0.0, 0.02, 0.002)
    r = run(system)
    assert r.error is None and len(r.rows) == 11 and r.rows["time"][-1] == 0.02
    # the scenario's own values win, the rest comes from the FMU
    system = load(scenario(tmp_path, f'[experiment]\nstep = 0.001\n'
                                     f'[components.a]\nfmu = "{fmus["d20"]}"\n'))
    assert (system.experiment.stop_time, system.experiment.step) == (0.02, 0.001)


def test_several_fmus_must_agree_and_are_named_when_they_do_not(fmus, tmp_path):
    agree = load(scenario(tmp_path, f'[components.a]\nfmu = "{fmus["d20"]}"\n'
                                    f'[components.b]\nfmu = "{fmus["d20b"]}"\n'
                                    f'[components.c]\nfmu = "{fmus["plain"]}"\n'))
    assert (agree.experiment.stop_time, agree.experiment.step) == (0.02, 0.002)
    with pytest.raises(ScenarioError) as info:
        load(scenario(tmp_path, f'[components.a]\nfmu = "{fmus["d20"]}"\n'
                                f'[components.b]\nfmu = "{fmus["d30"]}"\n'))
    text = str(info.value)
    assert "[experiment] needs 'stop_time': the FMUs' default experiments disagree on " \
           "stopTime (a (D20.fmu): 0.02, b (D30.fmu): 0.03)" in text
    # only a stop time declared: the step is still needed
    with pytest.raises(ScenarioError, match=r"needs 'step' \(no FMU declares a default "
                                            r"experiment with stepSize\)"):
        load(scenario(tmp_path, f'[components.a]\nfmu = "{fmus["stop"]}"\n'))
    with pytest.raises(ScenarioError, match=r"needs 'stop_time' \(no FMU declares"):
        load(scenario(tmp_path, f'[components.a]\nfmu = "{fmus["plain"]}"\n'))
    p = orchestrator_cli("run",
                         str(scenario(tmp_path, f'[components.a]\nfmu = "{fmus["d20"]}"\n'
                         f'[components.b]\nfmu = "{fmus["d30"]}"\n')),
                         "--output-file", str(tmp_path / "o.csv"))
    assert p.returncode == 1 and "disagree on stopTime" in p.stderr


# -- input tables ----------------------------------------------------------------------

#: x continuous (interpolated), count_in and mode_in discrete (held), flag_in Boolean;
#: an event at the start (two rows at t = 0) and one at 6 ms, on the 2 ms grid
TABLE = """time,x,count_in,mode_in,flag_in
0,0.5,4,1,0
0,1.0,1,2,1
0.006,2.0,2,3,0
0.006,-1.0,3,1,1
0.0135,0.25,5,2,0
"""


def test_an_input_table_drives_inputs_as_fmpy_simulate_does(fmus, tmp_path):
    """One FMU and a table, our master against fmpy.simulate_fmu with the same table
    (an FMU that cannot vary its step, so FMPy keeps to the 2 ms grid): FMPy sets the
    inputs at the start of every step and records after it, which is our exchange
    without feedthrough; every numeric output agrees (the integers and Booleans
    exactly; the Reals to 1e-12: FMPy's times are k * 0.002, 0.018000000000000002
    where ours, counted in nanoseconds, are 0.018)."""
    (tmp_path / "in.csv").write_text(TABLE)
    path = scenario(tmp_path, f'''
[experiment]
stop_time = 0.02
step = 0.002
feedthrough = false
[components.a]
fmu = "{fmus["fixed"]}"
parameters = {{ gain = 3.0, offset = 0.125 }}
[inputs]
a = "in.csv"
''')
    system = load(path)
    ours = run(system).rows
    theirs = simulate_fmu(str(fmus["fixed"]), stop_time=0.02, output_interval=0.002,
                          input=fmpy_read_csv(str(tmp_path / "in.csv")),
                          start_values={"gain": 3.0, "offset": 0.125})
    assert len(ours) == len(theirs) == 11
    for name in ("time", "y", "integral"):
        column = name if name == "time" else f"a.{name}"
        assert ours[column] == pytest.approx(theirs[name], rel=1e-12, abs=1e-15), name
    for name in ("count", "mode", "flag"):
        assert ours[f"a.{name}"].tolist() == theirs[name].tolist(), name
    # and what the inputs were: x interpolated and held as FMPy does, by hand
    with_feedthrough = run(system, feedthrough=True).rows
    t = with_feedthrough["time"]
    x = np.where(t < 0.006, np.interp(t, [0, 0.006], [1.0, 2.0]),
                 np.interp(t, [0.006, 0.0135], [-1.0, 0.25]))
    x[0] = 0.5                              # the row of the start: before its event
    x[t >= 0.0135] = 0.25
    assert np.allclose(with_feedthrough["a.y"], 3.0 * x + 0.125, rtol=0, atol=1e-15)


def test_input_tables_in_a_system_both_algorithms_and_ssp(fmus, tmp_path):
    """a's x from a table, b's x from a.y and its count_in from another table: the
    rows are a plain computation's; both loops alike; the SSP export carries the
    tables and re-imports to the same rows."""
    (tmp_path / "a.csv").write_text("time,x\n0,0\n0.01,1\n")
    (tmp_path / "b.csv").write_text("time,count_in\n0,1\n0.004,3\n0.004,5\n")
    for algorithm in ("gauss-seidel", "jacobi"):
        path = scenario(tmp_path, f'''
connections = ["a.y -> b.x"]
[experiment]
stop_time = 0.01
step = 0.001
algorithm = "{algorithm}"
[components.a]
fmu = "{fmus["plain"]}"
[components.b]
fmu = "{fmus["plain"]}"
parameters = {{ gain = 1.0 }}
[inputs]
a = "a.csv"
b = "b.csv"
[recording]
variables = ["a.y", "b.y", "b.count"]
''')
        system = load(path)
        results = [Master(system, compiled_loop=c) for c in (False, True)]
        rows = [m.run().rows for m in results]
        assert results[1].loop_used == "compiled"
        for name in rows[0].dtype.names:
            assert rows[0][name].tolist() == rows[1][name].tolist(), name
        r = rows[0]
        t = r["time"]
        assert np.allclose(r["a.y"], 2.0 * t * 100, rtol=0, atol=1e-13)   # x = 100 t
        assert np.array_equal(r["b.y"], r["a.y"])                        # gain 1
        held = np.where(t < 0.004 - 1e-12, 1, 5)    # the table's value at each point
        expected = np.concatenate([[0], np.cumsum(held[:-1])])
        assert r["b.count"].tolist() == expected.tolist()
        back = ssp.load(ssp.export(system, tmp_path / f"{algorithm}.ssp"))
        again = run(back).rows
        for name in r.dtype.names:
            assert again[name].tolist() == r[name].tolist(), name
        back.close()


@pytest.mark.parametrize("table, extra, words", [
    ("time,y\n0,1\n", "", "column 'y': a has output 'y', not an input"),
    ("time,nothing\n0,1\n", "", "a has no input 'nothing'"),
    ("time,x\n0,1\n", 'connections = ["b.y -> a.x"]\n', "a.x is connected"),
    ("time,text_in\n0,1\n", "", "is String; a table of numbers drives"),
    ("time,mode_in\n0,1\n1,4\n", "", "mode_in = 4 is not the value of an item"),
    ("time,x\n0,1\n1,nan\n", "", "not a finite number"),
    ("time,x\n0.5,1\n0.25,2\n", "", "goes back from 0.5 to 0.25 (line 3)"),
    ("time,count_in\n0,-1\n0.5,1001\n", "", ""),                 # no bounds on count_in
])
def test_bad_input_tables_are_refused_by_name(fmus, tmp_path, table, extra, words):
    (tmp_path / "in.csv").write_text(table)
    path = scenario(tmp_path, extra + f'''
[experiment]
stop_time = 0.01
step = 0.001
[components.a]
fmu = "{fmus["plain"]}"
[components.b]
fmu = "{fmus["plain"]}"
[inputs]
a = "in.csv"
''')
    if not words:
        load(path)
        return
    with pytest.raises(ScenarioError) as info:
        load(path)
    assert words in str(info.value) and "[inputs] a" in str(info.value)


def test_a_missing_table_or_component_is_named(fmus, tmp_path):
    base = f'[experiment]\nstop_time = 0.01\nstep = 0.001\n[components.a]\nfmu = "{fmus["plain"]}"\n'
    with pytest.raises(ScenarioError, match="no input table"):
        load(scenario(tmp_path, base + '[inputs]\na = "missing.csv"\n'))
    with pytest.raises(ScenarioError, match="no component 'z'"):
        load(scenario(tmp_path, base + '[inputs]\nz = "missing.csv"\n'))
