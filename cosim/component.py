"""One FMU instance, driven through fmpy.

``FmuFile`` checks and extracts an FMU archive once; ``Component`` is one instance of it.
Every FMI call goes through ``Component._call``, which turns an fmpy ``FMICallException``
into an error that names the component, the call, the simulation time and the FMU's own
log messages.
"""
import atexit
import ctypes
import itertools
import os
import shutil
import sys
import tempfile
import zipfile
from collections import deque
from pathlib import Path, PurePosixPath
from xml.etree import ElementTree

import fmpy
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.model_description import ValidationError
from fmpy.validation import validate_model_description

from .errors import FmuError, SimulationError

#: Bounds on what an FMU archive may unpack to (a zip bomb is refused, not extracted).
MAX_UNPACKED_BYTES = 2 * 1024 ** 3
MAX_ENTRIES = 20_000
STATUS = {0: "OK", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
PLATFORM = fmpy.platform + fmpy.sharedLibraryExtension
_CALLBACKS_KEPT = []  # FMUs may hold the callback pointers until the process ends: never free them
_LOG_TARGETS = {}     # componentEnvironment number -> Component._log of a live component
_LOG_NUMBERS = itertools.count(1)


def _route_log(env, instance, status, category, message):
    """The one logger behind fmpy's formatting proxy: dispatches on the componentEnvironment."""
    target = _LOG_TARGETS.get(env or 0)
    if target is not None:
        target(env, instance, status, category, message)


_ROUTER = fmi2CallbackLoggerTYPE(_route_log)


def _formatting_logger():
    """fmpy's native proxy formats printf-style messages but forwards them all to the one Python
    logger registered last; (re)register the router, and return the proxy's function pointer."""
    from fmpy.logging import addLoggerProxy

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _ROUTER
    addLoggerProxy(ctypes.byref(callbacks))
    return callbacks.logger


def leave_process(code):
    """Exit with ``code`` without finalizing the interpreter.

    A pythonfmu FMU's library, loaded into this process, can corrupt the heap after the
    interpreter is finalized (glibc aborts with 134 instead of the documented exit code, about
    one run in sixteen here).  Output is flushed and our exit handlers (removal of the extracted
    FMUs) still run; only the interpreter's and the libraries' own teardown is skipped."""
    sys.stdout.flush()
    sys.stderr.flush()
    atexit._run_exitfuncs()
    os._exit(code)


class FmuFile:
    """A checked, extracted FMU archive with its model description."""

    def __init__(self, path):
        self.path = Path(path)
        self.unzip_dir = _safe_extract(self.path)
        atexit.register(shutil.rmtree, self.unzip_dir, True)
        xml = self.unzip_dir / "modelDescription.xml"
        version = _fmi_version(self.path, xml)
        if version != "2.0":
            raise FmuError(f"{self.path}: FMI version {version} is not supported; "
                           f"this master runs FMI 2.0 co-simulation FMUs: export the model as FMI 2.0")
        try:
            self.md = read_model_description(str(xml))
        except ValidationError as exc:  # fmpy's XML Schema and consistency checks: one problem per line
            raise FmuError(f"{self.path}: the model description is invalid (fmpy validation)", exc.problems) from None
        except Exception as exc:  # fmpy raises plain exceptions for inconsistent descriptions
            raise FmuError(f"{self.path}: invalid modelDescription.xml: {exc}") from None
        problems = validate_model_description(self.md, validate_variable_names=False)
        if problems:
            raise FmuError(f"{self.path}: the model description is invalid (fmpy validation)", problems)
        interface = self.md.coSimulation or self.md.modelExchange  # model exchange: cosim.model_exchange
        if interface is None:
            raise FmuError(f"{self.path}: the FMU has neither a CoSimulation nor a ModelExchange interface; "
                           f"export it for co-simulation or model exchange")
        binary = self.unzip_dir / "binaries" / fmpy.platform / (interface.modelIdentifier
                                                                + fmpy.sharedLibraryExtension)
        if not binary.exists():
            found = sorted(p.parent.name for p in (self.unzip_dir / "binaries").glob("*/*")) if (
                self.unzip_dir / "binaries").exists() else []
            raise FmuError(f"{self.path}: no binary for this platform ({PLATFORM}: expected "
                           f"binaries/{fmpy.platform}/{binary.name}); the FMU has {found or 'no binaries'}")
        self.variables = {v.name: v for v in self.md.modelVariables}


def _fmi_version(path, xml):
    """The fmiVersion attribute, read before anything else so that FMI 1.0 or 3.0 get a clear message."""
    try:
        root = ElementTree.parse(xml).getroot()
    except ElementTree.ParseError as exc:
        raise FmuError(f"{path}: modelDescription.xml is not well-formed XML: {exc}") from None
    if root.tag != "fmiModelDescription":
        raise FmuError(f"{path}: modelDescription.xml has root element <{root.tag}>, not <fmiModelDescription>")
    return root.get("fmiVersion", "(none given)")


def _safe_extract(path):
    """Extract into a fresh folder, refusing unsafe names and unbounded sizes before writing anything."""
    if not path.exists():
        raise FmuError(f"FMU file not found: {path}")
    if not zipfile.is_zipfile(path):
        raise FmuError(f"{path}: not an FMU (not a zip archive)")
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        if len(infos) > MAX_ENTRIES:
            raise FmuError(f"{path}: {len(infos)} archive entries exceed the limit of {MAX_ENTRIES}")
        for info in infos:
            name = info.filename
            parts = PurePosixPath(name).parts
            if "\\" in name or name.startswith("/") or ":" in name or ".." in parts:
                raise FmuError(f"{path}: unsafe entry '{name}' would escape the extraction folder; refused")
            if (info.external_attr >> 16) & 0o170000 == 0o120000:
                raise FmuError(f"{path}: entry '{name}' is a symbolic link; refused")
        if "modelDescription.xml" not in {i.filename for i in infos}:
            raise FmuError(f"{path}: not an FMU (no modelDescription.xml at the archive root)")
        declared = sum(i.file_size for i in infos)
        if declared > MAX_UNPACKED_BYTES:
            raise FmuError(f"{path}: unpacks to {declared} bytes, over the limit of {MAX_UNPACKED_BYTES}")
        target = Path(tempfile.mkdtemp(prefix=f"cosim_{path.stem}_"))
        written = 0
        try:
            for info in infos:
                dest = target / info.filename
                if info.is_dir():
                    dest.mkdir(parents=True, exist_ok=True)
                    continue
                dest.parent.mkdir(parents=True, exist_ok=True)
                with zf.open(info) as src, open(dest, "wb") as out:
                    while chunk := src.read(1 << 20):
                        written += len(chunk)
                        if written > MAX_UNPACKED_BYTES:
                            raise FmuError(f"{path}: unpacks to more than {MAX_UNPACKED_BYTES} bytes; refused")
                        out.write(chunk)
        except zipfile.BadZipFile as exc:
            shutil.rmtree(target, True)
            raise FmuError(f"{path}: corrupt archive: {exc}") from None
        except FmuError:
            shutil.rmtree(target, True)
            raise
    return target


class Component:
    """One instance of an FMU in the system, with its value references resolved once."""

    interface = "coSimulation"    # the interface driven; cosim.model_exchange overrides both
    fmpy_class = FMU2Slave

    def __init__(self, name, fmu_file, log_limit=200):
        self.name = name
        self.file = fmu_file
        self.md = fmu_file.md
        self.variables = fmu_file.variables
        self.messages = deque(maxlen=log_limit)
        self.time = None
        interface = getattr(self.md, self.interface)
        self.can_save_state = bool(interface.canGetAndSetFMUstate)
        #: the fmpy object of this instance, for tools that call FMI functions directly (benchmarks, kernels)
        self.fmu = self.fmpy_class(guid=self.md.guid, unzipDirectory=str(fmu_file.unzip_dir),
                                      modelIdentifier=interface.modelIdentifier, instanceName=name)
        self._callbacks = fmi2CallbackFunctions()
        self._log_number = next(_LOG_NUMBERS)
        _LOG_TARGETS[self._log_number] = self._log
        self._callbacks.logger = _formatting_logger()
        self._callbacks.componentEnvironment = self._log_number
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        _CALLBACKS_KEPT.append(self._callbacks)   # holds no reference to this component
        self._instantiated = False
        self.worst = 0   # worst status an FMI call returned: after error or fatal, FMI allows fewer calls

    def _log(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.append(f"[{STATUS.get(status, status)}] {text}")

    # --- the one wrapper ---------------------------------------------------------------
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
            self.worst = max(self.worst, getattr(exc, "status", 4))
            raise self.failure(exc, error) from None

    # --- life cycle ------------------------------------------------------------------------
    def instantiate(self, start, stop, logging=True):
        try:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging)
        except Exception:
            raise FmuError(f"component '{self.name}': fmi2Instantiate failed for {self.file.path} (wrong GUID, "
                           f"missing resources or a library the binary needs)", list(self.messages)) from None
        self._instantiated = True
        self._call("setupExperiment", None, start, stop, error=FmuError)
        self.time = None

    def enter_initialization(self):
        self._call("enterInitializationMode", error=FmuError)

    def exit_initialization(self, start):
        self._call("exitInitializationMode", error=FmuError)
        self.time = start

    def set_start_values(self, values):
        """Set parameters and start values by variable name, each with its FMI type."""
        for name, value in values.items():
            v = self.variables[name]
            if v.type == "Real":
                self._call("setReal", [v.valueReference], [float(value)], error=FmuError)
            elif v.type in ("Integer", "Enumeration"):
                self._call("setInteger", [v.valueReference], [int(value)], error=FmuError)
            elif v.type == "Boolean":
                self._call("setBoolean", [v.valueReference], [bool(value)], error=FmuError)
            else:
                self._call("setString", [v.valueReference], [str(value)], error=FmuError)

    def real_buffer(self, names):
        """Value references and a value array for exchanging these Real variables in one call."""
        n = len(names)
        vrs = (ctypes.c_uint * n)(*[self.variables[v].valueReference for v in names])
        return vrs, (ctypes.c_double * n)(), n

    def get_real(self, vrs, values, n):
        self._call("fmi2GetReal", self.fmu.component, vrs, n, values)

    def set_real(self, vrs, values, n):
        self._call("fmi2SetReal", self.fmu.component, vrs, n, values)

    def do_step(self, t, h):
        self.time = t
        self._call("fmi2DoStep", self.fmu.component, t, h, 1)
        self.time = t + h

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
        if self._instantiated and self.worst < 4:
            self._instantiated = False
            if self.worst < 3:
                try:
                    self.fmu.terminate()
                except Exception:
                    pass
            try:  # fmi2FreeInstance only: unloading a pythonfmu library while its interpreter objects
                self.fmu.fmi2FreeInstance(self.fmu.component)  # live on corrupts the heap at exit
            except Exception:
                pass
        _LOG_TARGETS.pop(self._log_number, None)
