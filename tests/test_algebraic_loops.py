"""Algebraic loops solved (``[experiment] algebraic_loops = "solve"``,
orchestrator/loops.py) on two feedthrough C FMUs of our own (tests/fmus/c/loops.c:
y = a u^2 + k u + c + s t), each result against the loop's closed-form solution."""

import numpy as np
import pytest
from fmpy.util import read_csv
from fmpy.validation import validate_fmu
from orchestrator import ssp
from orchestrator.api import load_system, run
from orchestrator.master import AlgebraicLoopError, Master
from orchestrator.scenario import ScenarioError, load
from orchestrator.system import Component, Connection, Experiment, System

from independent import orchestrator_cli
from typed_fmus import C_SOURCES, compile_library, pack

PARAMETERS = (("a", 2, "0.0"), ("k", 3, "1.0"), ("c", 4, "0.0"), ("s", 5, "0.0"))


def model_description(model, kind="Real", derivatives=True):
    """Loop's model description: u -> y with y depending on u; ``derivatives``
    declares fmi2GetDirectionalDerivative; ``kind`` the ports' type (an Integer
    loop is refused before any value moves)."""
    rows = [f'<ScalarVariable name="u" valueReference="0" causality="input" '
            f'variability="{"continuous" if kind == "Real" else "discrete"}">'
            f'<{kind} start="0"/></ScalarVariable>',
            f'<ScalarVariable name="y" valueReference="1" causality="output" '
            f'variability="{"continuous" if kind == "Real" else "discrete"}" '
            f'initial="calculated"><{kind}/></ScalarVariable>']
    rows += [f'<ScalarVariable name="{n}" valueReference="{vr}" causality="parameter" '
             f'variability="fixed"><Real start="{v}"/></ScalarVariable>'
             for n, vr, v in PARAMETERS]
    provides = ' providesDirectionalDerivative="true"' if derivatives else ""
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription '
            f'fmiVersion="2.0" modelName="{model}" '
            f'guid="{{c0ffee00-0000-4000-8000-0000000100{len(model):02d}}}" '
            f'generationTool="a C toolchain"><CoSimulation modelIdentifier="Loop" '
            f'canHandleVariableCommunicationStepSize="true"{provides}/>'
            f'<ModelVariables>{"".join(rows)}</ModelVariables><ModelStructure><Outputs>'
            f'<Unknown index="2" dependencies="1"/></Outputs><InitialUnknowns>'
            f'<Unknown index="2" dependencies="1"/></InitialUnknowns></ModelStructure>'
            f'</fmiModelDescription>')


@pytest.fixture(scope="module")
def loop_fmus(tmp_path_factory):
    """{"dd": with directional derivatives, "fd": without, "int": Integer ports}."""
    out = tmp_path_factory.mktemp("loop_fmus")
    lib = compile_library(C_SOURCES / "loops.c", out, "Loop")
    fmus = {}
    for key, md in (("dd", model_description("LoopDD")),
                    ("fd", model_description("LoopFD", derivatives=False)),
                    ("int", model_description("LoopInt", kind="Integer"))):
        fmus[key] = pack(out / f"{key}.fmu", md, lib, "Loop")
    assert validate_fmu(str(fmus["dd"])) == [] and validate_fmu(str(fmus["fd"])) == []
    return fmus


def two_in_a_loop(fmu, a_values, b_values, f=(1.0, 1.0), o=(0.0, 0.0), tolerance=1e-13,
                  stop_time=0.1, step=0.01, algorithm="gauss-seidel", fmu_b=None):
    """a.y -> b.u (f[0], o[0]) and b.y -> a.u (f[1], o[1])."""
    return System(
        name="loop", source="<test>",
        components={"a": Component("a", fmu, a_values),
                    "b": Component("b", fmu_b or fmu, b_values)},
        connections=[Connection("a", "y", "b", "u", f[0], o[0]),
                     Connection("b", "y", "a", "u", f[1], o[1])],
        experiment=Experiment(stop_time=stop_time, step=step, algorithm=algorithm,
                              algebraic_loops="solve", loop_tolerance=tolerance))


#: a: y = 2 u + 0.5 + 3 t; b: y = 0.25 u - 1; a.y -> b.u x 3 + 1; b.y -> a.u x 0.8 - 0.2
LINEAR = dict(a_values={"k": 2.0, "c": 0.5, "s": 3.0}, b_values={"k": 0.25, "c": -1.0},
              f=(3.0, 0.8), o=(1.0, -0.2))


def linear_solution(t):
    """(a.y, b.y) of LINEAR: x = a.u solves x = f2 (k2 (f1 (k1 x + c1 + s t) + o1)
    + c2) + o2, linear in x."""
    k1, c1, s, k2, c2, (f1, f2), (o1, o2) = 2.0, 0.5, 3.0, 0.25, -1.0, (3.0, 0.8), (1.0, -0.2)
    x = (f2 * (k2 * (f1 * (c1 + s * t) + o1) + c2) + o2) / (1 - f2 * k2 * f1 * k1)
    ya = k1 * x + c1 + s * t
    return ya, k2 * (f1 * ya + o1) + c2


