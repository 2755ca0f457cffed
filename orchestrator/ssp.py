"""SSP 1.0 (System Structure and Parameterization) in and out of the data model.

:func:`export` writes a system as an .ssp archive: ``SystemStructure.ssd`` with every
component's connectors (inputs, outputs and bound parameters, typed, with units),
inline parameter bindings, the connections with their linear transformations, the
units, the default experiment, and the FMUs under ``resources/``. What SSP 1.0 cannot
say (communication step, algorithm, step multiples, Gauss-Seidel order, recording,
variants) goes into an annotation of type ``org.astftsmc-fmi.master`` that other tools
ignore. The file validates against the SSP 1.0 schema that FMPy ships.

:func:`load` reads an .ssp (or a SystemStructure.ssd in a folder) written by any tool
into the same :class:`~orchestrator.system.System` the TOML scenarios give; parameter
bindings (inline or .ssv, with prefix) are applied; every construct we do not support
is reported by name.
"""

import hashlib
import tempfile
import zipfile
from pathlib import Path

from fmpy import read_model_description
from lxml import etree

from .scenario import ScenarioError, check
from .system import Component, Connection, Experiment, System, Variant

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
MASTER = "urn:astftsmc-fmi:master"
ANNOTATION = "org.astftsmc-fmi.master"
NS = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "m": MASTER}
FMU_TYPE = "application/x-fmu-sharedlibrary"
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _q(ns, tag):
    return f"{{{NS[ns]}}}{tag}"


