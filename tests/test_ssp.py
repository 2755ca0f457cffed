"""SSP in and out: the exported file against the SSP 1.0 schema, back into the same
data model and the same result, run by FMPy's SSP runner and by the Open Simulation
Platform's libcosim, and other tools' files with what we do not support named."""

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import needs
from independent import orchestrator_cli, case2_difference_from_libcosim, libcosim_record
from orchestrator import ssp
from orchestrator.api import run
from orchestrator.scenario import ScenarioError, load

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
AXES = ("phi", "theta", "psi")


@pytest.fixture(scope="module")
def case2_ssp(fmu_dir, tmp_path_factory):
    return ssp.export(load(SCENARIOS / "case2.toml", fmu_dir),
                      tmp_path_factory.mktemp("ssp") / "case2.ssp")


def ssd_root(path):
    with zipfile.ZipFile(path) as z:
        return etree.fromstring(z.read("SystemStructure.ssd"))


def test_exported_ssp_validates_and_says_everything(case2_ssp, fmu_dir):
    root = ssd_root(case2_ssp)
    ssp.validate(root)                      # SSP 1.0 schema, as FMPy ships it
    ns = ssp.NS
    with zipfile.ZipFile(case2_ssp) as z:
        names = set(z.namelist())
    for model in ("QuadrotorAttitude", "ASTFTSMC", "Disturbance", "AttitudeReference",
                  "ASTNTSMC", "CascadedPID"):
        assert f"resources/{model}.fmu" in names
    assert len(root.findall(".//ssd:Connection", ns)) == 24
    u = root.find(".//ssd:Component[@name='plant']/ssd:Connectors/"
                  "ssd:Connector[@name='u_phi']/ssc:Real", ns)
    assert u.get("unit") == "N.m"
    assert root.find(".//ssd:Units/ssc:Unit[@name='N.m']/ssc:BaseUnit", ns).attrib == \
        {"kg": "1", "m": "2", "s": "-2"}
    p = root.find(".//ssd:Component[@name='controller']//ssv:Parameter"
                  "[@name='input_interpolation']/ssv:Integer", ns)
    assert p.get("value") == "1"
    assert root.find("ssd:DefaultExperiment", ns).get("stopTime") == "20.0"
    # every bound parameter is also a typed connector of kind parameter (SSP 1.0
    # 5.3.3: bindings address connectors), with the unit of its FMU variable
    toml = load(SCENARIOS / "case2.toml", fmu_dir)
    for name, comp in toml.components.items():
        element = root.find(f".//ssd:Component[@name='{name}']", ns)
        kinds = {c.get("name"): c.get("kind")
                 for c in element.findall("ssd:Connectors/ssd:Connector", ns)}
        for var in comp.values:
            assert kinds.get(var) == "parameter", (name, var)
    theta0 = root.find(".//ssd:Component[@name='plant']/ssd:Connectors/"
                       "ssd:Connector[@name='theta0']/ssc:Real", ns)
    assert theta0.get("unit") == "rad"


def test_reimport_gives_the_same_data_model_and_a_bit_identical_result(case2_ssp,
                                                                       fmu_dir):
    toml = load(SCENARIOS / "case2.toml", fmu_dir)
    back = ssp.load(case2_ssp)
    assert back.name == toml.name and back.experiment == toml.experiment
    assert back.connections == toml.connections and back.record == toml.record
    assert list(back.components) == list(toml.components)
    for name, comp in toml.components.items():
        other = back.components[name]
        assert other.values == comp.values and other.step_multiple == comp.step_multiple
        assert other.fmu.read_bytes() == comp.fmu.read_bytes()
    assert {k: (v.component, v.values) for k, v in back.variants.items()} == \
        {k: (v.component, v.values) for k, v in toml.variants.items()}
    a = run(toml, stop_time=0.3).rows
    b = run(back, stop_time=0.3).rows
    assert a.dtype.names == b.dtype.names
    for name in a.dtype.names:
        assert np.array_equal(a[name], b[name]), name


def test_a_transformation_survives_the_round_trip(tmp_path, fmu_paths, probe_fmu):
    scenario = tmp_path / "deg.toml"
    scenario.write_text(f'''
connections = [{{ from = "plant.phi", to = "probe.x", factor = 57.29577951308232, offset = 1.5 }}]
[experiment]
stop_time = 0.002
step = 0.001
algorithm = "jacobi"
[components.plant]
fmu = "{fmu_paths["QuadrotorAttitude"]}"
parameters = {{ phi0 = 0.5 }}
[components.probe]
fmu = "{probe_fmu}"
step_multiple = 2
''')
    system = load(scenario)
    back = ssp.load(ssp.export(system, tmp_path / "deg.ssp"))
    assert back.connections == system.connections and back.connections[0].transform
    assert back.components["probe"].step_multiple == 2
    assert back.experiment.algorithm == "jacobi"


