"""The compiled step loop: Gauss-Seidel and Jacobi macro steps in C, a block of steps per call.

``CompiledLoop.make`` takes over the step loop of a run from ``execution``'s Python loop where it
can: the ports that ``algorithms.Exchange`` wired once (value references, ctypes buffers, the
sources of every input with its factor and offset) and the FMI function pointers of each
``FMI2CoSimulation`` are handed to ``step_loop.c``, which makes the Python path's calls in the same order
with the same arithmetic (results bit for bit the same, tests/test_kernel.py) and writes the
sampled rows of a block into one array that the observers then get at once.
An isolated component whose values go through shared memory is called as an FMU is, through
cosim.fmi.isolation.shared's functions.  Stepped by Python instead, through a callback, with the
Python path's code: other components (model exchange, FMI 3.0, proxies without shared values), ports with
Integer, Boolean or String signals, algebraic loops; a run whose recorded signals are not all
Real, or that has no compiled port, runs the Python loop.  A failed call ends the block; the
error is then raised as the Python path raises it, after the rows before it are recorded.

The C file is compiled on first use with the system compiler (cosim.run.compiler) into a cache
folder (cosim.run.kernel_cache); without a compiler the Python loop runs.  The C file exports the layout of its structs and the values of its enums
(cosim_layout); a library whose layout differs from the ctypes declarations here is not used
(``why`` says where they differ) and the Python loop runs.  A cached library that does not load
or lacks its symbols (cosim_steps, cosim_layout) is built again once.  COSIM_STEP_LOOP=python chooses the
Python loop.  The kernel is called from the run's own thread with the interpreter lock released,
so a pythonfmu FMU's calls find that thread's Python state (cheap), and other threads (a
watchdog, dask) keep running.
"""
import _ctypes
import ctypes
import os
import threading
from contextlib import contextmanager
from pathlib import Path

from fmpy.fmi1 import FMICallException

from ..fmi import blackbox
from ..fmi.blackbox import FILL, FUNCTIONS, PULL, PUSH, STEP, Where, function   # (in the arena: see there)
from ..fmi.fmi2_cs import FMI2CoSimulation
from . import compiler, kernel_cache
from .algorithms import GaussSeidel, Jacobi

SOURCE = Path(__file__).with_name("step_loop.c")
FLAGS = ("-O2", "-ffp-contract=off")   # no fused multiply-add: a product and a sum round as in Python
SCHEMES = {GaussSeidel: 0, Jacobi: 1}
BLOCK_SECONDS = 0.02       # a block ends after the step that passes it: signals, progress, rows seen that often
MAX_ROW_VALUES = 1 << 20   # the rows of one block: at most 8 MiB
NONE, FAILED_PUSH, FAILED_STEP, FAILED_PULL, NON_FINITE, FAILED_PYTHON, LATE = range(7)
_LIBRARY = {}              # "library": the loaded kernel or None, "why": why there is none
_FORCED = []               # non-empty within python_loop()

PYTHON_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_double)


