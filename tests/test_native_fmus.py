"""The native FMUs (fmus/native.py): the same models as plain FMI 2.0 co-simulation
FMUs in C, for hosts without Python. Each is checked against its pythonfmu twin: the
same model description, the same numbers alone and in the closed loop, the same
refusals; then what only a native FMU has (FMU state, its sources, no Python in the
host: libcosim and ecos)."""

import csv
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv
from fmpy.validation import validate_fmu

import needs
from fmus.native import NATIVE_MODELS
from independent import (case2_difference_from_libcosim, fmpy_cli, input_table, memoized,
                         refusal)
from orchestrator import scenario as scenario_module
from orchestrator import ssp
from orchestrator.api import run
from orchestrator.scenario import ScenarioError, load
from test_fmu_standalone import controller_inputs, plant_inputs
from test_vehicle_closed_loop import SATURATING_STEP

REPO = Path(__file__).resolve().parent.parent
INPUTS = REPO / "scenarios" / "inputs"
CASE2 = REPO / "scenarios" / "case2.toml"
AXES = ("phi", "theta", "psi")
MODELS = tuple(NATIVE_MODELS)


@pytest.fixture(scope="module")
def native_paths(native_fmu_dir):
    return {m: native_fmu_dir / f"{m}.fmu" for m in MODELS}


# -- the model description: the twin's, generated from the same declarations --------

@pytest.mark.parametrize("model", MODELS)
def test_native_fmu_passes_fmpy_validate(native_paths, model):
    assert validate_fmu(str(native_paths[model])) == []
    cli = fmpy_cli("validate", native_paths[model])   # `python -m fmpy validate`
    assert cli.returncode == 0 and "No problems found" in cli.stdout, cli.stdout


def _ports(md):
    return [(v.name, v.valueReference, v.type, v.causality, v.variability, v.initial,
             v.start, v.unit, v.description, v.declaredType) for v in md.modelVariables]


@pytest.mark.parametrize("model", MODELS)
def test_native_model_description_equals_its_twins(native_paths, fmu_paths, model):
    ours, twin = (read_model_description(str(p)) for p in (native_paths[model],
                                                          fmu_paths[model]))
    assert _ports(ours) == _ports(twin)
    for attribute in ("modelName", "description", "author", "version", "fmiVersion",
                      "variableNamingConvention"):
        assert getattr(ours, attribute) == getattr(twin, attribute), attribute
    assert [(u.name, str(u.baseUnit)) for u in ours.unitDefinitions] == \
        [(u.name, str(u.baseUnit)) for u in twin.unitDefinitions]
    for structure in ("outputs", "initialUnknowns"):
        assert [(u.variable.name, [d.name for d in u.dependencies])
                for u in getattr(ours, structure)] == \
            [(u.variable.name, [d.name for d in u.dependencies])
             for u in getattr(twin, structure)], structure
    de, dt = ours.defaultExperiment, twin.defaultExperiment
    assert (de.startTime, de.stopTime, de.stepSize) == (dt.startTime, dt.stopTime,
                                                        dt.stepSize)
    assert ours.guid != twin.guid
    cs, ct = ours.coSimulation, twin.coSimulation
    assert cs.modelIdentifier == ct.modelIdentifier
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.needsExecutionTool and ct.needsExecutionTool
    with zipfile.ZipFile(native_paths[model]) as z:
        page = z.read("documentation/index.html").decode()
        names = set(z.namelist())
    with zipfile.ZipFile(fmu_paths[model]) as z:
        twin_page = z.read("documentation/index.html").decode()
    table = lambda html: html[html.index("<table>"):html.index("</table>")]  # noqa
    assert table(page) == table(twin_page)
    assert "No Python is needed" in page
    assert "sources/buildDescription.xml" in names and "sources/fmi2_model.c" in names


# -- alone under fmpy.simulate_fmu ------------------------------------------------------

