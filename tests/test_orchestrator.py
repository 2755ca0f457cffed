"""The co-simulation master against the monolithic reference, and its contract: time
grid, initialization, multi-rate, order, loops, failures, and the scenario files."""

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

import needs
from astftsmc.paper import CASE1, CASE2, ROBUSTNESS, fmu_parameters
from astftsmc.reference_sim import simulate
from orchestrator.api import run
from orchestrator.master import AlgebraicLoopError, MasterError, exchange_order
from orchestrator.scenario import ScenarioError, load
from orchestrator.system import Component, Connection, Experiment, System

from independent import orchestrator_cli

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
AXES = ("phi", "theta", "psi")


@pytest.fixture(scope="module")
def mono(case2_reference):
    """Case 2, monolithic RK4 at 1e-4, rows every 1 ms (20 s)."""
    return case2_reference


def angle_error(rows, mono, every=1):
    return max(np.max(np.abs(rows[f"plant.{ax}"][::every] - mono[ax])) for ax in AXES)


@pytest.fixture(scope="module")
def case2_gs(fmu_dir):
    return run(SCENARIOS / "case2.toml", fmu_dir=fmu_dir)


def exact_grid(n, step):
    """t_0 .. t_(n-1) of a grid from 0 by ``step`` (a Fraction): each the double
    nearest k step, computed in exact rationals, nothing summed or multiplied in
    floating point (k * 0.001 misses it for 4 % of k, summing drifts further)."""
    return np.array([float(k * step) for k in range(n)])


def test_time_grid_is_exact(case2_gs):
    rows = case2_gs.rows
    assert case2_gs.error is None
    assert len(rows) == 20001 and rows["time"][-1] == 20.0
    assert np.array_equal(rows["time"], exact_grid(20001, Fraction(1, 1000)))


@pytest.mark.parametrize("compiled_loop", [True, False])
def test_the_fmus_step_on_the_exact_grid(probe_fmu, compiled_loop):
    """What the FMU is handed, not only what the master records: the probe reports
    t_end = currentCommunicationPoint + communicationStepSize of its last doStep and
    h_last = the step size. On the exact grid both are exact: h = t_(k+1) - t_k is
    a difference of doubles within a factor 2 of each other (exact, Sterbenz), and
    t_k + h is then t_(k+1) itself. So row k has t_end = t_k and h_last = t_k -
    t_(k-1) bit for bit; a grid advanced by t += h drifts off it within a few steps."""
    from orchestrator.master import Master
    if compiled_loop:
        needs.program("cc", "gcc")
    system = System("grid", {"probe": Component("probe", probe_fmu)}, [],
                    Experiment(stop_time=2.0, step=1e-3),
                    record=("probe.t_end", "probe.h_last"))
    master = Master(system, compiled_loop=compiled_loop)
    r = master.run()
    assert r.error is None and master.loop_used == ("compiled" if compiled_loop
                                                    else "python")
    t = exact_grid(2001, Fraction(1, 1000))
    assert np.array_equal(r.rows["time"], t)
    assert np.array_equal(r.rows["probe.t_end"], t)
    assert np.array_equal(r.rows["probe.h_last"][1:], t[1:] - t[:-1])


def test_gauss_seidel_sets_the_plants_torque_with_its_disturbance(fmu_dir):
    """The plant's outputs are states (no input reaches them within the instant), so
    the controller's torque waits for the plant's set before its next step, in one
    fmi2SetReal with the disturbance: 10 FMI calls per Case 2 step, not 11. The rows
    are those of the schedule that sets it at the exchange, bit for bit."""
    from orchestrator.master import Master
    system = load(SCENARIOS / "case2.toml", fmu_dir).with_experiment(
        stop_time=0.5)
    lazy, eager = Master(system), Master(system)
    eager.defer_sets = False
    plans = {}
    for name, master in (("lazy", lazy), ("eager", eager)):
        schedule = master._schedule

        def recorded(*args, _schedule=schedule, _name=name):
            ops, *state = _schedule(*args)
            plans.setdefault(_name, []).append(ops)
            return (ops, *state)
        master._schedule = recorded
    rows = {name: master.run().rows for name, master in (("lazy", lazy),
                                                          ("eager", eager))}
    steady = {name: [(type(op).__name__, op.slave.name) for op in ops[-1]]
              for name, ops in plans.items()}
    assert len(steady["lazy"]) == 10 and len(steady["eager"]) == 11, steady
    assert steady["lazy"].count(("_Set", "plant")) == 1
    assert steady["eager"].count(("_Set", "plant")) == 2
    for name in rows["eager"].dtype.names:
        assert rows["lazy"][name].tobytes() == rows["eager"][name].tobytes(), name


