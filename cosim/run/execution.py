"""One run of one system: load, initialize, step over the exact time grid, notify observers.

The run always ends by telling every observer how it ended, so results computed before a
failure or an interruption are written.  SIGINT and SIGTERM only set a flag that is checked
between communication steps: a pythonfmu FMU runs its Python code in this interpreter, where a
KeyboardInterrupt raised mid-step would turn into an FMU error instead of an interruption.  A
second signal stops the run at once; ``cosim.run.watchdog`` ends a run stuck in an FMU call.
"""
import os
import signal
import sys
from dataclasses import dataclass, field

from ..errors import ConfigError, CosimError, Interrupted, Terminated
from ..fmi import isolation
from ..fmi.factory import can_save_state
from ..fmi.loader import load_fmus
from . import algorithms, compiler, kernel_cache, pacing, step_loop
from .system import SystemStructure
from .watchdog import Watchdog

MAX_WARNINGS = 5      # FMU warnings shown per component and run
_SHARED = {}


def shared_values():
    """The path of the library that passes isolated components' values through shared memory
    (cosim.fmi.isolation.shared), built once per process; None without one (no compiler, not Linux,
    COSIM_SHARED_VALUES=off): the values then travel on the pipe."""
    if "path" not in _SHARED:
        from ..fmi.isolation import shared      # for isolated components only: start-up (issue 26)

        path = None
        if os.environ.get("COSIM_SHARED_VALUES", "").lower() != "off" and hasattr(os, "memfd_create") \
                and sys.platform.startswith("linux"):
            try:
                path = str(kernel_cache.build(kernel_cache.folder(), shared.SOURCE, step_loop.FLAGS))
                path = path if shared.load(path) is not None else None
            except (compiler.CompileError, OSError):
                path = None
        _SHARED["path"] = path
    return _SHARED["path"]


class _Signals:
    """While active, SIGINT and SIGTERM are recorded in ``received`` instead of raising, whatever
    disposition the process had (an inherited SIG_IGN included: the one rule of cosim.cli)."""

    def __init__(self):
        self.received = None
        self.error = None          # a stop asked for by the watchdog (the run's time is up)
        self.pending = False       # checked after every step
        self.previous = {}

    def install(self):
        try:
            for signum in Interrupted.SIGNALS:
                self.previous[signum] = signal.signal(signum, self._record)
        except ValueError:  # not the main thread: signals are not ours to handle
            pass
        return self

    def _record(self, signum, frame):
        if self.received:            # the second: the user does not want to wait for the step to end
            raise Interrupted(signum)
        self.received, self.pending = signum, True

    def stop(self, error):
        self.error, self.pending = error, True

    def check(self):
        if self.received:
            raise Interrupted(self.received)
        if self.error:
            raise self.error

    def restore(self):
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)