def _mixer_commands(t, thrust, torque):
    """A ramp of thrust from 0 to ``thrust`` N and torques of amplitude ``torque`` N.m
    (the largest saturate the rotors: the priority rule's every branch)."""
    ramp = t / t[-1]
    return input_table(t, {"thrust": thrust * ramp,
                           "u_phi": torque * np.sin(40 * t),
                           "u_theta": -torque * ramp * np.cos(25 * t),
                           "u_psi": 0.5 * torque * np.sin(60 * t + 0.3)})


def _standalone_cases():
    t = np.arange(0.0, 0.3 + 1e-9, 1e-3)
    plant_table = lambda: input_table(t, plant_inputs(t))  # noqa: E731
    ctrl_table = lambda: input_table(t, controller_inputs(t))  # noqa: E731
    hover = lambda: read_csv(str(INPUTS / "controller_hover_measurement.csv"))  # noqa
    torques = lambda: read_csv(str(INPUTS / "plant_torques.csv"))  # noqa: E731
    cases = []
    for model in ("QuadrotorAttitude", "QuaternionAttitude"):
        cases += [(model, "plant_torques.csv", torques, {}),
                  (model, "tests' plant table", plant_table, {"theta0": 0.3,
                                                             "internal_step": 3e-4})]
    for model in ("ASTFTSMC", "ASTSMC", "ASTNTSMC", "CascadedPID"):
        cases += [(model, "controller_hover_measurement.csv", hover, {}),
                  (model, "tests' controller table", ctrl_table,
                   {"input_interpolation": 1}),
                  (model, "tests' controller table", ctrl_table,
                   {"input_interpolation": 2})]
    cases += [("ASTFTSMC", "tests' controller table", ctrl_table,
               {"observer_feedback": False, "lam": 8.0}),
              ("ASTFTSMC", "tests' controller table", ctrl_table,
               {"observer_torque": "applied", "input_interpolation": 1}),
              ("Disturbance", "none", None, {}),
              ("Disturbance", "none", None, {"d2_phi_noise_std": 0.1,
                                             "d2_phi_schedule_n": 2,
                                             "d2_phi_schedule_t1": 0.05,
                                             "d2_phi_schedule_t2": 0.1,
                                             "d2_phi_schedule_A2": 0.3,
                                             "d1_psi_step_time": 0.1,
                                             "d1_psi_step_height": 0.2}),
              ("AttitudeReference", "none", None, {}),
              ("AttitudeReference", "none", None, {"theta_omega": 3.0,
                                                   "psi_offset": 0.2}),
              # thrust up to beyond the rotors' limits, torques that saturate too
              ("Mixer", "commands", lambda: _mixer_commands(t, 0.9, 3e-4),
               {"vehicle": "cf2x_L250"}),
              ("Mixer", "commands", lambda: _mixer_commands(t, 15.0, 0.2), {}),
              # the circle is flown in closed loop below; these are the other kinds
              ("Trajectory", "none", None, {"kind": "hover", "hover_z": 1.5, "yaw": 0.3}),
              ("Trajectory", "none", None, {"kind": "step", "step_time": 0.1,
                                            "step_y1": -2.0}),
              ("Trajectory", "none", None, {"kind": "lissajous", "lissajous_delta": 0.3,
                                            "lissajous_b": 2.0, "lissajous_height": 1.0})]
    return cases


@pytest.mark.parametrize("model, inputs, table, start", _standalone_cases(),
                         ids=lambda v: v if isinstance(v, str) else None)
def test_native_fmu_alone_agrees_with_its_twin(native_paths, fmu_paths, model, inputs,
                                               table, start):
    """1e-12 asked; measured: identical (the compiled kernels both builds run)."""
    kw = dict(stop_time=0.3, output_interval=1e-3, start_values=start)
    if table is not None:
        kw["input"] = table()
    ours = simulate_fmu(str(native_paths[model]), **kw)
    twin = simulate_fmu(str(fmu_paths[model]), **kw)
    assert ours.dtype.names == twin.dtype.names and len(ours) == len(twin) == 301
    for name in ours.dtype.names:
        assert np.max(np.abs(ours[name] - twin[name])) <= 1e-12, name


# -- the closed loop ------------------------------------------------------------------

