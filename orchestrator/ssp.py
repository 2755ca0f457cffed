"""SSP (System Structure and Parameterization) 1.0 and 2.0 in and out of the data model.

:func:`export` writes a system as an .ssp archive: ``SystemStructure.ssd`` with every
component's connectors (inputs, outputs and bound parameters, typed, with units),
inline parameter bindings, the connections with their linear transformations, the
units, the default experiment, and the FMUs under ``resources/``. What SSP cannot
say (communication step, algorithm, step multiples, Gauss-Seidel order, recording,
variants, input tables: their CSV under ``resources/inputs/``) goes into an annotation
of type ``org.astftsmc-fmi.master`` that other tools ignore. Every component's
parameter values are one parameter set named ``parameters`` (PARAMETER_SET), so that
an importer applying sets by name (ecos) applies the whole system's; Enumerations are
declared with their items.

SSP 1.0 is the default: libcosim and FMPy 0.3.32 read 1.0 only. ``version="2.0"``
writes an SSP 2.0 file: the same namespaces (2.0 keeps SSP 1.0's), ``version="2.0"``
on the description and the parameter sets, the connectors of FMI 3.0 components typed
with FMI 3.0's own types (ssc:Float64, ssc:Int8 ... ssc:UInt64, ssc:Binary) and array
connectors with their ssc:Dimension. Every file written validates against the schemas
of its version: SSP 1.0's that FMPy ships, SSP 2.0's vendored in
``orchestrator/schema/ssp-2.0`` (the Modelica Association's, BSD licence).

:func:`load` reads an .ssp (or a SystemStructure.ssd in a folder) of SSP 1.0 or 2.0
written by any tool into the same :class:`~orchestrator.system.System` the TOML
scenarios give, each file validated against its version's schemas; parameter
bindings (inline or .ssv, with prefix) are applied; every construct we do not support
is reported by name.
"""

import functools
import os
import re
import zipfile
from dataclasses import dataclass, field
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
    if isinstance(value, bytes):                # SSP's Binary: xs:hexBinary
        return value.hex()
    return repr(value) if isinstance(value, float) else str(value)


#: the SSP versions written and read
VERSIONS = ("1.0", "2.0")
#: SSP 2.0's schemas, as the standard publishes them (package data, with its licence)
SCHEMA_2 = Path(__file__).resolve().parent / "schema" / "ssp-2.0"


@functools.lru_cache(maxsize=None)
def _schema(name, version="1.0"):
    """One schema of an SSP version, parsed once: 1.0's as FMPy ships them, 2.0's
    from SCHEMA_2."""
    if version == "2.0":
        return etree.XMLSchema(file=str(SCHEMA_2 / name))
    import fmpy.ssp
    return etree.XMLSchema(file=os.path.join(os.path.dirname(fmpy.ssp.__file__),
                                             "schema", name))


def _short(message):
    """A schema complaint on one line, the SSP namespaces as their prefixes."""
    for prefix, uri in NS.items():
        message = message.replace(f"{{{uri}}}", f"{prefix}:")
    return " ".join(message.split())


def validate(root, source="SystemStructure.ssd", schema="SystemStructureDescription.xsd",
             version=None):
    """Raise ScenarioError with the schema's complaints if ``root`` is not valid SSP
    of ``version`` (default: the one its ``version`` attribute declares, 1.0 if none
    or another)."""
    if version is None:
        version = root.get("version") if root.get("version") in VERSIONS else "1.0"
    checker = _schema(schema, version)
    if not checker.validate(root):
        errors = list(checker.error_log)
        shown = "; ".join(f"line {e.line}: {_short(e.message)}" for e in errors[:3])
        more = f" (and {len(errors) - 3} more)" if len(errors) > 3 else ""
        raise ScenarioError(f"{source}: not valid SSP {version}: {shown}{more}")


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

#: the SSP 1.0 type of each FMI 2.0 and 3.0 type an SSP 1.0 file can carry
SSP_TYPE = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer",
            "Boolean": "Boolean", "String": "String", "Enumeration": "Enumeration",
            "Binary": "Binary"}
