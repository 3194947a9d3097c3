"""Crash containment without isolation: the command as a parent that outlives the process doing the run.

``supervise(main)`` maps the run's flight recorder (cosim.fmi.blackbox: where the run is, the rows not
yet written) in shared memory, then forks before the command's modules are imported (cosim.master is
a light entry point: fmpy, numpy and the FMU code are the child's alone, and the parent, this
module's few imports, never imports them, after a crash neither); the child runs the command
(cosim.cli.run_and_leave) and marks the blackbox finished when it leaves as it meant to.  A
child that dies by a signal (a segfault or abort() in an FMU) or exits without finishing (an FMU
calling _exit) leaves the parent to write the rows it had not written, rename every CSV in progress
to its final name and say, in one message, which component, FMI call, signal and time: exit 4.  A
child that dies while it imports the command's modules (before cosim.cli.run_command begins) is an
internal error (exit 1) that says so; nothing was run.

Signals reach the parent (the child has a process group of its own) and are passed on (blocked from
the fork until each process has its handlers: none is lost, none counted twice; one that came before
the fork the child acts on, and the parent counts); a child that has not ended ``KILL_AFTER`` seconds
after the second one (an FMU stuck in a call that its watchdog cannot end, an import that hangs) is
killed, its rows written.  While the child runs, the parent removes the extracted
FMUs of killed runs (cosim.fmi.scratch.remove_orphans, of lock files made before the fork); those of
its child only when the child left without its exit handlers (a crash, the watchdog's emergency
exit).  A parent killed ends the child as SIGTERM does (PR_SET_PDEATHSIG).  COSIM_SUPERVISOR=off
runs the command in one process (as do a system without fork and a process that already runs
threads).

What it costs (docs/errors.md, "Crash containment without isolation"): the fork of a small process
(before the imports: the child copies the pages it writes of the interpreter's start-up heap, not
those of fmpy and numpy), nothing per step, and per CSV row the
copy into the shared buffer of the text that the compiled loop's blocks are written as at once
(cosim.results.recorder.CsvRecorder.samples).
"""
import ctypes
import math
import os
import select
import signal
import sys
import threading
import time
from pathlib import Path

from . import cli
from .errors import Interrupted, OutputError, code_of, describe_exit
from .fmi import blackbox
from .fmi.scratch import remove_orphans
from .results.output import commit_partial, lock_folder, partial_path
from .run.watchdog import GRACE

KILL_AFTER = GRACE + 2.0     # [s] after the second signal
ORPHAN_MARGIN = 0.05         # [s] a file's ctime may lag time.time() (the kernel's coarse clock: a tick)
PR_SET_PDEATHSIG = 1
SIGNALS = tuple(Interrupted.SIGNALS)


def enabled():
    return (os.environ.get("COSIM_SUPERVISOR", "").lower() not in ("off", "0", "no") and hasattr(os, "fork")
            and threading.active_count() == 1)


def supervise(main):
    """Run ``main()`` in a supervised child (see the module docstring); leaves the process."""
    if not enabled():
        cli.run_and_leave(main)
    blackbox.open_arena()
    sys.stdout.flush(), sys.stderr.flush()
    parent, forked = os.getpid(), time.time()
    signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)     # until each process has its handlers: none is lost
    pid = os.fork()
    if pid == 0:
        _child(parent)
        cli.run_and_leave(main)
    try:
        os.setpgid(pid, pid)
    except OSError:           # the child did it first (or has already ended)
        pass
    parent = Parent(pid)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)   # one that came since the fork: passed on now
    remove_orphans(before=forked - ORPHAN_MARGIN)         # other runs' (while the child runs; not its own)
    code = parent.wait()
    sys.stdout.flush(), sys.stderr.flush()
    os._exit(code)


def _child(parent):
    os.setpgid(0, 0)          # the terminal's signals go to the parent, which passes them on
    for signum in signal.sigpending() & set(SIGNALS):   # sent to the group before that: the parent has it too
        signal.sigwait([signum])
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)
    try:                      # the parent killed: the run ends as after SIGTERM, its rows written
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:   # it died before prctl
        os.kill(os.getpid(), signal.SIGTERM)


