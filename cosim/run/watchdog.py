"""What ends a run whose FMU never returns from a call made in this process.

A C function called through ctypes cannot be interrupted: the signal handlers of Python run
only once it returns.  A thread of its own watches the run instead:
  * a second SIGINT or SIGTERM (seen through ``signal.set_wakeup_fd``, which the interpreter
    writes to even while the main thread is stuck in C) that the run does not answer within
    ``GRACE`` seconds, or a first one it does not answer within ``PATIENCE`` seconds (every
    command ends within seconds of one signal);
  * a communication step (or initialization, or terminate) that takes longer than the
    ``step_timeout`` of the component the run is in;
  * the FMU calling exit() (a C ``atexit`` hook: the process would otherwise end with the
    FMU's exit code, and no message).
It also flushes the observers when a step has taken longer than ``FLUSH_AFTER`` seconds, so
the rows before a step that hangs or crashes are on disk.  Under the compiled step loop
(cosim.run.step_loop, which runs only where no step or run timeout is set) it finds the call in
progress through the loop, and hands the observers the rows of the loop's block first.
Then the observers write what they have (the CSV of the completed steps), the error is
printed, and the process leaves at once with the documented exit code (a simulation error's for a
timeout or an exit, the signal's for a signal): the stuck call cannot be abandoned any other way.  A component
that runs in its own process (cosim.fmi.isolation) times out by itself and the study goes on.
"""
import contextlib
import ctypes
import os
import select
import signal
import sys
import threading
import time

from ..errors import Interrupted, SimulationError
from ..fmi import blackbox

GRACE = 1.0          # [s] for the run to end by itself after a second signal
PATIENCE = 3.0       # [s] ... after the first one
FLUSH_AFTER = 0.1    # [s] in one step: the rows recorded before it are written out
_ACTIVE = []         # the watchdog of the run in progress (the exit hook reports to it)
_EXIT_HOOK = []
_AFTERWORDS = []     # what the command around the runs adds to an emergency report (see afterword)


@contextlib.contextmanager
def afterword(line):
    """While inside, an emergency exit's report ends with ``line`` (what the command running the runs
    has to say when one of them ends the process: a sweep, how to resume)."""
    _AFTERWORDS.append(line)
    try:
        yield
    finally:
        _AFTERWORDS.remove(line)


#: The FMI call a Component method is in, where it calls fmpy directly (else _call names it).
_METHOD_CALLS = {"do_step": "fmi2DoStep", "close": "fmi2Terminate", "instantiate": "fmi2Instantiate"}


def _in_process_call(thread_id):
    """(component, FMI function) of the call the run's thread is in, or (None, None)."""
    from ..fmi.fmi2_cs import FMI2CoSimulation   # here, not at the top: cosim.supervisor's parent reads GRACE
    from .step_loop import CompiledLoop          # without the FMI code (a run has both imported already)

    frame = sys._current_frames().get(thread_id)
    while frame is not None:
        name = frame.f_code.co_name
        owner = frame.f_locals.get("self") if name == "_call" or name in _METHOD_CALLS else None
        if isinstance(owner, FMI2CoSimulation):
            return owner, frame.f_locals.get("fname") if name == "_call" else _METHOD_CALLS[name]
        if isinstance(frame.f_locals.get("self"), CompiledLoop):   # the compiled step loop makes the call
            return frame.f_locals["self"].calling()
        frame = frame.f_back
    return None, None


def _compiled_loop(thread_id):
    """The compiled step loop the run's thread is in, or None."""
    from .step_loop import CompiledLoop          # (see _in_process_call)

    frame = sys._current_frames().get(thread_id)
    while frame is not None and not isinstance(frame.f_locals.get("self"), CompiledLoop):
        frame = frame.f_back
    return frame.f_locals["self"] if frame is not None else None


def _on_exit(_argument=None):
    """Called by the C library's exit(): an FMU ended the process in the middle of a run."""
    if _ACTIVE:
        dog = _ACTIVE[-1]
        comp, call = _in_process_call(dog.thread_id)
        who = f"component '{comp.name}'" if comp is not None else "an FMU"
        at = f" at t = {comp.time:.9g} s" if comp is not None and comp.time is not None else ""
        dog.emergency(SimulationError(f"{who} ended the master's process (exit) in {call or 'an FMI call'}{at}; "
                                      f"run it isolated (\"isolated\": true or --isolate) to keep the master alive",
                                      list(comp.messages) if comp is not None else []))


def install_exit_hook():
    """Report an exit() inside an FMU call (a C atexit handler).  Only for a process that leaves
    through ``os._exit`` (``cosim.cli.leave_process``): after a normal interpreter shutdown the C
    library would call the handler into a finalized interpreter."""
    if not _EXIT_HOOK:
        try:   # glibc exports __cxa_atexit, not atexit
            hook = ctypes.CFUNCTYPE(None, ctypes.c_void_p)(_on_exit)
            ctypes.CDLL(None).__cxa_atexit(hook, None, None)
            _EXIT_HOOK.append(hook)
        except (OSError, AttributeError):   # no C library to hook into: exit() ends the run unreported
            _EXIT_HOOK.append(None)