#: SSP 2.0's types: FMI 2.0's (Real, Integer ...) and FMI 3.0's, each by its own name
SSP2_TYPES = ("Real", "Integer", "Float64", "Float32", "Int8", "UInt8", "Int16",
              "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean", "String",
              "Enumeration", "Binary")
#: the element types that carry a unit
_WITH_UNIT = ("Real", "Float64", "Float32")
#: the one name of every component's parameter set: importers that apply sets by
#: name (ecos: ``init(parameter_set="parameters")``) apply the whole system's values
PARAMETER_SET = "parameters"


def ssp_type(v, version, where):
    """The SSP element type of variable ``v`` in a file of ``version``: in 1.0 the
    FMI 2.0 names (an FMI 3.0 Float64 is a Real); in 2.0 the variable's own type. A
    type or an array the version cannot say is refused, naming ``where``."""
    dimensions = getattr(v, "dimensions", None) or ()
    if version == "1.0":
        if v.type not in SSP_TYPE or dimensions:
            what = f"the array {v.name!r}" if dimensions else \
                f"{v.name!r} of type {v.type}"
            raise ScenarioError(f"{where}: SSP 1.0 cannot declare {what}: export "
                                "with --ssp-version 2.0")
        return SSP_TYPE[v.type]
    if v.type not in SSP2_TYPES:
        raise ScenarioError(f"{where}: {v.name!r} of type {v.type} has no SSP 2.0 "
                            "connector type this exporter writes")
    return v.type


def _refuse_for_ssp1(system, descriptions):
    """ScenarioError listing every variable of every component that SSP 1.0 cannot
    declare (an FMI 3.0 type other than Float64 and Int32, an array), if any."""
    found = []
    for name, comp in system.components.items():
        bad = []
        for v in descriptions[name].modelVariables:
            if v.causality in ("input", "output") or (v.causality == "parameter"
                                                      and v.name in comp.values):
                if getattr(v, "dimensions", None):
                    bad.append(f"{v.name!r} (an array of {v.type})")
                elif v.type not in SSP_TYPE:
                    bad.append(f"{v.name!r} ({v.type})")
        if bad:
            found.append(f"component {name!r}: " + ", ".join(bad))
    if found:
        raise ScenarioError(f"{system.source}: SSP 1.0 cannot declare " + "; ".join(found)
                            + ": export with --ssp-version 2.0")


def _typed(parent, ns, kind, unit=None, value=None, enumeration=None):
    """A typed element (ssc:Real, ssv:Enumeration, ...) of SSP element type ``kind``;
    ``enumeration`` names an ssc:Enumeration of the file's Enumerations (which SSP
    1.0 requires)."""
    attrib = {}
    if unit and kind in _WITH_UNIT:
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


