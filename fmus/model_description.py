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
