"""FMI 3.0 instances, driven through fmpy.fmi3 with the interface of cosim.fmi.fmi2_cs.Component, so
that algorithms, loops and recorders cannot tell an FMI 3.0 FMU from an FMI 2.0 one.

* Values: FMI 3.0 gets and sets whole arrays.  ``buffer`` returns, for a list of element names,
  the value references of the variables behind them (``Access``); when the names are exactly
  those variables' elements in order (a whole-array connection), one call fills the caller's
  buffer directly, else the values go through a buffer of the whole arrays (``u[2]`` alone: the
  other elements keep the values the FMU has).
* Life cycle: instantiate; the structural parameters the description sets, in Configuration
  Mode; enter initialization mode (tolerance, start and stop time); start values; exit.
* Co-simulation runs without event mode and without early return (``eventModeUsed`` and
  ``earlyReturnAllowed`` false): the FMU handles its events inside fmi3DoStep, which is all a
  fixed-grid master needs.  A terminate request after a completed step keeps that step and ends
  the run at the next one; one inside the step (discard or early return) ends it at once.
* Model exchange: cosim.fmi.fmi2_me's stepping, with FMI 3.0's names for the same calls.
"""
import ctypes
import os

from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import (
    FMU3Model,
    FMU3Slave,
    fmi3Boolean,
    fmi3Float64,
    fmi3IntermediateUpdateCallback,
    fmi3LogMessageCallback,
    fmi3ValueReference,
)

from ..errors import FmuError, Terminated
from .fmi2_cs import _LOG_TARGETS, ERROR_CATEGORIES, FMI2CoSimulation
from .fmi2_me import FMI2ModelExchange
from .value_types import REAL, TYPES


def _route_log(env, status, category, message):
    target = _LOG_TARGETS.get(env or 0)
    if target is not None:
        target(env, None, status, category, message)


_LOGGER = fmi3LogMessageCallback(_route_log)   # one logger for every instance, dispatching on the environment


class Access:
    """The variables behind a list of element names, for one FMI 3.0 get or set of whole arrays."""

    def __init__(self, vtype, elements):
        offsets, variables = {}, []
        for e in elements:
            if e.valueReference not in offsets:
                offsets[e.valueReference] = sum(v.size for v in variables)
                variables.append(e)
        self.vrs = (fmi3ValueReference * len(variables))(*[v.valueReference for v in variables])
        self.nvr = len(variables)
        self.n_full = sum(v.size for v in variables)
        self.index = [offsets[e.valueReference] + e.index for e in elements]
        self.direct = self.index == list(range(self.n_full)) and vtype.fmi[3].ctype is not None
        self.full = None if self.direct else vtype.buffer(self.n_full, 3)

    def __iter__(self):
        return iter(self.vrs)