class _Export:
    """What one export collects while it writes the components: the FMUs (and
    input tables) to pack, by their resource names, the units and the Enumerations
    to declare."""

    def __init__(self, version):
        self.version = version
        self.resources, self.units, self.enumerations = {}, {}, _Enumerations()

    def resource(self, fmu):
        return self.resources.setdefault(fmu.resolve(), f"resources/{fmu.name}")

    def connector(self, connectors, md, v, where):
        """One ssd:Connector for ``v``: typed, with its unit, its Enumeration, its
        dimensions (SSP 2.0)."""
        kind = ssp_type(v, self.version, where)
        c = etree.SubElement(connectors, _q("ssd", "Connector"), name=v.name,
                             kind=v.causality)
        enumeration = self.enumerations.name_of(md, v) if kind == "Enumeration" else None
        _typed(c, "ssc", kind, v.unit, enumeration=enumeration)
        # FMPy's shape: each Dimension's start, or its structural parameter's start
        for size in v.shape if getattr(v, "dimensions", None) else ():
            etree.SubElement(c, _q("ssc", "Dimension"), size=str(size))
        if v.unit and kind in _WITH_UNIT:
            self.units[v.unit] = next((u for u in md.unitDefinitions
                                       if u.name == v.unit), None)

    def component(self, elements, name, comp, md):
        """The ssd:Component ``name`` of ``comp``: its connectors and parameter set."""
        where = f"component {name!r}"
        element = etree.SubElement(elements, _q("ssd", "Component"), name=name,
                                   type=FMU_TYPE, source=self.resource(comp.fmu))
        connectors = etree.SubElement(element, _q("ssd", "Connectors"))
        variables = {v.name: v for v in md.modelVariables}
        for v in md.modelVariables:
            if v.causality in ("input", "output") or (v.causality == "parameter"
                                                      and v.name in comp.values):
                self.connector(connectors, md, v, where)
        if not comp.values:
            return
        bindings = etree.SubElement(element, _q("ssd", "ParameterBindings"))
        binding = etree.SubElement(bindings, _q("ssd", "ParameterBinding"))
        values = etree.SubElement(binding, _q("ssd", "ParameterValues"))
        pset = etree.SubElement(values, _q("ssv", "ParameterSet"), version=self.version,
                                name=PARAMETER_SET)
        params = etree.SubElement(pset, _q("ssv", "Parameters"))
        for var, value in comp.values.items():
            p = etree.SubElement(params, _q("ssv", "Parameter"), name=var)
            v = variables[var]
            kind = ssp_type(v, self.version, where)
            if kind == "Enumeration":
                _typed(p, "ssv", kind, value=_item_name(v, value),
                       enumeration=self.enumerations.name_of(md, v))
            else:
                _typed(p, "ssv", kind, value=value)

    def write_units(self, root):
        if not self.units:
            return
        units_node = etree.SubElement(root, _q("ssd", "Units"))
        for unit_name, definition in self.units.items():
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


def _export_connections(ssd_system, system):
    if not system.connections:
        return
    connections = etree.SubElement(ssd_system, _q("ssd", "Connections"))
    for c in system.connections:
        conn = etree.SubElement(connections, _q("ssd", "Connection"),
                                startElement=c.source, startConnector=c.source_variable,
                                endElement=c.target, endConnector=c.target_variable)
        if c.transform:
            etree.SubElement(conn, _q("ssc", "LinearTransformation"),
                             factor=repr(c.factor), offset=repr(c.offset))


def _export_master(default, system, out):
    """Our annotation on ssd:DefaultExperiment: what SSP has no place for. Returns
    the input tables to pack, {resource name: CSV path}."""
    exp = system.experiment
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
            _export_several(master, label, v, out.resources)
            continue
        var = etree.SubElement(master, _q("m", "Variant"), label=label,
                               component=v.component)
        if v.fmu is not None:
            var.set("source", out.resource(v.fmu))
        _export_values(var, v.values)
    return tables


def _refuse_solver_settings(system):
    """Our annotation does not carry a component's kind nor its solver settings
    (orchestrator.model_exchange): refused rather than lost."""
    chosen = [n for n, c in system.components.items() if c.kind is not None or c.solver]
    if chosen:
        raise ScenarioError(f"{system.source}: [components.{chosen[0]}] kind and solver "
                            "settings (kind, solver, rtol, atol, max_step) do not carry "
                            "over to an SSP yet: export without them")


def export(system: System, path, version="1.0") -> Path:
    """Write ``system`` as an SSP archive of ``version`` (1.0 or 2.0) at ``path``;
    returns the path. What the version cannot declare (an FMI 3.0 type or array in
    1.0) is refused, naming the component and variable."""
    if version not in VERSIONS:
        raise ScenarioError(f"SSP version {version!r}: this exporter writes "
                            f"{' or '.join(VERSIONS)}")
    _refuse_solver_settings(system)
    path = Path(path)
    out = _Export(version)
    root = etree.Element(_q("ssd", "SystemStructureDescription"),
                         nsmap={"ssd": SSD, "ssc": SSC, "ssv": SSV},
                         version=version, name=system.name,
                         generationTool="astftsmc-fmi orchestrator")
    ssd_system = etree.SubElement(root, _q("ssd", "System"), name=system.name)
    elements = etree.SubElement(ssd_system, _q("ssd", "Elements"))
    descriptions = {n: read_model_description(str(c.fmu))
                    for n, c in system.components.items()}
    if version == "1.0":
        _refuse_for_ssp1(system, descriptions)
    for name, comp in system.components.items():
        out.component(elements, name, comp, descriptions[name])
    _export_connections(ssd_system, system)
    out.enumerations.write(root)
    out.write_units(root)
    exp = system.experiment
    default = etree.SubElement(root, _q("ssd", "DefaultExperiment"),
                               startTime=repr(exp.start_time), stopTime=repr(exp.stop_time))
    tables = _export_master(default, system, out)
    validate(root, version=version)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd",
                   etree.tostring(root, pretty_print=True, xml_declaration=True,
                                  encoding="UTF-8"))
        for fmu, resource in out.resources.items():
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


