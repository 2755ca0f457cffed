"""Model-exchange FMUs as components (orchestrator/model_exchange.py): our C ME FMUs
(tests/fmus/c/me.c, FMI 2.0; me3.c, the ball in FMI 3.0) against FMPy's own simulate_fmu of the same FMU, analytic
solutions (bounce times, exp(-k t), a staircase's integral, a sampled linear system's
exact recurrence) and one-line refusals of bad settings."""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from orchestrator.api import run
from orchestrator.master import Master
from orchestrator.scenario import ScenarioError, load
from orchestrator.system import Component, Experiment, System

from independent import orchestrator_cli
from me_fmus import build_ball3, build_me_fmus

G, E, H0 = 9.81, 0.7, 1.0                     # the ball's defaults (me.c)
T1 = math.sqrt(2 * H0 / G)                    # the first bounce
T_ZENO = T1 * (1 + E) / (1 - E)               # where the bounces close in


@pytest.fixture(scope="module")
def me_fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("me_fmus")
    return {**build_me_fmus(out), "BouncingBall3": build_ball3(out)}


def _run(fmu, stop, step=0.01, values=None, **solver):
    system = System(name="me", source="<test>",
                    components={"a": Component("a", fmu, dict(values or {}), kind="me",
                                               solver=solver)},
                    connections=[], experiment=Experiment(stop_time=stop, step=step))
    return run(system)


@pytest.mark.parametrize("model, stop, values", [
    ("VanDerPol", 10.0, {}),
    ("BouncingBall", 2.5, {}),                 # before the Zeno point (see below)
    ("BouncingBall3", 2.5, {}),                # the same ball, FMI 3.0
    ("Decay", 3.0, {}),
    ("Staircase", 3.0, {"period": 0.123, "reset_at": 2.0}),   # time and step events
])
def test_ours_equals_fmpy_simulate_fmu(me_fmus, model, stop, values):
    """CVODE with the same tolerance and maximum step, FMPy's output interval our
    communication step: every communication point agrees (measured: 9.9e-15 at
    most, the staircase's x; the grids' times differ by 1.8e-15)."""
    r = _run(me_fmus[model], stop, values=values, rtol=1e-6)
    ref = simulate_fmu(str(me_fmus[model]), fmi_type="ModelExchange", stop_time=stop,
                       output_interval=0.01, relative_tolerance=1e-6,
                       start_values=values, record_events=False)
    assert r.error is None and len(r.rows) == len(ref) == round(stop / 0.01) + 1
    assert r.rows["time"] == pytest.approx(ref["time"], abs=1e-14)
    for name in ref.dtype.names[1:]:
        assert r.rows[f"a.{name}"] == pytest.approx(ref[name], rel=1e-12, abs=1e-13), name
    if model == "Staircase":
        assert ref["resets"][-1] >= 1          # the step event happened


@pytest.mark.parametrize("model", ["BouncingBall", "BouncingBall3"])
def test_bounce_times_are_the_analytic_ones(me_fmus, model):
    """t_1 = sqrt(2 h0 / g), t_(n+1) = t_n + 2 e^n t_1: the times CVODE's root
    finding located (the FMU keeps each in last_bounce) within 1e-6 s (measured:
    1.4e-8 s at most over the 11 bounces before t = 2.5 s), FMI 2.0 and 3.0."""
    r = _run(me_fmus[model], 2.5, step=1e-3, rtol=1e-8, atol=1e-10)
    assert r.error is None                      # (1 ms: a row between bounces)
    located = np.unique(r.rows["a.last_bounce"][r.rows["a.bounces"] > 0])
    analytic = T1 + np.concatenate(([0.0], np.cumsum(2 * T1 * E ** np.arange(1, 40))))
    analytic = analytic[analytic < 2.5]
    assert len(located) == len(analytic) == r.rows["a.bounces"][-1] == 11
    assert np.max(np.abs(located - analytic)) < 1e-6