@pytest.mark.parametrize("kind", ["dd", "fd"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_linear_loop_is_solved_to_1e_12(loop_fmus, kind, algorithm):
    """Every row, the start one (initialization) included, holds the closed-form
    solution to 1e-12 (measured: <= 5.3e-14 with loop_tolerance 1e-13), with the
    Jacobian from directional derivatives or from finite differences; the Python
    loop runs it."""
    master = Master(two_in_a_loop(loop_fmus[kind], **LINEAR, algorithm=algorithm))
    r = master.run()
    assert r.error is None, r.error
    ya, yb = linear_solution(r.rows["time"])
    assert np.max(np.abs(r.rows["a.y"] - ya)) <= 1e-12
    assert np.max(np.abs(r.rows["b.y"] - yb)) <= 1e-12
    assert master.loop_used == "python" and len(master.loop_ops) == 1
    solver = master.loop_ops[0]
    assert solver.jacobian_kind == {"dd": "directional derivatives",
                                    "fd": "finite differences"}[kind]
    assert solver.loop.text == "a.y -> b.u -> b.y -> a.u -> a.y"


def test_a_loop_of_three_with_a_reader_outside_it(loop_fmus):
    """a -> b -> c -> a (gains 2, -0.5, 1.5, offsets 1, 0, -2; a with 2 t) and d
    reading c outside the loop (y = 3 u): one tear; x = a.u solves x = 1.5 (-0.5
    (2 x + 1 + 2 t)) - 2, so x = (-2.75 - 1.5 t) / 2.5, and d.y = 3 c.y = 3 x at
    every row (measured errors 2.2e-16 and 8.9e-16)."""
    fmu = loop_fmus["fd"]
    system = System(
        name="three", source="<test>",
        components={"a": Component("a", fmu, {"k": 2.0, "c": 1.0, "s": 2.0}),
                    "b": Component("b", fmu, {"k": -0.5}),
                    "c": Component("c", fmu, {"k": 1.5, "c": -2.0}),
                    "d": Component("d", fmu, {"k": 3.0})},
        connections=[Connection("a", "y", "b", "u"), Connection("b", "y", "c", "u"),
                     Connection("c", "y", "a", "u"), Connection("c", "y", "d", "u")],
        experiment=Experiment(stop_time=0.1, step=0.01, algebraic_loops="solve",
                              loop_tolerance=1e-13))
    master = Master(system)
    r = master.run()
    assert r.error is None, r.error
    x = (-2.75 - 1.5 * r.rows["time"]) / 2.5
    assert [len(loop.tears) for loop in master.loops] == [1]
    assert np.max(np.abs(r.rows["c.y"] - x)) <= 1e-12
    assert np.max(np.abs(r.rows["d.y"] - 3 * x)) <= 1e-12


#: a: y = 0.5 u^2 + 0.32 + 0.32 t; b: y = u. x = a.u solves x = 0.5 x^2 + 0.32 (1 + t)
NONLINEAR = dict(a_values={"a": 0.5, "k": 0.0, "c": 0.32, "s": 0.32}, b_values={})


@pytest.mark.parametrize("kind", ["dd", "fd"])
def test_a_nonlinear_loop_converges_to_the_analytic_root(loop_fmus, kind):
    """x = 1 - sqrt(1 - 0.64 (1 + t)) (the root Newton reaches from u's start 0 and
    then from each point's solution) at every row to 1e-12 (measured: <= 9.9e-14)."""
    r = run(two_in_a_loop(loop_fmus[kind], **NONLINEAR, stop_time=0.5, step=0.05))
    assert r.error is None, r.error
    t = r.rows["time"]
    assert np.max(np.abs(r.rows["b.y"] - (1 - np.sqrt(1 - 0.64 * (1 + t))))) <= 1e-12
    assert r.rows["b.y"][-1] == pytest.approx(0.8, abs=1e-12)     # sqrt(0.04) at 0.5 s


def test_a_singular_start_falls_back_to_the_damped_fixed_point(loop_fmus):
    """From b.u = 1 the Jacobian of x = 0.5 x^2 + 0.32 is singular (dg/dx = x): the
    damped fixed-point iteration takes over, then Newton, to the same root."""
    master = Master(two_in_a_loop(loop_fmus["dd"], NONLINEAR["a_values"], {"u": 1.0},
                                  stop_time=0.05, step=0.05))      # b.u: the tear
    r = master.run()
    assert r.error is None, r.error
    assert master.loop_ops[0].stats["fixed_point"] > 0
    t = r.rows["time"]
    assert np.max(np.abs(r.rows["b.y"] - (1 - np.sqrt(1 - 0.64 * (1 + t))))) <= 1e-12


def test_the_directional_derivatives_give_the_finite_difference_jacobian(loop_fmus):
    """The Jacobian propagated through fmi2GetDirectionalDerivative equals the finite
    differences' at the same point to 1e-6 (their error is ~1e-8 here: measured
    1.4e-8)."""
    master = Master(two_in_a_loop(loop_fmus["dd"], **NONLINEAR, f=(1.5, 0.7),
                                  o=(0.1, 0.0)), reuse=False)
    try:
        master._load()
        master.order = master._order()
        master._plan()
        master._initialize()
        solver = master.loop_ops[0]
        x = solver.bus[solver.tear_slots].copy() + 0.3     # off the solution
        r = solver.residual(x)
        derived = solver.jacobian(x, r)
        propagate, solver.propagate = solver.propagate, None
        differenced = solver.jacobian(x, r)
        solver.propagate = propagate
    finally:
        for slave in master.slaves.values():
            slave.free()
    assert derived[0, 0] != -1.0                    # the loop's gain is in it
    np.testing.assert_allclose(derived, differenced, rtol=0, atol=1e-6)


def scenario_text(fmu, c, s, extra='algebraic_loops = "solve"'):
    """a: y = u^2 + c + s t; b: y = u; a loop through both."""
    return f'''connections = ["a.y -> b.u", "b.y -> a.u"]
[experiment]
stop_time = 0.1
step = 0.02
{extra}
[components.a]
fmu = "{fmu}"
parameters = {{ a = 1.0, k = 0.0, c = {c}, s = {s} }}
[components.b]
fmu = "{fmu}"
'''


def test_a_loop_with_no_solution_stops_the_run_naming_it(loop_fmus, tmp_path):
    """x = x^2 + 0.2 + t has a root while 0.2 + t <= 1/4: at 0.06 s it has none. The
    run stops there in one line (the loop's ports, the time, the residual), exit 1,
    and the rows of 0, 0.02 and 0.04 s are written."""
    scenario = tmp_path / "noroot.toml"
    scenario.write_text(scenario_text(loop_fmus["fd"], 0.2, 1.0))
    out = tmp_path / "noroot.csv"
    p = orchestrator_cli("run", scenario, "--output-file", out)
    assert p.returncode == 1, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith(f"error: {scenario}: algebraic loop a.y -> b.u -> b.y "
                               "-> a.u -> a.y not solved at t=0.06 s: smallest "
                               "residual 0.01 (")      # min of x^2 - x + 0.26: 0.01
    assert lines[0].endswith("(Newton, damped fixed point, Newton again, at most 50 "
                             "iterations each; loop_tolerance 1e-10)")
    rows = read_csv(str(out))
    assert list(rows["time"]) == [0.0, 0.02, 0.04]
    t = rows["time"]
    assert np.max(np.abs(rows["b.y"] - (1 - np.sqrt(1 - 4 * (0.2 + t))) / 2)) <= 1e-9


def test_loops_are_refused_by_default_and_integer_loops_always(loop_fmus):
    system = two_in_a_loop(loop_fmus["fd"], {}, {})
    with pytest.raises(AlgebraicLoopError, match=r"algebraic loop: a\.y -> b\.u -> b\.y "
                       r"-> a\.u -> a\.y \(\[experiment\] algebraic_loops = \"solve\""):
        run(System(**{**system.__dict__,
                      "experiment": Experiment(stop_time=0.1, step=0.01)}))
    integer = two_in_a_loop(loop_fmus["int"], {}, {})
    with pytest.raises(AlgebraicLoopError, match=r"^<test>: algebraic loop a\.y -> .*: "
                       r"a\.u is Integer; only loops of Real ports are solved"):
        run(integer)


def test_the_loop_settings_are_checked_and_travel_through_ssp(loop_fmus, tmp_path):
    scenario = tmp_path / "bad.toml"
    scenario.write_text(scenario_text(loop_fmus["fd"], 0.0, 0.0,
                                      'algebraic_loops = "maybe"'))
    with pytest.raises(ScenarioError, match=r"bad\.toml: \[experiment\] algebraic_loops "
                       r"must be one of 'refuse', 'solve', not 'maybe'"):
        load(scenario)
    scenario.write_text(scenario_text(loop_fmus["fd"], 0.0, 0.0,
                                      'algebraic_loops = "solve"\nloop_iterations = 0'))
    with pytest.raises(ScenarioError, match=r"loop_iterations must be a whole number"):
        load(scenario)
    scenario.write_text(scenario_text(loop_fmus["fd"], 0.0, 0.0,
                                      'algebraic_loops = "solve"\nloop_tolerance = 1e-12\n'
                                      'loop_iterations = 7'))
    system = load(scenario)
    exported = ssp.export(system, tmp_path / "loop.ssp")
    with load_system(exported) as back:
        assert back.experiment.algebraic_loops == "solve"
        assert back.experiment.loop_tolerance == 1e-12
        assert back.experiment.loop_iterations == 7
