"""Fuzzing the two loaders with hypothesis: generated and mutated TOML scenarios and
SSP archives either load or raise ScenarioError (the project's own error, one line);
no other exception, and no unpacked folder left behind. 500 examples each when
CI=true, fewer locally."""

import os
import tempfile
import warnings
import zipfile
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from lxml import etree

from orchestrator import ssp
from orchestrator.scenario import ScenarioError, load

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
EXAMPLES = 500 if os.environ.get("CI") == "true" else 40
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=False,
                suppress_health_check=[HealthCheck.too_slow,
                                       HealthCheck.function_scoped_fixture])

INTERESTING = ["plant", "disturbance", "QuadrotorAttitude.fmu", "Disturbance.fmu",
               "../x.fmu", "/etc/passwd", "plant.theta", "plant.theta0",
               "disturbance -> plant", "plant.phi -> plant.u_phi", "gauss-seidel",
               "jacobi", "true", "1e-3", "nan", "inf", "", "a.b", "..", "resources/"]
scalars = st.one_of(st.booleans(), st.integers(), st.integers(-2**70, 2**70),
                    st.floats(), st.text(max_size=12), st.sampled_from(INTERESTING),
                    st.dates(), st.datetimes())
toml_values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3)
                           | st.dictionaries(st.text(max_size=6) | st.sampled_from(
                               INTERESTING), inner, max_size=3), max_leaves=6)

KEY_PATHS = [("name",), ("description",), ("experiment",), ("experiment", "start_time"),
             ("experiment", "stop_time"), ("experiment", "step"),
             ("experiment", "algorithm"), ("experiment", "order"),
             ("experiment", "feedthrough"), ("experiment", "bogus"), ("components",),
             ("components", "plant"), ("components", "plant", "fmu"),
             ("components", "plant", "step_multiple"),
             ("components", "plant", "parameters"),
             ("components", "plant", "parameters", "theta0"),
             ("components", "plant", "parameters", "Jxx"),
             ("components", "disturbance", "fmu"), ("components", "x.y"),
             ("connections",), ("connections", 0), ("recording",),
             ("recording", "variables"), ("variants",), ("variants", "V"),
             ("variants", "V", "component"), ("variants", "V", "fmu"),
             ("variants", "V", "parameters")]


def base_scenario():
    return {"name": "fuzz", "connections": ["disturbance -> plant"],
            "experiment": {"stop_time": 0.01, "step": 0.001},
            "components": {
                "disturbance": {"fmu": "Disturbance.fmu"},
                "plant": {"fmu": "QuadrotorAttitude.fmu", "step_multiple": 1,
                          "parameters": {"theta0": 0.1}}},
            "recording": {"variables": ["plant.theta"]},
            "variants": {"V": {"component": "plant", "parameters": {"theta0": 0.2}}}}


def put(data, path, value):
    node = data
    for key in path[:-1]:
        if isinstance(node, dict):
            node = node.setdefault(key, {})
        elif isinstance(node, list) and isinstance(key, int) and key < len(node):
            node = node[key]
        else:
            return
    last = path[-1]
    if isinstance(node, dict):
        node[last] = value
    elif isinstance(node, list) and isinstance(last, int):
        if last < len(node):
            node[last] = value
        else:
            node.append(value)


def drop(data, path):
    node = data
    for key in path[:-1]:
        node = node.get(key) if isinstance(node, dict) else None
    if isinstance(node, dict):
        node.pop(path[-1], None)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def loads_or_refuses(path, **kwargs):
    """Load; a ScenarioError is a refusal (one line); anything else fails the test."""
    try:
        system = (ssp.load(path, **kwargs) if Path(path).suffix == ".ssp"
                  else load(path, **kwargs))
    except ScenarioError as e:
        assert "\n" not in str(e).strip(), str(e)
        event("refused")
        return None
    system.close()
    event("loaded")
    return system


@FUZZ
@given(changes=st.dictionaries(st.sampled_from(KEY_PATHS), toml_values, max_size=4),
       removed=st.lists(st.sampled_from(KEY_PATHS), max_size=2))
def test_generated_scenarios_load_or_raise_scenario_error(fmu_dir, fuzz_dir, changes,
                                                          removed):
    data = base_scenario()
    for path, value in changes.items():
        put(data, path, value)
    for path in removed:
        drop(data, path)
    try:
        text = tomli_w.dumps(data)
    except (TypeError, ValueError):
        assume(False)
    path = fuzz_dir / "generated.toml"
    path.write_text(text, encoding="utf-8")
    loads_or_refuses(path, fmu_dir=fmu_dir)


mutations = st.lists(st.tuples(st.sampled_from(["insert", "delete", "replace"]),
                               st.floats(0, 1), st.binary(min_size=1, max_size=8)),
                     min_size=1, max_size=4)


def mutate(data: bytes, edits):
    data = bytearray(data)
    for op, where, chunk in edits:
        i = int(where * len(data))
        if op == "insert":
            data[i:i] = chunk
        elif op == "delete":
            del data[i:i + len(chunk)]
        else:
            data[i:i + len(chunk)] = chunk
    return bytes(data)


