"""The FMI 3.0 builds of our FMUs (build/fmus-fmi3/: the native models through
fmus/native/fmi3_model.c on top of the FMI 2.0 wrapper). Each is checked against its
native FMI 2.0 twin, read by FMPy: the same variables, the same numbers under
``fmpy simulate`` and through our master (Case 2 bit for bit, alone and mixed with
FMI 2.0 FMUs), the same refusals; then the FMI 3.0 FMU state and its serialization,
and ``export-ssp --fmi 3``. The models without a native build are built with
pythonfmu3 (fmus/pythonfmu3_build.py) and checked against their pythonfmu FMI 2.0
twins: variables, ``simulate_fmu``, and the gust circle through our master, alone
and mixed with pythonfmu FMI 2.0 FMUs."""

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmus import pythonfmu3_build
from fmus.build import FMUS, THIRD_PARTY_FMUS, vehicle_extra_problem
from fmus.model_description import FMI3_TYPES
from fmus.native import NATIVE_MODELS
from independent import fmpy_cli, input_table, memoized, orchestrator_cli, refusal
from orchestrator import scenario as scenario_module
from orchestrator import ssp
from orchestrator.api import run
from orchestrator.scenario import load
from test_native_fmus import _scenario_with, _standalone_cases

REPO = Path(__file__).resolve().parent.parent
CASE2 = REPO / "scenarios" / "case2.toml"
MODELS = tuple(NATIVE_MODELS)
#: the state test's settings that give a model a state that moves under held inputs
STATEFUL_SETTINGS = {"PositionLoop": {"derivatives": "filter"},
                     "Trajectory": {"kind": "circle"}}
#: models whose state moves only after their inputs change (the position loop's filter
#: starts on its inputs): the inputs are doubled before the state is saved
STEPPED_INPUTS = {"PositionLoop"}
#: a static map of its inputs: its outputs cannot move under held inputs
STATELESS = {"Mixer"}


@pytest.fixture(scope="module")
def fmi3_paths(fmi3_fmu_dir):
    return {m: fmi3_fmu_dir / f"{m}.fmu" for m in MODELS}


@pytest.fixture(scope="module")
def fmi2_paths(native_fmu_dir):
    return {m: native_fmu_dir / f"{m}.fmu" for m in MODELS}


# -- the model description: the FMI 2.0 one, as FMI 3.0 ---------------------------------

@pytest.mark.parametrize("model", MODELS)
def test_fmi3_fmu_passes_fmpy_validate(fmi3_paths, model):
    assert validate_fmu(str(fmi3_paths[model])) == []
    cli = fmpy_cli("validate", fmi3_paths[model])     # `python -m fmpy validate`
    assert cli.returncode == 0 and "No problems found" in cli.stdout, cli.stdout


def _variables(md):
    return {v.name: v for v in md.modelVariables}


@pytest.mark.parametrize("model", MODELS)
def test_fmi3_model_description_is_the_fmi2_ones(fmi3_paths, fmi2_paths, model):
    """Every variable of the FMI 2.0 build, as FMPy reads both files: the same value
    reference, causality, variability, initial, start, unit, description, min/max
    and dependencies (by name), its type as FMI 3.0 names it; plus FMI 3.0's
    independent variable time; the capabilities."""
    three, two = _same_variables(fmi3_paths[model], fmi2_paths[model])
    cs = three.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.needsExecutionTool and not cs.hasEventMode


def _same_variables(fmi3_fmu, fmi2_fmu):
    """The FMI 3.0 model description carries the FMI 2.0 one's variables, structure,
    units and default experiment; returns both as FMPy reads them."""
    three = read_model_description(str(fmi3_fmu))
    two = read_model_description(str(fmi2_fmu))
    assert three.fmiVersion == "3.0" and two.fmiVersion == "2.0"
    v3, v2 = _variables(three), _variables(two)
    assert list(v3) == list(v2) + ["time"]
    assert v3["time"].causality == "independent"
    assert v3["time"].valueReference == len(v2)
    for name, old in v2.items():
        new = v3[name]
        assert new.type == FMI3_TYPES[old.type], name
        for key in ("valueReference", "causality", "variability", "initial", "unit",
                    "description", "min", "max"):
            assert getattr(new, key) == getattr(old, key), (name, key)
        assert str(new.start) == str(old.start), name
    experiment = lambda md: md.defaultExperiment and (  # noqa: E731
        md.defaultExperiment.stopTime, md.defaultExperiment.stepSize)
    assert experiment(three) == experiment(two)
    def structure(md, kind):
        return [(u.variable.name, sorted(d.name for d in u.dependencies))
                for u in getattr(md, kind)]
    for kind in ("outputs", "initialUnknowns"):
        assert structure(three, kind) == structure(two, kind), kind
    assert [u.name for u in three.unitDefinitions] == [u.name for u in two.unitDefinitions]
    assert three.guid != two.guid
    return three, two


