"""SSP 2.0 out and in (orchestrator/ssp.py): the files we write validate against the
standard's SSP 2.0 schemas (read here straight from the vendored folder), FMI 3.0
components' connectors carry FMI 3.0's own types, the round trip through an SSP 2.0
file gives the TOML run's rows, a bad element is refused in one line naming the file
and the element, and the SSP 1.0 output is byte for byte what the exporter wrote
before SSP 2.0 came (tests/data/ssp1-mixed.ssd, written by main's ssp.export)."""

import zipfile
from pathlib import Path

import pytest
from lxml import etree

import needs
import typed_fmus
from independent import orchestrator_cli
from orchestrator import ssp
from orchestrator.api import run
from orchestrator.scenario import ScenarioError, load
from orchestrator.system import Component, Connection, Experiment, System, Variant

HERE = Path(__file__).resolve().parent
SCENARIOS = HERE.parent / "scenarios"
SCHEMAS = HERE.parent / "orchestrator" / "schema" / "ssp-2.0"
#: FMI 2.0 a -> FMI 3.0 c -> FMI 2.0 b (as tests/test_fmi3.py chains them)
CHAIN = [("a", "y", "c", "u"), ("a", "count", "c", "n_in"), ("a", "flag", "c", "b_in"),
         ("c", "y", "b", "x"), ("c", "n", "b", "count_in"), ("c", "b", "b", "flag_in"),
         ("c", "text", "b", "text_in")]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    needs.program("cc", "gcc")
    out = tmp_path_factory.mktemp("ssp2")
    return {"fmi2": typed_fmus.build_types(out), "fmi3": typed_fmus.build_counter3(out)}


def mixed(fmus):
    """Every construct of our SSP writer in one system: FMI 2.0 and 3.0 components,
    each type, an Enumeration parameter, a linear transformation, a step multiple,
    an order, what to record, a record interval and a variant."""
    return System(
        "mixed", {"a": Component("a", fmus["fmi2"], {"x": 1.5, "count_in": 2,
                                                     "flag_in": True, "label": "A",
                                                     "initial_mode": "Fast"}),
                  "c": Component("c", fmus["fmi3"], {"k": 3.0, "label": "C3"}),
                  "b": Component("b", fmus["fmi2"], step_multiple=2)},
        [Connection(*c) for c in CHAIN[:3]]
        + [Connection("c", "y", "b", "x", 2.0, 0.5, True)]
        + [Connection(*c) for c in CHAIN[4:]],
        Experiment(stop_time=0.02, step=1e-3, order=("a", "c", "b")),
        record=("b.*", "c.y", "c.n", "c.text"), record_interval=2, source="<test>",
        variants={"k4": Variant("k4", "c", None, {"k": 4.0})})


def schema(name):
    return etree.XMLSchema(file=str(SCHEMAS / name))


def ssd_of(path):
    with zipfile.ZipFile(path) as z:
        return z.read("SystemStructure.ssd")


def same_rows(a, b):
    assert a.dtype == b.dtype
    for name in a.dtype.names:
        assert a[name].tolist() == b[name].tolist(), name


def test_ssp2_files_validate_and_type_fmi3_connectors_as_fmi3(fmus, tmp_path):
    root = etree.fromstring(ssd_of(ssp.export(mixed(fmus), tmp_path / "m.ssp", "2.0")))
    checker = schema("SystemStructureDescription.xsd")
    assert checker.validate(root), checker.error_log
    assert root.get("version") == "2.0"
    assert {p.get("version") for p in root.iter(ssp._q("ssv", "ParameterSet"))} == {"2.0"}

    def kinds(component):
        return {c.get("name"): etree.QName(c[0]).localname for c in root.findall(
            f".//ssd:Component[@name='{component}']/ssd:Connectors/ssd:Connector",
            ssp.NS)}
    # the FMI 3.0 component in FMI 3.0's types, the FMI 2.0 ones in FMI 2.0's
    assert kinds("c") == {"u": "Float64", "y": "Float64", "integral": "Float64",
                          "k": "Float64", "n_in": "Int32", "n": "Int32",
                          "b_in": "Boolean", "b": "Boolean", "label": "String",
                          "text": "String"}
    assert kinds("a")["x"] == "Real" and kinds("a")["count"] == "Integer"
    assert kinds("a")["mode"] == "Enumeration"
    k = root.find(".//ssd:Component[@name='c']//ssv:Parameter[@name='k']/ssv:Float64",
                  ssp.NS)
    assert k.get("value") == "3.0"
    # the SSP 1.0 schemas FMPy ships refuse what 2.0 adds: the versions differ here
    with pytest.raises(ScenarioError, match="not valid SSP 1.0: .*ssc:Float64"):
        ssp.validate(root, version="1.0")


def test_case2_round_trip_through_ssp2_gives_the_toml_rows(fmu_dir, tmp_path):
    """export 2.0, import, run: every column of every row as the TOML run's."""
    system = load(SCENARIOS / "case2.toml", fmu_dir)
    path = ssp.export(system, tmp_path / "case2.ssp", "2.0")
    assert schema("SystemStructureDescription.xsd").validate(etree.fromstring(
        ssd_of(path)))
    with ssp.load(path) as back:
        assert back.variants.keys() == system.variants.keys()
        same_rows(run(system, stop_time=0.05).rows, run(back, stop_time=0.05).rows)


def test_mixed_round_trip_through_ssp2_and_its_variant(fmus, tmp_path):
    system = mixed(fmus)
    with ssp.load(ssp.export(system, tmp_path / "m.ssp", "2.0")) as back:
        assert back.components["b"].step_multiple == 2 and back.record_interval == 2
        same_rows(run(system).rows, run(back).rows)
        assert back.variants == system.variants


