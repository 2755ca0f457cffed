"""The compiled step loop (orchestrator/csrc/stepper.c) against the master's Python
loop, its readable reference: the same rows, bit for bit, and the same errors, on
every kind of system the master runs (both algorithms, without feedthrough,
multi-rate, transformations, Integer and Enumeration ports, a failing FMU, a terminate
request with and without the step it completed, outputs nobody reads, input tables,
a NaN and an infinite output, a stop request); String ports run in the Python loop."""

from pathlib import Path

import numpy as np
import pytest

import needs
from orchestrator import stepper
from orchestrator.api import apply_overrides, load_system
from orchestrator.master import Master
from orchestrator.system import Component, Connection, Experiment, System

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="module")
def compiled():
    """The compiled loop must be there wherever a C compiler is (always under CI)."""
    needs.program("cc", "gcc")
    assert stepper.library() is not None, "a C compiler is here but the loop failed"


@pytest.fixture(scope="module")
def c_fmus(tmp_path_factory):
    from test_foreign_fmus import build_c_fmus
    return build_c_fmus(tmp_path_factory.mktemp("stepper_c_fmus"))


def both(system, stop_at=None):
    """(Python loop's result, compiled loop's result, loop the second one used)."""
    results = []
    for compiled_loop in (False, True):
        master = Master(system, compiled_loop=compiled_loop)
        if stop_at is not None:
            def progress(k, n, master=master):
                if k >= stop_at:
                    master.stop_requested = "stopped by the test"
            master.progress = progress
        results.append(master.run())
        used = master.loop_used
    return results[0], results[1], used


def assert_same(a, b):
    assert a.rows.dtype.names == b.rows.dtype.names and len(a.rows) == len(b.rows)
    for name in a.rows.dtype.names:
        np.testing.assert_array_equal(a.rows[name], b.rows[name], err_msg=name)
    assert str(a.error) == str(b.error) and a.terminated == b.terminated
    assert a.order == b.order


@pytest.mark.parametrize("changes", [dict(), dict(algorithm="jacobi"),
                                     dict(algorithm="jacobi", feedthrough=False),
                                     dict(feedthrough=False)])
def test_case2_is_the_same_with_either_loop(compiled, fmu_dir, changes):
    system = apply_overrides(load_system(SCENARIOS / "case2.toml", fmu_dir),
                             stop_time=1.0, **changes)
    a, b, used = both(system)
    assert used == "compiled" and a.error is None
    assert_same(a, b)


def test_multi_rate_order_and_transformations(compiled, probe_fmu, fmu_paths):
    system = System(
        "mixed", {"ref": Component("ref", fmu_paths["AttitudeReference"]),
                  "a": Component("a", probe_fmu, {"gain": 2.0}, 3),
                  "b": Component("b", probe_fmu, {}, 2)},
        [Connection("ref", "phi_ref", "a", "x", 57.3, 1.5, True),
         Connection("a", "y", "b", "x")],
        Experiment(stop_time=0.06, step=1e-3, order=("b", "ref", "a")))
    a, b, used = both(system)
    assert used == "compiled" and a.error is None
    assert_same(a, b)


def test_integer_ports_and_a_terminate_request(compiled, c_fmus):
    """Integer connections run compiled; Boolean ports fall back to the Python loop
    (same rows either way); a terminate request ends both alike."""
    counters = System(
        "counters", {"a": Component("a", c_fmus["Counter"]),
                     "b": Component("b", c_fmus["Counter"])},
        [Connection("a", "n", "b", "inc")], Experiment(stop_time=0.02, step=1e-3),
        record=("a.n", "b.n"))
    a, b, used = both(counters)
    assert used == "compiled" and list(b.rows["b.n"])[-1] == sum(range(21))   # GS: 1 + ... + 20
    assert_same(a, b)
    counters.connections.append(Connection("a", "odd", "b", "enable"))
    counters.record = None                       # every output: Booleans too
    a, b, used = both(counters)
    assert used == "python"
    assert_same(a, b)
    stopper = System("stop", {"s": Component("s", c_fmus["Stopper"], {"stop_at": 0.0105}),
                              "g": Component("g", c_fmus["Gain"])},
                     [Connection("s", "t", "g", "u")], Experiment(stop_time=1.0, step=1e-3))
    a, b, used = both(stopper)
    assert used == "compiled" and a.terminated.startswith("s asked to terminate")
    assert_same(a, b)


