"""``ProcessComponent``: a component whose FMU runs in a process of its own.

It has the interface of ``cosim.fmi.fmi2_cs.Component`` (the algorithms cannot tell them apart,
FMU state save and restore included), and forwards every call to ``cosim.fmi.isolation.host``
over two pipes.  When that process dies or a call does not return within the step timeout,
the error names the component, the FMI call, the signal or exit code and the time, and the
master goes on (the run fails with exit code 4; every completed step is recorded).

With the shared-memory library (``shared``, handed down by the run), values travel through a
block both processes map: inputs written there, a futex wake, outputs copied out after the
host's reply; the compiled step loop calls it as it calls an FMU.  Without it (no compiler, not
Linux, COSIM_SHARED_VALUES=off) inputs set with ``set_real`` are sent with the next message, and
the outputs read after a step come back with the step's reply.  Either way: one round trip per
FMU and communication step.
"""
import ctypes
import mmap
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import time
from collections import deque
from pathlib import Path

from ...errors import FmuError, SimulationError, describe_exit
from . import protocol as p
from . import shared as sh

LOAD_TIMEOUT = 120.0      # starting the interpreter and loading the FMU's library
#: Calls outside the step loop: a failure there is an FMU error (exit 3), as in-process.
SETUP_CALLS = ("load", "instantiate", "enter_initialization", "exit_initialization", "set_start_values", "close",
               "free")


