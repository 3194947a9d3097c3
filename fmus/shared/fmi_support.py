"""FMI 2.0 plumbing shared by our pythonfmu slaves (fmi3_support is FMI 3.0's, with pythonfmu3).

pythonfmu 0.7 writes no units, no output dependencies and no InitialUnknowns, and saves only
registered variables in an FMU state.  ``ArmSlave`` adds all three (the first two with
fmi_xml.complete, the state with slave_common), so that every FMU passes ``fmpy validate`` and
a master sees the true direct feedthrough of each output.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from . import fmi_xml
from .slave_common import SlaveCommon

PARAMETER = Fmi2Causality.parameter
INPUT = Fmi2Causality.input
OUTPUT = Fmi2Causality.output
CAUSALITY = Fmi2Causality          # by name: CAUSALITY["input"]


class ArmSlave(SlaveCommon, Fmi2Slave):
    """Base of our FMUs: vector variables with units, true ModelStructure, complete FMU state."""

    ERROR = Fmi2Status.error
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._getters = {}   # value reference -> getter, for every Real variable registered below
        self._places = {}    # value reference -> (attribute, index, index) of every settable Real variable

    # --- variables -----------------------------------------------------------------------
    def scalar(self, name, causality, unit, description, integer=False):
        """Register the attribute ``name`` as an FMI variable (parameters are fixed)."""
        variability = Fmi2Variability.fixed if causality == PARAMETER else Fmi2Variability.continuous
        if integer:
            variability = Fmi2Variability.fixed
        kind = Integer if integer else Real
        var = kind(name, causality=causality, variability=variability, description=description,
                   getter=lambda: getattr(self, name), setter=lambda v: self._set(name, v))
        self.register_variable(var)
        if not integer:
            self._fast_access(var, (name, None, None))
        self._units[name] = unit

    def vector(self, name, causality, unit, description, getter=None, size=None):
        """Register variables name[1] .. name[n] (structured naming): the list attribute ``name``,
        or an output of ``size`` elements computed on read by ``getter(i)``."""
        variability = Fmi2Variability.fixed if causality == PARAMETER else Fmi2Variability.continuous
        names = []
        for i in range(size or len(getattr(self, name))):
            vname = f"{name}[{i + 1}]"
            get = (lambda i=i: getter(i)) if getter else (lambda i=i: getattr(self, name)[i])
            setter = None if causality == OUTPUT else (lambda v, i=i: self._set_item(name, i, v))
            var = Real(vname, causality=causality, variability=variability, description=f"{description}, joint {i + 1}",
                       getter=get, setter=setter)
            self.register_variable(var, nested=False)
            self._fast_access(var, (name, i, None) if setter else None)
            self._units[vname] = unit
            names.append(vname)
        return names

    def matrix(self, name, causality, unit, description):
        """Register the list-of-rows attribute ``name`` as variables name[i,j]."""
        rows = getattr(self, name)
        for i, row in enumerate(rows):
            for j in range(len(row)):
                vname = f"{name}[{i + 1},{j + 1}]"
                var = Real(vname, causality=causality, variability=Fmi2Variability.fixed,
                           description=f"{description}, element ({i + 1},{j + 1})",
                           getter=lambda i=i, j=j: getattr(self, name)[i][j],
                           setter=lambda v, i=i, j=j: self._set_matrix_item(name, i, j, v))
                self.register_variable(var, nested=False)
                self._fast_access(var, (name, i, j))
                self._units[vname] = unit

    def _fast_access(self, var, place):
        self._getters[var.value_reference] = var.getter
        if place is not None:
            self._places[var.value_reference] = place

    # --- the FMI calls of every step: pythonfmu's get_real/set_real through one table ----------------
    def get_real(self, vrs):
        """As pythonfmu's (the same getters in the same order), without its per-variable dispatch."""
        getters = self._getters
        try:
            found = [getters[vr] for vr in vrs]
        except KeyError:    # a variable that is not ours or not Real: pythonfmu's way, with its error
            return super().get_real(vrs)
        return [float(get()) for get in found]

    def set_real(self, vrs, values):
        """As pythonfmu's setters one by one, but ``inputs_changed`` once per call: it recomputes from
        all current values, so once after the last value is the same as once after each."""
        places = self._places
        try:
            found = [places[vr] for vr in vrs]
        except KeyError:
            return super().set_real(vrs, values)
        for (name, i, j), value in zip(found, values):
            if i is None:
                setattr(self, name, value)
            elif j is None:
                getattr(self, name)[i] = value
            else:
                getattr(self, name)[i][j] = value
        if found:
            self.inputs_changed()

    def _set_item(self, name, i, value):
        getattr(self, name)[i] = value
        self.inputs_changed()

    def _set_matrix_item(self, name, i, j, value):
        getattr(self, name)[i][j] = value
        self.inputs_changed()

    def log(self, msg, status=Fmi2Status.ok, category=None, debug=None):
        """pythonfmu hands the text to the host's logger as a printf format: escape its '%'."""
        super().log(str(msg).replace("%", "%%"), status, category, debug)

    # --- model description ---------------------------------------------------------------
    def to_xml(self, model_options=dict()):
        return fmi_xml.complete(super().to_xml(model_options), self.vars.values(), self._units, self._dependencies)