def test_case2_with_native_fmus_is_the_pythonfmu_run(native_fmu_dir, fmu_dir):
    """Case 2, 20 s, our Gauss-Seidel master: native and pythonfmu FMUs (both on the
    compiled kernels) give the same rows bit for bit (measured)."""
    ours = run(CASE2, fmu_dir=native_fmu_dir)
    twin = run(CASE2, fmu_dir=fmu_dir)
    assert ours.error is None and twin.error is None
    assert len(ours.rows) == 20001
    assert ours.rows.dtype.names == twin.rows.dtype.names
    for name in ours.rows.dtype.names:
        assert np.array_equal(ours.rows[name], twin.rows[name]), name


def _scenario_with(tmp_path, fmus):
    """scenarios/case2.toml with some components' FMUs given by absolute path."""
    text = CASE2.read_text()
    for file, path in fmus.items():
        text = text.replace(f'fmu = "{file}"', f'fmu = "{path.as_posix()}"', 1)
    out = tmp_path / "mixed.toml"
    out.write_text(text)
    return out


@memoized
def pythonfmu_case2(fmu_dir, stop_time):
    """The rows of Case 2 with the pythonfmu FMUs (both mixed runs compare with it)."""
    twin = run(CASE2, fmu_dir=fmu_dir, stop_time=stop_time)
    assert twin.error is None, twin.error
    return twin.rows


@pytest.mark.parametrize("native", ["plant", "controller"])
def test_native_and_pythonfmu_fmus_run_in_one_scenario(native_paths, fmu_dir, tmp_path,
                                                       native):
    file = {"plant": "QuadrotorAttitude", "controller": "ASTFTSMC"}[native]
    mixed = _scenario_with(tmp_path, {f"{file}.fmu": native_paths[file]})
    system = load(mixed, fmu_dir)
    assert system.components[native].fmu == native_paths[file].resolve()
    other = "controller" if native == "plant" else "plant"
    assert system.components[other].fmu.parent == Path(fmu_dir).resolve()
    ours = run(mixed, fmu_dir=fmu_dir, stop_time=1.0)
    twin = pythonfmu_case2(fmu_dir, 1.0)
    assert ours.error is None
    for name in twin.dtype.names:
        assert np.array_equal(ours.rows[name], twin[name]), name


def test_experiment_key_fmus_chooses_the_native_folder(native_fmu_dir, tmp_path,
                                                       monkeypatch):
    monkeypatch.setitem(scenario_module.FMU_BUILDS, "native", native_fmu_dir)
    text = CASE2.read_text().replace('algorithm = "gauss-seidel"',
                                     'algorithm = "gauss-seidel"\nfmus = "native"')
    native = tmp_path / "native.toml"
    native.write_text(text)
    system = load(native)
    assert {c.fmu.parent for c in system.components.values()} == \
        {native_fmu_dir.resolve()}
    # export-ssp packs the chosen build
    archive = ssp.export(system, tmp_path / "native.ssp")
    with zipfile.ZipFile(archive) as z:
        md = z.read("resources/QuadrotorAttitude.fmu")
    (tmp_path / "packed.fmu").write_bytes(md)
    assert not read_model_description(str(tmp_path / "packed.fmu")) \
        .coSimulation.needsExecutionTool
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('fmus = "native"', 'fmus = "c"'))
    with pytest.raises(ScenarioError) as info:
        load(bad)
    message = str(info.value)
    assert str(bad) in message and "fmus" in message and "\n" not in message


def test_fmus_native_takes_an_fmu_without_a_twin_from_the_pythonfmu_build(
        native_fmu_dir, fmu_dir, tmp_path, monkeypatch):
    """`fmus = "native"` loads the vehicle circle, whose variants name third-party FMUs
    with no native build: the five of the stack come from the native folder, the
    variants' from the pythonfmu one (scenario.FALLBACK_BUILDS)."""
    monkeypatch.setitem(scenario_module.FMU_BUILDS, "native", native_fmu_dir)
    monkeypatch.setattr(scenario_module, "FALLBACK_BUILDS",
                        {native_fmu_dir.resolve(): fmu_dir})
    text = (VEHICLE / "circle.toml").read_text()
    assert "fmus = " not in text
    patched = tmp_path / "circle-native.toml"          # next to no FMU
    patched.write_text(text.replace("[experiment]", '[experiment]\nfmus = "native"', 1))
    system = load(patched, None)
    assert {n: c.fmu.parent for n, c in system.components.items()} == \
        {n: native_fmu_dir.resolve() for n in
         ("trajectory", "position", "controller", "mixer", "plant")}
    variants = [c.fmu for v in system.variants.values() for c in v.components.values()]
    variants += [v.fmu for v in system.variants.values() if v.fmu is not None]
    assert {f.name: f.parent for f in variants}["SE3Control.fmu"] == Path(fmu_dir).resolve()
    assert {f.name: f.parent for f in variants}["RotorPyMultirotor.fmu"] == \
        Path(fmu_dir).resolve()


