"""Instances reused between the runs of one process (orchestrator.pool): a reset
instance gives, bit for bit, the rows a fresh instance gives; an FMU that refuses
the reset, a run that failed, and an FMU of unknown make get fresh instances."""

from pathlib import Path

import numpy as np
import pytest
from orchestrator import pool
from orchestrator.api import apply_overrides
from orchestrator.master import Master
from orchestrator.scenario import load
from orchestrator.system import Component, Connection, Experiment, System

from test_foreign_fmus import SOURCE, build_c_fmus, model_description
from typed_fmus import compile_library, pack

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture(autouse=True)
def empty_pool():
    """Each test starts and ends with no kept instance and the default policy."""
    pool.clear()
    yield
    pool.policy = "known"
    pool.clear()


def _run(system, reuse=True, **overrides):
    """(rows, the Master's slaves by component) of one run."""
    master = Master(apply_overrides(system, **overrides), reuse=reuse)
    result = master.run()
    assert result.error is None and result.terminated is None, result.error
    return result.rows, dict(master.slaves)


def _same_rows(a, b):
    assert a.dtype == b.dtype and len(a) == len(b)
    for name in a.dtype.names:
        assert np.array_equal(a[name], b[name]), name       # bit for bit, no NaN here


@pytest.mark.parametrize("kind", ["pythonfmu", "native"])
def test_a_reset_instance_gives_the_rows_of_a_fresh_one(kind, request):
    """Case 2 (0.05 s) with phi0 = 0.3, then 0.0, then 0.3 again, the instances
    reused: each run's rows equal those of fresh instances (reuse=False), and the
    second and third runs ran on the first run's instances."""
    fmu_dir = request.getfixturevalue("fmu_dir" if kind == "pythonfmu"
                                      else "native_fmu_dir")
    system = load(SCENARIOS / "case2.toml", fmu_dir)
    a, b = {"plant.phi0": 0.3}, {"plant.phi0": 0.0}
    fresh_a, _ = _run(system, reuse=False, stop_time=0.05, values=a)
    fresh_b, _ = _run(system, reuse=False, stop_time=0.05, values=b)
    assert pool.idle() == 0
    rows1, slaves1 = _run(system, stop_time=0.05, values=a)
    assert pool.idle() == len(system.components)
    rows2, slaves2 = _run(system, stop_time=0.05, values=b)
    rows3, slaves3 = _run(system, stop_time=0.05, values=a)
    assert all(slaves3[n] is slaves2[n] is slaves1[n] for n in system.components)
    assert not np.array_equal(fresh_a["plant.phi"], fresh_b["plant.phi"])
    _same_rows(rows1, fresh_a)
    _same_rows(rows2, fresh_b)
    _same_rows(rows3, fresh_a)


def _gain_system(path, fmu_dir):
    """ref -> gain (y = k u + offset, offset 1) over 0.02 s."""
    return System(
        name="gain", source="<test>",
        components={"ref": Component("ref", Path(fmu_dir) / "AttitudeReference.fmu"),
                    "gain": Component("gain", path, {"offset": 1.0})},
        connections=[Connection("ref", "phi_ref", "gain", "u")],
        experiment=Experiment(stop_time=0.02, step=1e-3))


@pytest.fixture(scope="module")
def gain_fmus(tmp_path_factory):
    """The foreign C Gain, and the same with an fmi2Reset that refuses (fmi2Error)."""
    out = tmp_path_factory.mktemp("reset_fmus")
    paths = {}
    for label, defines in (("Gain", []), ("NoReset", ["REFUSE_RESET"])):
        lib = compile_library(SOURCE, out, f"Gain_{label}", ["MODEL_GAIN", *defines])
        folder = out / label
        folder.mkdir()
        paths[label] = pack(folder / "Gain.fmu", model_description("Gain"), lib, "Gain")
    return paths


def test_an_fmu_that_refuses_the_reset_gets_a_fresh_instance(gain_fmus, fmu_dir, caplog):
    """Policy "all": the foreign Gain is reset and reused; the one whose fmi2Reset
    returns fmi2Error is freed after each run (its message logged) and the next run
    instantiates afresh, with the same rows: y = 2 phi_ref + 1."""
    pool.policy = "all"
    for label, reused in (("Gain", True), ("NoReset", False)):
        system = _gain_system(gain_fmus[label], fmu_dir)
        with caplog.at_level("INFO", logger="orchestrator"):
            rows1, slaves1 = _run(system)
            rows2, slaves2 = _run(system)
        assert (slaves2["gain"] is slaves1["gain"]) == reused, label
        assert slaves2["ref"] is slaves1["ref"]
        _same_rows(rows1, rows2)
        phi_ref = 0.1 * np.cos(rows1["time"])
        assert rows1["gain.y"] == pytest.approx(2 * phi_ref + 1, abs=1e-15)
    assert "gain: fmi2Reset returned error; fmi2Reset is not supported" in caplog.text


def test_fmus_of_unknown_make_are_not_reused_by_default(gain_fmus, fmu_dir):
    """Policy "known": the foreign Gain (generationTool "a C toolchain") gets a
    fresh instance every run, the PythonFMU reference is reused."""
    system = _gain_system(gain_fmus["Gain"], fmu_dir)
    _, slaves1 = _run(system)
    _, slaves2 = _run(system)
    assert slaves2["gain"] is not slaves1["gain"]
    assert slaves2["ref"] is slaves1["ref"]


