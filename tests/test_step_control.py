"""Error-controlled communication steps (``[experiment] step_control``,
orchestrator/algorithm/step_control.py) on two masses with a spring and a damper
split over two C FMUs of our own (tests/fmus/c/masses.c), against the coupled
system's analytic solution."""

from dataclasses import replace

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from orchestrator import ssp
from orchestrator.api import load_system
from orchestrator.master import Master
from orchestrator.scenario import ScenarioError, load
from orchestrator.system import Component, Connection, Experiment, StepControl, System

from typed_fmus import C_SOURCES, compile_library, pack

PORTS = [("x_other", "input", 0, "0"), ("v_other", "input", 1, "0"),
         ("x", "output", 2, None), ("v", "output", 3, None), ("m", "parameter", 4, "1"),
         ("k", "parameter", 5, "1"), ("c", "parameter", 6, "0"),
         ("x0", "parameter", 7, "0"), ("v0", "parameter", 8, "0")]


def model_description(states=True):
    rows = []
    for name, causality, vr, start in PORTS:
        variability = "fixed" if causality == "parameter" else "continuous"
        initial = ' initial="calculated"' if causality == "output" else ""
        start = f' start="{start}"' if start is not None else ""
        rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" causality='
                    f'"{causality}" variability="{variability}"{initial}><Real{start}/>'
                    f'</ScalarVariable>')
    flag = ' canGetAndSetFMUstate="true"' if states else ""
    unknowns = '<Unknown index="3" dependencies=""/><Unknown index="4" dependencies=""/>'
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion='
            f'"2.0" modelName="Mass" guid="{{c0ffee00-0000-4000-8000-00000000020'
            f'{int(states)}}}" generationTool="a C toolchain"><CoSimulation '
            f'modelIdentifier="Mass" canHandleVariableCommunicationStepSize="true"'
            f'{flag}/><ModelVariables>{"".join(rows)}</ModelVariables><ModelStructure>'
            f'<Outputs>{unknowns}</Outputs><InitialUnknowns>{unknowns}</InitialUnknowns>'
            f'</ModelStructure></fmiModelDescription>')


@pytest.fixture(scope="module")
def mass_fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("masses")
    lib = compile_library(C_SOURCES / "masses.c", out, "Mass")
    fmus = {"states": pack(out / "Mass.fmu", model_description(), lib, "Mass"),
            "none": pack(out / "NoStates.fmu", model_description(False), lib, "Mass")}
    assert validate_fmu(str(fmus["states"])) == []
    return fmus


C, STOP = 0.4, 10.0


def pair(fmu, control=None, step=0.05, algorithm="jacobi"):
    """a (x0 = 1) and b (v0 = 0.2), unit masses, spring 1, damper C."""
    return System(
        name="masses", source="<test>",
        components={"a": Component("a", fmu, {"c": C, "x0": 1.0}),
                    "b": Component("b", fmu, {"c": C, "v0": 0.2})},
        connections=[Connection("a", "x", "b", "x_other"),
                     Connection("a", "v", "b", "v_other"),
                     Connection("b", "x", "a", "x_other"),
                     Connection("b", "v", "a", "v_other")],
        experiment=Experiment(stop_time=STOP, step=step, algorithm=algorithm,
                              step_control=control))


def analytic(t):
    """(x_a, x_b): the centre of mass moves at 0.1 from 0.5; d = x_a - x_b obeys
    d'' = -2 d - 2 C d', d(0) = 1, d'(0) = -0.2 (underdamped)."""
    g, wd = C, np.sqrt(2.0 - C * C)
    d = np.exp(-g * t) * (np.cos(wd * t) + (-0.2 + g) / wd * np.sin(wd * t))
    centre = 0.5 + 0.1 * t
    return centre + d / 2, centre - d / 2


def error(rows):
    xa, xb = analytic(rows["time"])
    return max(np.max(np.abs(rows["a.x"] - xa)), np.max(np.abs(rows["b.x"] - xb)))


def fixed_grid_steps(n):
    """The fewest steps >= n that split STOP (10 s) into whole nanoseconds."""
    return min(2**a * 5**b for a in range(11) for b in range(11) if 2**a * 5**b >= n)


def test_the_global_error_follows_the_tolerance_in_fewer_steps_than_a_fixed_grid(
        mass_fmus):
    """Tolerance 1e-3 .. 1e-6 (the local error of a step): the global error falls
    with it as sqrt(tolerance), as it must for a macro step whose inputs are held
    (first order: local error O(h^2), global O(h)): measured 4.3 to 4.8 sqrt(tol),
    bound 6 sqrt(tol). A fixed grid with at least as many steps as the controlled run
    accepted has the larger error (measured 1.9x to 2.1x): the controlled run needs
    fewer steps for the same error."""
    errors = []
    for tolerance in (1e-3, 1e-4, 1e-5, 1e-6):
        master = Master(pair(mass_fmus["states"], StepControl(tolerance, 1e-6, 1.0)))
        r = master.run()
        assert r.error is None, r.error
        assert master.loop_used == "step control"
        errors.append(error(r.rows))
        assert errors[-1] <= 6 * np.sqrt(tolerance), (tolerance, errors[-1])
        n = fixed_grid_steps(r.step_control["accepted"])
        fixed = Master(pair(mass_fmus["states"], step=STOP / n)).run()
        assert fixed.error is None and len(fixed.rows) == n + 1
        assert error(fixed.rows) > 1.5 * errors[-1], (tolerance, n, error(fixed.rows))
    assert errors == sorted(errors, reverse=True)


