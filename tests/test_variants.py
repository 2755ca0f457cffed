"""Variants that remove and add several components and their connections
([variants.NAME] remove / components / connections / order, orchestrator/scenario.py):
each runs as the scenario written out with those components would, and every
mistake is refused in one line naming the variant and what is wrong."""

import numpy as np
import pytest
from orchestrator.api import run
from orchestrator.scenario import ScenarioError, load

from independent import orchestrator_cli


#: Case 2's plant and controller both swapped, every connection given again (the
#: four of Case 2 touch one of them); listed controller first, yet each takes the
#: place of the one it replaces
BOTH = '''
[variants.Both]
remove = ["plant", "controller"]
connections = ["reference -> controller", "disturbance -> plant", "plant -> controller",
               "controller -> plant"]
[variants.Both.components.controller]
fmu = "CascadedPID.fmu"
parameters = { Ka_phi = 2.5, Kr_phi = 10.0, Ki_phi = 5.0 }
[variants.Both.components.plant]
fmu = "QuaternionAttitude.fmu"
parameters = { phi0 = 0.0, theta0 = 0.1, psi0 = 0.1 }
'''


def case2_with(tmp_path, extra, name="case2v"):
    from pathlib import Path
    text = (Path(__file__).parent.parent / "scenarios" / "case2.toml").read_text()
    path = tmp_path / f"{name}.toml"
    path.write_text(text + extra)
    return path


def test_a_variant_replacing_two_components_runs_as_the_scenario_written_out(fmu_dir,
                                                                           tmp_path):
    """Case 2 with plant and controller replaced by a variant gives, column for column
    and bit for bit, the rows of a scenario file that has those FMUs as its plant and
    controller (the same reference and disturbance, the same connections)."""
    system = load(case2_with(tmp_path, BOTH), fmu_dir).with_variant("Both")
    assert list(system.components) == ["reference", "disturbance", "plant", "controller"]
    assert system.components["plant"].fmu.name == "QuaternionAttitude.fmu"
    written = case2_with(tmp_path, "", "written")
    text = written.read_text()
    head, _, _ = text.partition("[components.plant]")
    written.write_text(head + '''
[components.plant]
fmu = "QuaternionAttitude.fmu"
parameters = { phi0 = 0.0, theta0 = 0.1, psi0 = 0.1 }
[components.controller]
fmu = "CascadedPID.fmu"
parameters = { Ka_phi = 2.5, Kr_phi = 10.0, Ki_phi = 5.0 }
''')
    ours = run(system, stop_time=0.3)
    truth = run(written, fmu_dir=fmu_dir, stop_time=0.3)
    assert ours.error is None and truth.error is None
    assert ours.rows.dtype.names == truth.rows.dtype.names
    assert "controller.rate_error_integral_phi" in ours.rows.dtype.names
    for name in truth.rows.dtype.names:
        assert np.array_equal(ours.rows[name], truth.rows[name]), name


def test_a_removed_component_takes_its_connections_and_columns_along(fmu_dir, tmp_path):
    """remove = ["disturbance"] alone: its connection to the plant goes with it (the
    plant's disturbance inputs keep their start value 0) and so do its columns; the
    rest runs as Case 2 with every disturbance amplitude 0."""
    path = case2_with(tmp_path, '\n[variants.Calm]\nremove = ["disturbance"]\n')
    system = load(path, fmu_dir).with_variant("Calm")
    assert not any("disturbance" in (c.source, c.target) for c in system.connections)
    ours = run(system, stop_time=0.3)
    zero = {f"disturbance.d{k}_{ax}_amplitude": 0.0 for k in (1, 2)
            for ax in ("phi", "theta", "psi")}
    truth = run(path, fmu_dir=fmu_dir, stop_time=0.3, values=zero)
    assert ours.error is None and truth.error is None
    assert not any(n.startswith("disturbance.") for n in ours.rows.dtype.names)
    for name in ours.rows.dtype.names:
        assert np.array_equal(ours.rows[name], truth.rows[name]), name