#: SSP's integer types: 1.0's Integer, 2.0's FMI 3.0 ones
_INTEGERS = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
             "UInt64")


def _value(element, where):
    kind = etree.QName(element).localname
    text = _attr(element, "value", where, required=True)
    if kind in ("Real", "Float64", "Float32"):
        return _real(text, where)
    if kind in _INTEGERS:
        return _integer(text, where)
    if kind == "Boolean":
        return _boolean(text, where)
    if kind in ("String", "Enumeration"):       # an Enumeration by its item's name
        return text
    if kind == "Binary":                        # xs:hexBinary (the schema checked it)
        return bytes.fromhex(text)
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
        ".//ssd:Connector/ssc:Clock": "clock connectors (SSP 2.0)",
        ".//ssd:Connector/ssd:Clock": "connectors associated with clocks (SSP 2.0)",
        ".//ssc:Dimension[@sizeConnector]":
            "array sizes given by a connector (ssc:Dimension sizeConnector, SSP 2.0)",
        ".//ssd:Connection[@startIndices]": "array slices in connections (startIndices)",
        ".//ssd:Connection[@endIndices]": "array slices in connections (endIndices)",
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
    named = f"{source}: SystemStructure.ssd" if workspace is not None else source
    root = _parse(data, source, named)
    if etree.QName(root).namespace != SSD or \
            etree.QName(root).localname != "SystemStructureDescription":
        raise ScenarioError(f"{source}: not an SSP system structure description (root "
                            f"element {etree.QName(root).localname!r})")
    if root.get("version") not in VERSIONS:
        raise ScenarioError(f"{source}: SSP version {root.get('version')!r} is not "
                            f"supported; this loader reads SSP {' and '.join(VERSIONS)}")
    validate(root, named)
    unsupported = _unsupported(root, source)
    if unsupported:
        raise ScenarioError(f"{source}: not supported: " + "; ".join(unsupported))
    components = {}
    for comp in root.findall("ssd:System/ssd:Elements/ssd:Component", NS):
        component = _load_component(comp, folder, source, components)
        components[component.name] = component
    connections = [_load_connection(conn, source) for conn in
                   root.findall("ssd:System/ssd:Connections/ssd:Connection", NS)]
    default = root.find("ssd:DefaultExperiment", NS)
    where = f"{source}: ssd:DefaultExperiment"
    start = _real(default.get("startTime", "0.0"), where, "startTime") \
        if default is not None else 0.0
    stop = _real(default.get("stopTime", "1.0"), where, "stopTime") \
        if default is not None else 1.0
    master = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation"
                       f"[@type='{ANNOTATION}']/m:Master", NS)
    ours = _load_master(master, source, folder, components, step) \
        if master is not None else _Master(step)
    if ours.step is None:
        raise ScenarioError(f"{source}: SSP {root.get('version')} gives no "
                            "communication step and the file has none of ours: "
                            "pass --step")
    system = System(name=root.get("name") or stem, components=components,
                    connections=connections,
                    experiment=Experiment(start, stop, ours.step, ours.algorithm,
                                          ours.order, ours.feedthrough, **ours.loops),
                    record=ours.record, source=source, variants=ours.variants,
                    inputs=tuple(ours.inputs), workspace=workspace,
                    record_interval=ours.interval)
    check(system)
    check_variants(system)
    return system


def _load_component(comp, folder, source, components):
    """The Component of an ssd:Component, its parameter bindings applied."""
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
        values.update(_load_binding(binding, folder, source, where))
    return Component(name, fmu, values)