def test_a_rejected_step_leaves_no_trace_and_runs_repeat(mass_fmus):
    """From a 1 s first step at 1e-6 the first tries are rejected: the rows are the
    accepted points only, in order, ending at the stop time, as close to the
    analytic solution as the tolerance asks; a second run gives the same bytes."""
    system = pair(mass_fmus["states"], StepControl(1e-6, 1e-6, 2.0), step=1.0,
                  algorithm="gauss-seidel")
    runs = [Master(system).run() for _ in range(2)]
    r = runs[0]
    assert r.error is None, r.error
    report = r.step_control
    assert report["rejected"] > 0 and report["steps"][0][3] is False
    accepted = [s for s in report["steps"] if s[3]]
    ends = [0.0] + [min(t + h, STOP) for t, h, _, _ in accepted]
    assert list(r.rows["time"]) == pytest.approx(ends, abs=1e-12)
    assert r.rows["time"][-1] == STOP and np.all(np.diff(r.rows["time"]) > 0)
    assert error(r.rows) <= 6e-3                    # 6 sqrt(tolerance), as above
    assert runs[1].rows.tobytes() == r.rows.tobytes()


def test_a_rejected_try_restores_every_fmu_and_the_bus(mass_fmus):
    """A try of 2 s at 1e-9 from the start is rejected: every FMU's state (its x and
    v, read back) and every bus value are again those of the start."""
    master = Master(pair(mass_fmus["states"], StepControl(1e-9, 1e-6, 2.0),
                         algorithm="gauss-seidel"), reuse=False)
    try:
        master._load()
        master.order = master._order()
        master._plan()
        master._initialize()
        before = {n: s.get(["x", "v"]) for n, s in master.slaves.items()}
        bus = master.bus.arrays["Real"].copy()
        error = master._try_step(0.0, 2.0, master._connected_slots(),
                                 master.bus.arrays["Real"])
        after = {n: s.get(["x", "v"]) for n, s in master.slaves.items()}
        assert error > 1.0
        assert after == before and master.bus.arrays["Real"].tobytes() == bus.tobytes()
    finally:
        for slave in master.slaves.values():
            slave.free()


def test_an_fmu_without_state_support_is_refused_by_name(mass_fmus):
    r = Master(pair(mass_fmus["none"], StepControl(1e-6))).run()
    assert str(r.error) == ("<test>: [experiment] step_control: a (NoStates.fmu) does "
                            "not declare canGetAndSetFMUstate; step control saves, "
                            "restores and varies every FMU's step")
    system = pair(mass_fmus["states"], StepControl(1e-6), step=0.05)
    multi = System(**{**system.__dict__, "components": {
        **system.components, "b": replace(system.components["b"], step_multiple=2)}})
    assert str(Master(multi).run().error) == (
        "<test>: [experiment] step_control: b has step_multiple 2; step control steps "
        "every component together")


def test_the_step_control_settings_load_check_and_travel_through_ssp(mass_fmus,
                                                                      tmp_path):
    text = (f'connections = ["a.x -> b.x_other", "b.x -> a.x_other"]\n[experiment]\n'
            f'stop_time = 1.0\nstep = 0.1\nstep_control = {{ CONTROL }}\n'
            f'[components.a]\nfmu = "{mass_fmus["states"]}"\n'
            f'[components.b]\nfmu = "{mass_fmus["states"]}"\n')
    scenario = tmp_path / "s.toml"
    scenario.write_text(text.replace("CONTROL", "tolerance = 1e-5, max_step = 0.5"))
    system = load(scenario)
    assert system.experiment.step_control == StepControl(1e-5, 1e-9, 0.5)
    with load_system(ssp.export(system, tmp_path / "s.ssp")) as back:
        assert back.experiment.step_control == StepControl(1e-5, 1e-9, 0.5)
    scenario.write_text(text.replace("CONTROL", "tolerance = 0.0"))
    with pytest.raises(ScenarioError, match=r"s\.toml: \[experiment\] step_control "
                       r"needs tolerance > 0"):
        load(scenario)
    scenario.write_text(text.replace("CONTROL", "tol = 1e-3"))
    with pytest.raises(ScenarioError, match=r"step_control: unknown keys \['tol'\]"):
        load(scenario)
