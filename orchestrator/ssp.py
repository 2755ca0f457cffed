"""SSP 1.0 (System Structure and Parameterization) in and out of the data model.

:func:`export` writes a system as an .ssp archive: ``SystemStructure.ssd`` with every
component's connectors (inputs, outputs and bound parameters, typed, with units),
inline parameter bindings, the connections with their linear transformations, the
units, the default experiment, and the FMUs under ``resources/``. What SSP 1.0 cannot
say (communication step, algorithm, step multiples, Gauss-Seidel order, recording,
variants, input tables: their CSV under ``resources/inputs/``) goes into an annotation
of type ``org.astftsmc-fmi.master`` that other tools ignore. Every component's
parameter values are one parameter set named ``parameters`` (PARAMETER_SET), so that
an importer applying sets by name (ecos) applies the whole system's; Enumerations are
declared with their items. The file validates against the SSP 1.0 schema that FMPy
ships.

:func:`load` reads an .ssp (or a SystemStructure.ssd in a folder) written by any tool
into the same :class:`~orchestrator.system.System` the TOML scenarios give; parameter
bindings (inline or .ssv, with prefix) are applied; every construct we do not support
is reported by name.
"""

import functools
import os
import re
import zipfile
from pathlib import Path

from fmpy import read_model_description
from lxml import etree

from .archive import ArchiveError, inside, private_folder, safe_extract
from .leftovers import folder_prefix
from .scenario import ScenarioError, check, check_variants, finite
from .system import Component, Connection, Experiment, StepControl, System, Variant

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


@functools.lru_cache(maxsize=None)
def _schema(name):
    """One of the SSP 1.0 schemas FMPy ships, parsed once."""
    import fmpy.ssp
    return etree.XMLSchema(file=os.path.join(os.path.dirname(fmpy.ssp.__file__),
                                             "schema", name))


def validate(root, source="SystemStructure.ssd", schema="SystemStructureDescription.xsd"):
    """Raise ScenarioError with the schema's complaints if ``root`` is not SSP 1.0."""
    checker = _schema(schema)
    if not checker.validate(root):
        errors = list(checker.error_log)
        shown = "; ".join(f"line {e.line}: {' '.join(e.message.split())}"
                          for e in errors[:3])
        more = f" (and {len(errors) - 3} more)" if len(errors) > 3 else ""
        raise ScenarioError(f"{source}: not valid SSP 1.0: {shown}{more}")


def _refuse_dtd(root, source):
    """ScenarioError naming the external DTD or the entity of a document that
    declares or uses any: the parser expands and fetches none, and an SSP file
    needs none, so one is refused rather than left for the schema to trip on."""
    info = root.getroottree().docinfo
    if info.system_url or info.public_id:
        raise ScenarioError(f"{source}: its DOCTYPE refers to the external DTD "
                            f"{info.system_url or info.public_id!r}; SSP files need no "
                            "DTD: refused (never fetched)")
    dtd = info.internalDTD
    for entity in dtd.iterentities() if dtd is not None else ():
        what = (f"external entity {entity.name!r} (SYSTEM {entity.system_url!r})"
                if entity.system_url else f"entity {entity.name!r}")
        raise ScenarioError(f"{source}: its DOCTYPE declares the {what}; SSP files "
                            "need no DTD or entities: refused (nothing expanded or read)")
    for node in root.iter(etree.Entity):
        raise ScenarioError(f"{source}: uses the entity reference {node.text}, which "
                            "SSP files need not: refused (nothing expanded or read)")