# -- the vehicle stack in closed loop ------------------------------------------------

VEHICLE = REPO / "scenarios" / "vehicle"
#: (scenario, stop time, values): the circle (filter derivatives), the same by
#: flatness, the Crazyflie circle (cf2x_L250: the rpm-polynomial mixer and plant),
#: and a step that saturates the rotors (tests/test_vehicle_closed_loop.py's)
VEHICLE_FLIGHTS = {
    "circle": ("circle.toml", 2.0, {}),
    "circle_flatness": ("circle.toml", 1.0, {"position.derivatives": "flatness"}),
    "circle_crazyflie": ("circle_crazyflie.toml", 2.0, {}),
    "saturating_step": ("hover.toml", 1.5, SATURATING_STEP),
}


@pytest.fixture(scope="module")
def vehicle_native_dir(native_fmu_dir, fmu_dir, tmp_path_factory):
    """The session's pythonfmu FMUs with every native twin in their place (the
    vehicle scenarios' variants name third-party FMUs, which have no native build)."""
    out = tmp_path_factory.mktemp("vehicle-native")
    for fmu in Path(fmu_dir).glob("*.fmu"):
        twin = Path(native_fmu_dir) / fmu.name
        (out / fmu.name).symlink_to(twin if twin.exists() else fmu)
    return out


@pytest.mark.parametrize("flight", VEHICLE_FLIGHTS)
def test_vehicle_stack_with_native_fmus_is_the_pythonfmu_run(vehicle_native_dir, fmu_dir,
                                                             flight):
    """Trajectory -> PositionLoop -> ASTFTSMC -> Mixer -> Multirotor, our
    Gauss-Seidel master: the native twins of all five and the pythonfmu FMUs (both on
    the compiled kernels) give the same rows bit for bit (measured)."""
    scenario, stop, values = VEHICLE_FLIGHTS[flight]
    rows = {}
    for label, folder in (("native", vehicle_native_dir), ("pythonfmu", fmu_dir)):
        system = load(VEHICLE / scenario, folder)
        tools = {name: read_model_description(str(c.fmu)).coSimulation.needsExecutionTool
                 for name, c in system.components.items()}
        assert set(tools) == {"trajectory", "position", "controller", "mixer", "plant"}
        assert set(tools.values()) == {label == "pythonfmu"}, tools
        result = run(system, stop_time=stop, values=values)
        assert result.error is None, result.error
        rows[label] = result.rows
    ours, twin = rows["native"], rows["pythonfmu"]
    assert len(ours) == round(stop / 1e-3) + 1
    assert ours.dtype.names == twin.dtype.names
    for name in ours.dtype.names:
        assert np.array_equal(ours[name], twin[name]), name
    if flight == "saturating_step":
        assert np.max(ours["mixer.saturation"]) > 0


def test_native_trajectory_refuses_minsnap_and_says_why(native_paths, fmu_paths):
    """The min-snap solver (trajectories.MinSnap) is Python only: the native
    Trajectory refuses the kind, its twin runs it."""
    ours = _reasons(refusal(str(native_paths["Trajectory"]), {"kind": "minsnap"}))
    assert ours == ["kind='minsnap' has no native build (its minimum-snap solver is "
                    "Python): use the pythonfmu Trajectory.fmu"]
    twin = simulate_fmu(str(fmu_paths["Trajectory"]), stop_time=0.1,
                        start_values={"kind": "minsnap"})
    assert twin["x_ref"][-1] > 0


