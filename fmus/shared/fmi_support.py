"""FMI plumbing shared by our pythonfmu slaves.

pythonfmu 0.7 writes no units, no output dependencies and no InitialUnknowns, and saves only
registered variables in an FMU state.  ``ArmSlave`` adds all three (the first two with
fmi_xml.complete), so that every FMU passes ``fmpy validate`` and a master sees the true direct
feedthrough of each output.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from . import fmi_xml

PARAMETER = Fmi2Causality.parameter
INPUT = Fmi2Causality.input
OUTPUT = Fmi2Causality.output


class FmuParameterError(ValueError):
    """A parameter value the model cannot run with."""


class ArmSlave(Fmi2Slave):
    """Base of our FMUs: vector variables with units, true ModelStructure, complete FMU state."""

    author = "NDO-NTSMC FMU project"
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._units = {}
        self._dependencies = {}

    # --- variables -----------------------------------------------------------------------
    def scalar(self, name, causality, unit, description, integer=False):
        """Register the attribute ``name`` as an FMI variable (parameters are fixed)."""
        variability = Fmi2Variability.fixed if causality == PARAMETER else Fmi2Variability.continuous
        if integer:
            variability = Fmi2Variability.fixed
        kind = Integer if integer else Real
        self.register_variable(kind(name, causality=causality, variability=variability, description=description,
                                    getter=lambda: getattr(self, name), setter=lambda v: self._set(name, v)))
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
            self.register_variable(Real(vname, causality=causality, variability=variability,
                                        description=f"{description}, joint {i + 1}", getter=get, setter=setter),
                                   nested=False)
            self._units[vname] = unit
            names.append(vname)
        return names

    def matrix(self, name, causality, unit, description):
        """Register the list-of-rows attribute ``name`` as variables name[i,j]."""
        rows = getattr(self, name)
        for i, row in enumerate(rows):
            for j in range(len(row)):
                vname = f"{name}[{i + 1},{j + 1}]"
                self.register_variable(Real(vname, causality=causality, variability=Fmi2Variability.fixed,
                                            description=f"{description}, element ({i + 1},{j + 1})",
                                            getter=lambda i=i, j=j: getattr(self, name)[i][j],
                                            setter=lambda v, i=i, j=j: self._set_matrix_item(name, i, j, v)),
                                       nested=False)
                self._units[vname] = unit

    def _set(self, name, value):
        setattr(self, name, value)
        self.inputs_changed()

    def _set_item(self, name, i, value):
        getattr(self, name)[i] = value
        self.inputs_changed()

    def _set_matrix_item(self, name, i, j, value):
        getattr(self, name)[i][j] = value
        self.inputs_changed()

    def inputs_changed(self):
        """Hook: an input or parameter was set (outputs that feed through must be recomputed)."""

    def depends(self, outputs, inputs):
        """Declare that ``outputs`` feed through directly from ``inputs`` (and from nothing else)."""
        for o in outputs:
            self._dependencies[o] = list(inputs)

    def log(self, msg, status=Fmi2Status.ok, category=None, debug=None):
        """pythonfmu hands the text to the host's logger as a printf format: escape its '%'."""
        super().log(str(msg).replace("%", "%%"), status, category, debug)

    def require(self, problems):
        """Stop initialization with one clear message when the parameters cannot be used."""
        if problems:
            message = f"{self.instance_name}: " + "; ".join(problems)
            self.log(message, Fmi2Status.error)
            raise FmuParameterError(message)

    # --- model description ---------------------------------------------------------------
    def to_xml(self, model_options=dict()):
        return fmi_xml.complete(super().to_xml(model_options), self.vars.values(), self._units, self._dependencies)

    # --- FMU state -----------------------------------------------------------------------
    def internal_state(self):
        """State that is not an FMI variable, as JSON-serializable values."""
        return {}

    def restore_internal_state(self, state):
        pass

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["__internal__"] = self.internal_state()
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        internal = state.pop("__internal__", {})
        super()._set_fmu_state(state)
        self.restore_internal_state(internal)