def _parse(data, source, named=None):
    """XML from bytes with no entity expansion, DTD or network access; a document
    with a DTD or entities refused, naming them and the file (``named``, or
    ``source``)."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False,
                             huge_tree=False, remove_comments=True)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as e:
        raise ScenarioError(f"{source}: not well-formed XML: "
                            f"{' '.join(str(e).split())}") from None
    if root is None:
        raise ScenarioError(f"{source}: empty XML document")
    _refuse_dtd(root, named or source)
    return root


def _read(path, shown):
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise ScenarioError(f"{shown}: cannot read: {e.strerror}") from None


# -- export ---------------------------------------------------------------------------

#: the SSP type of each FMI 2.0 and 3.0 type the master supports
SSP_TYPE = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer",
            "Boolean": "Boolean", "String": "String", "Enumeration": "Enumeration"}
#: the one name of every component's parameter set: importers that apply sets by
#: name (ecos: ``init(parameter_set="parameters")``) apply the whole system's values
PARAMETER_SET = "parameters"


def _typed(parent, ns, variable_type, unit=None, value=None, enumeration=None):
    """A typed element (ssc:Real, ssv:Enumeration, ...); ``enumeration`` names an
    ssc:Enumeration of the file's Enumerations (which SSP 1.0 requires)."""
    attrib = {}
    kind = SSP_TYPE.get(variable_type, variable_type)
    if unit and kind == "Real":
        attrib["unit"] = unit
    if value is not None:
        attrib["value"] = _text(value)
    if kind == "Enumeration" and enumeration is not None:
        attrib["name"] = enumeration
    return etree.SubElement(parent, _q(ns, kind), attrib)


class _Enumerations:
    """The Enumerations an export declares: one per FMU declared type, by its name
    (the FMU's model name prefixed if two FMUs declare different items under one
    name)."""

    def __init__(self):
        self.items = {}             # name -> {item: value}

    def name_of(self, md, v):
        from .scenario import enumeration_items
        items = enumeration_items(v)
        base = v.declaredType.name if v.declaredType is not None and \
            v.declaredType.name else v.name
        for name in (base, f"{md.modelName}.{base}"):
            if self.items.setdefault(name, items) == items:
                return name
        n = 2
        while self.items.setdefault(f"{md.modelName}.{base}.{n}", items) != items:
            n += 1
        return f"{md.modelName}.{base}.{n}"

    def write(self, root):
        if not self.items:
            return
        node = etree.SubElement(root, _q("ssd", "Enumerations"))
        for name, items in self.items.items():
            e = etree.SubElement(node, _q("ssc", "Enumeration"), name=name)
            for item, value in items.items():
                etree.SubElement(e, _q("ssc", "Item"), name=item, value=str(value))


def _item_name(v, value):
    """An Enumeration value as SSV writes it: the item's name."""
    if isinstance(value, str):
        return value
    from .scenario import enumeration_items
    for name, number in enumeration_items(v).items():
        if number == value:
            return name
    return str(value)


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
    resources, units, enumerations = {}, {}, _Enumerations()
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
                enumeration = enumerations.name_of(md, v) \
                    if v.type == "Enumeration" else None
                _typed(c, "ssc", v.type, v.unit, enumeration=enumeration)
                if v.unit and SSP_TYPE.get(v.type) == "Real":
                    units[v.unit] = next((u for u in md.unitDefinitions
                                          if u.name == v.unit), None)
        if comp.values:
            bindings = etree.SubElement(element, _q("ssd", "ParameterBindings"))
            binding = etree.SubElement(bindings, _q("ssd", "ParameterBinding"))
            values = etree.SubElement(binding, _q("ssd", "ParameterValues"))
            pset = etree.SubElement(values, _q("ssv", "ParameterSet"), version="1.0",
                                    name=PARAMETER_SET)
            params = etree.SubElement(pset, _q("ssv", "Parameters"))
            for var, value in comp.values.items():
                p = etree.SubElement(params, _q("ssv", "Parameter"), name=var)
                v = variables[var]
                if v.type == "Enumeration":
                    _typed(p, "ssv", v.type, value=_item_name(v, value),
                           enumeration=enumerations.name_of(md, v))
                else:
                    _typed(p, "ssv", v.type, value=value)
    connections = etree.SubElement(ssd_system, _q("ssd", "Connections")) \
        if system.connections else None
    for c in system.connections:
        conn = etree.SubElement(connections, _q("ssd", "Connection"),
                                startElement=c.source, startConnector=c.source_variable,
                                endElement=c.target, endConnector=c.target_variable)
        if c.transform:
            etree.SubElement(conn, _q("ssc", "LinearTransformation"),
                             factor=repr(c.factor), offset=repr(c.offset))
    enumerations.write(root)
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
    if system.record_interval != 1:
        master.set("recordInterval", str(system.record_interval))
    for key, value in _loop_attributes(exp).items():
        master.set(key, value)
    tables = {}
    for table in system.inputs:
        resource = f"resources/inputs/{table.component}.csv"
        tables[resource] = table.source
        etree.SubElement(master, _q("m", "Inputs"), component=table.component,
                         source=resource)
    for label, v in system.variants.items():
        if v.replaces_several:
            _export_several(master, label, v, resources)
            continue
        var = etree.SubElement(master, _q("m", "Variant"), label=label,
                               component=v.component)
        if v.fmu is not None:
            var.set("source", resources.setdefault(v.fmu.resolve(),
                                                   f"resources/{v.fmu.name}"))
        _export_values(var, v.values)
    validate(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd",
                   etree.tostring(root, pretty_print=True, xml_declaration=True,
                                  encoding="UTF-8"))
        for fmu, resource in resources.items():
            z.write(fmu, resource)
        for resource, table in tables.items():
            z.write(table, resource)
    return path