# -- fmpy simulate: the same numbers as the FMI 2.0 build -------------------------------

@pytest.mark.parametrize("model, inputs, table, start", _standalone_cases(),
                         ids=lambda v: v if isinstance(v, str) else None)
def test_fmi3_fmu_alone_agrees_with_its_fmi2_twin(fmi3_paths, fmi2_paths, model, inputs,
                                                  table, start):
    """FMPy's simulate_fmu of both builds (FMPy drives FMI 3.0 through its own FMI 3
    loop): every output identical (measured; the same C code under both APIs)."""
    kw = dict(stop_time=0.3, output_interval=1e-3, start_values=start)
    if table is not None:
        kw["input"] = table()
    ours = simulate_fmu(str(fmi3_paths[model]), **kw)
    twin = simulate_fmu(str(fmi2_paths[model]), **kw)
    assert ours.dtype.names == twin.dtype.names and len(ours) == len(twin) == 301
    for name in ours.dtype.names:
        assert np.array_equal(ours[name], twin[name]), name


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_simulate_command_runs_each_fmi3_fmu(fmi3_paths, fmi2_paths, model, tmp_path):
    """`fmpy simulate` (the command line, its FMI 3 path) on its default experiment's
    first 0.2 s: its CSV is the FMI 2.0 build's, character for character."""
    texts = []
    for path in (fmi3_paths[model], fmi2_paths[model]):
        out = tmp_path / f"{path.parent.name}.csv"
        p = fmpy_cli("simulate", path, "--stop-time", "0.2", "--output-file", out)
        assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
        texts.append(out.read_text())
    assert texts[0] == texts[1] and len(texts[0].splitlines()) > 100


# -- our master: Case 2 ---------------------------------------------------------------

@memoized
def _case2(fmu_dir, stop_time=None):
    result = run(CASE2, fmu_dir=fmu_dir, stop_time=stop_time)
    assert result.error is None, result.error
    return result.rows


def test_case2_from_fmi3_builds_is_the_fmi2_run(fmi3_fmu_dir, native_fmu_dir):
    """Case 2, 20 s, Gauss-Seidel: the FMI 3.0 builds give the FMI 2.0 builds' rows
    bit for bit (the same kernels: measured identical)."""
    ours, twin = _case2(fmi3_fmu_dir), _case2(native_fmu_dir)
    assert len(ours) == 20001 and ours.dtype == twin.dtype
    for name in ours.dtype.names:
        assert np.array_equal(ours[name], twin[name]), name


@pytest.mark.parametrize("fmi3", [("QuadrotorAttitude", "AttitudeReference"),
                                  ("ASTFTSMC", "Disturbance")], ids=["plant", "controller"])
def test_mixed_fmi2_and_fmi3_case2(fmi3_paths, fmu_dir, tmp_path, fmi3):
    """Two components FMI 3.0 (native), the other two the pythonfmu FMI 2.0 FMUs:
    the pythonfmu run's rows over 1 s, bit for bit."""
    mixed = _scenario_with(tmp_path, {f"{m}.fmu": fmi3_paths[m] for m in fmi3})
    system = load(mixed, fmu_dir)
    versions = {n: read_model_description(str(c.fmu)).fmiVersion
                for n, c in system.components.items()}
    assert sorted(versions.values()) == ["2.0", "2.0", "3.0", "3.0"], versions
    ours = run(mixed, fmu_dir=fmu_dir, stop_time=1.0)
    twin = _case2(fmu_dir, 1.0)
    assert ours.error is None and len(ours.rows) == 1001
    for name in twin.dtype.names:
        assert np.array_equal(ours.rows[name], twin[name]), name