class FMI3CoSimulation(FMI2CoSimulation):
    """One instance of an FMI 3.0 co-simulation FMU."""

    fmpy_class = FMU3Slave
    fmi = 3

    def __init__(self, name, fmu_file, log_limit=200):
        super().__init__(name, fmu_file, log_limit)
        self._flags = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()]
        self._flag_refs = [ctypes.byref(f) for f in self._flags]
        self._terminate = None     # a terminate request after a completed step: ends the run at the next one
        self._experiment = None

    def _make_callbacks(self):
        self._callbacks = None     # FMI 3.0 passes the logger and the environment to fmi3Instantiate*

    # --- life cycle ------------------------------------------------------------------------------
    def instantiate(self, start, stop, logging=False, tolerance=None):
        """fmi3Instantiate*, the structural parameters in Configuration Mode; initialization mode is entered
        with the tolerance, start and stop time by ``enter_initialization``."""
        fmu, md = self.fmu, self.md
        resources = (os.path.join(fmu.unzipDirectory, "resources") + os.path.sep).encode("utf-8")
        args = (self.name.encode("utf-8"), md.guid.encode("utf-8"), resources, False, bool(logging))
        environment = ctypes.c_void_p(self._log_number)
        try:
            if self.interface == "modelExchange":
                fmu.component = fmu.fmi3InstantiateModelExchange(*args, environment, _LOGGER)
            else:
                fmu.intermediateUpdate = fmi3IntermediateUpdateCallback()
                fmu.component = fmu.fmi3InstantiateCoSimulation(*args, False, False, None, 0, environment, _LOGGER,
                                                                 fmu.intermediateUpdate)
        except Exception:
            fmu.component = None
        if not fmu.component:
            raise FmuError(f"component '{self.name}': fmi3Instantiate{self.interface[0].upper()}"
                           f"{self.interface[1:]} failed for {self.file.path} (wrong instantiation token, missing "
                           f"resources or a library the binary needs)", list(self.messages))
        self._instantiated = True
        errors = [c for c in ERROR_CATEGORIES if c in {c.name for c in md.logCategories}]
        if not logging and errors:
            self._call("setDebugLogging", True, errors, error=FmuError)
        if self.file.structural:
            self._call("enterConfigurationMode", error=FmuError)
            self._set_named(self.file.structural)
            self._call("exitConfigurationMode", error=FmuError)
        self._experiment = (tolerance, start, stop)
        self.time = None

    def enter_initialization(self):
        self._call("enterInitializationMode", *self._experiment, error=FmuError)

    def set_start_values(self, values):
        """Parameters and start values by element name; an array is set whole (the elements the description
        leaves out keep the FMU's values).  Structural parameters were set in Configuration Mode."""
        self._set_named({k: v for k, v in values.items() if k not in self.file.structural})

    def _set_named(self, values):
        by_variable = {}
        for name, value in values.items():
            by_variable.setdefault(self.variables[name].valueReference, {})[name] = value
        for vr, given in by_variable.items():
            variable = self.variables[next(iter(given))].variable
            names = [n for n, e in self.variables.items() if e.variable is variable]
            vtype = TYPES[variable.type]
            access, buffer, n = self.buffer(vtype, names)
            if len(given) < n:
                self.get_values(vtype, access, buffer, n)
            for i, name in enumerate(names):
                if name in given:
                    buffer[i] = vtype.to_fmi(given[name])
            self._write(vtype, access, buffer, n, FmuError)

    # --- values ----------------------------------------------------------------------------------
    def buffer(self, vtype, names):
        """(Access, a buffer for the named elements, their number); the whole arrays behind a partial
        list are read once, so that setting some elements leaves the others as the FMU has them."""
        access = Access(vtype, [self.variables[n] for n in names])
        if access.full is not None and names and vtype.fmi[3].ctype is not None:
            self._call(vtype.fmi[3].get, self.fmu.component, access.vrs, access.nvr, access.full, access.n_full,
                       error=FmuError)
        return access, vtype.buffer(len(names), 3), len(names)

    def get_real(self, access, values, n):       # the Real path of every step: one FMI call when direct
        if access.direct:
            self._call("fmi3GetFloat64", self.fmu.component, access.vrs, access.nvr, values, n)
        else:
            self.get_values(REAL, access, values, n)

    def set_real(self, access, values, n):
        if access.direct:
            self._call("fmi3SetFloat64", self.fmu.component, access.vrs, access.nvr, values, n)
        else:
            self._write(REAL, access, values, n)

    def get_values(self, vtype, access, values, n):
        if vtype.fmi[3].ctype is None:         # Binary: fmpy copies the bytes out
            full = self._call("getBinary", list(access.vrs), access.n_full)
        elif access.direct:
            self._call(vtype.fmi[3].get, self.fmu.component, access.vrs, access.nvr, values, n)
            return
        else:
            full = access.full
            self._call(vtype.fmi[3].get, self.fmu.component, access.vrs, access.nvr, full, access.n_full)
        for i, k in enumerate(access.index):
            values[i] = full[k]

    def set_values(self, vtype, access, values, n):
        self._write(vtype, access, values, n)

    def _write(self, vtype, access, values, n, error=None):
        error = {"error": error} if error else {}
        if access.direct:
            self._call(vtype.fmi[3].set, self.fmu.component, access.vrs, access.nvr, values, n, **error)
            return
        full = access.full
        for i, k in enumerate(access.index):
            full[k] = values[i]
        if vtype.fmi[3].ctype is None:
            self._call("setBinary", list(access.vrs), full, **error)
        else:
            self._call(vtype.fmi[3].set, self.fmu.component, access.vrs, access.nvr, full, access.n_full, **error)

    # --- stepping --------------------------------------------------------------------------------
    def do_step(self, t, h):
        if self._terminate is not None:
            raise self._terminate
        self.time = t
        errors = self.errors_logged
        try:
            self.fmu.fmi3DoStep(self.fmu.component, t, h, True, *self._flag_refs)
        except FMICallException as exc:
            raise self.step_failed(exc, t, errors) from None
        self.stepped(t, h)

    def step_failed(self, exc, t, errors):
        """The error for a failed fmi3DoStep from t (``errors`` messages of status error logged before it):
        Terminated for a discard that asks to terminate without an error message, else the failure."""
        if getattr(exc, "status", None) == 2 and self._flags[1].value and errors == self.errors_logged:
            return Terminated(f"component '{self.name}' asked to end the simulation at t = {t:.9g} s "
                              f"(fmi3DoStep: discard, terminateSimulation)")
        self.worst = max(self.worst, getattr(exc, "status", 4))
        return self.failure(exc)

    def stepped(self, t, h):
        """After an fmi3DoStep from t that succeeded (its flags set; also called by the kernel of an
        isolated FMU's process, cosim.fmi.isolation.host): a terminate request inside the step fails it,
        one at its end ends the run at the next step."""
        _, terminate, early, last = self._flags
        if terminate.value:
            request = Terminated(f"component '{self.name}' asked to end the simulation at t = "
                                 f"{(last.value if early.value else t + h):.9g} s (fmi3DoStep: terminateSimulation)")
            if early.value and last.value < t + h:
                raise request             # inside the step: its end was not reached
            self._terminate = request
        self.time = t + h

    def save_state(self):
        return self._call("getFMUState")

    def restore_state(self, state):
        self._call("setFMUState", state)

    def free_state(self, state):
        self._call("freeFMUState", state)

    def serialize_state(self, state):
        """The FMU state as bytes (fmi3SerializeFMUState): a checkpoint that outlives the instance."""
        return self._call("serializeFMUState", state)

    def deserialize_state(self, data):
        return self._call("deserializeFMUState", data)


class FMI3ModelExchange(FMI2ModelExchange, FMI3CoSimulation):
    """An FMI 3.0 model-exchange FMU, integrated by the master (cosim.fmi.fmi2_me)."""

    interface = "modelExchange"
    fmpy_class = FMU3Model
    discrete_update = "updateDiscreteStates"
    derivatives = "getContinuousStateDerivatives"

    def _make_solver(self, start):
        self.nx = self._call("getNumberOfContinuousStates")   # the dimensions the structural parameters set
        self.nz = self._call("getNumberOfEventIndicators")
        return super()._make_solver(start)