class Parent:
    """Waits for the child, passes signals on, and completes the run of a child that died."""

    def __init__(self, pid):
        self.pid, self.killed = pid, False
        self.signals = cli.held_signals()   # before the fork: the child holds them too, and acts on them
        self.second = time.monotonic() if len(self.signals) >= 2 else None
        self._woken, woken = os.pipe()      # a signal wakes the wait (select, restarted, would not see it)
        for end in (self._woken, woken):
            os.set_blocking(end, False)
        signal.set_wakeup_fd(woken, warn_on_full_buffer=False)
        for signum in SIGNALS:
            signal.signal(signum, self._forward)

    def _forward(self, signum, frame):
        self.signals.append(signum)
        if len(self.signals) == 2:
            self.second = time.monotonic()
        try:
            os.kill(self.pid, signum)
        except ProcessLookupError:
            pass

    def wait(self):
        status = self._wait()
        code = os.waitstatus_to_exitcode(status)
        if not blackbox.HEADER.finished:
            code = self.report(code)
        if not blackbox.HEADER.cleaned:   # the extracted FMUs of a child that left without its exit handlers
            remove_orphans()
        if blackbox.HEADER.lock:              # the child's lock file (its flock ended with it)
            try:
                with lock_folder(Path(os.fsdecode(blackbox.HEADER.lock))):
                    pass
            except OutputError:               # another run holds it now
                pass
        return code

    def _wait(self):
        """The child's wait status; it is killed ``KILL_AFTER`` s after a second signal."""
        try:
            fd = os.pidfd_open(self.pid)
        except (AttributeError, OSError):     # no pidfd (not Linux 5.3+): look every 0.05 s
            fd = None
        try:
            while True:
                deadline = self.second + KILL_AFTER if self.second is not None else None
                timeout = max(0.0, deadline - time.monotonic()) if deadline is not None else None
                if fd is not None:
                    select.select([fd, self._woken], [], [], timeout)
                    try:
                        os.read(self._woken, 512)
                    except BlockingIOError:
                        pass
                else:
                    time.sleep(0.05 if timeout is None else min(0.05, timeout))
                done, status = os.waitpid(self.pid, os.WNOHANG)
                if done:
                    return status
                if deadline is not None and time.monotonic() >= deadline and not self.killed:
                    self.killed = True
                    os.kill(self.pid, signal.SIGKILL)
        finally:
            if fd is not None:
                os.close(fd)

    def report(self, code):
        """The message and exit code of a child that did not finish; its rows are written first."""
        files = complete_files()
        comp, call, t, index = where()
        who = f"component '{comp}'" if comp else "an FMU"
        at = f" at t = {t:.9g} s" if not math.isnan(t) else ""
        written = f"the completed steps are written ({', '.join(files)})" if files else "no result file was open"
        if not blackbox.HEADER.begun:         # before the command began: importing its modules
            return self.starting(code)
        if self.killed:
            signum = self.signals[-1]
            print(f"interrupted: stopped by {Interrupted.SIGNALS[signum][0]}; {who} did not return from "
                  f"{call or 'an FMI call'}{at} and the run's process was killed; {written}", file=sys.stderr)
            return Interrupted.SIGNALS[signum][1]
        if blackbox.HEADER.epitaph_path:      # a serial sweep's run: its row, failed, after the rows before it
            return self.epitaph(who, code, call, at, index)
        print(f"simulation error: {who} ended the master's run: its process {describe_exit(code)} in "
              f"{call or 'an FMI call'}{at}; {written}; run it isolated (\"isolated\": true or --isolate) to "
              f"let the study go on{last_words(index)}", file=sys.stderr)
        return code_of("simulation error")

    def starting(self, code):
        """A child that ended while it imported the command's modules (fmpy, numpy, the FMU code): nothing ran."""
        if self.killed:
            name, exit_code = Interrupted.SIGNALS[self.signals[-1]]
            print(f"interrupted: stopped by {name}; the run's process did not end while it was starting (importing "
                  f"the master's modules) and was killed; nothing was run", file=sys.stderr)
            return exit_code
        print(f"internal error: the run's process {describe_exit(code)} while it was starting (importing the "
              f"master's modules, before it read the description); nothing was run; check the Python environment "
              f"(python -c \"import cosim.command\")", file=sys.stderr)
        return code_of("internal error")

    @staticmethod
    def epitaph(who, code, call, at, index):
        h = blackbox.HEADER
        path = Path(os.fsdecode(h.epitaph_path))
        what = f"{who} ended the run's process: its process {describe_exit(code)} in {call or 'an FMI call'}{at}"
        cell = '"' + f"simulation error: {what}".replace('"', '""') + '"'
        try:
            with open(path, "a", encoding="utf-8") as fh:
                fh.write(h.epitaph.decode("utf-8").replace(blackbox.CRASH, cell))
            kept = f"its row is written as failed ({path.name}), after the rows of the runs before it"
        except (OSError, UnicodeDecodeError) as exc:
            kept = f"its row could not be written ({getattr(exc, 'strerror', exc)}); the rows before it are in {path}"
        print(f"simulation error: {what}; {kept}; run the same command again to go on (leave out --in-process to "
              f"run the FMUs isolated: a crash then fails one run, not the study){last_words(index)}", file=sys.stderr)
        return code_of("simulation error")