def test_experiment_key_fmus_chooses_the_fmi3_folder(fmi3_fmu_dir, tmp_path, monkeypatch):
    monkeypatch.setitem(scenario_module.FMU_BUILDS, "fmi3", fmi3_fmu_dir)
    toml = tmp_path / "fmi3.toml"
    toml.write_text(CASE2.read_text().replace('algorithm = "gauss-seidel"',
                                              'algorithm = "gauss-seidel"\nfmus = "fmi3"'))
    system = load(toml)
    assert {c.fmu.parent for c in system.components.values()} == {fmi3_fmu_dir.resolve()}


def test_fmi3_fmu_refuses_what_its_fmi2_twin_refuses(fmi3_paths, fmi2_paths):
    """A parameter the law cannot take: fmi3ExitInitializationMode fails with the FMI
    2.0 build's messages (which are the pythonfmu FMU's)."""
    values = {"rho1": 2.0, "Jxx": -1.0}
    messages = [[text for _, text in refusal(path, values).messages]
                for path in (fmi3_paths["ASTFTSMC"], fmi2_paths["ASTFTSMC"])]
    assert messages[0] == messages[1] and any("rho1=2.0" in m for m in messages[0])


# -- what an FMI 3.0 importer calls directly -------------------------------------------

def _instance(path, messages):
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave
    md = read_model_description(str(path))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    fmu.instantiate(loggingOn=True, logMessage=lambda env, status, category, text:
                    messages.append(text.decode()))
    return fmu, _variables(md)


@pytest.mark.parametrize("model", MODELS)
def test_fmi3_fmu_state_restore_and_serialization_repeat_the_run(fmi3_paths, model):
    """Every input held (the i-th at 1e-3 i), 500 steps of 1 ms, the FMU state saved,
    200 more steps; restored, the same 200 steps give the same outputs and time bit
    for bit; so does the state serialized and deserialized (fmi3SerializeFMUState)."""
    messages = []
    fmu, variables = _instance(fmi3_paths[model], messages)
    outputs = [v.valueReference for v in variables.values()
               if v.causality == "output" and v.type == "Float64"]
    time = variables["time"].valueReference
    try:
        # a String parameter that gives the model a state to carry (the position
        # loop's command filter, a moving trajectory): without one their outputs are
        # constant under held inputs, and the restore would prove nothing
        for name, value in STATEFUL_SETTINGS.get(model, {}).items():
            fmu.setString([variables[name].valueReference], [value])
        fmu.enterInitializationMode(startTime=0.0)
        inputs = [v.valueReference for v in variables.values() if v.causality == "input"]
        if inputs:
            fmu.setFloat64(inputs, [1e-3 * (i + 1) for i in range(len(inputs))])
        fmu.exitInitializationMode()

        def steps(k0, k1):
            rows = []
            for k in range(k0, k1):
                fmu.doStep(k * 1e-3, 1e-3)
                rows.append(fmu.getFloat64(outputs + [time]))
            return np.array(rows)

        k0 = 500
        steps(0, k0)
        if model in STEPPED_INPUTS:
            fmu.setFloat64(inputs, [2e-3 * (i + 1) for i in range(len(inputs))])
        saved = fmu.getFMUState()
        first = steps(k0, k0 + 200)
        # time: the last step's end, t + h; and the outputs move
        assert first[-1][-1] == (k0 + 199) * 1e-3 + 1e-3, model
        if model not in STATELESS:
            assert np.ptp(first[:, :-1], axis=0).max() > 0, model
        fmu.setFMUState(saved)
        assert fmu.getFloat64([time]) == [(k0 - 1) * 1e-3 + 1e-3]
        assert np.array_equal(first, steps(k0, k0 + 200))
        restored = fmu.deserializeFMUState(fmu.serializeFMUState(saved))
        fmu.setFMUState(restored)
        assert np.array_equal(first, steps(k0, k0 + 200))
        fmu.freeFMUState(saved)
        fmu.freeFMUState(restored)
    finally:
        fmu.terminate()
        fmu.freeInstance()
    assert messages == []


