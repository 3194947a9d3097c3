"""Shared fixtures: the FMUs, built once per session, and a thin fmpy driver for them.

The FMUs are loaded with fmpy's ``FMU2Slave`` (the same low-level interface a master uses),
with a logger callback that records every message, so tests can check what an FMU reports.
BLAS runs single-threaded: the tests' matrices are tiny, and a thread pool only adds overhead
(and competes with the FMUs for the two cores of the CI machine).  Every test runs with SIGINT and
SIGTERM as in a pytest started from a terminal (``terminal_signals``), whatever started it.
"""
import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import shutil  # noqa: E402 - after the BLAS settings
import signal  # noqa: E402
import tempfile  # noqa: E402
from ctypes import byref

import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from cosim.cli import leave_process
from fmus import build

_EXIT_STATUS = []


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Leave without finalizing the interpreter once pytest has reported: a pythonfmu library
    loaded into this process can corrupt the heap at interpreter teardown (glibc abort, exit 134),
    which would fail a run whose tests all passed (see cosim.fmi.fmi2_cs.leave_process)."""
    if _EXIT_STATUS:
        leave_process(_EXIT_STATUS[-1])


@pytest.fixture(autouse=True)
def terminal_signals():
    """SIGINT raises KeyboardInterrupt and SIGTERM has its default action in this process, during every test.

    A shell starts a background job (``cmd &`` in a script, ``nohup``, some CI runners) with SIGINT
    ignored, and an ignored signal stays ignored across fork and exec: in this process, where Python
    then installs no KeyboardInterrupt handler, and in every command a test starts.  The commands
    take SIGINT whatever they inherit (cosim.cli), but what a test calls in this process (a function,
    not a command) would see nothing happen.  A handler set here is reset to SIG_DFL in a child at exec, so the children get
    the dispositions of a terminal too; the ones this process had are restored after the test."""
    wanted = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}
    before = {signum: signal.signal(signum, handler) for signum, handler in wanted.items()}
    yield
    for signum, handler in before.items():
        if handler is not None:        # None: set outside Python; leave what the test left
            signal.signal(signum, handler)


@pytest.fixture(scope="session", autouse=True)
def once_per_run_folder(tmp_path_factory):
    """Names the run's shared folder to the test-FMU builders (support.once_per_run.shared): the xdist
    workers build each test FMU once per run, not once each."""
    from support import once_per_run

    os.environ[once_per_run.ENV] = str(once_per_run.root(tmp_path_factory))
    yield
    os.environ.pop(once_per_run.ENV, None)


#: The four pythonfmu FMUs this suite tests (fmus.build may know more, e.g. native ones).
NAMES = ["plant", "observer", "controller", "trajectory"]

#: Instances left allocated after a failed FMI call (FMI 2.0 allows no further call after fmi2Error or
#: fmi2Fatal, and pythonfmu may crash in fmi2FreeInstance then), and the callback structures of every
#: instance: an FMU may keep the pointers until the process ends, so they are never released.
_ABANDONED = []
_CALLBACKS_KEPT = []


class Fmu:
    """One instance of a co-simulation FMU, driven by variable name."""

    def __init__(self, path, unzipdir, model_description, instance_name, logging_on=False):
        self.path = str(path)
        self.md = model_description
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.vr = {name: v.valueReference for name, v in self.variables.items()}
        self.log = []  # (status, category, message) of every message the FMU logged
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:  # formats the variadic message as fmpy.simulation does
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(self._callbacks))
        except Exception:  # pragma: no cover - the proxy ships with fmpy's binaries
            pass
        _CALLBACKS_KEPT.append(self._callbacks)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance_name)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        self.time = 0.0
        self.closed = False
        self.failed = False

    def call(self, function, *args):
        """Call the fmpy method ``function``; after a failed call the instance is abandoned, not freed."""
        try:
            return getattr(self.fmu, function)(*args)
        except FMICallException:
            self.failed = True
            raise

    def _logger(self, env, instance_name, status, category, message):
        self.log.append((status, category.decode() if category else "", message.decode() if message else ""))

    def messages(self):
        return [m for _, _, m in self.log]

    # --- values by name ---------------------------------------------------------------------
    def set(self, values):
        reals = {k: v for k, v in values.items() if self.variables[k].type == "Real"}
        ints = {k: v for k, v in values.items() if self.variables[k].type == "Integer"}
        if reals:
            self.fmu.setReal([self.vr[k] for k in reals], [float(v) for v in reals.values()])
        if ints:
            self.fmu.setInteger([self.vr[k] for k in ints], [int(v) for v in ints.values()])

    def set_vector(self, name, values):
        self.set({f"{name}[{i + 1}]": v for i, v in enumerate(values)})

    def get(self, names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def get_vector(self, name, n=2):
        return self.get([f"{name}[{i + 1}]" for i in range(n)])

    # --- life cycle -------------------------------------------------------------------------
    def initialize(self, parameters=None, start_time=0.0):
        """setupExperiment, enterInitializationMode, set ``parameters``, exitInitializationMode."""
        self.call("setupExperiment", None, start_time)
        self.call("enterInitializationMode")
        if parameters:
            self.set(parameters)
        self.call("exitInitializationMode")
        self.time = start_time
        return self

    def step(self, h):
        self.call("doStep", self.time, h)
        self.time += h

    def close(self):
        if not self.closed:
            self.closed = True
            if self.failed:
                _ABANDONED.append(self)
            else:  # fmi2FreeInstance only: fmpy's freeInstance also unloads the library (dlclose), which
                self.fmu.fmi2FreeInstance(self.fmu.component)  # corrupts the heap of a live pythonfmu


#: The shared run of the paper study (``paper_study``): every variant, 3 s, as a user runs it.
PAPER_STOP = 3.0


@pytest.fixture(scope="session")
def paper_study(tmp_path_factory):
    """``python -m cosim.master paper.json --stop 3`` once per test run, in a child process (with
    the metrics and figures): (the completed process, the output folder).  Tests that need the
    paper study's own results read them from here instead of running it again; the pytest-xdist
    workers share the one run (support.once_per_run)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    from support import once_per_run

    def run(folder):
        done = subprocess.run([sys.executable, "-m", "cosim.master", "paper.json", "-o", str(folder / "out"), "-q",
                               "--stop", str(PAPER_STOP)], cwd=Path(__file__).resolve().parent.parent,
                              capture_output=True, text=True, timeout=300)
        (folder / "process.json").write_text(json.dumps([done.args, done.returncode, done.stdout, done.stderr]))

    folder = once_per_run.folder(tmp_path_factory, "paper_study", run)
    args, returncode, stdout, stderr = json.loads((folder / "process.json").read_text())
    return subprocess.CompletedProcess(args, returncode, stdout, stderr), folder / "out"


