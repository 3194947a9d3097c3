"""Base of the benchmark FMUs: Real variables by name, outputs declared without direct feedthrough.

pythonfmu 0.7 writes output dependencies as "unknown" (a master must then assume that every
input feeds through, and a ring of FMUs would be an algebraic loop).  Bundled into each
benchmark FMU under this globally unique module name.
"""
from xml.etree.ElementTree import SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
             "output": Fmi2Causality.output}


class BenchSlave(Fmi2Slave):
    author = "cosim benchmark"

    def real(self, name, causality):
        """Register the float attribute ``name`` (an output depends on no input directly)."""
        kind = CAUSALITY[causality]
        variability = Fmi2Variability.fixed if kind == Fmi2Causality.parameter else Fmi2Variability.continuous
        self.register_variable(Real(name, causality=kind, variability=variability))

    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        index = {v.name: i + 1 for i, v in enumerate(self.vars.values())}
        root.remove(root.find("ModelStructure"))
        structure = SubElement(root, "ModelStructure")
        outputs = [v.name for v in self.vars.values() if v.causality == Fmi2Causality.output]
        parameters = [index[v.name] for v in self.vars.values() if v.causality == Fmi2Causality.parameter]
        out_node = SubElement(structure, "Outputs")
        init_node = SubElement(structure, "InitialUnknowns")
        for name in outputs:
            SubElement(out_node, "Unknown", index=str(index[name]), dependencies="")
            SubElement(init_node, "Unknown", index=str(index[name]), dependencies=" ".join(map(str, parameters)))
        return root
