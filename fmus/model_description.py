"""Complete pythonfmu's modelDescription.xml with what pythonfmu 0.7.0 cannot write.

pythonfmu writes no units, no ``initial`` for outputs and no dependencies; hosts then
assume that every output depends on every input (false algebraic loops in OMSimulator)
and ``fmpy validate`` misses InitialUnknowns. From the slave's declarations
(:class:`astftsmc.fmu_support.DeclaredSlave`) this module adds:

- UnitDefinitions with SI base units, and ``unit`` on every Real that has one;
- ``initial="calculated"`` on outputs, which are computed, never fixed start values;
- ModelStructure/Outputs with the declared same-instant ``dependencies`` (empty for
  outputs of states);
- ModelStructure/InitialUnknowns: every output, depending on its declared inputs and
  on the parameters (the knowns of initialization mode).

:func:`to_fmi3` writes the FMI 3.0 description of the same model from the completed
FMI 2.0 one, so both come from the one set of declarations.
"""

import xml.etree.ElementTree as ET

# The FMI 2.0 schema fixes the order of fmiModelDescription's children.
_CHILD_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions",
                "LogCategories", "DefaultExperiment", "VendorAnnotations",
                "ModelVariables", "ModelStructure")


def complete(xml_bytes: bytes, declared: dict, units: dict, version: str,
             starts: dict = None) -> bytes:
    """The modelDescription.xml text with units, initial and model structure added.

    ``declared`` maps variable names to ``dict(unit=..., depends_on=(...))``;
    ``units`` maps unit names to their SI base-unit exponents; ``starts`` the true
    start values of Real variables, written with repr() because pythonfmu's 16
    significant digits do not read back as the same double (5/3, say).
    """
    root = ET.fromstring(xml_bytes)
    root.set("version", version)
    variables = root.find("ModelVariables").findall("ScalarVariable")
    index = {v.get("name"): i + 1 for i, v in enumerate(variables)}
    missing = set(index) ^ set(declared)
    if missing:
        raise ValueError(f"variables declared and registered differ: {sorted(missing)}")

    used_units = []
    for v in variables:
        name = v.get("name")
        unit = declared[name]["unit"]
        real = v.find("Real")
        if unit is not None:
            if real is None:
                raise ValueError(f"{name}: only Real variables can carry a unit")
            real.set("unit", unit)
            if unit not in used_units:
                used_units.append(unit)
        if real is not None and real.get("start") is not None and starts \
                and name in starts:
            real.set("start", repr(float(starts[name])))
        if v.get("causality") == "output":
            v.set("initial", "calculated")
            for typed in v:
                typed.attrib.pop("start", None)

    for old in root.findall("UnitDefinitions") + root.findall("ModelStructure"):
        root.remove(old)
    if used_units:
        defs = ET.Element("UnitDefinitions")
        for unit in used_units:
            ET.SubElement(ET.SubElement(defs, "Unit", name=unit), "BaseUnit",
                          {k: str(e) for k, e in units[unit].items()})
        root.append(defs)

    outputs = [v.get("name") for v in variables if v.get("causality") == "output"]
    parameters = [v.get("name") for v in variables if v.get("causality") == "parameter"]
    for name in outputs:
        for dep in declared[name]["depends_on"]:
            if dep not in index or \
                    variables[index[dep] - 1].get("causality") != "input":
                raise ValueError(f"output {name} declares a dependency on {dep}, "
                                 "which is not an input")

    def refs(names):
        return " ".join(str(i) for i in sorted(index[n] for n in names))

    structure = ET.SubElement(root, "ModelStructure")
    if outputs:
        out_node = ET.SubElement(structure, "Outputs")
        for name in outputs:
            ET.SubElement(out_node, "Unknown", index=str(index[name]),
                          dependencies=refs(declared[name]["depends_on"]))
        init_node = ET.SubElement(structure, "InitialUnknowns")
        for name in sorted(outputs, key=index.get):
            ET.SubElement(init_node, "Unknown", index=str(index[name]),
                          dependencies=refs(tuple(declared[name]["depends_on"])
                                            + tuple(parameters)))

    root[:] = sorted(root, key=lambda child: _CHILD_ORDER.index(child.tag))
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


# -- FMI 3.0 ---------------------------------------------------------------------------

#: FMI 2.0 type element -> FMI 3.0 variable element (the only types our models have)
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean",
              "String": "String"}
#: FMI 2.0 CoSimulation attribute -> its FMI 3.0 name (the others have none)
_FMI3_CS = {"modelIdentifier": "modelIdentifier",
            "needsExecutionTool": "needsExecutionTool",
            "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess",
            "canHandleVariableCommunicationStepSize":
                "canHandleVariableCommunicationStepSize",
            "canGetAndSetFMUstate": "canGetAndSetFMUState",
            "canSerializeFMUstate": "canSerializeFMUState",
            "providesDirectionalDerivative": "providesDirectionalDerivatives"}