# -- import ---------------------------------------------------------------------------

_INTEGER = re.compile(r"[+-]?[0-9]+")


def _export_values(parent, values):
    """A variant's values as m:Real, m:Integer, m:Boolean or m:String children."""
    for key, value in values.items():
        kind = ("Boolean" if isinstance(value, bool) else
                "Integer" if isinstance(value, int) else
                "Real" if isinstance(value, float) else "String")
        etree.SubElement(parent, _q("m", kind), name=key, value=_text(value))


#: the connection's attributes, as ssd:Connection names them
_ENDS = ("startElement", "startConnector", "endElement", "endConnector")


def _export_several(master, label, v, resources):
    """A variant that removes and adds components: an m:Variant without
    ``component``, with m:Remove, m:Component (its FMU under resources/, its values),
    m:Connection and m:Order children."""
    var = etree.SubElement(master, _q("m", "Variant"), label=label)
    for name in v.remove:
        etree.SubElement(var, _q("m", "Remove"), component=name)
    for name, comp in v.components.items():
        element = etree.SubElement(
            var, _q("m", "Component"), name=name, stepMultiple=str(comp.step_multiple),
            source=resources.setdefault(comp.fmu.resolve(), f"resources/{comp.fmu.name}"))
        _export_values(element, comp.values)
    for c in v.connections:
        conn = etree.SubElement(var, _q("m", "Connection"), dict(zip(_ENDS, (
            c.source, c.source_variable, c.target, c.target_variable))))
        if c.transform:
            conn.set("factor", repr(c.factor))
            conn.set("offset", repr(c.offset))
    for name in v.order or ():
        etree.SubElement(var, _q("m", "Order"), component=name)


def _load_values(element, where):
    return {_attr(e, "name", where, required=True): _value(e, where)
            for e in element if isinstance(e.tag, str)}