def _load_binding(binding, folder, source, where):
    """{parameter: value} of one ssd:ParameterBinding: its inline parameter sets
    and its .ssv file (validated against the schemas of the version it declares),
    the binding's prefix taken off the names."""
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
    values = {}
    for pset in sets:
        for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
            name = p.get("name")
            if prefix and name.startswith(prefix):
                name = name[len(prefix):]
            typed = [e for e in p if isinstance(e.tag, str)]
            if not typed:
                raise ScenarioError(f"{where}: parameter {name!r} has no value")
            values[name] = _value(typed[0], f"{where}: parameter {name!r}")
    return values


def _load_connection(conn, source):
    t = conn.find("ssc:LinearTransformation", NS)
    ends = [conn.get(k) for k in _ENDS]
    where = f"{source}: connection {ends[0]}.{ends[1]} -> {ends[2]}.{ends[3]}"
    return Connection(
        *ends,
        _real(t.get("factor", "1.0"), where, "factor") if t is not None else 1.0,
        _real(t.get("offset", "0.0"), where, "offset") if t is not None else 0.0,
        t is not None)


@dataclass
class _Master:
    """What our annotation says (the defaults where a file has none)."""
    step: float | None = None
    algorithm: str = "gauss-seidel"
    feedthrough: bool = True
    interval: int = 1
    order: tuple | None = None
    record: tuple | None = None
    inputs: list = field(default_factory=list)
    variants: dict = field(default_factory=dict)
    loops: dict = field(default_factory=dict)     # the loop and step-control settings


def _load_master(master, source, folder, components, step):
    """Our m:Master annotation: the step (``step`` wins over it), algorithm,
    recording, step multiples (set on ``components``), input tables, variants."""
    where = f"{source}: annotation {ANNOTATION}"
    ours = _Master(step)
    if step is None and master.get("step") is not None:
        ours.step = _real(master.get("step"), where, "step")
    ours.algorithm = master.get("algorithm", ours.algorithm)
    ours.feedthrough = _boolean(master.get("feedthrough", "true"), where, "feedthrough")
    ours.interval = _integer(master.get("recordInterval", "1"), where, "recordInterval")
    ours.loops = _loop_settings(master, where)
    for m in master.findall("m:Component", NS):
        if m.get("name") not in components:
            raise ScenarioError(f"{where}: m:Component names no component: "
                                f"{m.get('name')!r}")
        components[m.get("name")].step_multiple = _integer(
            _attr(m, "stepMultiple", where, required=True), where,
            f"stepMultiple of {m.get('name')!r}")
    ours.order = tuple(_attr(m, "component", where, required=True)
                       for m in master.findall("m:Order", NS)) or None
    ours.record = tuple(_attr(m, "variable", where, required=True)
                        for m in master.findall("m:Record", NS)) or None
    for m in master.findall("m:Inputs", NS):
        from .scenario import read_input_table
        from .system import InputTable
        comp = _attr(m, "component", where, required=True)
        if comp not in components:
            raise ScenarioError(f"{where}: m:Inputs names no component: {comp!r}")
        table = inside(folder, _attr(m, "source", where, required=True), where,
                       "input table")
        ours.inputs.append(InputTable(comp, table, read_input_table(
            table, f"{source}: input table of {comp!r}")))
    for v in master.findall("m:Variant", NS):
        label = _attr(v, "label", where, required=True)
        ours.variants[label] = _load_variant(v, label, f"{source}: variant {label!r}",
                                             folder, components)
    return ours


def _load_variant(v, label, where, folder, components):
    """The Variant of an m:Variant: one component in its place, or several."""
    if v.get("component") is None:
        return _load_several(v, label, where, folder, components)
    if v.get("component") not in components:
        raise ScenarioError(f"{where}: component must be one of "
                            f"{list(components)}, not {v.get('component')!r}")
    fmu = None
    if v.get("source") is not None:
        fmu = inside(folder, v.get("source"), where, "source")
        if not fmu.is_file():
            raise ScenarioError(f"{where}: no FMU at {v.get('source')!r} in "
                                "the archive")
    return Variant(label, v.get("component"), fmu, _load_values(v, where))