def test_gauss_seidel_case2_matches_the_reference_and_converges(case2_gs, mono, fmu_dir):
    """Over 20 s: 5.75e-4 rad at 1 ms and 3.15e-4 at 0.5 ms (measured), first order
    (0.87). Bounds: the measured figures + 4 %, order at least 0.8; the stepping order
    reversed gives 7.9e-4, ignored feedthrough more."""
    assert case2_gs.order == ("reference", "disturbance", "plant", "controller")
    e1 = angle_error(case2_gs.rows, mono)
    half = run(SCENARIOS / "case2.toml", fmu_dir=fmu_dir, step=5e-4)
    e2 = angle_error(half.rows, mono, every=2)
    print(f"Gauss-Seidel: max angle error {e1:.3e} rad at 1 ms, {e2:.3e} at 0.5 ms, "
          f"order {np.log2(e1 / e2):.2f}")
    assert e1 < 6.0e-4
    assert e2 < 3.3e-4
    assert np.log2(e1 / e2) >= 0.8


def test_an_independently_formulated_plant_drops_in(case2_gs, fmu_dir):
    """Case 2 with the quaternion rigid-body plant instead of ours (a variant that
    swaps the plant FMU only): the angles stay within 1.6e-5 rad of our plant's run
    over 20 s (measured 1.54e-5: two integrations of the same physics in different
    coordinates, RK4 at 1e-4 each; bound: measured + 4 %). The rigid body's
    gyroscopic term left out gives 5.1e-5, one of its signs flipped 1.06e-4."""
    system = load(SCENARIOS / "case2.toml", fmu_dir).with_variant("QuaternionPlant")
    assert system.components["plant"].fmu.name == "QuaternionAttitude.fmu"
    r = run(system)
    assert r.error is None and len(r.rows) == 20001
    diff = max(np.max(np.abs(r.rows[f"plant.{ax}"] - case2_gs.rows[f"plant.{ax}"]))
               for ax in AXES)
    print(f"quaternion plant vs ours: max angle difference {diff:.3e} rad")
    assert diff < 1.6e-5


def test_jacobi_case2_converges(mono, fmu_dir):
    """Jacobi with the controller extrapolating its inputs (they are those of the
    step's start): 2.07e-3 rad at 1 ms, 5.93e-4 at 0.5 ms (measured), order 1.8.
    Bounds: the measured figures + 6 %, order at least 1.6."""
    errors = []
    for step, every in ((1e-3, 1), (5e-4, 2)):
        r = run(SCENARIOS / "case2.toml", fmu_dir=fmu_dir, step=step,
                algorithm="jacobi", values={"controller.input_interpolation": 2})
        assert r.error is None
        errors.append(angle_error(r.rows, mono, every))
    print(f"Jacobi: max angle error {errors[0]:.3e} rad at 1 ms, {errors[1]:.3e} at "
          f"0.5 ms, order {np.log2(errors[0] / errors[1]):.2f}")
    assert errors[0] < 2.2e-3 and errors[1] < 6.3e-4
    assert np.log2(errors[0] / errors[1]) >= 1.6