def _load_several(v, label, where, folder, components):
    """The Variant of an m:Variant without ``component`` (:func:`_export_several`)."""
    remove = tuple(_attr(m, "component", where, required=True)
                   for m in v.findall("m:Remove", NS))
    for name in remove:
        if name not in components:
            raise ScenarioError(f"{where}: m:Remove names no component: {name!r}")
    incoming = {}
    for m in v.findall("m:Component", NS):
        name = _attr(m, "name", where, required=True)
        if name in components and name not in remove:
            raise ScenarioError(f"{where}: m:Component {name!r} is a component it does "
                                "not remove")
        fmu = inside(folder, _attr(m, "source", where, required=True), where, "source")
        if not fmu.is_file():
            raise ScenarioError(f"{where}: no FMU at {m.get('source')!r} in the archive")
        incoming[name] = Component(name, fmu, _load_values(m, f"{where}: {name}"), _integer(
            m.get("stepMultiple", "1"), where, f"stepMultiple of {name!r}"))
    connections = []
    for m in v.findall("m:Connection", NS):
        ends = [_attr(m, k, where, required=True) for k in _ENDS]
        transform = m.get("factor") is not None or m.get("offset") is not None
        connections.append(Connection(*ends, _real(m.get("factor", "1.0"), where, "factor"),
                                      _real(m.get("offset", "0.0"), where, "offset"),
                                      transform))
    order = tuple(_attr(m, "component", where, required=True)
                  for m in v.findall("m:Order", NS)) or None
    return Variant(label, remove=remove, components=incoming,
                   connections=tuple(connections), order=order)


def _attr(element, name, where, default=None, required=False):
    value = element.get(name)
    if value is None:
        if required:
            raise ScenarioError(f"{where}: needs the attribute {name!r}")
        return default
    return value


def _real(text, where, what="value"):
    try:
        value = float(text.strip())
    except (AttributeError, ValueError):
        raise ScenarioError(f"{where}: {what} must be a number, not {text!r}") from None
    if not finite(value):
        raise ScenarioError(f"{where}: {what} = {text!r} is not a finite number")
    return value


def _integer(text, where, what="value"):
    if not isinstance(text, str) or not _INTEGER.fullmatch(text.strip()):
        raise ScenarioError(f"{where}: {what} must be a whole number, not {text!r}")
    return int(text.strip())


def _boolean(text, where, what="value"):
    low = text.strip() if isinstance(text, str) else text
    if low not in ("true", "false", "1", "0"):
        raise ScenarioError(f"{where}: {what} must be true or false, not {text!r}")
    return low in ("true", "1")


def _value(element, where):
    kind = etree.QName(element).localname
    text = _attr(element, "value", where, required=True)
    if kind == "Real":
        return _real(text, where)
    if kind == "Integer":
        return _integer(text, where)
    if kind == "Boolean":
        return _boolean(text, where)
    if kind in ("String", "Enumeration"):       # an Enumeration by its item's name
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


def load(path, step=None) -> System:
    """An .ssp archive, or a SystemStructure.ssd in its folder, as a System.

    An archive is unpacked (every member checked, see :mod:`orchestrator.archive`)
    into a private folder of this load that the System's ``close()`` removes (use
    ``with ssp.load(path) as system:``); every file the .ssd names must lie inside the
    archive (or the .ssd's folder). ``step`` is the communication step for files
    without our annotation (SSP 1.0 has no place for one)."""
    path = Path(path)
    source = str(path)
    if path.is_dir():
        raise ScenarioError(f"{source}: is a folder; give the .ssp file or the "
                            "SystemStructure.ssd in it")
    if not path.exists():
        raise ScenarioError(f"{source}: no such file")
    if path.suffix.lower() != ".ssp":
        return _load(path.parent, _read(path, source), source, path.stem, step, None)
    workspace = private_folder(folder_prefix("ssp"))
    try:
        try:
            safe_extract(path, workspace.path)
        except ArchiveError as e:
            text = str(e)
            raise ScenarioError(text if text.startswith(source) else
                                f"{source}: {text}") from None
        ssd = workspace.path / "SystemStructure.ssd"
        if not ssd.is_file():
            raise ScenarioError(f"{source}: not an SSP: the archive has no "
                                "SystemStructure.ssd")
        return _load(workspace.path, _read(ssd, f"{source}: SystemStructure.ssd"),
                     source, path.stem, step, workspace)
    except BaseException:
        workspace.cleanup()
        raise