def test_zeno_point_stops_the_run_naming_it(me_fmus):
    """At the Zeno point (t = t_1 (1 + e) / (1 - e) = 2.5586 s) the events close in:
    the run stops after MAX_EVENTS events in one step, naming the component and
    the time, with the rows before it kept. (FMPy 0.3.32's simulate_fmu goes on and
    its ball falls through the floor, h = -1.03 at 3 s: the trap the comparison
    above stops before; not run here, it takes 8 s.)"""
    r = _run(me_fmus["BouncingBall"], 3.0, rtol=1e-8, atol=1e-10)
    assert str(r.error).startswith("a: do_step at t=2.558")
    assert "more than 1000 events between t=2.55 s and t=2.56 s (Zeno" in str(r.error)
    stopped = float(str(r.error).split("t=")[1].split(" ")[0])
    assert T_ZENO - 1e-4 < stopped <= T_ZENO + 1e-9        # measured: 5.7e-5 before
    assert r.rows["time"][-1] == pytest.approx(2.55)


def test_decay_against_exp(me_fmus):
    """x' = -k x, x(0) = 1, k = 2: CVODE gives x = exp(-k t) within 2e-9 at every
    point (measured 9.1e-10 at rtol 1e-10, atol 1e-12); explicit Euler with
    max_step 1e-3 gives its own recurrence x_n = (1 - k h)^n exactly (measured
    4.4e-16), 3.7e-4 from exp(-k t), its first-order error."""
    r = _run(me_fmus["Decay"], 1.0, rtol=1e-10, atol=1e-12)
    assert r.error is None
    assert np.max(np.abs(r.rows["a.x"] - np.exp(-2.0 * r.rows["time"]))) < 2e-9
    # atol reaches CVODE: a loose one (1e-2) costs accuracy (measured 3.3e-4)
    r = _run(me_fmus["Decay"], 1.0, rtol=1e-10, atol=1e-2)
    assert np.max(np.abs(r.rows["a.x"] - np.exp(-2.0 * r.rows["time"]))) > 1e-5
    r = _run(me_fmus["Decay"], 1.0, solver="euler", max_step=1e-3)
    n = np.arange(len(r.rows)) * 10                 # 10 sub-steps per 10 ms step
    assert np.max(np.abs(r.rows["a.x"] - (1 - 2.0 * 1e-3) ** n)) < 1e-14


def test_staircase_steps_at_its_time_events(me_fmus):
    """Time events every 0.123 s, between communication points: y = floor(t / 0.123)
    at every point, and x = the integral of y, which is exact only if each step of
    y happened at its own time (at the next communication point instead: errors up
    to 0.01 per step). Measured: 7.1e-15."""
    r = _run(me_fmus["Staircase"], 2.0, values={"period": 0.123})
    t = r.rows["time"]
    n = np.floor(t / 0.123 + 1e-9)
    assert np.array_equal(r.rows["a.y"], n) and np.array_equal(r.rows["a.n"], n)
    integral = 0.123 * n * (n - 1) / 2 + n * (t - 0.123 * n)
    assert np.max(np.abs(r.rows["a.x"] - integral)) < 1e-12


SCENARIO = '''
[experiment]
stop_time = 1.0
step = 0.01
algorithm = "jacobi"
[components.me]
fmu = "{fmu}"
kind = "me"
rtol = 1e-10
atol = 1e-12
parameters = {{ k = 2.0 }}
[components.cs]
fmu = "{fmu}"
parameters = {{ k = 2.0 }}
[[connections]]
from = "me.x"
to = "cs.u"
[[connections]]
from = "cs.x"
to = "me.u"
'''


def test_an_me_component_coupled_to_a_cs_component(me_fmus, tmp_path):
    """The Decay FMU twice, as model exchange and (its default) co-simulation, each
    fed the other's x held over the step (Jacobi): both follow the exact recurrence
    x_(k+1) = a x_k + (1 - a) / k * x'_k, a = exp(-k h), of the sampled system
    (measured: 5.3e-9 for the ME one, CVODE's error restarted at every step, as its
    input changes; 2.1e-9 for the CS one, which steps exactly on the ME one's x).
    The ME component makes the system run the Python loop."""
    path = tmp_path / "coupled.toml"
    path.write_text(SCENARIO.format(fmu=me_fmus["Decay"]))
    system = load(path)
    assert system.components["me"].kind == "me" and system.components["cs"].kind is None
    master = Master(system)
    r = master.run()
    assert r.error is None and master.loop_used == "python"
    a = math.exp(-2.0 * 0.01)
    x = np.ones((101, 2))
    for k in range(100):
        x[k + 1] = a * x[k] + (1 - a) / 2.0 * x[k, ::-1]
    assert np.max(np.abs(r.rows["me.x"] - x[:, 0])) < 1e-8
    assert np.max(np.abs(r.rows["cs.x"] - x[:, 1])) < 1e-8