def test_fmpy_ssp_runner_runs_the_file_and_differs_as_documented(fmu_dir, tmp_path):
    """FMPy's runner (fmpy.ssp.simulation, 0.3.32) ignores the file's parameter
    bindings and transformations, starts connections at 0 and labels each row with
    its step's start: so the robustness test's plant starts at the FMU default
    theta0 = 0.1, not at the bound 0.5 our master applies."""
    path = ssp.export(load(SCENARIOS / "robustness.toml", fmu_dir), tmp_path / "rob.ssp")
    p = subprocess.run([sys.executable, "-m", "fmpy.ssp.simulate", str(path),
                        "--stop-time", "0.01"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    from fmpy.ssp.simulation import simulate_ssp
    theirs = simulate_ssp(str(path), stop_time=0.01, step_size=1e-3)
    ours = run(ssp.load(path), stop_time=0.01).rows
    assert ours["plant.theta"][0] == 0.5
    assert abs(theirs["plant.theta"][0] - 0.1) < 1e-3     # after one step from 0.1
    assert theirs["time"][0] == 0.0 and len(theirs) == 10 and len(ours) == 11


def test_libcosim_runs_our_ssp_and_agrees_with_our_jacobi(case2_ssp):
    """The Open Simulation Platform's libcosim (libcosimpy) runs the exported Case 2
    with its fixed-step algorithm: every slave steps, then every output is read and
    every input set. Its observer samples after that exchange's reads, before the
    inputs are set, so a feedthrough output (the torque) carries the previous
    point's inputs. Our Jacobi with feedthrough = false exchanges and records the
    same way, and time is counted in nanoseconds by both: the plant's angles and the
    torques agree to 1e-9 over 2 s (measured: identical)."""
    assert case2_difference_from_libcosim(case2_ssp, steps=2000) <= 1e-9


def _edit_ssd(case2_ssp, tmp_path, edit):
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(case2_ssp) as z:
        z.extractall(folder)
    ssd = folder / "SystemStructure.ssd"
    tree = etree.parse(str(ssd))
    edit(tree.getroot())
    tree.write(str(ssd), xml_declaration=True, encoding="UTF-8")
    return ssd


def test_an_ssd_in_a_folder_with_an_ssv_and_a_prefix_is_read(case2_ssp, tmp_path):
    """Another tool's layout: the plant's parameters in a .ssv file with a prefix."""
    ns = ssp.NS

    def move_to_ssv(root):
        plant = root.find(".//ssd:Component[@name='plant']", ns)
        bindings = plant.find("ssd:ParameterBindings", ns)
        plant.remove(bindings)
        b = etree.SubElement(etree.SubElement(plant, f"{{{ssp.SSD}}}ParameterBindings"),
                             f"{{{ssp.SSD}}}ParameterBinding", source="plant.ssv",
                             prefix="plant.")
        plant.insert(1, b.getparent())
    ssd = _edit_ssd(case2_ssp, tmp_path, move_to_ssv)
    (ssd.parent / "plant.ssv").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
        'SystemStructureParameterValues" version="1.0" name="p"><ssv:Parameters>'
        '<ssv:Parameter name="plant.theta0"><ssv:Real value="0.25"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet>')
    system = ssp.load(ssd)
    assert system.components["plant"].values == {"theta0": 0.25}
    assert run(system, stop_time=0.002).rows["plant.theta"][0] == 0.25


def test_what_we_do_not_support_is_named(case2_ssp, tmp_path):
    ns = ssp.NS

    def add_unsupported(root):
        elements = root.find("ssd:System/ssd:Elements", ns)
        etree.SubElement(elements, f"{{{ssp.SSD}}}System", name="inner")
        binding = root.find(".//ssd:Component[@name='plant']//ssd:ParameterBinding", ns)
        etree.SubElement(binding, f"{{{ssp.SSD}}}ParameterMapping")
    ssd = _edit_ssd(case2_ssp, tmp_path, add_unsupported)
    with pytest.raises(ScenarioError) as info:
        ssp.load(ssd)
    text = str(info.value)
    assert "not supported" in text and "nested ssd:System" in text
    assert "ssd:ParameterMapping" in text


def test_a_file_without_our_annotation_needs_a_step(case2_ssp, tmp_path):
    def drop_annotation(root):
        default = root.find("ssd:DefaultExperiment", ssp.NS)
        default.remove(default.find("ssd:Annotations", ssp.NS))
    ssd = _edit_ssd(case2_ssp, tmp_path, drop_annotation)
    with pytest.raises(ScenarioError, match="pass --step"):
        ssp.load(ssd)
    system = ssp.load(ssd, step=2e-3)
    assert system.experiment.step == 2e-3 and system.experiment.algorithm == "gauss-seidel"
    p = orchestrator_cli("run", str(ssd), "--step",
                         "0.002", "--stop-time", "0.01", "--output-file",
                         str(tmp_path / "o.csv"))
    assert p.returncode == 0, p.stderr


def test_export_ssp_command(tmp_path, fmu_dir):
    out = tmp_path / "c1.ssp"
    p = orchestrator_cli("export-ssp",
                         str(SCENARIOS / "case1.toml"), "-o", str(out), "--fmu-dir",
                         str(fmu_dir))
    assert p.returncode == 0 and "validated" in p.stdout, p.stderr
    ssp.validate(ssd_root(out))


# a plain exit: our FMUs reset pythonfmu's state before the C exit handlers, which
# otherwise used it after free ("corrupted double-linked list"; astftsmc/pythonfmu_exit.py)
SIMULATE = """
import sys
from fmpy import simulate_fmu
from fmpy.util import write_csv
write_csv(sys.argv[2], simulate_fmu(sys.argv[1], stop_time=0.3, output_interval=1e-3))
"""


def test_the_closed_loop_as_one_container_fmu_matches_our_jacobi(fmu_dir, tmp_path):
    """fmu-manipulation-toolbox packs Case 2 into one FMU that fmpy.simulate_fmu
    co-simulates; its parallel mode is our Jacobi with feedthrough = false, and the
    angles agree to 1e-9 over 0.3 s (measured 2e-12 at 0.5 s: the container keeps
    its own clock, so rounding differs slightly)."""
    needs.module("fmu_manipulation_toolbox")
    from fmpy.util import read_csv

    from orchestrator import container
    system = load(SCENARIOS / "case2.toml", fmu_dir)
    outputs = [f"plant.{a}" for a in AXES] + [f"controller.u_{a}" for a in AXES]
    fmu = container.build(system, tmp_path / "case2.fmu", outputs)
    out = tmp_path / "container.csv"
    p = subprocess.run([sys.executable, "-c", SIMULATE, str(fmu), str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    theirs = read_csv(str(out))
    ours = run(system, stop_time=0.3, algorithm="jacobi", feedthrough=False).rows
    assert len(theirs) == len(ours) == 301
    for a in AXES:
        assert np.max(np.abs(theirs[f"plant.{a}"] - ours[f"plant.{a}"])) < 1e-9
        assert np.max(np.abs(theirs[f"controller.u_{a}"]
                             - ours[f"controller.u_{a}"])) < 1e-6


def test_a_connection_offset_is_applied_by_us_after_the_round_trip_and_by_libcosim(
        tmp_path, fmu_paths, probe_fmu):
    """x = 2 phi_ref + 0.5 on the connection: the probe's held input is exactly that,
    from the TOML file, from its SSP export re-imported, and under libcosim."""
    scenario = tmp_path / "offset.toml"
    scenario.write_text(f'''
connections = [{{ from = "ref.phi_ref", to = "probe.x", factor = 2.0, offset = 0.5 }}]
[experiment]
stop_time = 0.05
step = 0.001
[components.ref]
fmu = "{fmu_paths["AttitudeReference"]}"
[components.probe]
fmu = "{probe_fmu}"
[recording]
variables = ["ref.phi_ref", "probe.seen"]
''')
    system = load(scenario)
    rows = run(system).rows
    ref = rows["ref.phi_ref"]
    assert np.all(rows["probe.seen"][1:] == 2.0 * ref[1:] + 0.5)
    path = ssp.export(system, tmp_path / "offset.ssp")
    back = run(ssp.load(path)).rows
    assert np.array_equal(back["probe.seen"], rows["probe.seen"])

    theirs = libcosim_record(path, [("probe", "seen")], 50)[:, 0]
    # libcosim steps every slave on the values of the step's start: our Jacobi
    ours = run(system, algorithm="jacobi", feedthrough=False).rows
    assert np.all(ours["probe.seen"][2:] == 2.0 * ref[1:-1] + 0.5)
    assert np.array_equal(np.array(theirs), ours["probe.seen"][1:])