def test_ssp1_output_is_what_it_was_before_ssp2(fmus, tmp_path):
    """tests/data/ssp1-mixed.ssd: main's ssp.export of mixed() before SSP 2.0 (the
    same bytes for every scenario of scenarios/, compared by hand when it came)."""
    written = ssd_of(ssp.export(mixed(fmus), tmp_path / "m.ssp"))
    assert written == (HERE / "data" / "ssp1-mixed.ssd").read_bytes()


def rewritten(path, out, edit, extra=()):
    """A copy of the SSP at ``path`` with its SystemStructure.ssd edited and the
    ``extra`` members (name, bytes) added."""
    root = etree.fromstring(ssd_of(path))
    edit(root)
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(out, "w") as z:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "SystemStructure.ssd":
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            z.writestr(item, data)
        for name, data in extra:
            z.writestr(name, data)
    return out


def test_an_ssp2_file_with_a_bad_element_is_refused_in_one_line(fmus, tmp_path):
    good = ssp.export(mixed(fmus), tmp_path / "m.ssp", "2.0")

    def bogus(root):
        connector = root.find(".//ssd:Component[@name='c']//ssd:Connector[@name='u']",
                              ssp.NS)
        etree.SubElement(connector, ssp._q("ssd", "Bogus"))
    bad = rewritten(good, tmp_path / "bad.ssp", bogus)
    p = orchestrator_cli("run", bad, "--output-file", tmp_path / "o.csv")
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert p.stderr.startswith(f"error: {bad}: SystemStructure.ssd: not valid SSP 2.0: "
                               "line "), p.stderr
    assert "Element 'ssd:Bogus': This element is not expected" in p.stderr
    assert not (tmp_path / "o.csv").exists()


def test_a_2_0_type_in_a_file_saying_1_0_is_refused(fmus, tmp_path):
    good = ssp.export(mixed(fmus), tmp_path / "m.ssp", "2.0")
    bad = rewritten(good, tmp_path / "v1.ssp", lambda root: root.set("version", "1.0"))
    with pytest.raises(ScenarioError, match=r"not valid SSP 1\.0: line \d+: Element "
                                            r"'ssc:Float64': This element is not"):
        ssp.load(bad)
    other = rewritten(good, tmp_path / "v3.ssp", lambda root: root.set("version", "3.0"))
    with pytest.raises(ScenarioError, match=r"SSP version '3.0' is not supported; this "
                                            r"loader reads SSP 1.0 and 2.0"):
        ssp.load(other)


def test_ssp2_constructs_we_do_not_run_are_refused_by_name(fmus, tmp_path):
    good = ssp.export(mixed(fmus), tmp_path / "m.ssp", "2.0")

    def sliced(root):
        root.find(".//ssd:Connection", ssp.NS).set("startIndices", "1")
    with pytest.raises(ScenarioError, match=r"not supported: array slices in "
                                            r"connections \(startIndices\)"):
        ssp.load(rewritten(good, tmp_path / "slice.ssp", sliced))


def test_an_ssv_file_of_ssp2_is_validated_and_applied(fmus, tmp_path):
    """A parameter file of SSP 2.0 (ssv:Float64) bound by source: its value runs."""
    good = ssp.export(mixed(fmus), tmp_path / "m.ssp", "2.0")
    ssv = (b'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv="'
           + ssp.SSV.encode() + b'" version="2.0" name="p"><ssv:Parameters>'
           b'<ssv:Parameter name="k"><ssv:Float64 value="-1.25"/></ssv:Parameter>'
           b'</ssv:Parameters></ssv:ParameterSet>')
    assert schema("SystemStructureParameterValues.xsd").validate(etree.fromstring(ssv))

    def by_file(root):
        c = root.find(".//ssd:Component[@name='c']", ssp.NS)
        c.remove(c.find("ssd:ParameterBindings", ssp.NS))
        bindings = etree.SubElement(c, ssp._q("ssd", "ParameterBindings"))
        etree.SubElement(bindings, ssp._q("ssd", "ParameterBinding"),
                         source="resources/c.ssv")
    path = rewritten(good, tmp_path / "ssv.ssp", by_file, [("resources/c.ssv", ssv)])
    with ssp.load(path) as back:
        assert back.components["c"].values == {"k": -1.25}
        # the run is the one with the value given inline (c's label back at its start)
        same_rows(run(back).rows, run(mixed(fmus), values={"c.k": -1.25,
                                                           "c.label": "three"}).rows)
    # a 2.0 element in an SSV saying 1.0
    path = rewritten(good, tmp_path / "ssv1.ssp", by_file, [
        ("resources/c.ssv", ssv.replace(b'version="2.0"', b'version="1.0"'))])
    with pytest.raises(ScenarioError, match=r"resources/c.ssv: not valid SSP 1\.0: "
                                            r"line 2: Element 'ssv:Float64'"):
        ssp.load(path)


def test_the_command_line_writes_ssp2_and_says_so(fmu_dir, tmp_path):
    out = tmp_path / "case2.ssp"
    p = orchestrator_cli("export-ssp", SCENARIOS / "case2.toml", "--fmu-dir", fmu_dir,
                         "-o", out, "--ssp-version", "2.0")
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == f"wrote {out} (SSP 2.0, validated against its schemas)"
    assert etree.fromstring(ssd_of(out)).get("version") == "2.0"
    p = orchestrator_cli("export-ssp", "-h")
    assert "default 1.0, as long as libcosim and FMPy (0.3.32) read SSP 1.0 only" in \
        " ".join(p.stdout.split())
