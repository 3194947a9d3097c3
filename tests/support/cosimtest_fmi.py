"""Base class of the small test FMUs: named variables with units, declared direct feedthrough,
and internal attributes kept in the FMU state.

pythonfmu 0.7 writes output dependencies as "unknown" (a master must then assume every
input feeds through) and saves only registered variables in an FMU state; the master tests
need both to be exact.  Bundled into every test FMU under this one, globally unique name, with
fmus/shared/fmi_xml.py as ``cosimtest_fmi_xml`` (tests/support/build_test_fmus.py).
"""
from cosimtest_fmi_xml import complete
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

#: unit -> the attributes of its BaseUnit: SI base-unit exponents, and the factor to the base unit
UNITS = {"m": {"m": 1}, "mm": {"m": 1, "factor": 0.001}, "m/s": {"m": 1, "s": -1},
         "N": {"kg": 1, "m": 1, "s": -2}, "s": {"s": 1}, "kg": {"kg": 1},
         "N/m": {"kg": 1, "s": -2}, "N.s/m": {"kg": 1, "s": -1}}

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
        return complete(super().to_xml(model_options), self.vars.values(), self._units, self._dependencies, UNITS)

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