# -- refusals -------------------------------------------------------------------------

REFUSALS = [
    ("ASTFTSMC", {"rho1": 1.2}), ("ASTFTSMC", {"a": 1.1, "Jyy": 0.0}),
    ("ASTFTSMC", {"eta": -0.5}), ("ASTFTSMC", {"K1_theta0": -1.0}),
    ("QuadrotorAttitude", {"Jzz": -0.1}), ("QuadrotorAttitude", {"theta0": 1.55}),
    ("Disturbance", {"d2_phi_schedule_n": 2, "d2_phi_schedule_t1": 5.0,
                     "d2_phi_schedule_t2": 5.0}),
    # beyond tests/test_fmus_together.py: every other check, and Python's repr
    ("ASTFTSMC", {"kernel": "fo'o", "l21": -1e-7, "internal_step": 0.0}),
    ("ASTSMC", {"rho1": 0.3, "eps": -1e-07, "K1_psi0": -2.5}),
    ("ASTNTSMC", {"p_over_q": 2.5, "beta_theta": 0.0, "mu": -1e20,
                  "alpha_phi0": -0.001}),
    ("CascadedPID", {"Ki_psi": -3.0, "input_interpolation": 5, "Jxx": -1e-5}),
    ("QuaternionAttitude", {"Jxx": 0.0, "kernel": "x"}),
    ("Disturbance", {"d1_psi_schedule_n": 7, "d2_theta_noise_std": 1.0,
                     "d2_theta_noise_sample_time": 0.0}),
    ("QuadrotorAttitude", {"cos_theta_min": 1.0}),
    ("AttitudeReference", {"kernel": "native"}),
    ("ASTFTSMC", {"observer_torque": "held", "K1_psi0": -1.0}),
    ("Multirotor", {"mass": -1.0, "rotor_direction_2": 0.5, "rotor_speed0_3": -2.0}),
    ("Multirotor", {"vehicle": "bumblebee", "mass": -1.0}),
    ("Multirotor", {"vehicle": "cf2x_L250", "k_d": float("nan"), "z0": float("inf"),
                    "kernel": "x"}),
    ("Multirotor", {"tau_m": 0.0, "thrust_curve": "cubic", "internal_step": -1.0,
                    "rotor_speed_max": -1.0, "g": -9.81, "k_flap": -1e-3}),
    ("Multirotor", {"vehicle": "cf2x_L250", "thrust_curve": "quadratic", "k_eta": 0.0}),
    ("Mixer", {"k_eta": 0.0, "k_m": float("inf"), "rotor_speed_min": -1.0,
               "rotor_speed_max": -2.0, "rotor_direction_3": 0.5, "rotor_y_2": float("nan"),
               "kernel": "x"}),
    ("Mixer", {"vehicle": "bumblebee", "k_eta": 0.0}),
    ("Mixer", {"thrust_curve": "cubic", "k_eta": 0.0}),
    ("Mixer", {"vehicle": "cf2x_L250", "rpm2thrust_2": -1e-10}),
    ("Mixer", {"vehicle": "cf2x_L250", "rpm2torque_1": float("nan")}),
    ("Mixer", {"rotor_direction_1": -1.0, "rotor_direction_3": -1.0, "kernel": "x"}),
    ("Mixer", {"rotor_x_1": 0.5, "rotor_x_3": 0.25}),
    ("PositionLoop", {"mass": -1.0, "kp_y": float("nan"), "kd_z": -1.0,
                      "derivatives": "fd", "filter_zeta": 0.0,
                      "internal_step": float("inf"), "kernel": "x"}),
    ("PositionLoop", {"vehicle": "bumblebee", "mass": -1.0}),
    ("Trajectory", {"kind": "spiral", "yaw": float("nan")}),
    ("Trajectory", {"kind": "circle", "circle_radius_x": float("inf"),
                    "lissajous_A": float("nan"), "kernel": "x"}),
]