def test_fmi3_values_of_each_type_read_and_write(fmi3_paths):
    """Int32, Boolean and String through the FMI 3.0 calls: the start values the model
    description declares, then what was set."""
    messages = []
    fmu, variables = _instance(fmi3_paths["ASTFTSMC"], messages)
    vr = {n: variables[n].valueReference for n in
          ("input_interpolation", "observer_feedback", "kernel", "lam")}
    try:
        assert fmu.getInt32([vr["input_interpolation"]]) == \
            [int(variables["input_interpolation"].start)] == [0]
        assert fmu.getBoolean([vr["observer_feedback"]]) == [True]
        assert fmu.getString([vr["kernel"]]) == ["compiled"]
        assert fmu.getFloat64([vr["lam"]]) == [float(variables["lam"].start)]
        fmu.setInt32([vr["input_interpolation"]], [2])
        fmu.setBoolean([vr["observer_feedback"]], [False])
        fmu.setString([vr["kernel"]], ["python"])
        assert fmu.getInt32([vr["input_interpolation"]]) == [2]
        assert fmu.getBoolean([vr["observer_feedback"]]) == [False]
        assert fmu.getString([vr["kernel"]]) == ["python"]
    finally:
        fmu.freeInstance()
    assert messages == []


def test_fmi3_calls_of_another_type_are_refused_by_name(fmi3_paths):
    from fmpy.fmi1 import FMICallException
    messages = []
    fmu, variables = _instance(fmi3_paths["ASTFTSMC"], messages)
    try:
        with pytest.raises(FMICallException):
            fmu.getInt32([variables["lam"].valueReference])
        with pytest.raises(FMICallException):
            fmu.setFloat64([variables["time"].valueReference], [1.0])
        with pytest.raises(FMICallException):
            fmu.getUInt8([0])
    finally:
        fmu.freeInstance()
    vr = variables["lam"].valueReference
    assert messages == [
        f"x: fmi3GetInt32: lam (value reference {vr}) is a Float64, not a Int32",
        f"x: fmi3SetFloat64: time (value reference {len(variables) - 1}) is the "
        "independent variable: it can be got, not set",
        "x: fmi3GetUInt8: Jxx (value reference 0) is a Float64, not a UInt8"], messages


def test_fmi3_fmu_recompiles_from_its_sources_with_the_same_results(fmi3_paths, tmp_path):
    """``fmpy compile`` (cmake, from sources/buildDescription.xml) rebuilds the binary of
    the FMI 3.0 FMU without one; the same numbers (measured: identical)."""
    import needs
    needs.program("cmake")
    original, stripped = fmi3_paths["ASTFTSMC"], tmp_path / "ASTFTSMC.fmu"
    with zipfile.ZipFile(original) as src, zipfile.ZipFile(stripped, "w") as dst:
        for info in src.infolist():
            if not info.filename.startswith("binaries/"):
                dst.writestr(info, src.read(info))
    p = fmpy_cli("compile", stripped, cwd=tmp_path)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    ours, rebuilt = (simulate_fmu(str(f), stop_time=0.2) for f in (original, stripped))
    for name in ours.dtype.names:
        assert np.array_equal(ours[name], rebuilt[name]), name


# -- export-ssp --fmi 3 -----------------------------------------------------------------

def test_export_ssp_fmi3_packs_the_fmi3_builds(fmi3_fmu_dir, native_fmu_dir, tmp_path):
    """`export-ssp --fmi 3` (with the test's build as --fmu-dir): an SSP 1.0 file whose
    components are the FMI 3.0 FMUs, which runs to Case 2's rows; an FMI 2.0 component
    is refused by name."""
    out = tmp_path / "case2-fmi3.ssp"
    p = orchestrator_cli("export-ssp", CASE2, "--fmi", "3", "--fmu-dir", fmi3_fmu_dir,
                         "-o", out)
    assert p.returncode == 0, p.stderr
    with zipfile.ZipFile(out) as z:
        packed = [n for n in z.namelist() if n.endswith(".fmu")]
        assert len(packed) == 7     # the four components and the variants' three
        for name in packed:
            (tmp_path / Path(name).name).write_bytes(z.read(name))
            assert read_model_description(str(tmp_path / Path(name).name)) \
                .fmiVersion == "3.0", name
    with ssp.load(out) as system:
        rows = run(system, stop_time=0.5).rows
    twin = _case2(fmi3_fmu_dir, 0.5)
    for name in twin.dtype.names:
        assert np.array_equal(rows[name], twin[name]), name
    bad = orchestrator_cli("export-ssp", CASE2, "--fmi", "3", "--fmu-dir",
                           native_fmu_dir, "-o", tmp_path / "bad.ssp")
    assert bad.returncode == 1 and not (tmp_path / "bad.ssp").exists()
    assert bad.stderr.strip().endswith(
        "--fmi 3: not FMI 3.0 FMUs: reference (AttitudeReference.fmu, FMI 2.0), "
        "disturbance (Disturbance.fmu, FMI 2.0), plant (QuadrotorAttitude.fmu, FMI 2.0), "
        "controller (ASTFTSMC.fmu, FMI 2.0)"), bad.stderr