@pytest.mark.parametrize("variant,message", [
    ('remove = ["nope"]',
     "[variants.V] remove: no component 'nope' in the scenario (its components: "
     "reference, disturbance, plant, controller)"),
    ('remove = ["plant", "plant"]', "[variants.V] remove: 'plant' is named twice"),
    ('component = "plant"\nremove = ["controller"]',
     "[variants.V] mixes the two forms of a variant: ['component'] (one component in "
     "its place) with ['remove'] (components removed and added): use one"),
    ('remove = []\n[variants.V.components.plant]\nfmu = "QuaternionAttitude.fmu"',
     "[variants.V].components.plant: the scenario already has a component 'plant': "
     "add it to remove to replace it"),
    ('remove = []', "[variants.V] changes nothing: give remove, components or "
                    "connections"),
    ('remove = ["controller"]\nconnections = ["controller -> plant"]',
     "[variants.V]: connections[0]: no component 'controller'"),
    ('remove = ["controller"]\n[variants.V.components.controller]\nfmu = "Nope.fmu"',
     "[variants.V].components.controller"),
    ('remove = ["controller"]\n[variants.V.components.controller]\nfmu = "CascadedPID.fmu"'
     '\nparameters = { lam = 1.0 }',
     "with [variants.V] in place: [components.controller.parameters]"),
    ('remove = ["reference", "disturbance", "plant", "controller"]',
     "[variants.V] removes every component and adds none"),
    ('remove = "plant"', "[variants.V] remove must be an array of strings"),
])
def test_mistakes_in_a_variant_are_named(fmu_dir, tmp_path, variant, message):
    path = case2_with(tmp_path, f"\n[variants.V]\n{variant}\n")
    with pytest.raises(ScenarioError) as info:
        load(path, fmu_dir)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and message in text, text
    assert "\n" not in text


def test_a_scenario_order_needs_the_variant_s_own(fmu_dir, tmp_path):
    """With [experiment] order, a variant that changes the components must give its
    own (named in the message); one that only reconnects keeps the scenario's."""
    order = 'order = ["reference", "disturbance", "plant", "controller"]\n'
    base = case2_with(tmp_path, "").read_text().replace(
        'algorithm = "gauss-seidel"\n', 'algorithm = "gauss-seidel"\n' + order)
    path = tmp_path / "ordered.toml"
    path.write_text(base + '\n[variants.Calm]\nremove = ["disturbance"]\n')
    with pytest.raises(ScenarioError, match=r"\[variants.Calm\] changes the components, "
                       r"so it needs its own order \(the scenario's \[experiment\] order "
                       r"is \['reference', 'disturbance', 'plant', 'controller'\]\)"):
        load(path, fmu_dir)
    path.write_text(base + '\n[variants.Calm]\nremove = ["disturbance"]\n'
                    'order = ["reference", "plant", "controller"]\n')
    system = load(path, fmu_dir).with_variant("Calm")
    assert system.experiment.order == ("reference", "plant", "controller")
    path.write_text(base + '\n[variants.Cut]\nremove = []\n'
                    'connections = []\n')
    assert load(path, fmu_dir).with_variant("Cut").experiment.order == \
        ("reference", "disturbance", "plant", "controller")