def _reasons(error):
    """The logged reasons of a refusal: 'refusing: fmi2ExitInitializationMode at t=0 s
    returned <status>: <message>; <message> ...', without each build's last line."""
    text = str(error)
    assert text.startswith("refusing: fmi2ExitInitializationMode at t=0 s"), text
    messages = text.split(": ", 3)[3].split("; ")
    return [m for m in messages if "parameters refused" not in m
            and "Fatal py exception" not in m]


@pytest.mark.parametrize("model, values", REFUSALS)
def test_native_fmu_refuses_what_its_twin_refuses_with_the_same_reasons(
        native_paths, fmu_paths, model, values):
    ours = _reasons(refusal(str(native_paths[model]), values))
    twin = _reasons(refusal(str(fmu_paths[model]), values))
    assert ours and ours == twin


def test_native_plant_discards_the_step_at_gimbal_lock(native_paths):
    from fmpy.fmi1 import FMICallException
    from orchestrator.slave import FMUError, Slave
    s = Slave(str(native_paths["QuadrotorAttitude"]), "plant")
    try:
        s.initialize(0.0, values={"theta0": 1.45, "u_theta": 0.5})
        with pytest.raises(FMUError) as info:
            for k in range(1000):
                theta_before = s.get(["theta"])[0]
                s.do_step(k * 1e-3, 1e-3)
        assert s.get(["theta"])[0] == theta_before
        with pytest.raises(FMICallException) as status:       # and it keeps refusing
            s._fmu.doStep(s.time, 1e-3)
        assert status.value.status == 2                      # fmi2Discard
    finally:
        s.free()
    message = str(info.value)
    assert "fmi2DoStep" in message and "discard" in message
    assert "gimbal lock at t=0.1251 s" in message and "theta=1.5208" in message


# -- FMU state -----------------------------------------------------------------------