#: the FMI 3.0 build's independent variable
TIME = "time"
_FMI3_ROOT = ("description", "author", "version", "copyright", "license",
              "generationTool", "generationDateAndTime", "variableNamingConvention")
_FMI3_CHILD_ORDER = ("CoSimulation", "UnitDefinitions", "TypeDefinitions",
                     "LogCategories", "DefaultExperiment", "ModelVariables",
                     "ModelStructure")


def to_fmi3(xml_bytes: bytes, instantiation_token: str) -> bytes:
    """The FMI 3.0 co-simulation modelDescription.xml of the model a completed FMI 2.0
    one (:func:`complete`) describes: the same variables with the same value
    references, names, descriptions, causalities, variabilities, initial, units,
    start values, min/max, the same dependencies and default experiment, the same
    capability flags (under their FMI 3.0 names), and no event mode. FMI 3.0 names
    dependencies by value reference where FMI 2.0 counts variables from 1, and
    requires an independent variable: ``time``, after the last value reference.

    Raises ValueError for what this mapping does not carry (an Enumeration, a
    derivative: no model of ours has one), naming the variable."""
    old = ET.fromstring(xml_bytes)
    root = ET.Element("fmiModelDescription", fmiVersion="3.0",
                      modelName=old.get("modelName"),
                      instantiationToken=instantiation_token)
    for key in _FMI3_ROOT:
        if old.get(key) is not None:
            root.set(key, old.get(key))
    cs_old = old.find("CoSimulation")
    cs = ET.SubElement(root, "CoSimulation")
    for key, new in _FMI3_CS.items():
        if cs_old.get(key) is not None:
            cs.set(new, cs_old.get(key))
    cs.set("hasEventMode", "false")
    for tag in ("UnitDefinitions", "DefaultExperiment"):   # the same schema in both
        if old.find(tag) is not None:
            root.append(old.find(tag))
    if old.find("LogCategories") is not None:
        logs = ET.SubElement(root, "LogCategories")
        for category in old.find("LogCategories"):
            ET.SubElement(logs, "Category", {
                k: v.replace("fmi2", "fmi3") for k, v in category.attrib.items()})
    variables = old.find("ModelVariables").findall("ScalarVariable")
    new_variables = ET.SubElement(root, "ModelVariables")
    for v in variables:
        new_variables.append(_fmi3_variable(v))
    new_variables.append(_independent_time(old, variables))
    _fmi3_structure(old, root, [v.get("valueReference") for v in variables])
    root[:] = sorted(root, key=lambda child: _FMI3_CHILD_ORDER.index(child.tag))
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _fmi3_variable(v):
    """One FMI 2.0 ScalarVariable as its FMI 3.0 variable element."""
    typed = next(iter(v))
    if typed.tag not in FMI3_TYPES or typed.get("derivative") is not None:
        raise ValueError(f"{v.get('name')}: an FMI 2.0 {typed.tag}"
                         f"{' with a derivative' if typed.tag in FMI3_TYPES else ''} "
                         "has no FMI 3.0 mapping here")
    attrib = dict(v.attrib)
    attrib.update((k, val) for k, val in typed.attrib.items()
                  if not (typed.tag == "String" and k == "start"))
    element = ET.Element(FMI3_TYPES[typed.tag], attrib)
    if typed.tag == "String" and typed.get("start") is not None:
        ET.SubElement(element, "Start", value=typed.get("start"))
    return element


def _independent_time(old, variables):
    """FMI 3.0's independent variable (required: exactly one), ``time``, with the
    value reference after the last one (the FMI 3.0 wrapper answers it)."""
    if any(v.get("name") == TIME for v in variables):
        raise ValueError(f"a variable is named {TIME!r}, the name of FMI 3.0's "
                         "independent variable here")
    time = ET.Element("Float64", name=TIME, valueReference=str(
        1 + max((int(v.get("valueReference")) for v in variables), default=-1)),
        causality="independent", variability="continuous",
        description="the simulation time")
    if old.find("UnitDefinitions/Unit[@name='s']") is not None:
        time.set("unit", "s")
    return time


def _fmi3_structure(old, root, value_references):
    """ModelStructure with Output and InitialUnknown elements, dependencies as value
    references (FMI 2.0's are indices counted from 1)."""
    structure = ET.SubElement(root, "ModelStructure")
    old_structure = old.find("ModelStructure")
    if old_structure is None:
        return

    def vrs(indices):
        return " ".join(value_references[int(i) - 1] for i in (indices or "").split())

    for group, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        node = old_structure.find(group)
        for unknown in (node if node is not None else ()):
            ET.SubElement(structure, tag,
                          valueReference=value_references[int(unknown.get("index")) - 1],
                          dependencies=vrs(unknown.get("dependencies")))
