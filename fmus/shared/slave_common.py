"""What our slaves share whatever their FMI version: the input-change hook, the model built from
the parameters once (again only after a parameter is set), declared output dependencies, one
clear message for unusable parameters, and an FMU state that includes the model's internal state.  fmi_support (pythonfmu, FMI 2.0) and fmi3_support (pythonfmu3, FMI 3.0)
put it in front of their library's slave class.  Standard library only.
"""


class FmuParameterError(ValueError):
    """A parameter value the model cannot run with."""


class SlaveCommon:
    """Mixin before Fmi2Slave or Fmi3Slave; ``ERROR`` is the library's error status."""

    author = "NDO-NTSMC FMU project"
    license = "MIT"
    ERROR = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._units = {}
        self._dependencies = {}
        self._parameter_names = set()
        self._model = None

    def _parameter(self, name, causality):
        """Note that the attribute ``name`` is registered as a variable of ``causality`` (an enum member
        of pythonfmu or pythonfmu3)."""
        if causality.name == "parameter":
            self._parameter_names.add(name)

    def _set(self, name, value):
        setattr(self, name, value)
        self._changed(name)

    def _changed(self, name):
        if name in self._parameter_names:
            self.parameters_changed()
        self.inputs_changed()

    def inputs_changed(self):
        """Hook: an input or parameter was set (outputs that feed through must be recomputed)."""

    def parameters_changed(self):
        """A parameter was set: the model is built again when it is next used."""
        self._model = None

    def model(self):
        """``build_model()``, kept until a parameter is set: the step need not gather its parameters."""
        if self._model is None:
            self._model = self.build_model()
        return self._model

    def build_model(self):
        """Hook: the model object the step calls, made from the current parameter values."""

    def depends(self, outputs, inputs):
        """Declare that ``outputs`` feed through directly from ``inputs`` (and from nothing else)."""
        for o in outputs:
            self._dependencies[o] = list(inputs)

    def require(self, problems):
        """Stop initialization with one clear message when the parameters cannot be used."""
        if problems:
            message = f"{self.instance_name}: " + "; ".join(problems)
            self.log(message, self.ERROR)
            raise FmuParameterError(message)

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