def test_failures_stop_both_alike(compiled, probe_fmu, fmu_paths):
    failing = System("fail", {"ref": Component("ref", fmu_paths["AttitudeReference"]),
                              "p": Component("p", probe_fmu, {"fail_at_step": 21})},
                     [Connection("ref", "phi_ref", "p", "x")],
                     Experiment(stop_time=0.05, step=1e-3))
    a, b, used = both(failing)
    assert used == "compiled" and "refusing doStep 21 at t=0.02 s" in str(a.error)
    assert_same(a, b)
    nan = System("nan", {"p": Component("p", probe_fmu, {"nan_at": 0.013})}, [],
                 Experiment(stop_time=0.05, step=1e-3), record=("p.y",))
    a, b, used = both(nan)
    assert str(a.error).startswith("p.y = nan at t=0.013 s")
    assert_same(a, b)



def test_an_infinite_output_stops_both_alike(compiled, probe_fmu):
    """Not only NaN: an output that overflows to inf mid-run stops both loops at the
    exchange where it appears. The clock's t_end (the end of its last step) reaches p
    times 1e308, so p.y = 1e308 t_end is finite up to t = 1.79 s and inf from 1.8 s
    (the largest double is 1.797e308), the step that overflows being the 180th."""
    system = System("inf", {"clock": Component("clock", probe_fmu),
                            "p": Component("p", probe_fmu)},
                    [Connection("clock", "t_end", "p", "x", 1e308, 0.0, True)],
                    Experiment(stop_time=3.0, step=0.01), record=("p.y",))
    with np.errstate(over="ignore"):            # the overflow is the point
        a, b, used = both(system)
    assert used == "compiled"
    assert str(a.error).startswith("p.y = inf at t=1.8 s: an output that is not a "
                                   "finite number"), a.error
    assert len(b.rows) == 180 and b.rows["time"][-1] == 1.79
    assert np.isfinite(b.rows["p.y"]).all() and b.rows["p.y"][-1] == 1.79e308
    assert_same(a, b)

def test_a_stop_request_ends_both_at_the_same_point(compiled, fmu_dir):
    system = apply_overrides(load_system(SCENARIOS / "case2.toml", fmu_dir), stop_time=2.0)
    a, b, used = both(system, stop_at=500)
    assert used == "compiled" and str(a.error) == "stopped by the test at t=0.5 s"
    assert_same(a, b)


@pytest.fixture(scope="module")
def types_fmu(tmp_path_factory):
    import typed_fmus
    needs.program("cc", "gcc")
    return typed_fmus.build_types(tmp_path_factory.mktemp("stepper_types"))


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("feedthrough", [True, False])
def test_a_completed_terminate_request_and_outputs_nobody_reads(compiled, types_fmu,
                                                                algorithm, feedthrough):
    """a completes its step to 9 ms and asks to terminate: both loops keep that row
    (b's step and the exchange of that point included) and name 9 ms; b.y, a
    feedthrough output nobody reads, is recorded after the exchange's sets (with
    feedthrough) or before them (without), alike in both loops."""
    system = System(
        "chain", {"a": Component("a", types_fmu, {"stop_at": 0.009, "x": 1.5}),
                  "b": Component("b", types_fmu, {"gain": -2.0})},
        [Connection("a", "integral", "b", "x"), Connection("a", "count", "b", "count_in"),
         Connection("a", "mode", "b", "mode_in")],
        Experiment(stop_time=0.05, step=1e-3, algorithm=algorithm,
                   feedthrough=feedthrough),
        record=("a.integral", "a.count", "a.mode", "b.y", "b.integral", "b.count", "b.mode"))
    a, b, used = both(system)
    assert used == "compiled" and a.error is None
    assert a.terminated.startswith("a asked to terminate at t=0.009 s")
    assert len(a.rows) == 10 and a.rows["time"][-1] == 0.009
    lag = not feedthrough and algorithm == "jacobi"     # b.x set after b.y is read
    expected = -2.0 * a.rows["a.integral"][:-1] if lag else -2.0 * a.rows["a.integral"][1:]
    assert np.array_equal(a.rows["b.y"][1:], expected)
    assert_same(a, b)


def test_string_ports_run_in_the_python_loop(compiled, types_fmu):
    system = System("text", {"a": Component("a", types_fmu, {"label": "A"}),
                             "b": Component("b", types_fmu, {"label": "B"})},
                    [Connection("a", "text", "b", "text_in")],
                    Experiment(stop_time=0.01, step=1e-3), record=("b.text", "b.y"))
    a, b, used = both(system)
    assert used == "python" and list(b.rows["b.text"]) == ["B|A|"] * 11
    assert_same(a, b)


