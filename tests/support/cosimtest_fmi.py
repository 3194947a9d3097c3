"""Base class of the small test FMUs: named variables with units, declared direct feedthrough,
and internal attributes kept in the FMU state.

pythonfmu 0.7 writes output dependencies as "unknown" (a master must then assume every
input feeds through) and saves only registered variables in an FMU state; the master tests
need both to be exact.  Bundled into every test FMU under this one, globally unique name.
"""
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

#: unit -> (SI base-unit exponents, factor to the base unit)
UNITS = {"m": ({"m": 1}, 1.0), "mm": ({"m": 1}, 0.001), "m/s": ({"m": 1, "s": -1}, 1.0),
         "N": ({"kg": 1, "m": 1, "s": -2}, 1.0), "s": ({"s": 1}, 1.0), "kg": ({"kg": 1}, 1.0),
         "N/m": ({"kg": 1, "s": -2}, 1.0), "N.s/m": ({"kg": 1, "s": -1}, 1.0)}

CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
             "output": Fmi2Causality.output}


class TestSlave(Fmi2Slave):
    """Register variables with ``real``; list non-variable state attributes in ``internal``."""

    author = "cosim master tests"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._units = {}
        self._dependencies = {}
        self.internal = []

    def real(self, name, causality, unit=None, getter=None, depends=(), attribute=None):
        """One Real variable; an output with ``getter`` is computed on read and depends directly
        on the inputs named in ``depends`` (and on nothing else)."""
        kind = CAUSALITY[causality]
        variability = Fmi2Variability.fixed if kind == Fmi2Causality.parameter else Fmi2Variability.continuous
        attribute = attribute or name
        if getter is None:
            if "[" in name:                      # name[i] is element i of the list attribute name
                base, index = name[:-1].split("[")
                i = int(index) - 1
                getter = lambda: getattr(self, base)[i]  # noqa: E731
                setter = lambda v: getattr(self, base).__setitem__(i, v)  # noqa: E731
            else:
                getter = lambda: getattr(self, attribute)  # noqa: E731
                setter = lambda v: setattr(self, attribute, v)  # noqa: E731
        else:
            setter = None
        self.register_variable(Real(name, causality=kind, variability=variability, getter=getter, setter=setter),
                               nested=False)
        if unit:
            self._units[name] = unit
        if kind == Fmi2Causality.output:
            self._dependencies[name] = list(depends)

    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        index = {v.name: i + 1 for i, v in enumerate(self.vars.values())}
        for element in root.find("ModelVariables"):
            unit = self._units.get(element.get("name"))
            if unit:
                element.find("Real").set("unit", unit)
        used = sorted(set(self._units.values()))
        if used:
            definitions = Element("UnitDefinitions")
            for unit in used:
                exponents, factor = UNITS[unit]
                attrib = {k: str(v) for k, v in exponents.items()}
                if factor != 1.0:
                    attrib["factor"] = repr(factor)
                SubElement(SubElement(definitions, "Unit", name=unit), "BaseUnit", attrib)
            root.insert(list(root).index(root.find("CoSimulation")) + 1, definitions)
        root.remove(root.find("ModelStructure"))
        structure = SubElement(root, "ModelStructure")
        outputs = [v.name for v in self.vars.values() if v.causality == Fmi2Causality.output]
        parameters = [index[v.name] for v in self.vars.values() if v.causality == Fmi2Causality.parameter]
        if outputs:
            out_node = SubElement(structure, "Outputs")
            init_node = SubElement(structure, "InitialUnknowns")
            for name in outputs:
                inputs = sorted(index[i] for i in self._dependencies[name])
                SubElement(out_node, "Unknown", index=str(index[name]), dependencies=" ".join(map(str, inputs)))
                SubElement(init_node, "Unknown", index=str(index[name]),
                           dependencies=" ".join(map(str, sorted(inputs + parameters))))
        return root

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state.update({name: getattr(self, name) for name in self.internal})
        return state                          # pythonfmu restores unknown keys with setattr


def rk4(f, x, v, h, n):
    """n RK4 substeps of x' = v, v' = f(x, v) over h."""
    dt = h / n
    for _ in range(n):
        k1x, k1v = v, f(x, v)
        k2x, k2v = v + 0.5 * dt * k1v, f(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v)
        k3x, k3v = v + 0.5 * dt * k2v, f(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v)
        k4x, k4v = v + dt * k3v, f(x + dt * k3x, v + dt * k3v)
        x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return x, v