@pytest.mark.parametrize("model, extra, words", [
    ("Decay", 'rtol = 1e-6', ["[components.a]", "rtol: solver settings apply to a "
                                                "model-exchange component"]),
    ("BouncingBall", 'kind = "cs"', ["[components.a] kind = 'cs'",
                                     "BouncingBall.fmu is not a co-simulation FMU"]),
    ("BouncingBall", 'kind = "hybrid"', ["[components.a] kind must be one of 'cs', "
                                         "'me', not a string ('hybrid')"]),
    ("BouncingBall", 'solver = "rk4"', ["[components.a] solver must be one of 'cvode', "
                                        "'euler', not a string ('rk4')"]),
    ("BouncingBall", 'rtol = -1e-6', ["[components.a] rtol must be a finite number > 0, "
                                      "not a number (-1e-06)"]),
    ("BouncingBall", 'max_step = "big"', ["[components.a] max_step must be a finite "
                                          "number > 0, not a string ('big')"]),
])
def test_bad_settings_are_refused_in_one_line(me_fmus, tmp_path, model, extra, words):
    path = tmp_path / "bad.toml"
    path.write_text(f'[experiment]\nstop_time = 0.1\nstep = 0.01\n[components.a]\n'
                    f'fmu = "{me_fmus[model]}"\n{extra}\n')
    with pytest.raises(ScenarioError) as e:
        load(path)
    assert "\n" not in str(e.value) and str(e.value).startswith(str(path))
    for word in words:
        assert word in str(e.value), str(e.value)
    if extra.startswith("kind ="):            # the command line: exit 1, one line
        p = orchestrator_cli("run", path, "--output-file", tmp_path / "o.csv")
        assert p.returncode == 1 and "Traceback" not in p.stderr
        assert [line for line in p.stderr.splitlines() if line.startswith("error:")] \
            == [f"error: {e.value}"]


def test_export_refuses_what_it_cannot_carry(me_fmus, tmp_path):
    """An SSP (our annotation) and a container carry no kind nor solver settings:
    refused naming the component, rather than lost."""
    from orchestrator import container, ssp
    path = tmp_path / "coupled.toml"
    path.write_text(SCENARIO.format(fmu=me_fmus["Decay"]))
    system = load(path)
    with pytest.raises(ScenarioError, match=r"\[components.me\] kind and solver settings"):
        ssp.export(system, tmp_path / "c.ssp")
    with pytest.raises(ScenarioError, match=r"a container cannot carry me \(kind = 'me'"):
        container.description(system, [])
    assert not (tmp_path / "c.ssp").exists()


def test_a_cvode_failure_stops_the_run_naming_it(me_fmus):
    """max_step 1e-7 on 10 ms steps: CVODE's 500 internal steps per call run out
    in the first step; the run stops naming the component, the time and CVODE's
    own message, with the first row kept."""
    r = _run(me_fmus["VanDerPol"], 1.0, max_step=1e-7)
    assert str(r.error).startswith("a: CVode at t=0 s returned error: CVODE's CVode "
                                   "failed (code -1): At t = ")
    assert "mxstep steps taken before reaching tout" in str(r.error)
    assert len(r.rows) == 1


def test_a_request_to_terminate_ends_the_run_cleanly(me_fmus):
    """The staircase asks to terminate at its third time event, t = 3 x 0.123 =
    0.369 s, inside the step from 0.36 s: the run ends cleanly at the last point
    before it, saying who asked and when."""
    r = _run(me_fmus["Staircase"], 1.0, values={"period": 0.123, "stop_n": 3})
    assert r.error is None
    assert r.terminated.startswith("a asked to terminate at t=0.369 s")
    assert r.rows["time"][-1] == pytest.approx(0.36) and r.rows["a.n"][-1] == 2