class Port(ctypes.Structure):
    _fields_ = [("instance", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("get_real", ctypes.c_void_p), ("in_vrs", ctypes.c_void_p), ("in_values", ctypes.c_void_p),
                ("n_in", ctypes.c_size_t), ("out_vrs", ctypes.c_void_p), ("out_values", ctypes.c_void_p),
                ("n_out", ctypes.c_size_t), ("sources", ctypes.c_void_p), ("factors", ctypes.c_void_p),
                ("offsets", ctypes.c_void_p), ("errors", ctypes.c_void_p), ("time", ctypes.c_double),
                ("warnings", ctypes.c_void_p), ("warned", ctypes.c_int), ("warned_in", ctypes.c_int * 4),
                ("warned_at", ctypes.c_double * 4)]


class Pace(ctypes.Structure):
    """A paced run's deadlines and lateness record (cosim.run.pacing.Pacer) as step_loop.c reads them."""

    _fields_ = [("t0", ctypes.c_double), ("factor", ctypes.c_double), ("limit", ctypes.c_double),
                ("lateness", ctypes.c_void_p), ("overruns", ctypes.c_long)]


class Fact(ctypes.Structure):
    """One entry of step_loop.c's layout table (cosim_layout)."""

    _fields_ = [("name", ctypes.c_char_p), ("value", ctypes.c_long)]


def python_layout():
    """The layout the declarations above give, named as step_loop.c's cosim_layout names its own."""
    facts = {}
    for struct in (Port, Pace, Where):
        facts[f"sizeof({struct.__name__})"] = ctypes.sizeof(struct)
        for field, _ in struct._fields_:
            facts[f"offsetof({struct.__name__}, {field})"] = getattr(struct, field).offset
            facts[f"sizeof({struct.__name__}.{field})"] = getattr(struct, field).size
    names = ("FILL", "PUSH", "STEP", "PULL", "NONE", "FAILED_PUSH", "FAILED_STEP", "FAILED_PULL", "NON_FINITE",
             "FAILED_PYTHON", "LATE")
    facts.update((name, globals()[name]) for name in names)
    return facts


def c_layout(lib):
    """{name: value} of the compiled library's layout table."""
    lib.cosim_layout.restype = ctypes.c_int
    lib.cosim_layout.argtypes = [ctypes.POINTER(ctypes.POINTER(Fact))]
    table = ctypes.POINTER(Fact)()
    return {table[i].name.decode(): table[i].value for i in range(lib.cosim_layout(ctypes.byref(table)))}


def layout_differences(lib):
    """Where the library's structs and enums differ from the ctypes declarations ([] where they agree)."""
    try:
        theirs = c_layout(lib)
    except AttributeError:
        return ["the library has no layout table (cosim_layout)"]
    ours = python_layout()
    return [f"{name}: C {theirs.get(name, 'none')}, Python {ours.get(name, 'none')}"
            for name in dict.fromkeys([*ours, *theirs]) if theirs.get(name) != ours.get(name)]


def build(folder=None, source_file=SOURCE, force=False):
    """The compiled kernel's path in ``folder`` (default: the cache), built when missing, damaged or
    ``force``d (cosim.run.kernel_cache); raises compiler.CompileError or OSError."""
    return kernel_cache.build(folder or kernel_cache.folder(), source_file, FLAGS, force)


@contextmanager
def python_loop():
    """Runs started within the block take the Python step loop (the benchmarks compare the two)."""
    _FORCED.append(True)
    try:
        yield
    finally:
        _FORCED.pop()


def library():
    """The loaded kernel (a ctypes.CDLL), or None where there is none (see ``why``); built once per process."""
    if _FORCED:
        return None
    if "library" not in _LIBRARY:
        lib, why = None, None
        if os.environ.get("COSIM_STEP_LOOP", "").lower() == "python":
            why = "COSIM_STEP_LOOP=python"
        else:
            try:
                lib, why = _load_cached()
            except (compiler.CompileError, OSError) as exc:
                lib, why = None, f"the compiled step loop is not available: {exc}"
        _LIBRARY.update(library=lib, why=why)
    return _LIBRARY["library"]


def _load_cached():
    """(kernel, None) or (None, why) from the cache; a cached library that does not load, or lacks
    its symbols (a stale or foreign file under the name), is built again once."""
    try:
        lib, why = load(build())
    except OSError:
        lib = None
    if lib is not None:
        return lib, None
    return load(build(force=True))


def load(path):
    """(the kernel at ``path``, None), or (None, why) where its layout differs from the declarations here;
    raises OSError where it cannot be loaded."""
    lib = ctypes.CDLL(str(path))
    differ = layout_differences(lib) + ([] if hasattr(lib, "cosim_steps") else ["the library has no cosim_steps"])
    if differ:
        _ctypes.dlclose(lib._handle)      # a file built again under this name then loads anew
        return None, (f"the compiled step loop is not used: {Path(path).name} does not match the ctypes "
                      f"declarations of cosim/run/step_loop.py ({'; '.join(differ[:4])}"
                      f"{f'; {len(differ) - 4} more' if len(differ) > 4 else ''}); the Python loop runs")
    lib.cosim_steps.restype = ctypes.c_long
    lib.cosim_steps.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, PYTHON_STEP,
                                *[ctypes.c_double] * 4, *[ctypes.c_long] * 4, ctypes.c_void_p,
                                ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.POINTER(Where),
                                ctypes.POINTER(Pace)]
    return lib, None


def why():
    """Why there is no compiled kernel in this process (None when there is one)."""
    return "within step_loop.python_loop()" if library() is None and _FORCED else _LIBRARY["why"]


def compiled(port):
    """Whether the kernel can make this port's FMI calls itself (an isolated one's through shared memory)."""
    c = port.component
    return (type(c) is FMI2CoSimulation or getattr(c, "shared_values", False) is True) and not port.typed_in \
        and not port.typed_out


def _address(buffer, index=0):
    return ctypes.addressof(buffer) + index * ctypes.sizeof(buffer._type_)


def _fmi(fmu, name):
    return ctypes.cast(getattr(fmu.dll, name), ctypes.c_void_p).value