def test_the_command_line_describes_and_runs_it(fmu_dir, tmp_path):
    """describe lists what the variant removes, adds and connects; run --variant runs
    it (result named after it)."""
    path = case2_with(tmp_path, BOTH)
    done = orchestrator_cli("describe", path, "--fmu-dir", fmu_dir, timeout=120)
    assert done.returncode == 0, done.stderr
    assert ("  Both: removes plant, controller; adds controller (CascadedPID.fmu), "
            "plant (QuaternionAttitude.fmu)") in done.stdout
    assert "    connects controller.u_phi -> plant.u_phi" in done.stdout
    out = tmp_path / "both.csv"
    done = orchestrator_cli("run", path, "--fmu-dir", fmu_dir, "--variant", "Both",
                            "--stop-time", "0.05", "--output-file", out, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "controller.rate_error_integral_phi" in out.read_text().splitlines()[0]


def test_it_travels_in_an_ssp_and_runs_the_same(fmu_dir, tmp_path):
    """Exported to SSP (our annotation: m:Remove, m:Component with its FMU and values,
    m:Connection, m:Order) and read back, the variant is the same and runs to the
    same rows, bit for bit."""
    from orchestrator import ssp
    extra = BOTH.replace("[variants.Both]\n", "[variants.Both]\norder = "
                         '["reference", "disturbance", "controller", "plant"]\n') \
        .replace('fmu = "CascadedPID.fmu"\n', 'fmu = "CascadedPID.fmu"\nstep_multiple = 2\n') \
        + '\n[variants.Scaled]\nremove = ["disturbance"]\nconnections = [{ from = ' \
        '"reference.phi_ref", to = "plant.d1_phi", factor = 0.5, offset = 0.25 }]\n'
    toml = load(case2_with(tmp_path, extra), fmu_dir)
    assert toml.variants["Both"].components["controller"].step_multiple == 2
    with ssp.load(ssp.export(toml, tmp_path / "v.ssp")) as back:
        for label in ("Both", "Scaled"):
            a, b = toml.variants[label], back.variants[label]
            assert (a.remove, a.connections, a.order) == (b.remove, b.connections, b.order)
            assert {n: (c.fmu.name, c.values, c.step_multiple) for n, c in
                    a.components.items()} == {n: (c.fmu.name, c.values, c.step_multiple)
                                              for n, c in b.components.items()}
            ours = run(back.with_variant(label), stop_time=0.05)
            truth = run(toml.with_variant(label), stop_time=0.05)
            assert ours.error is None and truth.error is None
            assert ours.rows.dtype.names == truth.rows.dtype.names
            for name in truth.rows.dtype.names:
                assert np.array_equal(ours.rows[name], truth.rows[name]), (label, name)


def test_recorded_names_follow_the_components(fmu_dir, tmp_path):
    """[recording] names of a component removed for good are dropped, those of a
    component put in its place apply to the new one; a variant that leaves nothing
    of the list is refused."""
    recording = '\n[recording]\nvariables = ["plant.phi", "controller.u_*", "disturbance.*"]\n'
    path = case2_with(tmp_path, BOTH + '\n[variants.Calm]\nremove = ["disturbance"]\n'
                      + recording)
    system = load(path, fmu_dir)
    assert system.with_variant("Both").record == system.record
    assert system.with_variant("Calm").record == ("plant.phi", "controller.u_*")
    rows = run(system.with_variant("Both"), stop_time=0.01).rows
    assert rows.dtype.names == ("time", "plant.phi", "controller.u_phi", "controller.u_theta",
                                "controller.u_psi", "disturbance.d1_phi",
                                "disturbance.d1_theta", "disturbance.d1_psi",
                                "disturbance.d2_phi", "disturbance.d2_theta",
                                "disturbance.d2_psi")
    path = case2_with(tmp_path, '\n[variants.Calm]\nremove = ["disturbance"]\n'
                      '\n[recording]\nvariables = ["disturbance.*"]\n')
    with pytest.raises(ScenarioError) as info:
        load(path, fmu_dir)
    assert str(info.value) == (f"{path}: with [variants.Calm] in place: [recording] "
                               "variables name only components the variant removes")


@pytest.mark.parametrize("edit,message", [
    (('<m:Remove component="plant"/>', '<m:Remove component="nope"/>'),
     "variant 'Both': m:Remove names no component: 'nope'"),
    (('<m:Remove component="plant"/>', ''),
     "variant 'Both': m:Component 'plant' is a component it does not remove"),
    (('<m:Connection startElement="plant"', '<m:Connection startElement="nope"'),
     "with [variants.Both] in place: connection nope."),
])
def test_a_broken_variant_in_an_ssp_is_named(fmu_dir, tmp_path, edit, message):
    import zipfile
    from orchestrator import ssp
    archive = ssp.export(load(case2_with(tmp_path, BOTH), fmu_dir), tmp_path / "v.ssp")
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(archive) as z:
        z.extractall(folder)
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    assert edit[0] in text
    ssd.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ScenarioError) as info:
        ssp.load(ssd)
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)


@pytest.mark.parametrize("label", ["\n", " ASTSMC", "", "a\tb"])
def test_a_variant_name_with_control_characters_or_spaces_is_refused_in_one_line(
        tmp_path, label):
    """A variant's name goes into one-line messages, result file names and
    --variant: a newline (which the loader fuzz found: it split a refusal over two
    lines), a tab, surrounding spaces or nothing are refused, the name quoted."""
    escaped = label.replace("\n", "\\n").replace("\t", "\\t")
    path = case2_with(tmp_path, f'\n[variants."{escaped}"]\ncomponent = "controller"\n')
    with pytest.raises(ScenarioError) as info:
        load(path)
    message = str(info.value)
    assert "\n" not in message and f"variant name {label!r}" in message, message
    assert message.startswith(f"{path}: [variants]: ")


def test_a_component_name_with_a_newline_is_refused_in_one_line(tmp_path):
    """The loaders' fuzz found [components."\\n"] refused over two lines: the
    name is quoted where the message shows the table."""
    path = case2_with(tmp_path, '\n[components."\\n"]\nfmu = "Disturbance.fmu"\n')
    with pytest.raises(ScenarioError) as info:
        load(path)
    message = str(info.value)
    assert message == (f"{path}: [components.'\\n']: component name '\\n' must be "
                       "non-empty, without '.', '->', surrounding spaces or control "
                       "characters"), message