def test_fmu_state_restored_at_5_s_repeats_the_run_to_6_s(native_paths):
    """The four native FMUs of Case 2 coupled by hand (Jacobi, 1 ms): every FMU's
    state saved at t = 5 s, the loop run to 6 s, every state restored, run to 6 s
    again: the same outputs bit for bit; and a serialized state restores the same."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from orchestrator import scenario
    system = scenario.load(CASE2, native_paths["ASTFTSMC"].parent)
    fmus, vrs = {}, {}
    for name, comp in system.components.items():
        md = read_model_description(str(comp.fmu))
        vrs[name] = {v.name: v for v in md.modelVariables}
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(comp.fmu)),
                      modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        for var, value in comp.values.items():
            v = vrs[name][var]
            {"Real": f.setReal, "Integer": f.setInteger,
             "Boolean": f.setBoolean, "String": f.setString}[v.type](
                [v.valueReference], [value])
        fmus[name] = f
    links = [(c.source, vrs[c.source][c.source_variable].valueReference, c.target,
              vrs[c.target][c.target_variable].valueReference) for c in system.connections]

    def exchange():
        values = [fmus[s].getReal([o])[0] for s, o, _, _ in links]
        for (_, _, t, i), v in zip(links, values):
            fmus[t].setReal([i], [v])

    def outputs():
        return [fmus[n].getReal([v.valueReference for v in vrs[n].values()
                                 if v.causality == "output"]) for n in sorted(fmus)]

    def run_to(k0, k1):
        rows = []
        for k in range(k0, k1):
            for f in fmus.values():
                f.doStep(k * 1e-3, 1e-3)
            exchange()
            rows.append(outputs())
        return rows

    for f in fmus.values():
        f.enterInitializationMode()
    exchange()
    for f in fmus.values():
        f.exitInitializationMode()
    exchange()
    try:
        run_to(0, 5000)
        saved = {n: f.getFMUstate() for n, f in fmus.items()}
        first = run_to(5000, 6000)
        for n, f in fmus.items():
            f.setFMUstate(saved[n])
        second = run_to(5000, 6000)
        flat = lambda rows: np.array([x for r in rows for o in r for x in o])  # noqa
        assert len(first) == 1000 and np.array_equal(flat(first), flat(second))
        serialized = {n: f.serializeFMUstate(saved[n]) for n, f in fmus.items()}
        for n, f in fmus.items():
            f.setFMUstate(f.deSerializeFMUstate(serialized[n]))
        assert np.array_equal(flat(first), flat(run_to(5000, 6000)))
        for n, f in fmus.items():
            f.freeFMUstate(saved[n])
    finally:
        for f in fmus.values():
            f.terminate()
            f.freeInstance()


# -- the sources ----------------------------------------------------------------------

def test_native_fmu_recompiles_from_its_sources_with_the_same_results(native_paths,
                                                                      tmp_path):
    """``fmpy compile`` (cmake and the system compiler, from sources/buildDescription.xml)
    rebuilds the binary of an FMU without one; the rebuilt FMU gives the same numbers
    (measured: identical)."""
    needs.program("cmake")
    needs.program("cc", "gcc")
    original = native_paths["ASTFTSMC"]
    stripped = tmp_path / "ASTFTSMC.fmu"
    with zipfile.ZipFile(original) as src, zipfile.ZipFile(stripped, "w") as dst:
        for info in src.infolist():
            if not info.filename.startswith("binaries/"):
                dst.writestr(info, src.read(info))
    p = fmpy_cli("compile", stripped, cwd=tmp_path)   # `python -m fmpy compile`
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    with zipfile.ZipFile(stripped) as z:
        assert any(n.startswith("binaries/") and n.endswith(".so") for n in z.namelist())
    kw = dict(stop_time=0.3, output_interval=1e-3,
              input=read_csv(str(INPUTS / "controller_hover_measurement.csv")))
    ours, rebuilt = simulate_fmu(str(original), **kw), simulate_fmu(str(stripped), **kw)
    for name in ours.dtype.names:
        assert np.array_equal(ours[name], rebuilt[name]), name


def test_build_without_a_c_compiler_builds_the_pythonfmu_fmus_and_says_why(tmp_path):
    env = dict(os.environ, CC=str(tmp_path / "no-such-cc"))
    p = subprocess.run([sys.executable, str(REPO / "build_fmus.py"), "-o",
                        str(tmp_path / "fmus"), "--native-dir", str(tmp_path / "native"),
                        "QuadrotorAttitude"], capture_output=True, text=True, cwd=REPO,
                       env=env)
    assert p.returncode == 0, p.stderr
    skipped = [line for line in p.stdout.splitlines() if "skipped" in line]
    assert len(skipped) == 1 and "native FMUs" in skipped[0] and "no-such-cc" in \
        skipped[0], p.stdout
    assert (tmp_path / "fmus" / "QuadrotorAttitude.fmu").is_file()
    assert not (tmp_path / "native").exists()


# -- other hosts, without Python ----------------------------------------------------------

@pytest.fixture(scope="module")
def native_case2_ssp(native_fmu_dir, tmp_path_factory):
    return ssp.export(load(CASE2, native_fmu_dir),
                      tmp_path_factory.mktemp("native-ssp") / "case2.ssp")


def test_libcosim_runs_the_native_ssp_and_agrees_with_our_jacobi(native_case2_ssp):
    """As tests/test_ssp.py does for the pythonfmu FMUs: angles and torques to 1e-9
    over 2 s against our Jacobi with feedthrough = false (measured: identical)."""
    assert case2_difference_from_libcosim(native_case2_ssp, steps=2000) <= 1e-9


def _ecos():
    """(ecos executable copied into a folder of its own with libtbb.so.12, that
    folder) from the pip packages ecospy and tbb, else skip (fail under CI)."""
    spec = importlib.util.find_spec("ecospy")
    if spec is None:
        needs._missing("ecospy is not installed (pip install ecospy tbb)")
    binaries = Path(spec.origin).parent / "binaries"
    if not (binaries / "ecos").is_file():
        needs._missing(f"ecospy has no ecos executable for this platform in {binaries}")
    tbb = [Path(p) / "libtbb.so.12" for p in (sys.prefix + "/lib",
                                             sys.base_prefix + "/lib")]
    tbb = [p for p in tbb if p.is_file()]
    if not tbb:
        needs._missing("libtbb.so.12 (pip install tbb) is not in the interpreter's lib")
    return binaries, tbb[0]


def _no_python_env(folder):
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME")}
    env["LD_LIBRARY_PATH"] = str(folder)   # libtbb only: no libpython there
    return env


@memoized
def jacobi_as_ecos(ssp_path):
    """Our Jacobi, feedthrough = false, over 1 s of the SSP with the FMUs' defaults
    (as ecos runs it: see below); both ecos tests compare with it."""
    return run(ssp.load(ssp_path), stop_time=1.0, algorithm="jacobi", feedthrough=False,
               values={"controller.input_interpolation": 0}).rows


def test_ecos_simulates_the_native_ssp_without_python(native_case2_ssp, tmp_path):
    """ecos (ecospy's C++ command line) runs the native Case 2 SSP in a subprocess
    with no LD_PRELOAD and no libpython on its library path; its CSV (6 decimals)
    holds the angles of our Jacobi with feedthrough = false. ecos applies none of the
    SSP's inline parameter bindings: the FMUs run with their defaults, which are Case
    2's except the controller's input_interpolation (1 in the scenario, 0 by
    default), so ours runs with that default too."""
    binaries, tbb = _ecos()
    folder = tmp_path / "ecos"
    folder.mkdir()
    for name in ("ecos", "proxyfmu", "libecosc.so"):
        if (binaries / name).is_file():
            shutil.copy(binaries / name, folder / name)
            (folder / name).chmod(0o755)
    shutil.copy(tbb, folder / "libtbb.so.12")
    work = tmp_path / "run"
    work.mkdir()
    p = subprocess.run([str(folder / "ecos"), "simulate", "--path", str(native_case2_ssp),
                        "--stopTime", "1", "--stepSize", "0.001"], cwd=work,
                       capture_output=True, text=True, env=_no_python_env(folder))
    assert p.returncode == 0, (p.returncode, p.stdout[-1000:], p.stderr[-1000:])
    with open(next(work.glob("*.csv"))) as f:
        rows = list(csv.reader(f))
    header = [h.strip() for h in rows[0]]
    theirs = np.array([[float(r[header.index(f"plant::{a}[REAL]")]) for a in AXES]
                       for r in rows[1:]])
    ours = jacobi_as_ecos(native_case2_ssp)
    mine = np.column_stack([ours[f"plant.{a}"] for a in AXES])[:len(theirs)]
    assert len(theirs) == 1000
    assert np.max(np.abs(theirs - mine)) <= 5e-7 + 1e-9     # the CSV's rounding


def test_ecos_angles_at_full_precision_agree_with_our_jacobi(native_case2_ssp,
                                                             tmp_path):
    """ecospy's own API (its C library, in a subprocess with no LD_PRELOAD; the FMUs
    need no Python) reads the angles as doubles: 1.4e-10 rad over 1 s measured against
    our Jacobi with feedthrough = false (ecos sums time as a float: t = 1.0000000000000007
    at the end)."""
    _, tbb = _ecos()
    folder = tmp_path / "lib"
    folder.mkdir()
    shutil.copy(tbb, folder / "libtbb.so.12")
    script = """
import json, sys
from ecospy import EcosSimulation
names = [f"plant::{a}" for a in ("phi", "theta", "psi")]
rows = []
with EcosSimulation(ssp_path=sys.argv[1], step_size=1e-3) as sim:
    sim.init()
    rows.append([sim.get_real(v) for v in names])
    for _ in range(1000):
        sim.step()
        rows.append([sim.get_real(v) for v in names])
json.dump(rows, open(sys.argv[2], "w"))
"""
    out = tmp_path / "ecos.json"
    p = subprocess.run([sys.executable, "-c", script, str(native_case2_ssp), str(out)],
                       capture_output=True, text=True, env=_no_python_env(folder))
    assert p.returncode == 0, (p.returncode, p.stderr[-1000:])
    theirs = np.array(json.loads(out.read_text()))
    ours = jacobi_as_ecos(native_case2_ssp)
    mine = np.column_stack([ours[f"plant.{a}"] for a in AXES])
    assert theirs.shape == mine.shape
    assert np.max(np.abs(theirs - mine)) <= 1e-9