def test_a_counter_whose_reset_keeps_its_count_is_right_under_the_default(c_fmus):
    """Why "known" is the default: the foreign Counter's fmi2Reset does not clear its
    count n. Reused ("all"), its second run starts from the first's count; with the
    default, both runs count 0, 1, ..., 20."""
    system = System(name="count", source="<test>",
                    components={"a": Component("a", c_fmus["Counter"])},
                    connections=[], experiment=Experiment(stop_time=0.02, step=1e-3))
    counts = list(range(21))
    for _ in range(2):
        rows, _ = _run(system)
        assert list(rows["a.n"]) == counts
    pool.policy = "all"
    _run(system)
    rows, _ = _run(system)
    assert list(rows["a.n"]) == [20 + n for n in counts]


@pytest.fixture(scope="module")
def c_fmus(tmp_path_factory):
    return build_c_fmus(tmp_path_factory.mktemp("c_fmus"))


def test_after_a_failed_run_the_next_one_instantiates_afresh(probe_fmu):
    """A probe that refuses its 5th doStep ends the run with an error: none of its
    instances is kept, and the next run (no failure) has fresh ones, whose rows
    equal a run on instances made for it (reuse=False)."""
    system = System(name="probe", source="<test>",
                    components={"p": Component("p", probe_fmu, {"gain": 2.0})},
                    connections=[], experiment=Experiment(stop_time=0.01, step=1e-3))
    failing = Master(apply_overrides(system, values={"p.fail_at_step": 5}))
    result = failing.run()
    assert result.error is not None and "fmi2DoStep" in str(result.error)
    assert pool.idle() == 0
    rows, slaves = _run(system)
    assert slaves["p"] is not failing.slaves["p"]
    fresh, _ = _run(system, reuse=False)
    _same_rows(rows, fresh)
    assert list(rows["p.steps"]) == list(range(11))


@pytest.fixture(scope="module")
def typed(tmp_path_factory):
    import needs
    import typed_fmus
    needs.program("cc", "gcc")
    out = tmp_path_factory.mktemp("typed")
    return {"fmi2": typed_fmus.build_types(out), "fmi3": typed_fmus.build_counter3(out)}


def test_fmi3_and_typed_fmi2_instances_reset_to_fresh_ones_rows(typed):
    """Policy "all": tests/test_fmi3.py's chain (FMI 2.0 Types -> FMI 3.0 Counter3 ->
    Types, every type both ways) with k = 3, then k = -1, then k = 3 on the same
    instances (fmi2Reset, fmi3Reset): the rows of fresh instances, and the
    independent computation's."""
    import typed_fmus
    from test_fmi3 import expected, mixed
    pool.policy = "all"
    first, other = {"k": 3.0, "label": "C3"}, {"k": -1.0, "label": "other"}
    fresh, _ = _run(mixed(typed, c_values=first), reuse=False)
    runs = [_run(mixed(typed, c_values=values)) for values in (first, other, first)]
    assert all(runs[2][1][n] is runs[0][1][n] for n in ("a", "b", "c"))
    assert runs[1][0]["c.y"][-1] != runs[0][0]["c.y"][-1]
    _same_rows(runs[2][0], fresh)
    _same_rows(runs[0][0], fresh)
    typed_fmus.assert_rows(runs[1][0], *expected(20, "gauss-seidel", c_values=other))


def test_each_instantiation_of_our_fmus_leaves_no_class_behind(fmu_paths):
    """pythonfmu 0.7.0 runs the FMU's entry script again at each instantiation and
    keeps what it defines; ours defines no class (fmus/build.py ENTRY): five fresh
    instances of the Disturbance FMU leave no more Disturbance classes than one (the
    imported one), and the entry module's namespace keeps its reference count (the binary releases
    one reference per instantiation, which the script takes again)."""
    import gc
    import sys

    from orchestrator.slave import slave
    counts = []
    for _ in range(5):
        instance = slave(fmu_paths["Disturbance"], "d")
        name = (Path(instance.unzip_dir) / "resources" / "slavemodule.txt").read_text()
        instance.free()
        gc.collect()
        entry = sys.modules[name.strip()]
        classes = [o for o in gc.get_objects() if isinstance(o, type)
                   and o.__name__ == "Disturbance"
                   and o.__module__.startswith(entry.__name__)]
        counts.append((len(classes), sys.getrefcount(entry.__dict__)))
    # as many classes after the fifth as after the first (one, or more if this
    # process met the same FMU before, from another build), none more per instance
    assert len(set(counts)) == 1 and counts[0][0] >= 1, counts


def test_after_fatal_the_instance_is_dropped_and_the_next_run_is_fresh(fmu_dir):
    """The controller refuses input_interpolation = 3 with fmi2Fatal: that instance
    is dropped with no further call (FMI: none is allowed, not even free), none of
    the run's instances is kept, and the next run's fresh instances give the rows of
    instances made for it."""
    system = load(SCENARIOS / "case2.toml", fmu_dir)
    failing = Master(apply_overrides(system, stop_time=0.02,
                                     values={"controller.input_interpolation": 3}))
    result = failing.run()
    assert result.error is not None and "returned fatal" in str(result.error)
    controller = failing.slaves["controller"]
    assert controller._fatal and controller._fmu is None
    assert pool.idle() == 0
    rows, slaves = _run(system, stop_time=0.02)
    assert all(slaves[n] is not failing.slaves[n] for n in system.components)
    fresh, _ = _run(system, reuse=False, stop_time=0.02)
    _same_rows(rows, fresh)
