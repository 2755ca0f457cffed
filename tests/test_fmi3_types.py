"""Every FMI 3.0 scalar type hosted (orchestrator/fmitypes.py, exchange.py,
recording.py): a C FMU of our own (tests/fmus/c/fmi3_types.c, compiled here against
the FMI 3.0 headers FMPy ships) with an input and an output of each of Float32,
Float64, Int8, UInt8, Int16, UInt16, Int32, UInt32, Int64, UInt64, Boolean, String,
Binary and Enumeration. Its outputs against FMPy's simulate_fmu at every point and in
each type; the CSV and Parquet files in each type; chains carrying each type through
a second instance (the widenings) and through FMI 2.0 components (Real <-> Float64,
Integer <-> Int32) against a plain computation; the connection rules and the value
checks; the SSP 2.0 round trip; and an FMU with arrays refused, naming every one."""

import json
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from lxml import etree

import needs
import typed_fmus
from independent import orchestrator_cli
from orchestrator import recording, ssp
from orchestrator.api import apply_overrides, run
from orchestrator.master import Master
from orchestrator.scenario import ScenarioError, check, load
from orchestrator.system import Component, Connection, Experiment, System

#: (type, start of the input, extra attributes of the input)
TYPES = [("Float32", "0.1", {}), ("Float64", "0.25", {}), ("Int8", "125", {}),
         ("UInt8", "253", {}), ("Int16", "32765", {"min": "-1000"}),
         ("UInt16", "65533", {"max": "65534"}), ("Int32", "2147483645", {}),
         ("UInt32", "4294967293", {}), ("Int64", "9223372036854775805", {}),
         ("UInt64", "18446744073709551613", {}), ("Boolean", "false", {}),
         ("String", "s", {}), ("Binary", "0a0b", {}),
         ("Enumeration", "2", {"declaredType": "Letter"})]
NAMES = [t for t, _, _ in TYPES]
LETTERS = {"A": 1, "B": 2, "C": 3}
INTEGER_BITS = {"Int8": (8, True), "UInt8": (8, False), "Int16": (16, True),
                "UInt16": (16, False), "Int32": (32, True), "UInt32": (32, False),
                "Int64": (64, True), "UInt64": (64, False)}


def model_description(arrays=False):
    """modelDescription.xml (FMI 3.0) of fmi3_types.c: ``<T>_in`` (value reference
    1 + 4t) and ``<T>_out`` (2 + 4t) of each type; ``arrays``: the arrays of 3 too
    (``<T>_ain``, ``<T>_aout``), which the master refuses."""
    rows, outputs = [], []
    for t, (kind, start, extra) in enumerate(TYPES):
        ports = [("in", 1, start, extra, ""), ("out", 2, None, {}, "")]
        if arrays:
            ports += [("ain", 3, " ".join([start] * 3), extra, '<Dimension start="3"/>'),
                      ("aout", 4, None, {}, '<Dimension start="3"/>')]
        for suffix, offset, value, attrs, inner in ports:
            vr = 1 + 4 * t + offset - 1
            causality = "input" if value is not None else "output"
            a = "".join(f' {k}="{v}"' for k, v in (attrs if value else {}).items())
            if kind == "Enumeration" and value is None:
                a += ' declaredType="Letter"'             # outputs need it too
            if value is not None and kind in ("String", "Binary"):   # Start elements
                inner += f'<Start value="{start}"/>' * (3 if suffix == "ain" else 1)
            elif value is not None:
                a += f' start="{value}"'
            rows.append(f'<{kind} name="{kind}_{suffix}" valueReference="{vr}" '
                        f'causality="{causality}" variability="discrete"{a}>{inner}'
                        f'</{kind}>')
            if causality == "output":
                outputs.append((vr, vr - 1))
    structure = "".join(f'<Output valueReference="{o}" dependencies="{i}"/>'
                        for o, i in outputs) + \
        "".join(f'<InitialUnknown valueReference="{o}"/>' for o, _ in outputs)
    items = "".join(f'<Item name="{n}" value="{v}"/>' for n, v in LETTERS.items())
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription '
            'fmiVersion="3.0" modelName="AllTypes3" '
            'instantiationToken="{3e9e5000-0000-4000-8000-0000000000a3}">'
            '<CoSimulation modelIdentifier="AllTypes3" '
            'canHandleVariableCommunicationStepSize="true"/>'
            f'<TypeDefinitions><EnumerationType name="Letter">{items}</EnumerationType>'
            '</TypeDefinitions><ModelVariables>'
            '<Float64 name="time" valueReference="0" causality="independent" '
            f'variability="continuous"/>{"".join(rows)}</ModelVariables>'
            f'<ModelStructure>{structure}</ModelStructure></fmiModelDescription>')


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    needs.program("cc", "gcc")
    out = tmp_path_factory.mktemp("fmi3types")
    lib = typed_fmus.compile_library(typed_fmus.C_SOURCES / "fmi3_types.c", out,
                                     "AllTypes3")
    pack = typed_fmus.pack
    return {"all": pack(out / "AllTypes3.fmu", model_description(), lib, "AllTypes3",
                        platform=typed_fmus.fmpy.platform_tuple),
            "arrays": pack(out / "Arrays3.fmu", model_description(arrays=True), lib,
                           "AllTypes3", platform=typed_fmus.fmpy.platform_tuple),
            "fmi2": typed_fmus.build_types(out), "out": out}