def test_input_tables_are_loaded_alike_by_both_loops(compiled, types_fmu, tmp_path):
    """An input table (interpolated Real, held Integer, an event on the grid and two
    rows at the start, of which FMPy's interpolation takes the first) loads the same
    values in C as in Python, into a component stepping every 2 ms."""
    from orchestrator.scenario import read_input_table
    from orchestrator.system import InputTable
    path = tmp_path / "in.csv"
    path.write_text("time,x,count_in\n0,1,7\n0,2,1\n0.005,3,2\n0.005,-1,3\n0.0125,0.5,4\n")
    table = InputTable("a", path, read_input_table(path, "test"))
    system = System("table", {"a": Component("a", types_fmu, {}, 2),
                              "b": Component("b", types_fmu)},
                    [Connection("a", "y", "b", "x")],
                    Experiment(stop_time=0.02, step=1e-3, algorithm="jacobi"),
                    record=("a.y", "a.count", "b.y", "b.integral"), inputs=(table,))
    a, b, used = both(system)
    assert used == "compiled" and a.error is None
    # count_in at a's points 0, 2, ..., 18 ms: 7, 1, 1, then 3 from 5 ms, 4 from 12.5 ms
    assert a.rows["a.y"][0] == 2.0 and a.rows["a.count"][-1] == 7 + 1 + 1 + 3 * 4 + 4 * 3
    assert_same(a, b)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_fmi3_components_run_compiled_alike(compiled, types_fmu, tmp_path_factory,
                                            algorithm):
    """An FMI 3.0 FMU between two FMI 2.0 ones on Real and Integer ports runs in the
    C loop (fmi3DoStep with its flags, fmi3Get/SetFloat64 and Int32) as in Python,
    its terminate request (terminateSimulation after the step to 7 ms) too; and one
    that asks for event handling stops both alike."""
    import typed_fmus
    fmi3 = typed_fmus.build_counter3(tmp_path_factory.mktemp("stepper_fmi3"))
    for values, words in [({"k": 3.0}, None), ({"stop_at": 0.007}, "terminate"),
                          ({"event_at": 0.004}, "error")]:
        system = System(
            "mixed", {"a": Component("a", types_fmu, {"x": 1.5, "count_in": 2}),
                      "c": Component("c", fmi3, values, 2),
                      "b": Component("b", types_fmu)},
            [Connection("a", "y", "c", "u"), Connection("a", "count", "c", "n_in"),
             Connection("c", "y", "b", "x"), Connection("c", "n", "b", "count_in")],
            Experiment(stop_time=0.02, step=1e-3, algorithm=algorithm),
            record=("a.y", "c.y", "c.integral", "c.n", "b.y", "b.count"))
        a, b, used = both(system)
        assert used == "compiled"
        if words == "terminate":
            assert a.terminated.startswith("c asked to terminate at t=0.008 s")
            assert a.rows["time"][-1] == 0.008        # c steps every 2 ms: 6 -> 8 ms
        elif words == "error":
            assert "eventHandlingNeeded" in str(a.error)
        else:
            assert a.error is None and len(a.rows) == 21
        assert_same(a, b)


def test_without_its_source_the_master_runs_the_python_loop(monkeypatch, tmp_path,
                                                             caplog, fmu_dir):
    """An install that lacks csrc/stepper.c (a wheel built without its package data)
    runs Case 2 in the Python loop, saying why once, instead of failing."""
    monkeypatch.setattr(stepper, "SOURCE", tmp_path / "missing" / "stepper.c")
    monkeypatch.setattr(stepper, "_loaded", [])
    with caplog.at_level("INFO", logger="orchestrator"):
        assert stepper.library() is None
    assert "stepper.c" in caplog.text and "Python loop" in caplog.text
    system = apply_overrides(load_system(SCENARIOS / "case2.toml", fmu_dir),
                             stop_time=0.01)
    master = Master(system)
    result = master.run()
    assert result.error is None and len(result.rows) == 11
    assert master.loop_used == "python"


def test_a_wheel_carries_the_c_sources_compiled_at_run_time(tmp_path):
    """pyproject.toml ships every C source the code compiles after installation:
    the step kernels, the native FMUs' wrapper and the master's step loop."""
    import shutil
    import subprocess
    import sys
    import zipfile
    packages = ("astftsmc", "fmus", "orchestrator", "studies")
    # from a copy: setuptools would reuse what an earlier build left in build/lib
    source = tmp_path / "source"
    for name in packages:
        shutil.copytree(ROOT / name, source / name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    # with build isolation, as pip installs it (pyproject.toml's build-system)
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                           "-w", str(tmp_path / "wheel"), str(source)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    wheel, = (tmp_path / "wheel").glob("*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    needed = {p.relative_to(ROOT).as_posix() for package in packages
              for p in (ROOT / package).rglob("*") if p.suffix in (".c", ".h")}
    assert len(needed) > 10 and not needed - names, sorted(needed - names)