@FUZZ
@given(edits=mutations)
def test_mutated_scenario_files_load_or_raise_scenario_error(fmu_dir, fuzz_dir, edits):
    path = fuzz_dir / "mutated.toml"
    path.write_bytes(mutate((SCENARIOS / "case2.toml").read_bytes(), edits))
    loads_or_refuses(path, fmu_dir=fmu_dir)


# -- SSP -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def base_ssp(fmu_dir, fuzz_dir):
    scenario = fuzz_dir / "base.toml"
    scenario.write_text(tomli_w.dumps(base_scenario()))
    path = ssp.export(load(scenario, fmu_dir), fuzz_dir / "base.ssp")
    with zipfile.ZipFile(path) as z:
        members = {i.filename: z.read(i) for i in z.infolist()}
    return members


@pytest.fixture(scope="module")
def private_tmp(tmp_path_factory):
    """A $TMPDIR for the SSP fuzzing: whatever a load unpacks must be gone after it."""
    return tmp_path_factory.mktemp("TMPDIR")


ATTRIBUTES = ["name", "source", "value", "startElement", "startConnector",
              "endElement", "endConnector", "factor", "offset", "startTime", "stopTime",
              "step", "algorithm", "feedthrough", "stepMultiple", "kind", "unit", "type",
              "version", "prefix", "label", "component", "variable", "implementation"]
ATTRIBUTE_VALUES = st.one_of(st.text(max_size=12), st.sampled_from(
    INTERESTING + ["resources/QuadrotorAttitude.fmu", "../../etc/passwd", "INF", "NaN",
                   "-1", "0", "1.5", "2147483648", "file:///etc/passwd", "p.ssv",
                   "resources/../resources/Disturbance.fmu"]))
xml_edits = st.lists(st.one_of(
    st.tuples(st.just("set"), st.integers(0, 200), st.sampled_from(ATTRIBUTES),
              ATTRIBUTE_VALUES),
    st.tuples(st.just("remove"), st.integers(0, 200), st.none(), st.none()),
    st.tuples(st.just("duplicate"), st.integers(0, 200), st.none(), st.none())),
    min_size=1, max_size=4)
member_names = st.one_of(st.text(min_size=1, max_size=12), st.sampled_from(
    ["../evil", "/abs", "resources", "resources/x/../../../evil", "a\\b", "p.ssv",
     "SystemStructure.ssd", "resources/QuadrotorAttitude.fmu"]))
extra_members = st.lists(st.tuples(member_names, st.sampled_from(["file", "link",
                                                                  "dir"]),
                                   st.binary(max_size=64)), max_size=2)


def _clean(text):
    return "".join(c for c in text if c.isprintable() or c == " ")


def edit_ssd(data, edits):
    root = etree.fromstring(data)
    for op, index, attribute, value in edits:
        elements = list(root.iter())
        element = elements[index % len(elements)]
        if op == "set":
            element.set(attribute, _clean(value))
        elif op == "remove" and element is not root:
            element.getparent().remove(element)
        elif op == "duplicate" and element is not root:
            element.addnext(etree.fromstring(etree.tostring(element)))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8")


def write_ssp(path, members, extras=()):
    with warnings.catch_warnings(), zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        warnings.simplefilter("ignore", UserWarning)     # duplicate names, on purpose
        for name, data in members.items():
            z.writestr(name, data)
        for name, kind, data in extras:
            info = zipfile.ZipInfo(name + ("/" if kind == "dir" else ""))
            if kind == "link":
                info.create_system = 3
                info.external_attr = (0o120777) << 16
            try:
                z.writestr(info, data if kind != "dir" else b"")
            except (ValueError, UnicodeEncodeError):
                pass
    return path


def _load_in_private_tmp(path, private_tmp):
    saved = tempfile.tempdir
    tempfile.tempdir = str(private_tmp)
    try:
        loads_or_refuses(path, step=1e-3)
    finally:
        tempfile.tempdir = saved
    assert [p.name for p in private_tmp.iterdir() if p.name.startswith("astftsmc-ssp-")] \
        == []


@FUZZ
@given(edits=xml_edits, extras=extra_members)
def test_generated_ssps_load_or_raise_scenario_error(base_ssp, fuzz_dir, private_tmp,
                                                     edits, extras):
    members = dict(base_ssp)
    members["SystemStructure.ssd"] = edit_ssd(members["SystemStructure.ssd"], edits)
    path = write_ssp(fuzz_dir / "generated.ssp", members, extras)
    _load_in_private_tmp(path, private_tmp)


@FUZZ
@given(edits=mutations, whole_archive=st.booleans())
def test_mutated_ssps_load_or_raise_scenario_error(base_ssp, fuzz_dir, private_tmp,
                                                   edits, whole_archive):
    path = fuzz_dir / "mutated.ssp"
    if whole_archive:       # the zip itself damaged: headers, directory, data
        write_ssp(path, base_ssp)
        path.write_bytes(mutate(path.read_bytes(), edits))
    else:
        members = dict(base_ssp)
        members["SystemStructure.ssd"] = mutate(members["SystemStructure.ssd"], edits)
        write_ssp(path, members)
    _load_in_private_tmp(path, private_tmp)
