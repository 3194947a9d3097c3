"""The parts of a modelDescription.xml that pythonfmu 0.7 (FMI 2.0) and pythonfmu3 (FMI 3.0) do not
write: units, UnitDefinitions and the true ModelStructure (every output's direct feedthrough, and
its InitialUnknowns).

Without declared dependencies a master must assume that every input feeds through to every
output, so a ring of FMUs would be an algebraic loop.  Our FMUs (fmi_support.ArmSlave), the test
FMUs and the benchmark FMUs all complete their descriptions with ``complete`` (FMI 3.0:
``complete3``, for fmi3_support.ArmSlave); the native plant's build writes its UnitDefinitions
with ``unit_definitions``.  Standard library only, and no imports from this package, so that
this file can also be bundled alone under another name.
"""
from xml.etree.ElementTree import Element, SubElement

#: Every unit our FMUs use -> the attributes of its BaseUnit: SI base-unit exponents, and a
#: ``factor`` where the unit is a multiple of the base unit.
UNITS = {
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "s": {"s": 1}, "1/s": {"s": -1}, "kg": {"kg": 1}, "m": {"m": 1}, "m/s2": {"m": 1, "s": -2},
    "kg.m2": {"kg": 1, "m": 2}, "kg.m2/s": {"kg": 1, "m": 2, "s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1}, "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
}


def unit_definitions(names, table=UNITS):
    """The UnitDefinitions element of the units ``names`` (in sorted order), from ``table``."""
    definitions = Element("UnitDefinitions")
    for unit in sorted(names):
        SubElement(SubElement(definitions, "Unit", name=unit), "BaseUnit", {k: str(v) for k, v in table[unit].items()})
    return definitions


def complete(root, variables, units, dependencies, table=UNITS):
    """Complete pythonfmu's model description ``root`` in place and return it.

    ``variables``: the slave's variables in registration order (``self.vars.values()``);
    ``units``: {variable name: unit}, set on its Real element and defined from ``table``;
    ``dependencies``: {output name: names of the inputs it feeds through from directly}, none
    for an output not listed.  InitialUnknowns: each output depends on those inputs and on
    every parameter.
    """
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    structure = _units_and_structure(root, units, table, lambda element: element.find("Real"))
    outputs = [v.name for v in variables if v.causality.name == "output"]
    parameters = [index[v.name] for v in variables if v.causality.name == "parameter"]
    if outputs:
        out_node = SubElement(structure, "Outputs")
        init_node = SubElement(structure, "InitialUnknowns")
        for name in outputs:
            inputs = sorted(index[i] for i in dependencies.get(name, ()))
            SubElement(out_node, "Unknown", index=str(index[name]), dependencies=" ".join(map(str, inputs)))
            SubElement(init_node, "Unknown", index=str(index[name]),
                       dependencies=" ".join(map(str, sorted(inputs + parameters))))
    return root


def _units_and_structure(root, units, table, value_of):
    """Set each unit on its variable's value element (``value_of``), add the UnitDefinitions of the units
    used, and replace the ModelStructure by an empty one, which is returned."""
    used = set()
    for element in root.find("ModelVariables"):
        unit, value = units.get(element.get("name")), value_of(element)
        if unit and value is not None:
            value.set("unit", unit)
            used.add(unit)
    if used:
        root.insert(list(root).index(root.find("CoSimulation")) + 1, unit_definitions(used, table))
    root.remove(root.find("ModelStructure"))
    return SubElement(root, "ModelStructure")


def array_name(name):
    """The FMI 3.0 array variable of an element name: ``q[2]`` -> ``q``."""
    return name.split("[", 1)[0]


def complete3(root, variables, units, dependencies, table=UNITS):
    """``complete`` for pythonfmu3's FMI 3.0 description: units on the Float64 variables, UnitDefinitions,
    and a ModelStructure of value references (``dependencies``: {output: names of the inputs it feeds
    through from}; InitialUnknowns: those inputs and every parameter)."""
    vr = {v.name: v.value_reference for v in variables}
    structure = _units_and_structure(root, units, table, lambda element: element if element.tag == "Float64" else None)
    outputs = [v.name for v in variables if v.causality.name == "output"]
    parameters = [vr[v.name] for v in variables if v.causality.name == "parameter"]
    for kind in ("Output", "InitialUnknown"):
        for name in outputs:
            inputs = sorted(vr[i] for i in dependencies.get(name, ()))
            known = inputs if kind == "Output" else sorted(inputs + parameters)
            SubElement(structure, kind, valueReference=str(vr[name]), dependencies=" ".join(map(str, known)))
    return root
