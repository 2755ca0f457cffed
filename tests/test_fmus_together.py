"""The four FMUs as a host sees them: valid model descriptions with honest
dependencies, one process for all of them, separate instances, refused parameters whose
reasons reach the caller, and a hand-coupled closed loop that matches the monolithic
reference."""

import shutil
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from astftsmc.paper import CASE2
from astftsmc.reference_sim import simulate
from fmus.build import FMUS, build_each, build_fmu, core_package_name
from orchestrator.slave import FMUError, Slave

from independent import fmpy_cli, refusal, same_instant_reactions

AXES = ("phi", "theta", "psi")


@pytest.mark.parametrize("model", FMUS)
def test_fmu_passes_fmpy_validate(fmu_paths, model):
    assert validate_fmu(str(fmu_paths[model])) == []
    cli = fmpy_cli("validate", fmu_paths[model])      # `python -m fmpy validate`
    assert cli.returncode == 0, cli.stdout + cli.stderr
    assert "No problems found" in cli.stdout


@pytest.mark.parametrize("model", FMUS)
def test_model_description_declares_units_initial_and_documentation(fmu_paths, model):
    md = read_model_description(str(fmu_paths[model]))
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.causality in ("input", "output") and v.type == "Real" \
                and not v.name.startswith(("K1_", "K2_")):
            assert v.unit in units, (v.name, v.unit)
        if v.causality == "output":
            assert v.initial == "calculated" and v.start is None
        if v.type != "Real":
            assert v.variability in ("fixed", "discrete"), v.name
    assert {u.variable.name for u in md.initialUnknowns} == \
        {v.name for v in md.modelVariables if v.causality == "output"}
    with zipfile.ZipFile(fmu_paths[model]) as z:
        page = z.read("documentation/index.html").decode()
    for v in md.modelVariables:
        assert f"<td>{v.name}</td>" in page
    assert "LD_PRELOAD" in page and "numpy" in page


@pytest.mark.parametrize("model", ["ASTFTSMC", "QuadrotorAttitude"])
def test_declared_dependencies_are_exactly_the_measured_feedthrough(fmu_paths, model):
    """An output declared independent of an input must not react to it within the
    instant, and every declared dependency must really be there (generic state).

    The paper's inertia has Jzz = Jxx + Jyy, which cancels u_theta's dependence on
    dphi exactly (d n1/d dphi = r (Jxx + Jyy - Jzz)); the probe uses a generic J."""
    md = read_model_description(str(fmu_paths[model]))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    rng = np.random.default_rng(3)
    base = {n: float(rng.uniform(0.05, 0.3)) for n in inputs}
    generic_J = dict(Jxx=0.05, Jyy=0.06, Jzz=0.1)
    reacts = same_instant_reactions(str(fmu_paths[model]), inputs, outputs, base,
                                     generic_J)
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    for o in outputs:
        measured = {i for i in inputs if o in reacts[i]}
        assert measured == declared[o], (o, measured ^ declared[o])


def gauss_seidel_by_hand(fmu_paths, stop_time, h, input_interpolation):
    """Sources and plant step first, then the controller with the plant's outputs of
    the step's end (it has direct feedthrough); angles at every communication point."""
    names = dict(plant="QuadrotorAttitude", ctrl="ASTFTSMC", dist="Disturbance",
                 ref="AttitudeReference")
    s = {k: Slave(str(fmu_paths[m]), k) for k, m in names.items()}
    plant_out = ["phi", "theta", "psi", "dphi", "dtheta", "dpsi"]
    ref_out = [f"{d}{ax}_ref" for d in ("", "d", "dd") for ax in AXES]
    dist_out = [f"d{k}_{ax}" for k in (1, 2) for ax in AXES]
    u_out = [f"u_{ax}" for ax in AXES]

    def feed_controller():
        s["ctrl"].set(dict(zip(plant_out, s["plant"].get(plant_out))))
        s["ctrl"].set(dict(zip(ref_out, s["ref"].get(ref_out))))

    def feed_plant():
        s["plant"].set(dict(zip(u_out, s["ctrl"].get(u_out))))
        s["plant"].set(dict(zip(dist_out, s["dist"].get(dist_out))))

    try:
        for slave in s.values():
            slave.setup(0.0, stop_time)
            slave.enter_initialization()
        s["ctrl"].set({"input_interpolation": input_interpolation})
        feed_controller()      # settle the initial values in dependency order
        feed_plant()
        for slave in s.values():
            slave.exit_initialization()
        angles = [s["plant"].get(["phi", "theta", "psi"])]
        for k in range(round(stop_time / h)):
            t = k * h
            for key in ("plant", "dist", "ref"):
                s[key].do_step(t, h)
            feed_controller()
            s["ctrl"].do_step(t, h)
            feed_plant()
            angles.append(s["plant"].get(["phi", "theta", "psi"]))
        return np.array(angles)
    finally:
        for slave in s.values():
            slave.free()