class CompiledLoop:
    """The step loop of one run in the kernel; ``steps`` is a generator as execution's Python loop."""

    _first = None        # class defaults: the watchdog may look at a loop that is still being made
    where = None

    @classmethod
    def make(cls, algo, exchange, experiment, decimation, sampling):
        """The compiled loop for this run, or None where the Python loop must run it."""
        scheme = SCHEMES.get(type(algo))
        if scheme is None or library() is None:
            return None
        if sampling and any(port.typed_out for port in exchange.ports.values()):
            return None
        entries = (algo.ports if scheme else algo.groups)
        native = [not scheme and len(e) == 1 and id(e[0]) not in algo.loops and compiled(e[0])
                  or scheme and compiled(e) for e in entries]
        if not any(native):
            return None
        return cls(algo, exchange, experiment, decimation, sampling, scheme, entries, native)

    def __init__(self, algo, exchange, experiment, decimation, sampling, scheme, entries, native):
        self.lib, self.scheme, self.exp, self.dec = library(), scheme, experiment, decimation
        self.ports = (Port * len(entries))()
        self.native = {}                  # kernel port index -> the algorithm.Port it steps
        self._keep = []                   # the arrays the kernel points into
        self._python = []                 # kernel port index -> callable(phase, t, h) (None: compiled)
        for i, (entry, is_native) in enumerate(zip(entries, native)):
            if is_native:
                port = entry if scheme else entry[0]
                self._wire(self.ports[i], port)
                self.native[i] = port
                self._python.append(None)
            elif scheme:
                self._python.append(self._phases(entry))
            else:
                self._python.append(lambda phase, t, h, group=entry: algo.step_group(group, t, h))
        self._callback = PYTHON_STEP(self._call_python)
        self._raised = None
        self._first = None                # the step the block in the kernel started after, while it runs
        self._recorded = 0                # rows of that block the observers have
        self._lock = threading.Lock()     # the watchdog's thread may record rows too (drain)
        self._box = blackbox.NO_LOOP      # the blackbox's Header while this loop holds its memory
        self.where = Where()
        self.width, self.columns, self.rows = 0, None, None
        if sampling:
            addresses = [_address(p.out_values, j) for p in exchange.ports.values() for j in range(p.n_out)]
            self.columns = (ctypes.c_void_p * max(1, len(addresses)))(*addresses)
            self.width = 1 + len(addresses)
            self.max_rows = max(1, min(4096, MAX_ROW_VALUES // self.width))
            self.rows = (ctypes.c_double * (self.max_rows * self.width))()

    def _wire(self, s, port):
        c = port.component
        if type(c) is FMI2CoSimulation:
            s.instance = c.fmu.component
            s.set_real, s.do_step, s.get_real = (_fmi(c.fmu, f) for f in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal"))
        else:                             # cosim.fmi.isolation.shared's functions (Jacobi: the steps asked at once)
            s.instance, s.set_real, s.do_step, s.get_real = c.compiled_functions(self.scheme == SCHEMES[Jacobi])
        s.in_vrs, s.in_values, s.n_in = _address(port.in_vrs), _address(port.in_values), port.n_in
        s.out_vrs, s.out_values, s.n_out = _address(port.out_vrs), _address(port.out_values), port.n_out
        n = max(1, port.n_in)
        sources = (ctypes.c_void_p * n)(*[_address(buffer, j) for buffer, j, _, _ in port.plan])
        factors = (ctypes.c_double * n)(*[factor for _, _, factor, _ in port.plan])
        offsets = (ctypes.c_double * n)(*[offset for _, _, _, offset in port.plan])
        s.sources, s.factors, s.offsets = _address(sources), _address(factors), _address(offsets)
        s.errors = ctypes.addressof(c.error_count)
        s.warnings = ctypes.addressof(c.warning_count)
        self._keep += [sources, factors, offsets]

    @staticmethod
    def _phases(port):
        """One Jacobi phase of a port that Python steps."""
        def phase(k, t, h):
            if k == FILL:
                port.fill()
            elif k == PUSH:
                port.push()
            elif k == STEP:
                port.component.do_step(t, h)
            else:
                port.pull()
        return phase

    def _call_python(self, index, phase, t, h):
        try:
            self._python[index](phase, t, h)
            return 0
        except BaseException as exc:  # noqa: BLE001 - raised again once the kernel has returned
            self._raised = exc
            return 1

    def steps(self, observers, progress, pacer=None):
        """Run every step (paced by ``pacer``, cosim.run.pacing, if given); progress[1] counts the steps
        completed; yields after each block (rows recorded)."""
        exp, dec, n = self.exp, self.dec, self.exp.n_steps
        args = (self.ports, len(self.ports), self.scheme, self._callback, exp.start, exp.step, exp.last_step,
                exp.stop, n)
        width = self.width - 1 if self.columns is not None else 0
        most = self.max_rows * dec if self.columns is not None else n
        for i, port in self.native.items():
            self.ports[i].time = port.component.time
        self._observers, self._progress = observers, progress
        self._box = box = self._to_blackbox(observers)
        try:
            yield from self._blocks(args, width, most, box, pacer)
        finally:
            blackbox.loop_release(box)

    def _blocks(self, args, width, most, box, pacer):
        n, rows, k = self.exp.n_steps, ctypes.addressof(self.rows) if self.columns is not None else None, 0
        pace = None if pacer is None else ctypes.byref(Pace(pacer.t0, pacer.factor, pacer.limit if pacer.policy == "fail"
                                                            else 0.0, pacer.lateness.ctypes.data, 0))
        while k < n:
            with self._lock:
                self._first, self._recorded = k, 0
                box.loop_first, box.loop_recorded = k, 0
            done = self.lib.cosim_steps(*args, k, min(n, k + most), self.dec, self.columns, width, rows, BLOCK_SECONDS,
                                        ctypes.byref(self.where), pace)
            with self._lock:
                self._first = None
                for i, port in self.native.items():
                    s = self.ports[i]
                    port.component.time = s.time
                    if s.warned:
                        for phase, name in FUNCTIONS[port.component.fmi].items():
                            if s.warned_in[phase]:
                                port.component.warned(name, s.warned_at[phase])
                        s.warned = 0
                self._progress[1] = done
                if pacer is not None:
                    pacer.overruns, pacer.done = pace._obj.overruns, done
                self._record(k, done)
                box.loop_first = -1
            if done > k:
                yield done
            if self.where.failed == LATE:
                raise pacer.too_late(done)
            if self.where.failed != NONE:
                self._raise()
            k = done

    def _record(self, k, done):
        """Give the observers the rows of the block from step k that steps up to ``done`` wrote and they
        do not have yet (with self._lock held)."""
        count = done // self.dec - k // self.dec if self.columns is not None else 0
        if count > self._recorded:
            import numpy

            values = numpy.frombuffer(self.rows, count=count * self.width)[self._recorded * self.width:]
            values = values.reshape(count - self._recorded, self.width).tolist()
            for obs in self._observers:
                obs.samples(k // self.dec + 1 + self._recorded, values)
            self._recorded = self._box.loop_recorded = count

    def _to_blackbox(self, observers):
        """Where and the rows into the shared arena (cosim.fmi.blackbox): its Header, or NO_LOOP."""
        shared = blackbox.attach_loop(type(self.rows) if self.columns is not None else None, self.width,
                                      self.dec, self.exp, observers, [self.native[i].component._box if i in self.native
                                                                      else -1 for i in range(len(self.ports))],
                                      [self.native[i].component.fmi if i in self.native else 2
                                       for i in range(len(self.ports))])
        if shared is None:
            return blackbox.NO_LOOP
        box, self.where, self.rows = shared[0], shared[1], shared[2] if shared[2] is not None else self.rows
        return box

    # --- for cosim.run.watchdog, from its thread or the exit hook, while the kernel is stuck in an FMU -----
    def calling(self):
        """(component, FMI function) of the call the kernel is in, or (None, None)."""
        if self._first is None or self.where is None:
            return None, None
        i = self.where.port
        port = self.native.get(i)
        if port is None:
            return None, None
        port.component.time = self.ports[i].time
        return port.component, function(port.component.fmi, self.where.phase)

    def drain(self, progress=False):
        """Give the observers the rows of the steps completed so far in the block in progress (and
        count those steps in the run's progress)."""
        if self.where is None:        # still being made (the lock is made before ``where``)
            return
        with self._lock:
            if self._first is not None:
                done = self.where.step - 1
                self._record(self._first, done)
                if progress:
                    self._progress[1] = done

    def _raise(self):
        """Raise the error of the call that ended the block, as the Python path raises it."""
        w = self.where
        if w.failed == FAILED_PYTHON:
            raised, self._raised = self._raised, None
            raise raised
        port = self.native[w.port]
        comp = port.component
        if w.failed == NON_FINITE:
            port._non_finite()
        phase = {FAILED_PUSH: PUSH, FAILED_STEP: STEP, FAILED_PULL: PULL}[w.failed]
        exc = FMICallException(function=function(comp.fmi, phase), status=w.status)
        if w.failed == FAILED_STEP:
            raise comp.step_failed(exc, comp.time, w.errors_before)
        raise comp.call_failed(exc)