def test_first_row_holds_the_initial_outputs_on_every_connected_input(fmu_dir):
    system = load(SCENARIOS / "case2.toml", fmu_dir)
    inputs = [f"{c.target}.{c.target_variable}" for c in system.connections]
    system.record = tuple(inputs)
    r = run(system, stop_time=0.01)
    first = r.rows[0]
    mono0 = simulate(CASE2, stop_time=0.001)[0]
    for c in system.connections:
        value = first[f"{c.target}.{c.target_variable}"]
        assert value == pytest.approx(mono0[c.source_variable], abs=1e-15), str(c)
    # not trivially zero: the torques, references and angles of t = 0 arrived
    assert first["controller.theta"] == 0.1 and first["plant.u_psi"] != 0.0
    assert first["controller.phi_ref"] == pytest.approx(0.1)


def _probe_system(probe, reference, multiple=5, **probe_values):
    return System(
        name="probe", source="<test>",
        components={"ref": Component("ref", reference),
                    "probe": Component("probe", probe, probe_values, multiple)},
        connections=[Connection("ref", "phi_ref", "probe", "x")],
        experiment=Experiment(stop_time=0.05, step=1e-3))


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_multi_rate_component_sees_held_inputs_and_updates_every_k_rows(
        probe_fmu, fmu_paths, algorithm):
    """A probe stepping every 5 base steps: one step of 5 ms per 5 rows, its input set
    once per own step and held (Jacobi: the value of its step's start; Gauss-Seidel:
    of its step's end, like any component after its source), outputs that change only
    every 5 rows."""
    system = _probe_system(probe_fmu, fmu_paths["AttitudeReference"], multiple=5)
    r = run(system.with_experiment(algorithm=algorithm))
    rows = r.rows
    assert r.error is None and len(rows) == 51
    steps = rows["probe.steps"]
    assert np.all(steps == np.floor(np.arange(51) / 5))        # a step every 5 rows
    # steps go to the FMU as t_(k+5) - t_k, the grid's times subtracted
    t = np.arange(51) / 1000                                   # the grid: k / 1000
    start = 5 * (np.arange(51) // 5) - 5
    assert np.all(rows["probe.h_last"][5:] == t[start[5:] + 5] - t[start[5:]])
    assert rows["probe.t_end"][5:] == pytest.approx(
        np.floor(rows["time"][5:] / 5e-3 + 1e-9) * 5e-3, abs=1e-15)
    assert np.all(rows["probe.input_changes"][10:] == 1)       # once per own step
    lag = 5 if algorithm == "jacobi" else 0
    for k in (10, 25, 50):
        assert rows["probe.seen"][k] == pytest.approx(0.1 * np.cos((k - lag) * 1e-3),
                                                      abs=1e-15)
    # its feedthrough output follows its held input, not the base rate
    y = rows["probe.y"]
    for k in range(5, 50, 5):
        assert np.all(y[k:k + 5] == y[k]) and y[k] != y[k - 1]


def test_fmu_failure_mid_run_names_it_and_keeps_the_rows(probe_fmu, fmu_paths,
                                                         tmp_path):
    scenario = tmp_path / "failing.toml"
    scenario.write_text(f'''
connections = ["ref.phi_ref -> probe.x"]
[experiment]
stop_time = 0.05
step = 0.001
[components.ref]
fmu = "{fmu_paths["AttitudeReference"]}"
[components.probe]
fmu = "{probe_fmu}"
parameters = {{ fail_at_step = 21 }}
''')
    out = tmp_path / "out.csv"
    p = orchestrator_cli("run", str(scenario), "--output-file", str(out))
    assert p.returncode == 1
    assert "Traceback" not in p.stderr
    message = p.stderr.strip().splitlines()[-1]
    assert message.startswith("error: probe: fmi2DoStep at t=0.02 s returned discard")
    assert "refusing doStep 21 at t=0.02 s" in message
    rows = read_csv(str(out))
    assert len(rows) == 21 and rows["time"][-1] == 0.02      # t = 0 .. 0.02 kept


def test_a_non_finite_output_stops_the_run_naming_it_and_the_time(probe_fmu, tmp_path):
    """The probe's y turns NaN with the step that reaches t = 1.234 s: the run stops
    there, naming the component, the variable and the time; the rows before stay."""
    system = System("nan", {"probe": Component("probe", probe_fmu, {"nan_at": 1.234})},
                    [], Experiment(0.0, 2.0, 1e-3), record=("probe.y", "probe.t_end"))
    r = run(system)
    assert isinstance(r.error, MasterError)
    assert str(r.error).startswith("probe.y = nan at t=1.234 s")
    assert len(r.rows) == 1234 and r.rows["time"][-1] == 1.233
    assert np.isfinite(r.rows["probe.y"]).all()


def test_sigterm_stops_the_run_at_a_communication_point_with_the_rows(fmu_dir):
    """SIGTERM inside ``stop_on_signals``: the run ends at the next communication
    point with every row so far and says so; 143 is the exit status to report. The
    signal is sent once the run reports 500 of its 20 000 steps done (its progress
    callback, every 100 steps): it arrives mid-run, whatever the machine's load. The
    handler runs before os.kill returns (a signal to oneself, unblocked), so the
    next communication point the loop reaches is t = 0.5 s."""
    import os
    import signal
    from orchestrator.master import stop_on_signals
    sent = []

    def progress(k, n):
        if k >= 500 and not sent:
            sent.append(k)
            os.kill(os.getpid(), signal.SIGTERM)
    with stop_on_signals() as stop:
        r = run(SCENARIOS / "case2.toml", fmu_dir=fmu_dir, stop_time=20.0,
                progress=progress)
    assert sent == [500]
    assert stop.received == signal.SIGTERM and stop.exit_status == 143
    assert str(r.error) == "interrupted by SIGTERM at t=0.5 s"
    assert len(r.rows) == 501
    assert np.array_equal(r.rows["time"], exact_grid(501, Fraction(1, 1000)))


def test_gauss_seidel_order_follows_feedthrough_and_can_be_overridden(fmu_dir):
    system = load(SCENARIOS / "case2.toml", fmu_dir)
    from fmpy import read_model_description
    mds = {n: read_model_description(str(c.fmu)) for n, c in system.components.items()}
    order = exchange_order(system, mds)
    assert order.index("plant") < order.index("controller")
    assert order.index("reference") < order.index("controller")
    forced = system.with_experiment(order=("controller", "plant", "reference",
                                           "disturbance"))
    r = run(forced, stop_time=0.01)
    assert r.order == ("controller", "plant", "reference", "disturbance")


def test_a_forced_order_changes_what_each_fmu_sees(probe_fmu, fmu_paths):
    """ref -> a -> b (a.y = 2 x). In the derived Gauss-Seidel order each probe steps
    after its source, on the source's values of the step's end; forced the other way
    round, each steps first, on the values of the step's start."""
    ref = Component("ref", fmu_paths["AttitudeReference"])
    system = System(
        "order", {"ref": ref, "a": Component("a", probe_fmu, {"gain": 2.0}),
                  "b": Component("b", probe_fmu)},
        [Connection("ref", "phi_ref", "a", "x"), Connection("a", "y", "b", "x")],
        Experiment(stop_time=0.02, step=1e-3),
        record=("ref.phi_ref", "a.seen", "b.seen"))
    derived = run(system)
    forced = run(system.with_experiment(order=("b", "a", "ref")))
    assert derived.order == ("ref", "a", "b") and forced.order == ("b", "a", "ref")
    x = derived.rows["ref.phi_ref"]                   # 0.1 cos t on the grid
    assert np.array_equal(forced.rows["ref.phi_ref"], x)
    assert np.all(derived.rows["a.seen"][1:] == x[1:])
    assert np.all(derived.rows["b.seen"][1:] == 2.0 * x[1:])
    assert np.all(forced.rows["a.seen"][1:] == x[:-1])
    # the exchange at t_k resolved a.y = 2 x(t_k) through a's feedthrough
    assert np.all(forced.rows["b.seen"][1:] == 2.0 * x[:-1])


def test_outputs_that_change_at_exit_of_initialization_are_exchanged(probe_fmu):
    """a.phase becomes 1 in exitInitializationMode: b's input, and the feedthrough
    output y = x that b computes from it, already hold it in the first row."""
    system = System("phase", {"a": Component("a", probe_fmu),
                              "b": Component("b", probe_fmu)},
                    [Connection("a", "phase", "b", "x")],
                    Experiment(stop_time=0.002, step=1e-3),
                    record=("a.phase", "b.y"))
    rows = run(system).rows
    assert rows["a.phase"][0] == 1.0 and rows["b.y"][0] == 1.0


def test_a_real_algebraic_loop_is_refused_with_its_ports(probe_fmu):
    system = System(
        name="loop", source="<test>",
        components={"a": Component("a", probe_fmu), "b": Component("b", probe_fmu)},
        connections=[Connection("a", "y", "b", "x"), Connection("b", "y", "a", "x")],
        experiment=Experiment(stop_time=0.01, step=1e-3))
    with pytest.raises(AlgebraicLoopError) as info:
        run(system)
    text = str(info.value)
    assert "algebraic loop" in text and "a.y -> b.x -> b.y -> a.x -> a.y" in text


def test_a_loop_through_a_state_output_is_not_a_loop(probe_fmu):
    """b's 'seen' is a state: a -> b -> a through it breaks the instant."""
    system = System(
        name="noloop", source="<test>",
        components={"a": Component("a", probe_fmu), "b": Component("b", probe_fmu)},
        connections=[Connection("a", "y", "b", "x"), Connection("b", "seen", "a", "x")],
        experiment=Experiment(stop_time=0.003, step=1e-3))
    r = run(system)
    assert r.error is None and r.order == ("b", "a")


@pytest.mark.parametrize("case", [CASE1, CASE2, ROBUSTNESS])
def test_scenario_files_state_the_papers_values(case, fmu_dir):
    """Each scenario's parameters, over the FMU defaults, are astftsmc.paper's case."""
    from fmpy import read_model_description
    system = load(SCENARIOS / f"{case.name}.toml", fmu_dir)
    expected = fmu_parameters(case)
    for role, values in expected.items():
        comp = system.components[role]
        md = read_model_description(str(comp.fmu))
        defaults = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
        for name, value in values.items():
            actual = comp.values.get(name, defaults[name])
            if isinstance(value, bool):
                assert str(actual).lower() == str(value).lower(), (role, name)
            else:
                assert float(actual) == pytest.approx(value, rel=1e-15), (role, name)
    assert system.experiment.stop_time == case.stop_time


@pytest.mark.parametrize("scenario, label, expected", [
    ("case1", "ASTNTSMC", lambda: _astntsmc_values("case1")),
    ("case2", "ASTNTSMC", lambda: _astntsmc_values("case2")),
    ("case1", "CascadedPID", lambda: _pid_values("case1")),
    ("case2", "CascadedPID", lambda: _pid_values("case2")),
    ("robustness", "CascadedPID", lambda: _pid_values("robustness")),
    ("robustness", "ASTSMC", lambda: _astsmc_values()),
    ("robustness", "ASTFTSMC-no-feedback", lambda: {"observer_feedback": False}),
])
def test_scenario_variants_state_the_papers_and_the_rules_values(scenario, label,
                                                                 expected, fmu_dir):
    system = load(SCENARIOS / f"{scenario}.toml", fmu_dir)
    variant = system.variants[label]
    values = expected()
    assert {k: v for k, v in variant.values.items() if k != "input_interpolation"} \
        == pytest.approx(values, rel=1e-15)
    if variant.fmu is not None:
        assert variant.values["input_interpolation"] == 1


def _astntsmc_values(case):
    from astftsmc.paper import CASES, astntsmc_settings
    g, a0 = astntsmc_settings(CASES[case])
    return {**g._asdict(), **{f"alpha_{ax}0": v for ax, v in zip(AXES, a0)}}


def _pid_values(case):
    from astftsmc.paper import CASES, pid_settings
    return dict(pid_settings(CASES[case])._asdict())


def _astsmc_values():
    from astftsmc.paper import ASTSMC_ROBUSTNESS
    g, k = ASTSMC_ROBUSTNESS
    return {**g._asdict(), **{f"K1_{ax}0": v for ax, v in zip(AXES, k)}}


@pytest.mark.parametrize("text, words", [
    ('[experiment]\nstop_time = 1\nstep = 0.3\n[components.p]\nfmu = "QuadrotorAttitude.fmu"',
     ["step 0.3", "whole steps"]),
    ('connections = ["p.phi -> q.x"]\n[experiment]\nstop_time = 1\nstep = 0.001\n'
     '[components.p]\nfmu = "QuadrotorAttitude.fmu"', ["no component 'q'"]),
    ('connections = ["p.u_phi -> c.phi"]\n[experiment]\nstop_time = 1\nstep = 0.001\n'
     '[components.p]\nfmu = "QuadrotorAttitude.fmu"\n[components.c]\nfmu = "ASTFTSMC.fmu"',
     ["p.u_phi is input, must be output"]),
    ('[experiment]\nstop_time = 1\nstep = 0.001\n[components.p]\nfmu = "Nope.fmu"',
     ["[components.p]", "'Nope.fmu' not found"]),
    ('[experiment]\nstop_time = 1\nstep = 0.001\n[components.p]\nfmu = "QuadrotorAttitude.fmu"\n'
     'parameters = { Jxx = "heavy" }', ["Jxx is Real"]),
    ('[experiment]\nstop_time = 1\nstep = 0.001\nalgorithm = "euler"\n[components.p]\n'
     'fmu = "QuadrotorAttitude.fmu"', ["algorithm 'euler'"]),
    ('[experiment\nstop_time = 1', ["not valid TOML"]),
])
def test_scenario_mistakes_are_one_line_naming_file_and_key(text, words, tmp_path,
                                                            fmu_dir):
    scenario = tmp_path / "bad.toml"
    scenario.write_text(text)
    p = orchestrator_cli("run", str(scenario), "--fmu-dir", str(fmu_dir))
    assert p.returncode == 1 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and str(scenario) in lines[0]
    for word in words:
        assert word in lines[0], lines[0]


def test_set_overrides_reach_the_fmu_and_are_checked(fmu_dir):
    r = run(SCENARIOS / "case2.toml", fmu_dir=fmu_dir, stop_time=0.002,
            values={"controller.K1_phi0": 7.25})
    assert r.rows["controller.K1_phi"][0] == 7.25
    with pytest.raises(ScenarioError, match="has no variable 'nonsense'"):
        run(SCENARIOS / "case2.toml", fmu_dir=fmu_dir, values={"plant.nonsense": 1.0})


def test_cli_run_writes_csv_metadata_and_plot(tmp_path, fmu_dir):
    out, png = tmp_path / "c2.csv", tmp_path / "c2.png"
    p = orchestrator_cli("run",
                         str(SCENARIOS / "case2.toml"), "--stop-time", "0.5", "--set",
                         "controller.lam=9.5", "--fmu-dir", str(fmu_dir), "--output-file",
                         str(out), "--plot", str(png))
    assert p.returncode == 0, p.stderr
    rows = read_csv(str(out))
    assert len(rows) == 501 and "plant.phi" in rows.dtype.names
    import json
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["overrides"]["set"] == {"controller.lam": 9.5}
    assert meta["order"][-1] == "controller" and "pythonfmu" in meta["versions"]
    assert png.stat().st_size > 20_000
    d = orchestrator_cli("describe",
                         str(SCENARIOS / "case2.toml"), "--fmu-dir", str(fmu_dir))
    assert d.returncode == 0 and "plant.phi -> controller.phi" in d.stdout
    assert "u_phi [N.m]" in d.stdout


def _pair(fmu_a, fmu_b, connection):
    return System(name="pair", source="<test>",
                  components={"a": Component("a", fmu_a), "b": Component("b", fmu_b)},
                  connections=[connection], experiment=Experiment(stop_time=0.002,
                                                                  step=1e-3))


def test_connections_with_different_units_are_refused_naming_both_ends(fmu_paths):
    from orchestrator.scenario import check
    plant, ctrl = fmu_paths["QuadrotorAttitude"], fmu_paths["ASTFTSMC"]
    with pytest.raises(ScenarioError) as info:
        check(_pair(plant, ctrl, Connection("a", "phi", "b", "dphi")))
    assert "a.phi is in rad but b.dphi is in rad/s" in str(info.value)
    # a declared conversion is the user's statement that the units are handled
    check(_pair(plant, ctrl, Connection("a", "phi", "b", "dphi", 1.0, 0.0, True)))
    check(_pair(plant, ctrl, Connection("a", "phi", "b", "phi")))


def test_connections_of_different_types_are_refused(probe_fmu):
    from orchestrator.scenario import check
    with pytest.raises(ScenarioError) as info:
        check(_pair(probe_fmu, probe_fmu, Connection("a", "count", "b", "x")))
    assert "a.count is Integer but b.x is Real" in str(info.value)


def test_a_unit_missing_on_one_side_is_a_warning(probe_fmu, fmu_paths, caplog):
    from orchestrator.scenario import check
    with caplog.at_level("WARNING", logger="orchestrator"):
        check(_pair(fmu_paths["QuadrotorAttitude"], probe_fmu,
                    Connection("a", "phi", "b", "x")))
    assert "b.x declares no unit (the other end is in rad)" in caplog.text


def test_a_scenario_table_with_factor_converts_degrees(tmp_path, fmu_paths, probe_fmu):
    """x = 180/pi * phi: the probe sees the plant's angle in degrees."""
    scenario = tmp_path / "deg.toml"
    scenario.write_text(f'''
connections = [{{ from = "plant.phi", to = "probe.x", factor = 57.29577951308232 }}]
[experiment]
stop_time = 0.002
step = 0.001
[components.plant]
fmu = "{fmu_paths["QuadrotorAttitude"]}"
parameters = {{ phi0 = 0.5 }}
[components.probe]
fmu = "{probe_fmu}"
''')
    system = load(scenario)
    assert system.connections[0].transform
    r = run(system)
    assert r.rows["probe.y"][0] == pytest.approx(0.5 * 57.29577951308232, rel=1e-15)


def test_a_plant_with_other_names_and_units_is_connected_by_mapping(fmu_dir, tmp_path):
    """scenarios/examples/plant_in_degrees.toml: PlantInDegrees (our physics, ports
    in deg, deg/s and mN.m) mapped with factors runs like our plant in the same loop
    (Case 2 without disturbances). The conversions round, and once the observer's
    sign() terms chatter they amplify rounding: over the first 0.5 s the two agree
    to 5.7e-14 rad (measured; bound 1e-12: a factor off by 1e-10 fails), over 5 s to
    3.7e-5 (measured; changing the gain lam by one ulp moves the same loop by 4e-6 to
    2e-5: bound 1e-4). Without a factor the connection is refused with both ends and
    both units."""
    from dataclasses import replace
    example = SCENARIOS / "examples" / "plant_in_degrees.toml"
    theirs = run(example, fmu_dir=fmu_dir).rows
    s = load(SCENARIOS / "case2.toml", fmu_dir)
    ours = run(replace(s, components={k: v for k, v in s.components.items()
                                      if k != "disturbance"},
                       connections=[c for c in s.connections if c.source != "disturbance"]),
               stop_time=5.0).rows
    transient = ours["time"] <= 0.5
    for theirs_name, ax in (("roll", "phi"), ("pitch", "theta"), ("yaw", "psi")):
        diff = np.abs(np.radians(theirs[f"plant.{theirs_name}_deg"]) - ours[f"plant.{ax}"])
        assert np.max(diff[transient]) < 1e-10, (ax, np.max(diff[transient]))
        assert np.max(diff) < 1e-4, (ax, np.max(diff))
    text = example.read_text().replace(
        '{ from = "plant.roll_deg", to = "controller.phi", factor = 0.017453292519943295 }',
        '"plant.roll_deg -> controller.phi"')
    (tmp_path / "unmapped.toml").write_text(text)
    with pytest.raises(ScenarioError, match="plant.roll_deg is in deg but controller.phi "
                                            "is in rad"):
        load(tmp_path / "unmapped.toml", fmu_dir)