def test_all_four_fmus_in_one_process_close_the_loop_like_the_reference(fmu_paths):
    """All four pythonfmu FMUs share one interpreter and step together; coupled by
    Gauss-Seidel at 1 ms for 1 s with the controller ramping its inputs over each step
    (input_interpolation = 1), the angles follow the monolithic RK4 reference (step
    1e-4) of the same equations to 1e-3 rad. With held inputs the observer chases the
    staircase of samples and the loop drifts several times further: the reason the
    parameter exists."""
    mono = simulate(CASE2, step=1e-4, output_interval=1e-3, stop_time=1.0)
    mono = np.column_stack([mono[ax] for ax in AXES])
    ramped = gauss_seidel_by_hand(fmu_paths, 1.0, 1e-3, input_interpolation=1)
    held = gauss_seidel_by_hand(fmu_paths, 1.0, 1e-3, input_interpolation=0)
    assert ramped.shape == mono.shape
    assert np.all(ramped[0] == mono[0])
    error_ramped = np.max(np.abs(ramped - mono))
    assert error_ramped < 1e-3, error_ramped
    assert np.max(np.abs(held - mono)) > 3 * error_ramped
    bundled = {m.split(".")[0] for m in sys.modules if m.startswith("_astftsmc_")}
    assert len(bundled) >= 4, "each FMU runs its own bundled, hash-named equations"


def test_two_instances_of_one_fmu_keep_their_own_state(fmu_paths):
    a = Slave(str(fmu_paths["QuadrotorAttitude"]), "a")
    b = Slave(str(fmu_paths["QuadrotorAttitude"]), "b")
    try:
        a.initialize(0.0, values={"phi0": 0.3, "u_phi": 0.05})
        b.initialize(0.0, values={"phi0": -0.2, "u_phi": -0.02, "Jxx": 0.1})
        for k in range(100):
            a.do_step(k * 1e-3, 1e-3)
            b.do_step(k * 1e-3, 1e-3)
        # phi'' = u/Jxx (theta = 0 and all rates start at 0 on the other axes)
        pa, pb = a.get(["phi"])[0], b.get(["phi"])[0]
        assert pa == pytest.approx(0.3 + 0.5 * 0.05 / 0.0552 * 0.1 ** 2, rel=1e-9)
        assert pb == pytest.approx(-0.2 - 0.5 * 0.02 / 0.1 * 0.1 ** 2, rel=1e-9)
    finally:
        a.free()
        b.free()


def test_a_build_in_a_process_that_ran_pythonfmu_fmus_has_their_binaries(fmu_paths,
                                                                       tmp_path):
    """pythonfmu's binary puts each FMU's resources/ (a copy of the pythonfmu package,
    without its binaries) first on sys.path, for good; builders spawned by such a
    process (a pytest worker, a notebook) imported pythonfmu.builder from there and
    wrote FMUs without pythonfmu's binary, which no host can load."""
    import fmpy
    s = Slave(str(fmu_paths["Disturbance"]), "d")
    try:
        s.initialize(0.0)
    finally:
        s.free()
    assert any((Path(p) / "slavemodule.txt").is_file() for p in sys.path)
    built = dict(build_each(["Disturbance", "AttitudeReference"], tmp_path,
                            library=None, jobs=2))
    for model, fmu in built.items():
        assert not isinstance(fmu, Exception), fmu
        with zipfile.ZipFile(fmu) as z:
            assert f"binaries/{fmpy.platform}/{model}{fmpy.sharedLibraryExtension}" \
                in z.namelist(), model


def test_fmus_built_from_different_equation_versions_share_a_process(fmu_paths,
                                                                     tmp_path):
    """The collision plan: a plant built from a changed copy of the equations (the
    inertia read as twice its value) bundles another package name, and in one process
    each plant keeps its own equations (pythonfmu issue #228)."""
    import astftsmc
    core = tmp_path / "astftsmc"
    shutil.copytree(Path(astftsmc.__file__).parent, core,
                    ignore=shutil.ignore_patterns("__pycache__"))
    dyn = core / "dynamics.py"
    dyn.write_text(dyn.read_text().replace("b0 = (u_phi - n0) / Jxx",
                                           "b0 = (u_phi - n0) / (2.0 * Jxx)"))
    plant_script = Path(__file__).resolve().parent.parent / "fmus" / "quadrotor_attitude.py"
    assert core_package_name(plant_script, core) != core_package_name(plant_script)
    other = build_fmu("QuadrotorAttitude", tmp_path / "out", core_dir=core)
    a = Slave(str(fmu_paths["QuadrotorAttitude"]), "ours")
    b = Slave(str(other), "changed")
    try:
        for s in (a, b):
            s.initialize(0.0, values={"u_phi": 0.0552, "theta0": 0.0, "psi0": 0.0})
            s.do_step(0.0, 0.1)
        # phi'' = u / Jxx = 1 rad/s^2 for ours, 0.5 for the changed copy
        assert a.get(["dphi"])[0] == pytest.approx(0.1, rel=1e-12)
        assert b.get(["dphi"])[0] == pytest.approx(0.05, rel=1e-12)
    finally:
        a.free()
        b.free()