class Watchdog:
    """Watches one run from a thread of its own (see the module docstring)."""

    def __init__(self, run, components, progress, observers, timeouts, stopper=None, run_timeout=None):
        self.run, self.components, self.progress, self.observers = run, components, progress, observers
        self.timeouts = timeouts            # component name -> seconds (or None)
        self.stopper, self.run_timeout = stopper, run_timeout     # stopper.stop(error): end after this step
        self.deadline = time.monotonic() + run_timeout if run_timeout else None
        self.thread_id = threading.get_ident()
        self.done = threading.Event()
        self.signals = []
        self._wakeup = None
        self._thread = None

    def start(self):
        if threading.current_thread() is threading.main_thread():
            r, w = os.pipe()
            os.set_blocking(w, False)
            previous = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
            if previous != -1:                  # someone else listens: leave it to them
                signal.set_wakeup_fd(previous)
                os.close(r), os.close(w)
            else:
                self._wakeup = (r, w)
        if self._wakeup or any(t is not None for t in self.timeouts.values()) or self.observers or self.deadline:
            self._thread = threading.Thread(target=self._watch, name="cosim-watchdog", daemon=True)
            self._thread.start()
        _ACTIVE.append(self)
        return self

    def stop(self):
        self.done.set()
        if self in _ACTIVE:
            _ACTIVE.remove(self)
        if self._wakeup:
            signal.set_wakeup_fd(-1)
            os.write(self._wakeup[1], b"\0")     # wake the thread up
        if self._thread is not None:
            self._thread.join()
        if self._wakeup:
            for fd in self._wakeup:
                os.close(fd)

    def _watch(self):
        """The watch loop; an unexpected error in one look (a bug, a run half set up) is reported once
        on stderr and the watch goes on: a run must never lose its step timeouts and second signal."""
        poll = min([t / 10 for t in self.timeouts.values() if t is not None] + [FLUSH_AFTER / 2])
        state = {"marker": None, "since": time.monotonic(), "first": None, "second": None, "flushed": True}
        reported = False
        while not self.done.is_set():
            try:
                if self._look(poll, state):
                    return
            except Exception as exc:  # noqa: BLE001 - see the docstring
                if not reported:
                    reported = True
                    print(f"warning: the watchdog of run {self.run} met {type(exc).__name__}: {exc}; it goes on",
                          file=sys.stderr)
                self.done.wait(poll)

    def _look(self, poll, state):
        """One look at the run (see the module docstring); True when the run is done."""
        marker, since, flushed = state["marker"], state["since"], state["flushed"]
        first, second = state["first"], state["second"]
        try:
            if self._wakeup and select.select([self._wakeup[0]], [], [], poll)[0]:
                self.signals += [s for s in os.read(self._wakeup[0], 64) if s in Interrupted.SIGNALS]
            elif not self._wakeup:
                self.done.wait(poll)
            if self.done.is_set():
                return True
            now = time.monotonic()
            if self.signals:
                first = first or now
                second = second or (now if len(self.signals) >= 2 else None)
                if now - first > PATIENCE or second is not None and now - second > GRACE:
                    self.emergency(Interrupted(self.signals[-1]))
            if self.deadline is not None and now > self.deadline:
                self._out_of_time(now)
            if tuple(self.progress) != marker:
                marker, since, flushed = tuple(self.progress), now, False
                return False
            if not flushed and now - since > FLUSH_AFTER:   # the run is inside a step, not writing rows
                flushed = True
                loop = _compiled_loop(self.thread_id)
                try:
                    if loop is not None:       # the rows the compiled step loop has not handed over yet
                        loop.drain()
                except Exception:  # noqa: BLE001 - a failed write is the run's to report
                    pass
                for obs in self.observers:
                    obs.flush()
            comp, call = _in_process_call(self.thread_id)
            limit = self.timeouts.get(comp.name) if comp is not None else None
            if limit is not None and now - since > limit:
                at = f" at t = {comp.time:.9g} s" if comp.time is not None else ""
                self.emergency(SimulationError(
                    f"component '{comp.name}': {call} did not return within {limit:g} s (step_timeout){at}; a call "
                    f"into an FMU in the master's process cannot be stopped: the results so far are written and the "
                    f"master exits (run the component isolated to let the study go on)", list(comp.messages)))
            return False
        finally:
            state.update(marker=marker, since=since, first=first, second=second, flushed=flushed)

    def _out_of_time(self, now):
        """Past the run's time: stop after this step; a step that does not end is the in-process hang."""
        error = SimulationError(f"the run took longer than its run_timeout of {self.run_timeout:g} s and was stopped; "
                                f"raise run_timeout in the experiment if it needs more time")
        if self.stopper is not None and self.stopper.error is None:
            self.stopper.stop(error)
        if now > self.deadline + GRACE:
            comp, _ = _in_process_call(self.thread_id)
            if comp is not None:
                self.emergency(error)

    def emergency(self, error):
        """Write what the observers have, report ``error`` and leave the process with its exit code."""
        status = "interrupted" if isinstance(error, Interrupted) else "failed"
        loop = _compiled_loop(self.thread_id)
        if loop is not None:          # the rows of the steps completed in the kernel's block
            try:
                loop.drain(progress=True)
            except Exception:  # noqa: BLE001 - what the observers already have is still written
                pass
        for obs in self.observers:
            try:
                obs.end(status)
            except Exception:  # noqa: BLE001 - the others must still be written
                pass
        print(error.report(), file=sys.stderr)
        print(f"{self.run}: {status} after {self.progress[1]} steps; the results so far are written "
              f"(no metrics or figures)", file=sys.stderr)
        for line in _AFTERWORDS:
            print(line, file=sys.stderr)
        sys.stderr.flush()
        sys.stdout.flush()
        blackbox.finished()          # reported: a supervising parent passes the code on
        os._exit(error.exit_code)
