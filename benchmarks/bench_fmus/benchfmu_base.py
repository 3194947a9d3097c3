"""Base of the benchmark FMUs: Real variables by name, outputs declared without direct feedthrough.

pythonfmu 0.7 writes output dependencies as "unknown" (a master must then assume that every
input feeds through, and a ring of FMUs would be an algebraic loop).  Bundled into each
benchmark FMU under this globally unique module name, with fmus/shared/fmi_xml.py as
``benchfmu_fmi_xml`` (benchmarks/bench_fmus/__init__.py).
"""
from benchfmu_fmi_xml import complete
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
        return complete(super().to_xml(model_options), self.vars.values(), {}, {})