@pytest.mark.parametrize("model, values, words", [
    ("ASTFTSMC", {"rho1": 1.2}, ["rho1=1.2", "(0.5, 1)"]),
    ("ASTFTSMC", {"a": 1.1, "Jyy": 0.0}, ["a=1.1", "Jyy=0.0"]),
    ("ASTFTSMC", {"eta": -0.5}, ["eta=-0.5", "non-negative"]),
    ("ASTFTSMC", {"K1_theta0": -1.0}, ["K1_theta0=-1.0"]),
    ("QuadrotorAttitude", {"Jzz": -0.1}, ["Jzz=-0.1"]),
    ("QuadrotorAttitude", {"theta0": 1.55}, ["gimbal lock", "theta=1.55"]),
    ("Disturbance", {"d2_phi_schedule_n": 2, "d2_phi_schedule_t1": 5.0,
                     "d2_phi_schedule_t2": 5.0}, ["d2_phi_schedule_t1..t2"]),
])
def test_refused_parameters_reach_the_caller_with_their_reason(fmu_paths, model, values,
                                                               words):
    message = str(refusal(str(fmu_paths[model]), values))
    assert message.startswith("refusing: fmi2ExitInitializationMode at t=0 s")
    for word in words:
        assert word in message, message


def test_plant_stops_at_gimbal_lock_naming_time_and_angle(fmu_paths):
    s = Slave(str(fmu_paths["QuadrotorAttitude"]), "plant")
    try:
        s.initialize(0.0, values={"theta0": 1.45, "u_theta": 0.5})
        theta_before = None
        with pytest.raises(FMUError) as info:
            for k in range(1000):
                theta_before = s.get(["theta"])[0]
                s.do_step(k * 1e-3, 1e-3)
        theta = s.get(["theta"])[0]
        with pytest.raises(FMUError):          # and it keeps refusing
            s.do_step(s.time, 1e-3)
    finally:
        s.free()
    message = str(info.value)
    assert "fmi2DoStep" in message and "gimbal lock at t=0.1251 s" in message
    assert "theta=1.5208" in message
    assert theta == theta_before               # the refused step is discarded whole
    assert abs(np.cos(theta)) >= 0.05


def every_ordered_pair_once(items):
    """A sequence of ``items`` in which every ordered pair (a, b), a != b, follows
    each other exactly once: an Eulerian circuit of the complete directed graph
    (Hierholzer), n (n - 1) + 1 items long."""
    successors = {a: [b for b in items if b != a] for a in items}
    stack, circuit = [items[0]], []
    while stack:
        if successors[stack[-1]]:
            stack.append(successors[stack[-1]].pop())
        else:
            circuit.append(stack.pop())
    return circuit[::-1]


def test_each_fmu_loads_after_another_fmus_folder_is_gone(fmu_paths):
    """fmpy.simulate_fmu deletes its extraction after the run; an FMU simulated after
    it must not look for its bundled modules there (each FMU bundles its own). Every
    ordered pair of FMUs runs in that order once, each run right after the other's
    (one sequence: 133 runs of 12 FMUs rather than 132 separate pairs' 264)."""
    from fmpy import simulate_fmu
    models = list(FMUS)
    sequence = every_ordered_pair_once(models)
    pairs = list(zip(sequence, sequence[1:]))
    assert len(pairs) == len(set(pairs)) == len(models) * (len(models) - 1)
    assert all(a != b for a, b in pairs)
    previous = None
    for model in sequence:
        result = simulate_fmu(str(fmu_paths[model]), stop_time=0.002,
                              output_interval=1e-3)
        assert len(result) == 3, (previous, model)
        previous = model


INPUTS = Path(__file__).resolve().parent.parent / "scenarios" / "inputs"


@pytest.mark.parametrize("model, inputs", [
    ("ASTSMC", "controller_hover_measurement.csv"),
    ("ASTNTSMC", "controller_hover_measurement.csv"),
    ("CascadedPID", "controller_hover_measurement.csv"),
    ("QuaternionAttitude", "plant_torques.csv"),
])
def test_every_other_fmu_runs_under_the_fmpy_command_line(fmu_paths, model, inputs,
                                                          tmp_path):
    """(The first four FMUs: tests/test_fmu_standalone.py.)"""
    from fmpy.util import read_csv
    out = tmp_path / "out.csv"
    p = fmpy_cli("simulate", fmu_paths[model], "--input-file", INPUTS / inputs,
                 "--stop-time", "0.2", "--output-interval", "0.01", "--output-file", out)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = read_csv(str(out))
    assert len(rows) == 21 and all(np.all(np.isfinite(rows[n])) for n in rows.dtype.names)