def _loop_attributes(exp):
    """Our m:Master's attributes of the algebraic-loop and step-control settings
    that differ from the defaults."""
    attributes = {}
    if exp.algebraic_loops != Experiment.algebraic_loops:
        attributes["algebraicLoops"] = exp.algebraic_loops
    if exp.loop_tolerance != Experiment.loop_tolerance:
        attributes["loopTolerance"] = repr(exp.loop_tolerance)
    if exp.loop_iterations != Experiment.loop_iterations:
        attributes["loopIterations"] = str(exp.loop_iterations)
    if exp.step_control is not None:
        c, default = exp.step_control, StepControl()
        attributes["stepTolerance"] = repr(c.tolerance)
        for key, field in (("minStep", "min_step"), ("maxStep", "max_step")):
            if getattr(c, field) != getattr(default, field):
                attributes[key] = repr(getattr(c, field))
    return attributes


def _loop_settings(master, where):
    """The algebraic-loop settings of our m:Master annotation (Experiment fields;
    scenario.check tests their values)."""
    settings = {}
    if master.get("algebraicLoops") is not None:
        settings["algebraic_loops"] = master.get("algebraicLoops")
    if master.get("loopTolerance") is not None:
        settings["loop_tolerance"] = _real(master.get("loopTolerance"), where,
                                           "loopTolerance")
    if master.get("loopIterations") is not None:
        settings["loop_iterations"] = _integer(master.get("loopIterations"), where,
                                               "loopIterations")
    if master.get("stepTolerance") is not None:
        settings["step_control"] = StepControl(**{
            field: _real(master.get(key), where, key) for key, field in (
                ("stepTolerance", "tolerance"), ("minStep", "min_step"),
                ("maxStep", "max_step")) if master.get(key) is not None})
    return settings