# -- the pythonfmu3 builds: the models without a native twin ---------------------------

GUST = REPO / "scenarios" / "vehicle" / "gust.toml"


@pytest.fixture(scope="module")
def pythonfmu3_paths(fmi3_fmu_dir, fmu_dir):
    """model -> (its pythonfmu3 FMI 3.0 build, its pythonfmu FMI 2.0 twin); the
    third-party ones only where the vehicle extra imports (as for FMI 2.0)."""
    if pythonfmu3_build.available():
        pytest.skip(pythonfmu3_build.available())
    models = [m for m in (*FMUS, *THIRD_PARTY_FMUS) if m not in NATIVE_MODELS]
    if vehicle_extra_problem():
        models = [m for m in models if m not in THIRD_PARTY_FMUS]
    return {m: (fmi3_fmu_dir / f"{m}.fmu", fmu_dir / f"{m}.fmu") for m in models}


PYTHONFMU3_MODELS = ("PlantInDegrees", "Wind", "RotorPyMultirotor", "SE3Control",
                     "Mellinger")


def _pythonfmu3(paths, model):
    if model not in paths:
        pytest.skip(f"{model}: not built here ({vehicle_extra_problem()})")
    return paths[model]


@pytest.mark.parametrize("model", PYTHONFMU3_MODELS)
def test_pythonfmu3_build_validates_and_has_its_twins_variables(pythonfmu3_paths, model):
    """fmpy validate; the FMI 2.0 pythonfmu build's variables (names, value
    references, causality, variability, initial, start, unit, dependencies); no FMU
    state (pythonfmu3 0.3.4 would save the variables only, not the slave's state)."""
    three, two = _pythonfmu3(pythonfmu3_paths, model)
    assert validate_fmu(str(three)) == []
    md, _ = _same_variables(three, two)
    cs = md.coSimulation
    assert cs.needsExecutionTool and not cs.hasEventMode
    assert not cs.canGetAndSetFMUstate and not cs.canSerializeFMUstate
    assert md.generationTool.startswith("PythonFMU3 with PythonFMU 0.7.0")


def _t():
    return np.arange(0.0, 0.2 + 1e-9, 1e-3)


#: model -> (input table or None, start values): a gust on each axis, torques about
#: each axis, rotor commands stepping off hover
PYTHONFMU3_CASES = {
    "Wind": (None, {"kind": "gust", "gust_shape": "1-cosine", "gust_onset_x": 0.02,
                    "gust_length_x": 0.1, "gust_onset_y": 0.05, "gust_amplitude_y": -2.0,
                    "gust_onset_z": 0.0, "gust_length_z": 0.3}),
    "PlantInDegrees": (lambda: input_table(_t(), {
        "tau_x_mNm": 50 * np.sin(30 * _t()), "tau_y_mNm": -20 * _t(),
        "tau_z_mNm": 10 * np.cos(20 * _t())}), {}),
    "RotorPyMultirotor": (lambda: input_table(_t(), {
        f"rotor_speed_cmd_{i}": 469.2042233735731 + 40 * i * np.sin(10 * i * _t())
        for i in range(1, 5)}), {"vehicle": "hummingbird", "z0": 1.0}),
}