def passed(kind, x, n):
    """What fmi3_types.c's output of type ``kind`` is for input ``x`` after ``n``
    steps, computed in Python: x + n in the type's own arithmetic."""
    if kind == "Float32":
        return float(np.float32(x) + np.float32(n))
    if kind == "Float64":
        return x + n
    if kind in INTEGER_BITS:
        bits, signed = INTEGER_BITS[kind]
        low = -2 ** (bits - 1) if signed else 0
        return (x + n - low) % 2 ** bits + low
    if kind == "Boolean":
        return x != (n % 2 == 1)
    if kind == "String":
        return f"{x[:40]}#{n}"
    if kind == "Binary":
        return bytes(x[:63]) + bytes([n & 0xFF])
    return x                                        # Enumeration


def start_value(kind, text):
    if kind in ("Float32", "Float64"):
        return float(np.float32(text)) if kind == "Float32" else float(text)
    if kind == "Boolean":
        return text == "true"
    if kind == "String":
        return text
    if kind == "Binary":
        return bytes.fromhex(text)
    return int(text)


def by_hand(fmu, steps=5, h=1e-3):
    """The String and Binary outputs at every point, through FMPy's FMU3Slave."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave
    md = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                      modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    got = {"String_out": [], "Binary_out": []}
    for k in range(steps + 1):
        if k:
            slave.doStep((k - 1) * h, h)
        got["String_out"] += slave.getString([refs["String_out"]])
        got["Binary_out"] += slave.getBinary([refs["Binary_out"]])
    slave.terminate()
    slave.freeInstance()
    return {n: np.array(v + [None], object)[:-1] for n, v in got.items()}


def alone(fmus, stop_time=0.005, values=None):
    return System("alone", {"c": Component("c", fmus["all"], dict(values or {}))}, [],
                  Experiment(stop_time=stop_time, step=1e-3), source="<test>")


def test_every_output_in_its_own_type_equals_fmpy_and_the_c_arithmetic(fmus):
    """5 steps: the 8- to 64-bit integers wrap at the third (their starts are 2 or
    3 below the top); a 64-bit value through a double would be rounded."""
    master = Master(alone(fmus))
    ours = master.run().rows
    assert master.loop_used == "python"
    outputs = [f"{k}_out" for k in NAMES]
    theirs = simulate_fmu(str(fmus["all"]), stop_time=0.005, output_interval=1e-3,
                          output=outputs)
    # FMPy 0.3.32's simulate_fmu records no String or Binary of an FMI 3.0 FMU:
    # those two from FMPy's FMU3Slave, stepped by hand
    assert "String_out" not in theirs.dtype.names
    theirs = {**{n: theirs[n] for n in theirs.dtype.names}, **by_hand(fmus["all"])}
    assert len(ours) == len(theirs["time"]) == 6
    dtypes = {k: ours.dtype[f"c.{k}_out"] for k in NAMES}
    assert {k: (d.kind, d.itemsize) for k, d in dtypes.items() if d.kind != "O"} == {
        "Float32": ("f", 4), "Float64": ("f", 8), "Int8": ("i", 1), "UInt8": ("u", 1),
        "Int16": ("i", 2), "UInt16": ("u", 2), "Int32": ("i", 4), "UInt32": ("u", 4),
        "Int64": ("i", 8), "UInt64": ("u", 8), "Boolean": ("b", 1),
        "Enumeration": ("i", 8)}
    for kind, start, _ in TYPES:
        column = ours[f"c.{kind}_out"].tolist()
        assert column == theirs[f"{kind}_out"].tolist(), kind
        assert column == [passed(kind, start_value(kind, start), n) for n in range(6)], kind
    assert ours["c.Int8_out"].tolist() == [125, 126, 127, -128, -127, -126]
    assert ours["c.UInt64_out"][3] == 0 and ours["c.Int64_out"][2] == 2 ** 63 - 1


def test_the_csv_and_parquet_keep_each_type(fmus, tmp_path):
    """``run --output-file`` to CSV (types in the JSON beside it) and to Parquet
    (Arrow's own types): each reads back as the run's rows, in each type."""
    rows = run(alone(fmus)).rows
    scenario = tmp_path / "all.toml"
    scenario.write_text(f'[experiment]\nstop_time = 0.005\nstep = 0.001\n'
                        f'[components.c]\nfmu = "{fmus["all"]}"\n')
    csv, parquet = tmp_path / "r.csv", tmp_path / "r.parquet"
    for out in (csv, parquet):
        p = orchestrator_cli("run", scenario, "--output-file", out)
        assert p.returncode == 0, p.stderr
    import pyarrow.parquet as pq
    arrow = {f.name: str(f.type) for f in pq.read_schema(parquet)}
    assert arrow["c.Float32_out"] == "float" and arrow["c.UInt64_out"] == "uint64"
    assert arrow["c.Int8_out"] == "int8" and arrow["c.Binary_out"] == "binary"
    assert arrow["c.String_out"] == "string" and arrow["c.Boolean_out"] == "bool"
    types = json.loads(csv.with_suffix(".json").read_text())["columns"]
    assert types["c.UInt16_out"] == "UInt16" and types["c.Binary_out"] == "Binary"
    assert types["c.Float64_out"] == "Real" and types["c.Int32_out"] == "Integer"
    assert '"0a0b05"' in csv.read_text().splitlines()[-1]   # Binary: quoted hex
    for back in (recording.read_csv(csv), recording.read_parquet(parquet)):
        assert back.dtype == rows.dtype
        for name in rows.dtype.names:
            assert back[name].tolist() == rows[name].tolist(), name


class AllTypesModel:
    """fmi3_types.c in Python, for simulate_chain: inputs set, outputs read."""

    def __init__(self):
        self.x = {k: start_value(k, s) for k, s, _ in TYPES}
        self.n = 0

    def outputs(self):
        return {f"{k}_out": passed(k, self.x[k], self.n) for k in NAMES}

    def step(self, h):
        self.n += 1

    def set(self, name, value):
        self.x[name[:-3]] = value


#: (source, output, target, input) between instances of the FMU: each type into
#: itself, or widened (each input fed once: the widenings into one type go to
#: different instances)
SAME = [("a", f"{k}_out", "b", f"{k}_in") for k in NAMES]
WIDER = [("a", f"{s}_out", target, f"{t}_in") for target, pairs in (
    ("b", [("Int8", "Int16"), ("Int16", "Int32"), ("Int32", "Int64"),
           ("UInt8", "UInt16"), ("UInt16", "UInt32"), ("UInt32", "UInt64"),
           ("Float32", "Float64")]),
    ("c", [("UInt8", "Int16"), ("UInt16", "Int32"), ("UInt32", "Int64")]),
    ("d", [("Enumeration", "Int64")])) for s, t in pairs]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("chain", [SAME, WIDER], ids=["same", "widened"])
def test_each_type_through_a_chain(fmus, algorithm, chain):
    names = sorted({c[0] for c in chain} | {c[2] for c in chain})
    system = System("chain", {n: Component(n, fmus["all"]) for n in names},
                    [Connection(*c) for c in chain],
                    Experiment(stop_time=0.005, step=1e-3, algorithm=algorithm),
                    source="<test>")
    check(system)
    rows = run(system).rows
    t, expected = typed_fmus.simulate_chain({n: AllTypesModel() for n in names},
                                            chain, 5, algorithm, True)
    typed_fmus.assert_rows(rows, t, expected)
    assert rows["b.Int64_out"].dtype == np.int64


def test_through_fmi2_components_real_float64_and_integer_int32(fmus):
    """FMI 2.0 Types -> FMI 3.0 -> FMI 2.0 Types: Real <-> Float64, Integer <->
    Int32, Boolean and String both ways, and an FMI 2.0 Integer widened into an
    Int64."""
    chain = [("a", "y", "c", "Float64_in"), ("a", "count", "c", "Int32_in"),
             ("a", "count", "c", "Int64_in"),
             ("a", "flag", "c", "Boolean_in"), ("c", "Float64_out", "b", "x"),
             ("c", "Int32_out", "b", "count_in"), ("c", "Boolean_out", "b", "flag_in"),
             ("c", "String_out", "b", "text_in")]
    a_values = {"x": 1.5, "count_in": 2, "flag_in": True}
    system = System("mixed", {"a": Component("a", fmus["fmi2"], dict(a_values)),
                              "c": Component("c", fmus["all"]),
                              "b": Component("b", fmus["fmi2"])},
                    [Connection(*c) for c in chain],
                    Experiment(stop_time=0.005, step=1e-3), source="<test>")
    rows = run(system).rows
    models = {"a": typed_fmus.TypesModel(**a_values), "c": AllTypesModel(),
              "b": typed_fmus.TypesModel()}
    t, expected = typed_fmus.simulate_chain(models, chain, 5, "gauss-seidel", True)
    typed_fmus.assert_rows(rows, t, expected)
    assert rows["c.Int32_out"].dtype == np.int32 and rows["b.count"].dtype == np.int32


@pytest.mark.parametrize("source, target, words", [
    ("Int16_out", "Int8_in", "c.Int16_out is Int16 but d.Int8_in is Int8"),
    ("UInt64_out", "Int64_in", "c.UInt64_out is UInt64 but d.Int64_in is Int64"),
    ("Int8_out", "UInt16_in", "c.Int8_out is Int8 but d.UInt16_in is UInt16"),
    ("Float64_out", "Float32_in", "c.Float64_out is Float64 but d.Float32_in is Float32"),
    ("Int64_out", "Enumeration_in", "c.Int64_out is Int64 but d.Enumeration_in is "
                                    "Enumeration"),
    ("Binary_out", "String_in", "c.Binary_out is Binary but d.String_in is String"),
])
def test_a_narrowing_or_foreign_connection_is_refused(fmus, source, target, words):
    system = System("bad", {"c": Component("c", fmus["all"]),
                            "d": Component("d", fmus["all"])},
                    [Connection("c", source, "d", target)],
                    Experiment(stop_time=0.005, step=1e-3), source="<test>")
    with pytest.raises(ScenarioError, match=words):
        check(system)


@pytest.mark.parametrize("var, value, words", [
    ("Int8_in", 128, r"Int8_in = 128 is outside the range of an Int8 \(-128 to 127\)"),
    ("UInt64_in", -1, r"UInt64_in = -1 is outside the range of an UInt64 "
                      r"\(0 to 18446744073709551615\)"),
    ("UInt64_in", 2 ** 64, "UInt64_in = 18446744073709551616 is outside the range"),
    ("Int16_in", -1001, r"Int16_in = -1001 is below its minimum -1000"),
    ("UInt16_in", 65535, r"UInt16_in = 65535 is above its maximum 65534"),
    ("Float32_in", 1e39, r"Float32_in = 1e\+39 is outside the range of a Float32"),
    ("Enumeration_in", "D", r"Enumeration_in = 'D' is not an item of its Enumeration"),
    ("Int32_in", 1.5, "Int32_in is Int32, not a number"),
])
def test_values_are_checked_against_each_type(fmus, var, value, words):
    with pytest.raises(ScenarioError, match=words):
        apply_overrides(alone(fmus), values={f"c.{var}": value})


def test_values_of_each_type_are_set(fmus):
    values = {"Int64_in": -2 ** 63, "UInt64_in": 2 ** 64 - 1, "Float32_in": 1.5,
              "Enumeration_in": "C", "Int8_in": -128, "String_in": "hello"}
    rows = run(alone(fmus, values=values)).rows
    assert rows["c.Int64_out"].tolist()[:2] == [-2 ** 63, -2 ** 63 + 1]
    assert rows["c.UInt64_out"].tolist()[:2] == [2 ** 64 - 1, 0]
    assert rows["c.Float32_out"].tolist()[:2] == [1.5, 2.5]
    assert rows["c.Enumeration_out"].tolist()[0] == 3
    assert rows["c.String_out"].tolist()[1] == "hello#1"


def test_an_fmu_with_arrays_is_refused_naming_every_one(fmus, tmp_path):
    scenario = tmp_path / "arrays.toml"
    scenario.write_text(f'[experiment]\nstop_time = 0.01\nstep = 0.001\n'
                        f'[components.c]\nfmu = "{fmus["arrays"]}"\n')
    with pytest.raises(ScenarioError) as info:
        load(scenario)
    text = str(info.value)
    assert "\n" not in text
    every = [f"{k}_{s}" for k in NAMES for s in ("ain", "aout")]
    assert f"arrays ({', '.join(every)}): the master's buses, connections and " \
           "recorded columns hold scalars only" in text, text


def test_the_ssp2_round_trip_declares_each_type(fmus, tmp_path):
    values = {"Int64_in": 7, "UInt64_in": 2 ** 64 - 1, "Float32_in": 0.75,
              "Binary_in": b"\x00\xff", "Enumeration_in": "C"}
    system = System("chain", {"a": Component("a", fmus["all"], values),
                              "b": Component("b", fmus["all"])},
                    [Connection("a", f"{k}_out", "b", f"{k}_in") for k in NAMES],
                    Experiment(stop_time=0.005, step=1e-3), source="<test>")
    path = ssp.export(system, tmp_path / "c.ssp", "2.0")
    with zipfile.ZipFile(path) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    kinds = {c.get("name"): etree.QName(c[0]).localname for c in root.findall(
        ".//ssd:Component[@name='b']/ssd:Connectors/ssd:Connector", ssp.NS)}
    assert kinds == {f"{k}_{s}": k for k in NAMES for s in ("in", "out")}
    assert root.find(".//ssv:Parameter[@name='Int64_in']/ssv:Int64", ssp.NS) is not None
    assert root.find(".//ssv:Parameter[@name='Binary_in']/ssv:Binary",
                     ssp.NS).get("value") == "00ff"
    with ssp.load(path) as back:
        assert back.components["a"].values == {**values, "Float32_in": 0.75}
        assert run(back).rows["a.Binary_out"][1] == b"\x00\xff\x01"
        a, b = run(system).rows, run(back).rows
        assert a.dtype == b.dtype
        for name in a.dtype.names:
            assert a[name].tolist() == b[name].tolist(), name
    with pytest.raises(ScenarioError, match=r"<test>: SSP 1.0 cannot declare component 'a': "
                                            r"'Float32_in' \(Float32\), 'Float32_out' "
                                            r"\(Float32\), 'Int8_in' \(Int8\)"):
        ssp.export(system, tmp_path / "c1.ssp")


def test_ssp2_declares_the_arrays_and_ssp1_refuses_them(fmus, tmp_path):
    """The exporter writes an array connector with its ssc:Dimension (valid SSP
    2.0), though the master does not run the FMU; SSP 1.0 has no arrays."""
    system = System("arrays", {"c": Component("c", fmus["arrays"])}, [],
                    Experiment(stop_time=0.005, step=1e-3), source="<test>")
    path = ssp.export(system, tmp_path / "a.ssp", "2.0")
    with zipfile.ZipFile(path) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    connector = root.find(".//ssd:Connector[@name='UInt64_aout']", ssp.NS)
    assert [etree.QName(e).localname for e in connector] == ["UInt64", "Dimension"]
    assert connector[1].get("size") == "3"
    with pytest.raises(ScenarioError) as info:
        ssp.export(system, tmp_path / "a1.ssp")
    every = [f"'{k}_{s}' ({k})" if s in ("in", "out") else f"'{k}_{s}' (an array of {k})"
             for k in NAMES for s in ("in", "out", "ain", "aout")
             if s not in ("in", "out") or k not in ssp.SSP_TYPE]
    assert str(info.value) == ("<test>: SSP 1.0 cannot declare component 'c': "
                               + ", ".join(every) + ": export with --ssp-version 2.0")
