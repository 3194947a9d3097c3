"""FMI 3.0 plumbing shared by our pythonfmu3 slaves: the registration API of fmi_support, with array ports.

The FMI 3.0 build of each FMU script (fmus/build.py, fmus/toolchain.py) imports this module where
the FMI 2.0 build imports fmi_support, so the same model code registers ``vector("q", ...)`` as one
Float64 array ``q`` of n elements (``matrix`` as a two-dimensional one) instead of the scalars
``q[1]`` .. ``q[n]``.  ``vector`` still returns the element names, which ``depends`` maps back to
their arrays, so a model declares its feedthrough the same way in both versions.

pythonfmu3 0.3.4 traps worked around here:
* its default setter of an array variable calls ``np.reshape(value, newshape=...)``, a keyword
  numpy 2.4 removed: setting an array input (or restoring an FMU state) fails fatally.  Every
  variable registered here has its own setter (outputs a no-op one: pythonfmu3 would otherwise
  install the default for an output whose attribute exists, and call it in fmi3SetFMUState);
* an array variable built with ``dimensions`` imports numpy inside the FMU; the dimensions are
  set after construction, so the FMUs need no numpy, as the FMI 2.0 ones;
* its slave sets ``author``, ``license``, ``description`` and ``default_experiment`` to None in
  ``__init__``, over the class attributes: they are set again from the class;
* FMI 3.0 requires the independent variable ``time``, which pythonfmu3 does not declare: it is
  registered first (value reference 0) and follows the steps of the model;
* like pythonfmu, it writes no output dependencies (an FMI 3.0 Output without ``dependencies``
  depends on every input): fmi_xml.complete3 writes the true ModelStructure and the units.
"""
from pythonfmu3 import DefaultExperiment, Dimension, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability
from pythonfmu3 import Float64, Int32

from . import fmi_xml
from .slave_common import SlaveCommon

PARAMETER = Fmi3Causality.parameter
INPUT = Fmi3Causality.input
OUTPUT = Fmi3Causality.output
CAUSALITY = Fmi3Causality          # by name: CAUSALITY["input"]


def _array(name, shape, **kwargs):
    variable = Float64(name, **kwargs)
    variable._dimensions = [Dimension(start=str(n)) for n in shape]   # not at construction: no numpy import
    return variable


class ArmSlave(SlaveCommon, Fmi3Slave):
    """Base of our FMI 3.0 FMUs: array variables with units, true ModelStructure, complete FMU state."""

    ERROR = Fmi3Status.error
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in ("author", "license", "description", "default_experiment"):   # pythonfmu3 sets them None
            setattr(self, name, getattr(type(self), name, None))
        self._time = self.default_experiment.start_time
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, description="simulation time",
                                       getter=lambda: self._time, setter=lambda t: setattr(self, "_time", t)))
        setup, step = self.setup_experiment, self.do_step   # the model's own, wrapped to follow the time

        def setup_experiment(start_time, *args):
            self._time = start_time
            return setup(start_time, *args)

        def do_step(current_time, step_size):
            result = step(current_time, step_size)
            self._time = current_time + step_size
            return result

        self.setup_experiment, self.do_step = setup_experiment, do_step

    # --- variables -----------------------------------------------------------------------
    def scalar(self, name, causality, unit, description, integer=False):
        """Register the attribute ``name`` as an FMI variable (parameters and integers are fixed)."""
        fixed = causality == PARAMETER or integer
        kind = Int32 if integer else Float64
        self._register(kind(name, causality=causality, description=description,
                            variability=Fmi3Variability.fixed if fixed else Fmi3Variability.continuous,
                            getter=lambda: getattr(self, name), setter=self._setter(name, causality)), unit)

    def vector(self, name, causality, unit, description, values=None, size=None):
        """Register the list attribute ``name`` (or an output of ``size`` elements computed on read by
        ``values()``, which returns them all) as a Float64 array; returns the element names name[1] .. name[n]."""
        n = size or len(getattr(self, name))
        get = (lambda: list(values())) if values else (lambda: list(getattr(self, name)))
        variability = Fmi3Variability.fixed if causality == PARAMETER else Fmi3Variability.continuous
        self._register(_array(name, [n], causality=causality, variability=variability, description=description,
                              getter=get, setter=self._setter(name, causality, list)), unit)
        return [f"{name}[{i + 1}]" for i in range(n)]

    def matrix(self, name, causality, unit, description):
        """Register the list-of-rows attribute ``name`` as a two-dimensional Float64 array (row-major)."""
        rows, columns = len(getattr(self, name)), len(getattr(self, name)[0])
        self._register(_array(name, [rows, columns], causality=causality,
                              variability=Fmi3Variability.fixed, description=description,
                              getter=lambda: [x for row in getattr(self, name) for x in row],
                              setter=self._setter(name, causality, lambda v: [list(v[i * columns:(i + 1) * columns])
                                                                              for i in range(rows)])), unit)

    def _setter(self, name, causality, convert=lambda v: v):
        if causality == OUTPUT:
            return lambda value: None
        return lambda value: self._set(name, convert(value))

    def _register(self, variable, unit):
        self.register_variable(variable, nested=False)
        self._parameter(variable.name, variable.causality)
        self._units[variable.name] = unit

    # --- model description ---------------------------------------------------------------
    def to_xml(self, model_options=dict()):
        return fmi_xml.complete3(super().to_xml(model_options), self.vars.values(), self._units,
                                 {fmi_xml.array_name(o): {fmi_xml.array_name(i) for i in inputs}
                                  for o, inputs in self._dependencies.items()})