def read_rows(path):
    """A results CSV as (columns, rows of floats): the values exactly as recorded (repr round-trips)."""
    import csv

    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        columns = next(reader)
        return columns, [[float(x) for x in row] for row in reader]


@pytest.fixture(scope="session")
def fmu_paths():
    """{name: path} of every FMU, built (if stale) once per session."""
    return {name: str(path) for name, path in build.ensure_built(NAMES).items()}


@pytest.fixture(scope="session")
def fmu_dirs(fmu_paths):
    """Each FMU extracted once per session, when first asked for: {name: (unzipdir, model description)}.
    Another FMU of fmus.build than those of ``fmu_paths`` (a native plant) is built and added to it."""
    root = tempfile.mkdtemp(prefix="fmu_tests_")

    class Extracted(dict):
        def __missing__(self, name):
            if name not in fmu_paths:
                fmu_paths[name] = str(build.ensure_built([name])[name])
            path = fmu_paths[name]
            self[name] = (extract(path, unzipdir=f"{root}/{name}"), read_model_description(path))
            return self[name]

    yield Extracted()
    shutil.rmtree(root, ignore_errors=True)


@pytest.fixture
def open_fmu(fmu_paths, fmu_dirs):
    """Factory: ``open_fmu(name, instance_name=None, logging_on=False)`` -> instantiated ``Fmu``.

    Every instance made is freed when the test ends.
    """
    made = []

    def factory(name, instance_name=None, logging_on=False):
        unzipdir, md = fmu_dirs[name]
        fmu = Fmu(fmu_paths[name], unzipdir, md, instance_name or f"{name}{len(made)}", logging_on)
        made.append(fmu)
        return fmu

    yield factory
    for fmu in reversed(made):
        fmu.close()