@pytest.mark.parametrize("model", PYTHONFMU3_CASES)
def test_pythonfmu3_build_alone_is_its_fmi2_twin(pythonfmu3_paths, model):
    """FMPy's simulate_fmu (its FMI 3 co-simulation loop against its FMI 2 one), 0.2 s
    with the same inputs: every output of the pythonfmu FMI 2.0 build, bit for bit
    (measured identical: the same Python class and kernels)."""
    three, two = _pythonfmu3(pythonfmu3_paths, model)
    table, start = PYTHONFMU3_CASES[model]
    kw = dict(stop_time=0.2, output_interval=1e-3, start_values=start)
    if table is not None:
        kw["input"] = table()
    ours, twin = simulate_fmu(str(three), **kw), simulate_fmu(str(two), **kw)
    assert ours.dtype.names == twin.dtype.names and len(ours) == len(twin) == 201
    for name in ours.dtype.names:
        assert np.array_equal(ours[name], twin[name]), name
    moving = [n for n in ours.dtype.names if n != "time" and np.ptp(ours[n]) > 0]
    assert moving, "the case moves no output"


def _gust(tmp_path, name, edit):
    toml = tmp_path / f"{name}.toml"
    # the gust on x from 0.1 s (gust.toml's starts at 2 s)
    toml.write_text(edit(GUST.read_text().replace("gust_onset_x = 2.0",
                                                   "gust_onset_x = 0.1", 1)))
    result = run(toml, stop_time=0.5)
    assert result.error is None, result.error
    assert len(result.rows) == 501
    versions = {n: read_model_description(str(c.fmu)).fmiVersion
                for n, c in load(toml).components.items()}
    return result.rows, versions


def test_gust_circle_through_our_master_with_the_fmi3_wind(pythonfmu3_paths, fmi3_fmu_dir,
                                                           fmu_dir, tmp_path,
                                                           monkeypatch):
    """scenarios/vehicle/gust.toml (the circle in wind) with ``fmus = "fmi3"``: every
    component FMI 3.0 (the Wind pythonfmu3's), 0.5 s through our master, gives the
    rows of the same run with the Wind from the pythonfmu FMI 2.0 build (the others
    FMI 3.0); and the mixed run, every other component the pythonfmu FMI 2.0 build and
    the Wind pythonfmu3's FMI 3.0 one, the rows of the all-pythonfmu run: both
    pythonfmu runtimes instantiated in one process, bit for bit."""
    wind3, wind2 = _pythonfmu3(pythonfmu3_paths, "Wind")
    monkeypatch.setitem(scenario_module.FMU_BUILDS, "fmi3", fmi3_fmu_dir)
    monkeypatch.setitem(scenario_module.FMU_BUILDS, "python", fmu_dir)
    fmi3 = lambda text: text.replace(  # noqa: E731
        'algorithm = "gauss-seidel"', 'algorithm = "gauss-seidel"\nfmus = "fmi3"', 1)
    wind = lambda path: lambda text: text.replace(  # noqa: E731
        'fmu = "Wind.fmu"', f'fmu = "{path.as_posix()}"', 1)
    ours, v_ours = _gust(tmp_path, "fmi3", fmi3)
    twin, v_twin = _gust(tmp_path, "fmi3_wind2", lambda text: wind(wind2)(fmi3(text)))
    mixed, v_mixed = _gust(tmp_path, "mixed", wind(wind3))
    python, v_python = _gust(tmp_path, "python", lambda text: text)
    assert set(v_ours.values()) == {"3.0"} and len(v_ours) == 6
    assert v_twin["wind"] == "2.0" and v_mixed["wind"] == "3.0"
    assert sorted(v_mixed.values()) == ["2.0"] * 5 + ["3.0"]
    assert set(v_python.values()) == {"2.0"}
    # MIL-F-8785C's rise 3/2 (1 - cos(pi (t - 0.1) / 0.5)) at 0.5 s: 2.7135254915624...
    assert ours["wind.wind_x"][0] == 0
    assert abs(ours["wind.wind_x"][-1] - 1.5 * (1 - math.cos(math.pi * 0.8))) < 1e-12
    for name in twin.dtype.names:
        assert np.array_equal(ours[name], twin[name]), name
        assert np.array_equal(mixed[name], python[name]), name


def test_pythonfmu3_build_refuses_what_its_fmi2_twin_refuses(pythonfmu3_paths):
    """A wind kind that does not exist and a ladder of no levels: exit initialization
    fails in both builds with the same messages (the reasons, then each runtime's
    line about the Python exception)."""
    values = {"kind": "storm", "ladder_steps_x": 0}
    messages = [[text for _, text in refusal(path, values).messages]
                for path in _pythonfmu3(pythonfmu3_paths, "Wind")]
    three, two = messages
    assert any("kind='storm' must be one of" in m for m in two), two
    assert three == two