def last_words(index):
    """'; its last log messages:' and the lines component ``index`` logged among the run's last ones."""
    lines = blackbox.logged(index)
    return "; its last log messages:" + "".join(f"\n  - {line}" for line in lines) if lines else ""


def where():
    """(component, FMI call, time, component number) the child was in when it died, from the blackbox."""
    h = blackbox.HEADER
    if h.loop_owned and h.loop_first >= 0:          # in the compiled step loop's block
        w = h.loop_where
        index = h.loop_ports[w.port] if 0 <= w.port < blackbox.MAX_PORTS else -1
        if index >= 0:
            return (blackbox.name_of(index, h.names), blackbox.function(h.loop_fmi[w.port], w.phase),
                    h.loop_start + (w.step - 1) * h.loop_step, index)
    return blackbox.name_of(h.component, h.names), blackbox.name_of(h.call, h.calls), h.time, h.component


def complete_files():
    """Write every CSV in progress whole: its buffered rows, the rows of the compiled loop's block,
    then the file under its final name.  The names written."""
    h, written = blackbox.HEADER, []
    for i, slot in enumerate(h.slots):
        if not slot.active:
            continue
        path = Path(os.fsdecode(slot.path))
        partial = partial_path(path)
        try:
            with open(partial, "r+b") as fh:
                if slot.used:                 # (an empty buffer: every byte is in the file, see blackbox.Spill)
                    fh.truncate(slot.base)
                    fh.seek(slot.base)
                    start = blackbox.SLOTS_AT + i * blackbox.SLOT_BYTES
                    fh.write(blackbox.ARENA[start:start + slot.used])
                else:
                    fh.seek(0, os.SEEK_END)
                if h.loop_owned and h.loop_first >= 0 and h.loop_slot == i:
                    fh.write(_block_rows(h).encode())
            commit_partial(path)
        except OSError as exc:
            print(f"output error: completing {partial} failed: {exc.strerror}; the rows on disk are kept there",
                  file=sys.stderr)
            continue
        written.append(path.name)
    return written


def _block_rows(h):
    """The CSV text of the rows the compiled loop's block wrote and had not handed to the recorder."""
    w = h.loop_where
    width, dec = h.loop_width, h.loop_dec
    count = (w.step - 1) // dec - h.loop_first // dec
    if count <= h.loop_recorded or width <= 0:
        return ""
    values = (ctypes.c_double * (count * width)).from_buffer(blackbox.ARENA, blackbox.ROWS_AT)
    return "".join(",".join(repr(v) for v in values[r * width:(r + 1) * width]) + "\n"
                   for r in range(h.loop_recorded, count))