def _text(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def validate(root):
    """Raise ScenarioError with the schema's complaints if ``root`` is not SSP 1.0."""
    from fmpy.ssp.ssd import validate_tree
    try:
        validate_tree(root, "SystemStructureDescription.xsd")
    except Exception as e:  # noqa: BLE001 - fmpy raises a bare Exception
        raise ScenarioError(str(e).replace("\n", "; ")) from None


# -- export ---------------------------------------------------------------------------

def _typed(parent, ns, variable_type, unit=None, value=None):
    attrib = {}
    if unit:
        attrib["unit"] = unit
    if value is not None:
        attrib["value"] = _text(value)
    return etree.SubElement(parent, _q(ns, variable_type), attrib)


def export(system: System, path) -> Path:
    """Write ``system`` as an SSP archive at ``path``; returns the path."""
    path = Path(path)
    descriptions = {n: read_model_description(str(c.fmu))
                    for n, c in system.components.items()}
    root = etree.Element(_q("ssd", "SystemStructureDescription"),
                         nsmap={"ssd": SSD, "ssc": SSC, "ssv": SSV},
                         version="1.0", name=system.name,
                         generationTool="astftsmc-fmi orchestrator")
    ssd_system = etree.SubElement(root, _q("ssd", "System"), name=system.name)
    elements = etree.SubElement(ssd_system, _q("ssd", "Elements"))
    resources, units = {}, {}
    for name, comp in system.components.items():
        md = descriptions[name]
        resource = resources.setdefault(comp.fmu.resolve(), f"resources/{comp.fmu.name}")
        element = etree.SubElement(elements, _q("ssd", "Component"), name=name,
                                   type=FMU_TYPE, source=resource)
        connectors = etree.SubElement(element, _q("ssd", "Connectors"))
        variables = {v.name: v for v in md.modelVariables}
        for v in md.modelVariables:
            if v.causality in ("input", "output") or (v.causality == "parameter"
                                                      and v.name in comp.values):
                c = etree.SubElement(connectors, _q("ssd", "Connector"), name=v.name,
                                     kind=v.causality)
                _typed(c, "ssc", v.type, v.unit)
                if v.unit:
                    units[v.unit] = next((u for u in md.unitDefinitions
                                          if u.name == v.unit), None)
        if comp.values:
            bindings = etree.SubElement(element, _q("ssd", "ParameterBindings"))
            binding = etree.SubElement(bindings, _q("ssd", "ParameterBinding"))
            values = etree.SubElement(binding, _q("ssd", "ParameterValues"))
            pset = etree.SubElement(values, _q("ssv", "ParameterSet"), version="1.0",
                                    name=name)
            params = etree.SubElement(pset, _q("ssv", "Parameters"))
            for var, value in comp.values.items():
                p = etree.SubElement(params, _q("ssv", "Parameter"), name=var)
                _typed(p, "ssv", variables[var].type, value=value)
    connections = etree.SubElement(ssd_system, _q("ssd", "Connections"))
    for c in system.connections:
        conn = etree.SubElement(connections, _q("ssd", "Connection"),
                                startElement=c.source, startConnector=c.source_variable,
                                endElement=c.target, endConnector=c.target_variable)
        if c.transform:
            etree.SubElement(conn, _q("ssc", "LinearTransformation"),
                             factor=repr(c.factor), offset=repr(c.offset))
    if units:
        units_node = etree.SubElement(root, _q("ssd", "Units"))
        for unit_name, definition in units.items():
            u = etree.SubElement(units_node, _q("ssc", "Unit"), name=unit_name)
            base = {}
            if definition is not None and definition.baseUnit is not None:
                b = definition.baseUnit
                base = {k: str(getattr(b, k)) for k in _BASE_UNITS if getattr(b, k)}
                if b.factor not in (None, 1.0):
                    base["factor"] = repr(b.factor)
                if b.offset not in (None, 0.0):
                    base["offset"] = repr(b.offset)
            etree.SubElement(u, _q("ssc", "BaseUnit"), base)
    exp = system.experiment
    default = etree.SubElement(root, _q("ssd", "DefaultExperiment"),
                               startTime=repr(exp.start_time), stopTime=repr(exp.stop_time))
    annotations = etree.SubElement(default, _q("ssd", "Annotations"))
    annotation = etree.SubElement(annotations, _q("ssc", "Annotation"), type=ANNOTATION)
    master = etree.SubElement(annotation, _q("m", "Master"), nsmap={"m": MASTER},
                              algorithm=exp.algorithm, step=repr(exp.step),
                              feedthrough=_text(exp.feedthrough))
    for name, comp in system.components.items():
        if comp.step_multiple != 1:
            etree.SubElement(master, _q("m", "Component"), name=name,
                             stepMultiple=str(comp.step_multiple))
    for name in exp.order or ():
        etree.SubElement(master, _q("m", "Order"), component=name)
    for item in system.record or ():
        etree.SubElement(master, _q("m", "Record"), variable=item)
    for label, v in system.variants.items():
        var = etree.SubElement(master, _q("m", "Variant"), label=label,
                               component=v.component)
        if v.fmu is not None:
            var.set("source", resources.setdefault(v.fmu.resolve(),
                                                   f"resources/{v.fmu.name}"))
        for key, value in v.values.items():
            kind = ("Boolean" if isinstance(value, bool) else
                    "Integer" if isinstance(value, int) else
                    "Real" if isinstance(value, float) else "String")
            etree.SubElement(var, _q("m", kind), name=key, value=_text(value))
    validate(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd",
                   etree.tostring(root, pretty_print=True, xml_declaration=True,
                                  encoding="UTF-8"))
        for fmu, resource in resources.items():
            z.write(fmu, resource)
    return path


# -- import ---------------------------------------------------------------------------

def _value(element, where):
    kind = etree.QName(element).localname
    text = element.get("value")
    if kind == "Real":
        return float(text)
    if kind == "Integer":
        return int(text)
    if kind == "Boolean":
        return text.strip().lower() in ("true", "1")
    if kind == "String":
        return text
    raise ScenarioError(f"{where}: parameter type {kind} is not supported")


def _unsupported(root, source):
    """Names of SSP constructs this loader does not implement."""
    found = []
    checks = {
        "ssd:System/ssd:Elements/ssd:System": "nested ssd:System",
        ".//ssd:SignalDictionaryReference": "ssd:SignalDictionaryReference",
        ".//ssd:SignalDictionaries": "ssd:SignalDictionaries",
        ".//ssd:ParameterMapping": "ssd:ParameterMapping",
        ".//ssc:BooleanMappingTransformation": "ssc:BooleanMappingTransformation",
        ".//ssc:IntegerMappingTransformation": "ssc:IntegerMappingTransformation",
        ".//ssc:EnumerationMappingTransformation": "ssc:EnumerationMappingTransformation",
        "ssd:System/ssd:Connectors": "connectors of the top-level system",
        "ssd:System/ssd:ParameterBindings": "parameter bindings of the top-level system",
    }
    for xpath, name in checks.items():
        if root.findall(xpath, NS):
            found.append(name)
    for comp in root.findall("ssd:System/ssd:Elements/ssd:Component", NS):
        if comp.get("type", FMU_TYPE) != FMU_TYPE:
            found.append(f"component {comp.get('name')!r} of type {comp.get('type')!r}")
        if comp.get("implementation") not in (None, "CoSimulation", "any"):
            found.append(f"component {comp.get('name')!r} implementation "
                         f"{comp.get('implementation')!r}")
    for conn in root.findall("ssd:System/ssd:Connections/ssd:Connection", NS):
        if conn.get("startElement") is None or conn.get("endElement") is None:
            found.append(f"connection to the system's own connector "
                         f"{conn.get('startConnector')}/{conn.get('endConnector')}")
    return found


def _extracted(path: Path) -> Path:
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / f"astftsmc-ssp-{digest}"
    if not (folder / "SystemStructure.ssd").is_file():
        with zipfile.ZipFile(path) as z:
            z.extractall(folder)
    return folder


def load(path, step=None) -> System:
    """An .ssp archive, or a SystemStructure.ssd in its folder, as a System.

    ``step`` is the communication step for files without our annotation (SSP 1.0
    has no place for one)."""
    path = Path(path)
    source = str(path)
    if not path.exists():
        raise ScenarioError(f"{source}: no such file")
    try:
        if path.suffix.lower() == ".ssp":
            folder = _extracted(path)
            root = etree.parse(str(folder / "SystemStructure.ssd")).getroot()
        else:
            folder = path.parent
            root = etree.parse(str(path)).getroot()
    except (zipfile.BadZipFile, KeyError, etree.XMLSyntaxError, OSError) as e:
        raise ScenarioError(f"{source}: not a readable SSP: {e}") from None
    validate(root)
    unsupported = _unsupported(root, source)
    if unsupported:
        raise ScenarioError(f"{source}: not supported: " + "; ".join(unsupported))

    components = {}
    for comp in root.findall("ssd:System/ssd:Elements/ssd:Component", NS):
        name = comp.get("name")
        where = f"{source}: component {name!r}"
        fmu = (folder / comp.get("source")).resolve()
        if not fmu.is_file():
            raise ScenarioError(f"{where}: no FMU at {comp.get('source')!r}")
        values = {}
        for binding in comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            prefix = binding.get("prefix", "")
            sets = binding.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
            if binding.get("source") is not None:
                ssv = folder / binding.get("source")
                if not ssv.is_file():
                    raise ScenarioError(f"{where}: no parameter file "
                                        f"{binding.get('source')!r}")
                sets.append(etree.parse(str(ssv)).getroot())
            for pset in sets:
                for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
                    name_ = p.get("name")
                    if prefix and name_.startswith(prefix):
                        name_ = name_[len(prefix):]
                    typed = [e for e in p if isinstance(e.tag, str)]
                    values[name_] = _value(typed[0], f"{where}: parameter {name_!r}")
        components[name] = Component(name, fmu, values)

    connections = []
    for conn in root.findall("ssd:System/ssd:Connections/ssd:Connection", NS):
        t = conn.find("ssc:LinearTransformation", NS)
        connections.append(Connection(
            conn.get("startElement"), conn.get("startConnector"), conn.get("endElement"),
            conn.get("endConnector"),
            float(t.get("factor", 1.0)) if t is not None else 1.0,
            float(t.get("offset", 0.0)) if t is not None else 0.0, t is not None))

    default = root.find("ssd:DefaultExperiment", NS)
    start = float(default.get("startTime", 0.0)) if default is not None else 0.0
    stop = float(default.get("stopTime", 1.0)) if default is not None else 1.0
    master = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation"
                       f"[@type='{ANNOTATION}']/m:Master", NS)
    algorithm, order, record, variants, feedthrough = "gauss-seidel", None, None, {}, True
    if master is not None:
        step = float(master.get("step")) if step is None else step
        algorithm = master.get("algorithm", algorithm)
        feedthrough = master.get("feedthrough", "true") == "true"
        for m in master.findall("m:Component", NS):
            components[m.get("name")].step_multiple = int(m.get("stepMultiple"))
        order = tuple(m.get("component") for m in master.findall("m:Order", NS)) or None
        record = tuple(m.get("variable") for m in master.findall("m:Record", NS)) or None
        for v in master.findall("m:Variant", NS):
            fmu = (folder / v.get("source")).resolve() if v.get("source") else None
            variants[v.get("label")] = Variant(
                v.get("label"), v.get("component"), fmu,
                {e.get("name"): _value(e, f"{source}: variant {v.get('label')!r}")
                 for e in v if isinstance(e.tag, str)})
    if step is None:
        raise ScenarioError(f"{source}: SSP 1.0 gives no communication step and the "
                            "file has none of ours: pass --step")
    system = System(name=root.get("name") or path.stem, components=components,
                    connections=connections,
                    experiment=Experiment(start, stop, step, algorithm, order,
                                          feedthrough),
                    record=record, source=source, variants=variants)
    check(system)
    return system
