"""One FMU instance, driven through fmpy.

``Component`` is one instance of an FMU file that ``cosim.fmi.loader`` checked and extracted.
Every FMI call goes through ``Component._call``, which turns an fmpy ``FMICallException``
into an error that names the component, the call, the simulation time and the FMU's own
log messages.  Underneath, ``Component._checked`` takes the place of fmpy's own call wrapper
for this instance: it raises as fmpy does and also sees the calls that return fmi2Warning,
which fmpy lets pass unseen.
"""
import ctypes
import itertools
from collections import deque

import fmpy
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Terminated,
)

from ..errors import FmuError, SimulationError, Terminated
from . import blackbox
from .value_types import REAL, TYPES

STATUS = {0: "OK", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
#: The log categories FMI 2.0 recommends for failed calls: kept on when logging is off.
ERROR_CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal")
_CALLBACKS_KEPT = []  # FMUs may hold the callback pointers until the process ends: never free them
_LOG_TARGETS = {}     # componentEnvironment number -> Component._log of a live component
_LOG_NUMBERS = itertools.count(1)


def _remembering(cls):
    """The fmpy FMU class ``cls`` whose instances take the argument and result types of their FMI
    functions from the first instance made in this process: fmpy's _loadFunctions finds them by
    inspecting every method's signature, the same for every instance of a class; later instances
    only look their functions up in their own binary.  Same name (fmpy picks the FMI version by it);
    FMI 2.0 and 3.0 classes (an FMI 1.0 class is returned as it is)."""
    found = _REMEMBERING.get(cls)
    if found is None and cls.__name__.startswith("FMU1"):    # FMI 1.0 names its functions by its model
        return cls
    if found is None:
        def _loadFunctions(self):
            table = _FUNCTION_TYPES.get(cls)
            if table is None:
                super(found, self)._loadFunctions()
                _FUNCTION_TYPES[cls] = {name: (f.argnames, f.argtypes, f.restype) for name, f in self._functions.items()}
                return
            for name, (argnames, argtypes, restype) in table.items():
                function = getattr(self.dll, name)    # AttributeError for a missing one, as in fmpy
                function.argnames, function.argtypes, function.restype = argnames, argtypes, restype
                self._functions[name] = function

        found = _REMEMBERING[cls] = type(cls.__name__, (cls,), {"_loadFunctions": _loadFunctions,
                                                                "__module__": __name__, "__doc__": cls.__doc__})
    return found


_REMEMBERING = {}       # fmpy class -> _remembering(class)
_FUNCTION_TYPES = {}    # fmpy class -> {FMI function: (argnames, argtypes, restype)} of its first instance


def _route_log(env, instance, status, category, message):
    """The one logger behind fmpy's formatting proxy: dispatches on the componentEnvironment."""
    target = _LOG_TARGETS.get(env or 0)
    if target is not None:
        target(env, instance, status, category, message)


def _route_unformatted(env, instance, status, category, message):
    """The logger of a pythonfmu FMU, which passes its text as the format with no arguments: the
    text is never formatted (a '%s' in it would make printf read arguments that are not there),
    only its '%%' are read as '%', as printf would."""
    _route_log(env, instance, status, category, message.replace(b"%%", b"%") if message else message)


_ROUTER = fmi2CallbackLoggerTYPE(_route_log)
_UNFORMATTED = fmi2CallbackLoggerTYPE(_route_unformatted)


def _formatting_logger():
    """fmpy's native proxy formats printf-style messages but forwards them all to the one Python
    logger registered last; (re)register the router, and return the proxy's function pointer."""
    from fmpy.logging import addLoggerProxy

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _ROUTER
    addLoggerProxy(ctypes.byref(callbacks))
    return callbacks.logger


def binary_failure(name, fmu_file, exc):
    """The FMU error for a binary that cannot be loaded, in the dynamic loader's own words: a library it
    needs is missing, it is built for another platform, or it lacks an FMI function."""
    text = str(exc)
    if isinstance(exc, AttributeError):   # ctypes: "<library>: undefined symbol: fmi2DoStep"
        symbol = text.rpartition("undefined symbol: ")[2] or text
        return FmuError(f"component '{name}': the binary of {fmu_file.path} lacks the FMI function {symbol}; "
                        f"the FMU is incomplete: export it again, or ask its vendor for one that implements "
                        f"the interface its modelDescription.xml declares")
    fix = ("install the library it names (ldd on the binary lists what is missing), or use an FMU built for "
           "this platform" if "cannot open shared object" in text or "No such file" in text else
           "use an FMU with a binary for this platform (fmpy.platform), or its sources")
    return FmuError(f"component '{name}': the binary of {fmu_file.path} cannot be loaded: "
                    f"{text.removeprefix('Failed to load shared library ')}; {fix}")


class FMI2CoSimulation:
    """One instance of an FMU in the system, with its value references resolved once."""

    interface = "coSimulation"    # the interface driven; cosim.fmi.fmi2_me overrides both
    fmpy_class = FMU2Slave
    fmi = 2                       # the FMI version: which binding of cosim.fmi.value_types exchanges values

    def __init__(self, name, fmu_file, log_limit=200):
        self.name = name
        self.file = fmu_file
        self.md = fmu_file.md
        self.variables = fmu_file.variables
        self.messages = deque(maxlen=log_limit)
        self.time = None
        self._box = blackbox.register(name)       # where a crash of this process is reported (cosim.supervisor)
        interface = getattr(self.md, self.interface)
        self.can_save_state = bool(interface.canGetAndSetFMUstate)
        #: the fmpy object of this instance, for tools that call FMI functions directly (benchmarks, kernels)
        try:
            self.fmu = _remembering(self.fmpy_class)(guid=self.md.guid, unzipDirectory=str(fmu_file.unzip_dir),
                                       modelIdentifier=interface.modelIdentifier, instanceName=name)
        except Exception as exc:  # noqa: BLE001 - fmpy raises a bare Exception (dlopen) or AttributeError (symbol)
            raise binary_failure(name, fmu_file, exc) from None
        self._log_number = next(_LOG_NUMBERS)    # the componentEnvironment: routes the FMU's log messages
        _LOG_TARGETS[self._log_number] = self._log
        self._make_callbacks()
        self._instantiated = False
        self.worst = 0   # worst status an FMI call returned: after error or fatal, FMI allows fewer calls
        self.error_count = ctypes.c_int(0)   # messages of status error or fatal the FMU sent (cosim.run.step_loop reads it)
        self.warning_count = ctypes.c_int(0)  # calls that returned fmi2Warning (cosim.run.step_loop counts here too)
        self._warned = set()                  # the FMI functions whose first warning is reported
        self._functions = self.fmu._functions
        self.fmu._call = self._checked

    def _make_callbacks(self):
        self._callbacks = fmi2CallbackFunctions()
        unformatted = (self.md.generationTool or "").startswith("PythonFMU")
        self._callbacks.logger = _UNFORMATTED if unformatted else _formatting_logger()
        self._callbacks.componentEnvironment = self._log_number
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        _CALLBACKS_KEPT.append(self._callbacks)   # holds no reference to this component

    @property
    def errors_logged(self):
        return self.error_count.value

    def _log(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.append(f"[{STATUS.get(status, status)}] {text}")
        self.error_count.value += status >= 3
        if blackbox.HEADER is not None:       # the last words before a crash, for cosim.supervisor
            blackbox.log(self._box, self.messages[-1])

    # --- the one wrapper ---------------------------------------------------------------
    def _checked(self, fname, *args):
        """fmpy's ``_FMU._call`` for this instance: an error status raises FMICallException, as in
        fmpy; a warning status (the call succeeded, the FMU wants the user told) is counted and
        reported."""
        f = self._functions[fname]
        if blackbox.HEADER is not None:
            blackbox.at(self._box, fname, self.time)
        res = f(*args)
        if res and f.restype is ctypes.c_int:
            if res > 1:
                raise FMICallException(function=fname, status=res)
            self.warning_count.value += 1
            self.warned(fname, self.time)
        return res

    def warned(self, fname, t):
        """Report the first call of ``fname`` that returned warning, in the log of messages (so that
        it travels from an isolated process as the FMU's messages do)."""
        if fname not in self._warned:
            self._warned.add(fname)
            at = f"at t = {t:.9g} s" if t is not None else "before the run started"
            self.messages.append(f"[status] {fname} returned warning {at}")

    def failure(self, exc, error=SimulationError, when=None):
        """The error for a failed FMI call, with the FMU's recent log messages."""
        status = STATUS.get(getattr(exc, "status", None), "failed")
        at = f" at t = {self.time:.9g} s" if self.time is not None and when is None else (when or "")
        function = getattr(exc, "function", "an FMI call")
        fix = " (the FMU discarded the step: it may need a smaller communication step)" if status == "discard" else ""
        messages = list(self.messages) or ["(the FMU logged nothing)"]
        return error(f"component '{self.name}': {function} returned {status}{at}{fix}; the FMU's log:", messages)

    def _call(self, fname, *args, error=SimulationError):
        try:
            return getattr(self.fmu, fname)(*args)
        except FMICallException as exc:
            raise self.call_failed(exc, error) from None

    def call_failed(self, exc, error=SimulationError):
        self.worst = max(self.worst, getattr(exc, "status", 4))
        return self.failure(exc, error)

    # --- life cycle ------------------------------------------------------------------------
    def instantiate(self, start, stop, logging=False, tolerance=None):
        """fmi2Instantiate and fmi2SetupExperiment (with the tolerance, when given, and the stop time).

        FMU logging is off unless asked for: exporters that log every call slow a run down.  The
        error categories an FMU declares (FMI 2.0's logStatusError, ...) stay on, so a failing call
        still comes with the FMU's message."""
        declared = {c.name for c in self.md.logCategories}
        errors = [c for c in ERROR_CATEGORIES if c in declared]
        try:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging)
        except Exception:
            raise FmuError(f"component '{self.name}': fmi2Instantiate failed for {self.file.path} (wrong GUID, "
                           f"missing resources or a library the binary needs)", list(self.messages)) from None
        self._instantiated = True
        if not logging and errors:
            self._call("setDebugLogging", True, errors, error=FmuError)
        self._call("setupExperiment", tolerance, start, stop, error=FmuError)
        self.time = None

    def enter_initialization(self):
        self._call("enterInitializationMode", error=FmuError)

    def exit_initialization(self, start):
        self._call("exitInitializationMode", error=FmuError)
        self.time = start

    def set_start_values(self, values):
        """Set parameters and start values by variable name, each with its FMI type (cosim.fmi.value_types)."""
        for name, value in values.items():
            v = self.variables[name]
            vtype = TYPES[v.type]
            vrs, buffer, n = self.buffer(vtype, [name])
            buffer[0] = vtype.to_fmi(value)
            self._call(vtype.fmi[2].set, self.fmu.component, vrs, n, buffer, error=FmuError)

    def buffer(self, vtype, names):
        """Value references and a value array for exchanging these variables of one type in one call."""
        n = len(names)
        vrs = (ctypes.c_uint * n)(*[self.variables[v].valueReference for v in names])
        return vrs, vtype.buffer(n, 2), n

    def real_buffer(self, names):
        return self.buffer(REAL, names)

    def get_real(self, vrs, values, n):
        self._call("fmi2GetReal", self.fmu.component, vrs, n, values)

    def set_real(self, vrs, values, n):
        self._call("fmi2SetReal", self.fmu.component, vrs, n, values)

    def get_values(self, vtype, vrs, values, n):
        self._call(vtype.fmi[2].get, self.fmu.component, vrs, n, values)

    def set_values(self, vtype, vrs, values, n):
        self._call(vtype.fmi[2].set, self.fmu.component, vrs, n, values)

    def do_step(self, t, h):
        self.time = t
        errors = self.errors_logged
        try:
            self.fmu.fmi2DoStep(self.fmu.component, t, h, 1)
        except FMICallException as exc:
            raise self.step_failed(exc, t, errors) from None
        self.time = t + h

    def step_failed(self, exc, t, errors):
        """The error for a failed fmi2DoStep from t, ``errors`` messages of status error logged before it:
        Terminated for a terminate request, else the failure."""
        if getattr(exc, "status", None) == 2 and errors == self.errors_logged and self._asks_to_terminate():
            return Terminated(f"component '{self.name}' asked to end the simulation at t = {t:.9g} s "
                              f"(fmi2DoStep: discard, fmi2Terminated)")
        self.worst = max(self.worst, getattr(exc, "status", 4))
        return self.failure(exc)

    def _asks_to_terminate(self):
        """fmi2GetBooleanStatus(fmi2Terminated) after a discarded step that logged no error: the FMU
        wants the run to end (pythonfmu says fmi2Terminated after any discard; with its error message
        that is a failure)."""
        try:
            return self.fmu.getBooleanStatus(fmi2Terminated)
        except Exception:  # noqa: BLE001 - an FMU without status functions does not ask
            return False

    def save_state(self):
        return self._call("getFMUstate")

    def restore_state(self, state):
        self._call("setFMUstate", state)

    def free_state(self, state):
        self._call("freeFMUstate", state)

    def close(self):
        """Terminate and free the instance; errors here are not worth hiding results for.

        FMI 2.0 allows only fmi2FreeInstance after fmi2Error and no call at all after fmi2Fatal
        (once, a run whose pythonfmu step had failed fatally aborted at exit with heap corruption)."""
        if self.warning_count.value > len(self._warned):
            self.messages.append(f"[status] {self.warning_count.value} FMI calls returned warning in all")
        if self._instantiated and self.worst < 4:
            self._instantiated = False
            if self.worst < 3:
                try:
                    self.fmu.terminate()
                except Exception:
                    pass
            try:  # fmi2FreeInstance only: unloading a pythonfmu library while its interpreter objects
                getattr(self.fmu, f"fmi{self.fmi}FreeInstance")(self.fmu.component)  # live on corrupts the heap
            except Exception:
                pass
        _LOG_TARGETS.pop(self._log_number, None)