def python_steps(algo, exchange, exp, dec, observers, progress, pacer=None):
    """The step loop in Python (cosim.run.step_loop has the compiled one), paced by ``pacer``
    (cosim.run.pacing) if given: progress[1] counts the steps completed; yields after each."""
    start, h, step = exp.start, exp.step, algo.step
    n, last, stop = exp.n_steps, exp.last_step, exp.stop      # the last step lands exactly on stop
    samples = [obs.sample for obs in observers]
    for k in range(1, n + 1):
        step(start + (k - 1) * h, h if k != n else last)
        late = pacer is not None and pacer.reach(k)
        progress[1] = k
        if k % dec == 0:
            row = exchange.row(start + k * h if k != n else stop)
            for sample in samples:
                sample(k // dec, row)
        if late:
            raise pacer.too_late(k)
        yield k


@dataclass
class RunResult:
    variant: str
    status: str                    # "ok", "terminated" (an FMU asked to end it), "failed", "interrupted"
    steps: int                     # communication steps completed
    error: CosimError = None       # or Interrupted
    warnings: list = field(default_factory=list)
    fmu_warnings: list = field(default_factory=list)   # what the FMUs logged with status warning
    pacing: dict = None            # a paced run's lateness report (cosim.run.pacing.Pacer.report)


def _tables(system, fmus):
    """cosim.run.table_source.load, imported only for a system with an input table (start-up, issue 26)."""
    if all(spec.table is None for spec in system.components.values()):
        return {}
    from . import table_source

    return table_source.load(system, fmus)


class Run:
    """A prepared run: structure checked, FMUs loaded; ``execute`` steps it once."""

    def __init__(self, system, files=None):
        self.system = system
        fmus = files or load_fmus(system)
        tables = _tables(system, fmus)               # the input tables, typed by the inputs they feed
        self.files = {name: tables.get(name) or fmus[name] for name in system.components}
        self.structure = SystemStructure(system, self.files)
        self.algorithm = algorithms.ALGORITHMS[system.experiment.algorithm]
        if self.algorithm.rolls_back_loops:
            for group in self.structure.loops:
                cannot = [c for c in group if not can_save_state(self.files[c], system.components[c])]
                if cannot:
                    raise ConfigError(f"algebraic loop through {', '.join(group)} "
                                      f"({'; '.join(self.structure.loop_variables(group))}): "
                                      f"{', '.join(cannot)} cannot save and restore its state, so the loop "
                                      f"cannot be iterated; break the loop or use \"algorithm\": \"jacobi\"")

    def timeouts(self):
        """The step timeout of each component: its own, else the experiment's (None: no limit)."""
        exp = self.system.experiment
        return {name: spec.step_timeout or exp.step_timeout for name, spec in self.system.components.items()}

    def execute(self, observers=()):
        system, exp = self.system, self.system.experiment
        components = {}
        status, error, done = "failed", None, 0   # done: communication steps completed
        signals = _Signals().install()
        started = False
        progress = ["initialization", 0]          # what the watchdog sees of the run
        timeouts = self.timeouts()
        pacer = pacing.Pacer.make(exp, system.decimation, lambda: signals.pending)
        watchdog = Watchdog(system.variant, components, progress, observers, timeouts, signals,
                            exp.run_timeout).start()
        try:
            for name, spec in system.components.items():
                components[name] = (self.files[name].component(name) if spec.table is not None else
                                    isolation.component(name, self.structure.files[name], spec, spec.isolated,
                                                        timeouts[name], watchdog.deadline,
                                                        shared_values() if spec.isolated else None))
            for name, comp in components.items():
                spec = system.components[name]
                comp.instantiate(exp.start, exp.stop, logging=bool(spec.logging),
                                 tolerance=self.structure.tolerances[name][0])
                comp.enter_initialization()
                comp.set_start_values(self.structure.start_values[name])
            exchange = algorithms.Exchange(self.structure, components)
            algo = self.algorithm(self.structure, exchange, exp)
            algo.initialize(exp.start)      # initialization mode: inputs at t0 known before the FMUs initialize
            for comp in components.values():
                comp.exit_initialization(exp.start)
            algo.initialize(exp.start)      # step mode: outputs at t0 as the initialized FMUs give them
            n, dec = exp.n_steps, system.decimation
            for obs in observers:
                if pacer is not None:
                    getattr(obs, "paced", lambda pacer: None)(pacer)
                obs.start(exchange.columns(), n // dec + 1)
            started = True
            for obs in observers:
                obs.sample(0, exchange.row(exp.start))
            watched = exp.run_timeout or any(t is not None for t in timeouts.values())   # the watchdog times steps
            compiled = None if watched else step_loop.CompiledLoop.make(algo, exchange, exp, dec, bool(observers))
            if pacer is not None:
                pacer.begin()
            steps = (compiled.steps(observers, progress, pacer) if compiled else
                     python_steps(algo, exchange, exp, dec, observers, progress, pacer))
            signals.check()
            progress[0] = "step"
            for _ in steps:
                if signals.pending:
                    signals.check()
            status = "ok"
        except Interrupted as exc:
            status, error = "interrupted", exc
        except Terminated as exc:         # an FMU asked to end the run: a normal end at t_done
            status, error = "terminated", Terminated(f"{exc}; the run ends at t = {exp.time(progress[1]):.9g} s, "
                                                     f"every communication point before is recorded")
        except CosimError as exc:
            error = exc
        finally:
            done = progress[1]
            if pacer is not None:
                pacer.end(done)
            signals.restore()
            if status == "failed" and signals.received:  # the signal made an FMU call fail: say so
                status, error = "interrupted", Interrupted(signals.received)
            if started:                      # the results first: a hang in fmi2Terminate cannot lose them
                for obs in observers:
                    obs.end(status)
            progress[0] = "terminate"
            for comp in components.values():
                try:
                    comp.close()
                except CosimError as exc:    # an isolated FMU that hung or died in fmi2Terminate
                    status, error = "failed", error or exc
            watchdog.stop()
        logged = [f"component '{name}' logged: {m}" if m.startswith("[warning]") else f"component '{name}': {m[9:]}"
                  for name, comp in components.items()
                  for m in [m for m in comp.messages if m.startswith(("[warning]", "[status]"))][-MAX_WARNINGS:]]
        return RunResult(system.variant, status, done, error, list(self.structure.warnings), logged,
                         pacer.report() if pacer is not None else None)