def _environment():
    """The child imports this cosim, wherever it was imported from."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[3])
    env["PYTHONPATH"] = os.pathsep.join([root] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return env


class ProcessComponent(sh.SharedValues):
    """One FMU instance in a process of its own, driven like an in-process component."""

    def __init__(self, name, fmu_file, spec=None, timeout=None, deadline=None, log_limit=200, shared=None):
        from ..factory import can_save_state

        self.name, self.file, self.md = name, fmu_file, fmu_file.md
        self.variables = fmu_file.variables
        self._messages = deque(maxlen=log_limit)     # read through .messages (shared.SharedValues)
        self.can_save_state = can_save_state(fmu_file, spec)
        self.time = None
        self.timeout, self.deadline = timeout, deadline
        self.fmu = None               # the fmpy object lives in the other process
        self._buffers = {}            # id(value references) -> (number, the array, kept alive)
        self._pending = []            # inputs set since the last message
        self._after_step = -1         # the buffer read right after each step
        self._cached = None           # (buffer number, bytes) read with the last step
        self._stepped = False
        self._dead = None             # the error once the process is gone
        self._call_file = tempfile.TemporaryFile()
        self._call_file.write(bytes([p.CALL_NAMES.index("load")]))
        self._call_file.flush()
        self._call_byte = mmap.mmap(self._call_file.fileno(), 1)
        self.fmi = 3 if str(self.md.fmiVersion).startswith("3") else 2    # as an in-process component's
        self._calls = p.FMI3_CALLS if self.fmi == 3 else p.FMI_CALLS
        self._next_id, self._expect = 0, deque()   # the ids of the requests whose replies are due, in order
        self._slots = []              # buffer number -> number of values (the shared block's layout)
        self.error_count, self.warning_count = ctypes.c_int(0), ctypes.c_int(0)   # counted in the FMU's process
        self._box = -1                # its calls are recorded there, not in this process's blackbox
        self._lib, self._library = (sh.load(shared) if shared else None), shared
        self.shared_values = self._lib is not None      # the compiled step loop may call it (compiled_functions)
        self._block, self._mapping, self._in_shared = (sh.new_block() if self._lib else -1), None, False
        self._proxy = sh.new_proxy() if self._lib else None
        from_master, to_child = os.pipe()       # (read end, write end)
        from_child, to_master = os.pipe()
        self.process = subprocess.Popen(
            [sys.executable, "-m", "cosim.fmi.isolation.host", str(from_master), str(to_master),
             str(self._call_file.fileno()), str(os.getpid()), str(self._block)],
            pass_fds=(from_master, to_master, self._call_file.fileno(), *([self._block] if self._lib else [])),
            env=_environment(),
            stdin=subprocess.DEVNULL, process_group=0)
        os.close(from_master)
        os.close(to_master)
        try:                          # its death is seen from the process, not from the pipe
            pidfd = os.pidfd_open(self.process.pid)
        except (AttributeError, OSError):
            pidfd = None
        self.channel = p.Channel(from_child, to_child, pidfd)
        self._owed = 1                # the reply to "load", read with the first call's
        self._send(p.CALL, pickle.dumps(("load", (name, fmu_file, spec), {})), "load")

    # --- the wire -----------------------------------------------------------------------
    def _send(self, kind, payload, method):
        if self._dead is not None:
            raise self._dead
        if self._in_shared:           # the host goes back to the pipe (the inputs set so far reach the FMU first)
            self._in_shared = False
            self._proxy.cached = -1
            self._shared_status(self._lib.proxy_to_pipe(self._proxy), "set_real")
        if kind in (p.SET_AND_STEP, p.SET_AND_GET, p.CALL):   # the inputs set since the last message go first
            payload = p.SLOT.pack(len(self._pending)) + b"".join(self._pending) + payload
            self._pending.clear()
        self._next_id = (self._next_id + 1) & 0xFFFFFFFF
        try:
            self.channel.send(kind + p.ID.pack(self._next_id) + payload)
        except OSError:
            raise self._lost(method) from None
        if kind not in (p.REGISTER_BUFFER, p.ENTER_SHARED):
            self._expect.append(self._next_id)

    def _request(self, kind, payload, method):
        self._send(kind, payload, method)
        while True:
            timeout, why = (LOAD_TIMEOUT, "loading") if self._owed else (self.timeout, "step_timeout")
            if self.deadline is not None and not self._owed:
                left = max(self.deadline - time.monotonic(), 0.0)
                if timeout is None or left < timeout:
                    timeout, why = left, "run_timeout"
            try:
                frame = self.channel.recv(timeout)
                if frame[:1] == p.LOG_MESSAGE:
                    self.messages.append(frame[1:].decode("utf-8", "replace"))
                    continue
                status, body = p.parse_reply(frame, self._expect[0])
                self._expect.popleft()
                error = p.unpack_error(body) if status != p.OK else None
            except p.Closed:
                raise self._lost(method) from None
            except p.TimedOut:
                raise self._lost(method, timed_out=(timeout, why)) from None
            except p.ProtocolError as exc:
                raise self._lost(method, broken=exc) from None
            except BaseException:       # Interrupted by a second signal: the call is abandoned
                self._kill()
                self._dead = SimulationError(f"component '{self.name}': its process was stopped by the interruption")
                raise
            if self._owed:
                self._owed -= 1
                if error is not None:
                    self._dead = error
                    self._kill()
                    raise self._dead
                continue
            if error is not None:
                raise error
            return body

    def _call(self, method, *args, **kwargs):
        result = self._request(p.CALL, pickle.dumps((method, args, kwargs)), method)
        try:
            return p.loads(result)
        except p.ProtocolError as exc:
            raise self._lost(method, broken=exc) from None

    def _lost(self, method, timed_out=None, broken=None, drain=False):
        """The error for a process that died, hung or broke the protocol during ``method``; the process
        (and its process group: what it started) is gone after it.  ``drain``: read the log it
        wrote on the pipe first (a death seen through the shared block)."""
        if drain:
            self._drain()
        marked = p.CALL_NAMES[self._call_byte[0]] if self._call_byte[0] < len(p.CALL_NAMES) else method
        call = self._calls.get(marked, self._calls.get(method, method))
        at = f" at t = {self.time:.9g} s" if self.time is not None else ""
        # a broken protocol is named by the request whose reply was due (the process may be past it: racy)
        error = FmuError if (method if broken is not None else marked) in SETUP_CALLS else SimulationError
        if broken is not None:        # named by the request whose reply was due (the process may be past it)
            self._kill()
            what = f"its process broke the protocol in {self._calls.get(method, method)}{at} ({broken}); it was killed"
        elif timed_out is not None:
            self._kill()
            limit, why = timed_out
            what = (f"{call} did not return within {limit:g} s (step_timeout){at}; its process was killed"
                    if why != "run_timeout" else f"{call} was still running when the run reached its run_timeout{at}; "
                                                 f"its process was killed")
        else:
            try:
                code = self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._kill()
                code = None
            what = f"its process {describe_exit(code)} in {call}{at}"
            self._kill()              # what it started (its process group)
        self._dead = error(f"component '{self.name}': {what}; the FMU's log:",
                           list(self.messages) or ["(the FMU logged nothing)"])
        self.channel.close()
        return self._dead

    def _drain(self):
        """The log messages left on the pipe by a process that ended (a second at most)."""
        end = time.monotonic() + 1.0
        try:
            while time.monotonic() < end:
                frame = self.channel.recv(max(end - time.monotonic(), 0.0))
                if frame[:1] == p.LOG_MESSAGE:
                    self.messages.append(frame[1:].decode("utf-8", "replace"))
        except (p.Closed, p.TimedOut, p.ProtocolError, OSError):
            pass

    def _kill(self):
        """End the process and its process group (the helpers an FMU forked), and reap it."""
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except OSError:               # the group is gone
            pass
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()

    def _number(self, names, n):
        entry = self._buffers.get(id(names))
        if entry is None:
            entry = self._buffers[id(names)] = (len(self._buffers), names)
            self._send(p.REGISTER_BUFFER, p.REGISTER.pack(entry[0], n) + p.pack_names(names), "set_real")
        return entry[0]

    # --- the interface of Component -------------------------------------------------------
    def real_buffer(self, names):
        """The variables travel by name: the FMU's process makes the buffer of its own component
        (FMI 2.0 value references, or FMI 3.0 whole arrays) from them.  With shared values the
        buffer's "value references" hold its number (its slot in the block)."""
        if self._lib is None:
            return tuple(names), (ctypes.c_double * len(names))(), len(names)
        n, number = len(names), len(self._slots)
        self._slots.append(n)
        self._send(p.REGISTER_BUFFER, p.REGISTER.pack(number, n) + p.pack_names(names), "set_real")
        return (ctypes.c_uint * max(n, 1))(number), (ctypes.c_double * n)(), n

    def set_real(self, vrs, values, n):
        if self._lib is not None:
            self._enter()
            return self._shared_status(self._lib.proxy_set_real(self._proxy, vrs, n, values), "set_real")
        self._pending.append(p.SLOT.pack(self._number(vrs, n)) + bytes(values))
        self._cached = None
        self._stepped = False

    def get_real(self, vrs, values, n):
        if self._lib is not None:
            self._enter()
            return self._shared_status(self._lib.proxy_get_real(self._proxy, vrs, n, values), "get_real")
        number = self._number(vrs, n)
        if self._stepped and self._after_step != number:
            self._after_step = number       # read with every later step's reply
        self._stepped = False
        if self._cached is not None and self._cached[0] == number and not self._pending:
            data = self._cached[1]
        else:
            data = self._request(p.SET_AND_GET, p.SLOT.pack(number), "get_real")
        self._cached = None
        if len(data) != 8 * n:        # never read past what the process sent
            raise self._lost("get_real", broken=p.ProtocolError(f"{len(data)} bytes of values where {8 * n} were due"))
        ctypes.memmove(values, data, 8 * n)

    def do_step(self, t, h):
        self.time = t
        if self._lib is not None:
            self._enter()
            self._shared_status(self._lib.proxy_do_step(self._proxy, t, h, 1), "do_step")
            self.time = t + h
            return
        data = self._request(p.SET_AND_STEP, p.STEP.pack(t, h, self._after_step), "do_step")
        self._cached = (self._after_step, data) if self._after_step >= 0 else None
        self._stepped = True
        self.time = t + h

    def instantiate(self, start, stop, *args, **kwargs):
        self._call("instantiate", start, stop, *args, **kwargs)
        self.time = None

    def enter_initialization(self):
        self._call("enter_initialization")

    def set_start_values(self, values):
        self._call("set_start_values", values)

    def exit_initialization(self, start):
        self._call("exit_initialization", start)
        self.time = start

    def save_state(self):
        return self._call("save_state")

    def restore_state(self, state):
        self._cached = None
        self._call("restore_state", state)

    def free_state(self, state):
        self._call("free_state", state)

    def close(self):
        """Terminate and free the instance, then end the process; a hang here raises the timeout's error."""
        try:
            if self._dead is None:
                self._call("close")
        finally:
            self.channel.close()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass
            self._kill()              # also what it started and left behind (its process group)
            self._call_byte.close()
            self._call_file.close()
            if self._mapping is not None:
                self._mapping.close()
            if self._block >= 0:
                os.close(self._block)
                self._block = -1

    def __getattr__(self, name):
        """Any other attribute or method of the component in the other process."""
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            kind, *value = p.loads(self._request(p.ATTRIBUTE, pickle.dumps(name), name))
        except (p.ProtocolError, ValueError) as exc:
            raise self._lost(name, broken=exc) from None
        if kind == "value":
            return value[0]

        def forward(*args, **kwargs):
            result, arrays = self._call(name, *args, **kwargs)
            for target, data in zip(args, arrays):
                if data is not None:
                    ctypes.memmove(target, data, min(len(data), ctypes.sizeof(target)))
            return result
        return forward