def _load(folder, data, source, stem, step, workspace) -> System:
    root = _parse(data, source, f"{source}: SystemStructure.ssd"
                  if workspace is not None else None)
    if etree.QName(root).namespace != SSD or \
            etree.QName(root).localname != "SystemStructureDescription":
        raise ScenarioError(f"{source}: not an SSP system structure description (root "
                            f"element {etree.QName(root).localname!r})")
    if root.get("version") == "1.1" or root.get("version", "").startswith("2."):
        raise ScenarioError(f"{source}: SSP version {root.get('version')!r} is not "
                            "supported; this loader reads SSP 1.0")
    validate(root, source)
    unsupported = _unsupported(root, source)
    if unsupported:
        raise ScenarioError(f"{source}: not supported: " + "; ".join(unsupported))

    components = {}
    for comp in root.findall("ssd:System/ssd:Elements/ssd:Component", NS):
        name = comp.get("name")
        where = f"{source}: component {name!r}"
        if not name or "." in name or "->" in name or name != name.strip():
            raise ScenarioError(f"{where}: a component name must be non-empty, without "
                                "'.', '->' or surrounding spaces")
        if name in components:
            raise ScenarioError(f"{where}: appears twice")
        fmu = inside(folder, comp.get("source"), where, "source")
        if not fmu.is_file():
            raise ScenarioError(f"{where}: no FMU at {comp.get('source')!r} in the "
                                "archive")
        values = {}
        for binding in comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            prefix = binding.get("prefix", "")
            sets = binding.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
            if binding.get("source") is not None:
                reference = binding.get("source")
                ssv = inside(folder, reference, where, "parameter file")
                shown = f"{source}: {reference}"
                if not ssv.is_file():
                    raise ScenarioError(f"{where}: no parameter file {reference!r} in "
                                        "the archive")
                pset = _parse(_read(ssv, shown), shown)
                validate(pset, shown, "SystemStructureParameterValues.xsd")
                sets.append(pset)
            for pset in sets:
                for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
                    name_ = p.get("name")
                    if prefix and name_.startswith(prefix):
                        name_ = name_[len(prefix):]
                    typed = [e for e in p if isinstance(e.tag, str)]
                    if not typed:
                        raise ScenarioError(f"{where}: parameter {name_!r} has no value")
                    values[name_] = _value(typed[0], f"{where}: parameter {name_!r}")
        components[name] = Component(name, fmu, values)

    connections = []
    for conn in root.findall("ssd:System/ssd:Connections/ssd:Connection", NS):
        t = conn.find("ssc:LinearTransformation", NS)
        ends = [conn.get(k) for k in ("startElement", "startConnector", "endElement",
                                      "endConnector")]
        where = f"{source}: connection {ends[0]}.{ends[1]} -> {ends[2]}.{ends[3]}"
        connections.append(Connection(
            *ends,
            _real(t.get("factor", "1.0"), where, "factor") if t is not None else 1.0,
            _real(t.get("offset", "0.0"), where, "offset") if t is not None else 0.0,
            t is not None))

    default = root.find("ssd:DefaultExperiment", NS)
    where = f"{source}: ssd:DefaultExperiment"
    start = _real(default.get("startTime", "0.0"), where, "startTime") \
        if default is not None else 0.0
    stop = _real(default.get("stopTime", "1.0"), where, "stopTime") \
        if default is not None else 1.0
    master = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation"
                       f"[@type='{ANNOTATION}']/m:Master", NS)
    algorithm, order, record, variants, feedthrough = "gauss-seidel", None, None, {}, True
    interval, loops = 1, {}
    inputs = []
    if master is not None:
        where = f"{source}: annotation {ANNOTATION}"
        if step is None and master.get("step") is not None:
            step = _real(master.get("step"), where, "step")
        algorithm = master.get("algorithm", algorithm)
        feedthrough = _boolean(master.get("feedthrough", "true"), where, "feedthrough")
        interval = _integer(master.get("recordInterval", "1"), where, "recordInterval")
        loops = _loop_settings(master, where)
        for m in master.findall("m:Component", NS):
            if m.get("name") not in components:
                raise ScenarioError(f"{where}: m:Component names no component: "
                                    f"{m.get('name')!r}")
            components[m.get("name")].step_multiple = _integer(
                _attr(m, "stepMultiple", where, required=True), where,
                f"stepMultiple of {m.get('name')!r}")
        order = tuple(_attr(m, "component", where, required=True)
                      for m in master.findall("m:Order", NS)) or None
        record = tuple(_attr(m, "variable", where, required=True)
                       for m in master.findall("m:Record", NS)) or None
        for m in master.findall("m:Inputs", NS):
            from .scenario import read_input_table
            from .system import InputTable
            comp = _attr(m, "component", where, required=True)
            if comp not in components:
                raise ScenarioError(f"{where}: m:Inputs names no component: {comp!r}")
            table = inside(folder, _attr(m, "source", where, required=True), where,
                           "input table")
            inputs.append(InputTable(comp, table, read_input_table(
                table, f"{source}: input table of {comp!r}")))
        for v in master.findall("m:Variant", NS):
            label = _attr(v, "label", where, required=True)
            vwhere = f"{source}: variant {label!r}"
            if v.get("component") is None:
                variants[label] = _load_several(v, label, vwhere, folder, components)
                continue
            if v.get("component") not in components:
                raise ScenarioError(f"{vwhere}: component must be one of "
                                    f"{list(components)}, not {v.get('component')!r}")
            fmu = None
            if v.get("source") is not None:
                fmu = inside(folder, v.get("source"), vwhere, "source")
                if not fmu.is_file():
                    raise ScenarioError(f"{vwhere}: no FMU at {v.get('source')!r} in "
                                        "the archive")
            variants[label] = Variant(label, v.get("component"), fmu,
                                      _load_values(v, vwhere))
    if step is None:
        raise ScenarioError(f"{source}: SSP 1.0 gives no communication step and the "
                            "file has none of ours: pass --step")
    system = System(name=root.get("name") or stem, components=components,
                    connections=connections,
                    experiment=Experiment(start, stop, step, algorithm, order,
                                          feedthrough, **loops),
                    record=record, source=source, variants=variants,
                    inputs=tuple(inputs), workspace=workspace, record_interval=interval)
    check(system)
    check_variants(system)
    return system
