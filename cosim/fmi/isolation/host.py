"""The FMU's own process: ``python -m cosim.fmi.isolation.host READ_FD WRITE_FD CALL_FD PARENT BLOCK_FD``.

It loads one component (co-simulation or model exchange, as in the master) and answers the
master's frames until the master closes the pipe.  It ignores SIGINT and SIGTERM (the master
decides when a run stops) and dies with the master (PR_SET_PDEATHSIG).  Before each call into
the FMU it writes the call's number into the shared byte CALL_FD, so that the master can name
the call a crash or a hang happened in.  With a shared block (BLOCK_FD >= 0, cosim.fmi.isolation.shared)
it serves the values of steps from there after ENTER_SHARED, in C (``host_serve``) for an FMI 2.0
co-simulation instance, through a Python callback for the others, until the master sends it back
to the pipe; the FMU's log messages go into the request's log area meanwhile (``shared.write_log``)
and reach the master with the reply of the call that logged them.
"""
import ctypes
import mmap
import os
import pickle
import signal
import sys
from collections import deque

from fmpy.fmi1 import FMICallException

from ..blackbox import FUNCTIONS    # by phase: the shared block's phases are the compiled loop's
from ..fmi2_cs import FMI2CoSimulation
from ..fmi3 import FMI3CoSimulation
from . import protocol as p
from . import shared as sh

PR_SET_PDEATHSIG = 1
BODY = 1 + p.ID.size      # a request's body starts after its kind and id


def _die_with_parent(parent):
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the closed pipe ends the process instead
        pass
    if os.getppid() != parent:        # the master died before prctl
        os._exit(0)


class Host:
    def __init__(self, channel, call_byte, parent=0, block=-1):
        self.channel, self.call_byte, self.parent, self.block = channel, call_byte, parent, block
        self.shared = None    # (library, Host struct, Mapping, its callback) once the master attached the block
        self.in_shared, self.raised = False, None
        self.component = None
        self.buffers = {}     # number -> (value references, values, n)
        self.states = {}      # number -> FMU state of the component
        self.next_state = 1

    def mark(self, method):
        self.call_byte[0] = p.CALL_NAMES.index(method)

    def log(self, text):
        if self.in_shared:                # in the request's log area: it reaches the master with the reply
            sh.write_log(self.shared[2].head, text)
            return
        self.channel.send(p.LOG_MESSAGE + text.encode("utf-8", "replace"))

    def reply(self, rid, payload=b"", status=p.OK):
        self.channel.send(p.REPLY + p.REPLY_HEAD.pack(rid, status) + payload)

    def serve(self):
        while True:
            try:
                frame = self.channel.recv()
            except p.Closed:
                return
            kind, (rid,) = frame[:1], p.ID.unpack_from(frame, 1)
            if kind == p.ENTER_SHARED:
                if self.serve_shared() < 0:
                    return
                continue
            if kind == p.REGISTER_BUFFER:
                number, n = p.REGISTER.unpack_from(frame, BODY)
                self.buffers[number] = self.component.real_buffer(p.unpack_names(frame[BODY + p.REGISTER.size:]))
                continue
            try:
                self.reply(rid, self.handle(kind, frame))
            except BaseException as exc:  # noqa: BLE001 - every failure goes back to the master
                self.reply(rid, p.pack_error(exc), p.FAILED)

    def _apply_sets(self, frame, offset):
        """Apply the inputs set since the last frame; the offset after them."""
        (count,) = p.SLOT.unpack_from(frame, offset)
        offset += p.SLOT.size
        for _ in range(count):
            (number,) = p.SLOT.unpack_from(frame, offset)
            vrs, values, n = self.buffers[number]
            offset += p.SLOT.size
            ctypes.memmove(values, frame[offset:offset + 8 * n], 8 * n)
            offset += 8 * n
            self.mark("set_real")
            self.component.set_real(vrs, values, n)
        return offset

    def _read(self, number):
        if number < 0:
            return b""
        vrs, values, n = self.buffers[number]
        self.mark("get_real")
        self.component.get_real(vrs, values, n)
        return bytes(values)

    def handle(self, kind, frame):
        if kind == p.SET_AND_STEP:
            offset = self._apply_sets(frame, BODY)
            t, h, read = p.STEP.unpack_from(frame, offset)
            self.mark("do_step")
            self.component.do_step(t, h)
            return self._read(read)
        if kind == p.SET_AND_GET:
            offset = self._apply_sets(frame, BODY)
            return self._read(p.SLOT.unpack_from(frame, offset)[0])
        if kind == p.ATTRIBUTE:       # the master's frames are trusted: pickled; the replies are JSON
            value = getattr(self.component, pickle.loads(frame[BODY:]))
            return p.dumps(["method"] if callable(value) else ["value", value])
        if kind == p.CALL:
            method, args, kwargs = pickle.loads(frame[self._apply_sets(frame, BODY):])
            return p.dumps(self.call(method, args, kwargs))
        raise ValueError(f"unknown frame {kind!r}")

    def call(self, method, args, kwargs):
        if method == "load":
            from ..factory import make_component

            self.mark("load")
            self.component = make_component(*args)
            self.component.messages = _Forwarding(self.component.messages, self.log)
            return {"can_save_state": self.component.can_save_state}
        self.mark(method if method in p.FMI_CALLS else "call")
        if method == "shared_attach":
            return self.attach(*args)
        if method == "save_state":
            number, self.next_state = self.next_state, self.next_state + 1
            self.states[number] = self.component.save_state()
            return number
        if method in ("restore_state", "free_state"):
            state = self.states[args[0]] if method == "restore_state" else self.states.pop(args[0])
            return getattr(self.component, method)(state)
        result = getattr(self.component, method)(*args, **kwargs)
        arrays = [bytes(a) if isinstance(a, ctypes.Array) else None for a in args]
        return result, arrays           # arrays the call filled in, copied back by the master


    # --- values through the shared block -----------------------------------------------------
    def attach(self, library, size, counts):
        lib = sh.load(library)
        mapping = sh.Mapping(self.block, counts, size)
        s = sh.Host(call_byte=ctypes.addressof(ctypes.c_char.from_buffer(self.call_byte)), parent=self.parent,
                    mark_set=p.CALL_NAMES.index("set_real"), mark_step=p.CALL_NAMES.index("do_step"),
                    mark_get=p.CALL_NAMES.index("get_real"))
        mapping.fill(s)
        c = self.component
        buffers = [self.buffers[k][0] for k in range(len(counts))]
        fmi3 = type(c) is FMI3CoSimulation and all(access.direct for access in buffers)
        kernel = type(c) is FMI2CoSimulation or fmi3
        vrs = (ctypes.c_void_p * max(len(counts), 1))(*[ctypes.addressof(access if not fmi3 else access.vrs)
                                                        if kernel else 0 for access in buffers])
        nvrs = (ctypes.c_size_t * max(len(counts), 1))(*[access.nvr if fmi3 else 0 for access in buffers])
        s.vrs, s.nvrs = ctypes.addressof(vrs), ctypes.addressof(nvrs)
        if kernel:      # the kernel makes its calls (as cosim.run.step_loop does in the master)
            s.instance, s.fmi3 = c.fmu.component, fmi3
            s.set_real, s.do_step, s.get_real = (ctypes.cast(getattr(c.fmu.dll, f), ctypes.c_void_p).value
                                                 for f in FUNCTIONS[c.fmi].values())
            s.errors, s.warnings = ctypes.addressof(c.error_count), ctypes.addressof(c.warning_count)
            if fmi3:    # its own flags: cosim.fmi.fmi3 reads them after the step
                s.event, s.terminate, s.early, s.last = map(ctypes.addressof, c._flags)
                s.refuse_step = c._terminate is not None
        else:           # model exchange, FMI 3.0 with partial arrays: the Python callback
            s.errors = s.warnings = ctypes.addressof(ctypes.c_int.in_dll(lib, "shared_scratch"))
        if self.shared is not None:
            s.seq = self.shared[1].seq
        self.shared = (lib, s, mapping, sh.PYTHON(self._request), (vrs, nvrs))
        return None

    def _request(self, op, _unused, t, h):
        """One request for a component the kernel cannot call (FMI 3.0, model exchange): the inputs set,
        the step, the outputs read, as the pipe's SET_AND_STEP does, with the values in the block."""
        try:
            c, mapping = self.component, self.shared[2]
            head = mapping.head
            for k in range(min(max(head.n_sets, 0), sh.MAX_SETS)):
                vrs, values, n = self.buffers[head.sets[k]]
                ctypes.memmove(values, mapping.slot_address(head.sets[k]), 8 * n)
                self.mark("set_real")
                c.set_real(vrs, values, n)
            if op == sh.OP_STEP:
                self.mark("do_step")
                c.do_step(t, h)
            if head.read >= 0:
                vrs, values, n = self.buffers[head.read]
                self.mark("get_real")
                c.get_real(vrs, values, n)
                ctypes.memmove(mapping.slot_address(head.read), values, 8 * n)
            return 0
        except BaseException as exc:  # noqa: BLE001 - sent to the master once the kernel returns
            self.raised = exc
            return 1

    def serve_shared(self):
        """Serve requests from the block until the master sends this process back to the pipe (0), or
        is gone (-1)."""
        lib, s, mapping, callback, _ = self.shared
        c = self.component
        functions = FUNCTIONS[getattr(c, "fmi", 2)]
        self.in_shared = True
        try:
            while True:
                code = lib.host_serve(ctypes.byref(s), callback)
                head = mapping.head
                if s.instance:
                    c.time = s.time
                if code <= 0:
                    return code
                error = None
                if code in (2, 3):           # the first warning of each call is in the log, as in the master
                    for phase in (sh.PUSH, sh.STEP, sh.PULL):
                        if s.warned_phase & (1 << phase):
                            c.warned(functions[phase], head.t if phase == sh.STEP or phase == sh.PUSH and
                                     head.op == sh.OP_STEP else s.time)
                if code == 3:                # an FMI 3.0 step that asked to terminate: its end as in cosim.fmi.fmi3
                    error = self._end_step(head)
                    s.refuse_step = c._terminate is not None
                if code in (2, 3) and error is None:
                    lib.host_publish(ctypes.byref(s), sh.REPLY_OK)
                    continue
                if error is not None:
                    pass
                elif s.refuse_step and s.failed_phase == sh.STEP:
                    error = c._terminate
                elif s.instance:
                    phase = s.failed_phase
                    exc = FMICallException(function=functions[phase], status=s.status)
                    c.time = head.t if phase != sh.PULL else s.time
                    error = (c.step_failed(exc, head.t, s.errors_before) if phase == sh.STEP else c.call_failed(exc))
                else:
                    error, self.raised = self.raised, None
                self.channel.send(p.SHARED_FAILED + p.REPLY_HEAD.pack(s.seq, p.FAILED) + p.pack_error(error))
                lib.host_publish(ctypes.byref(s), sh.REPLY_FAILED)
        finally:
            self.in_shared = False

    def _end_step(self, head):
        """After an FMI 3.0 step made by the kernel that asked to terminate: the component decides (a
        request inside the step fails it, one at its end ends the run at the next), then the outputs are
        read here; None, or the error of the request."""
        c, mapping = self.component, self.shared[2]
        try:
            c.stepped(head.t, head.h)
            self.shared[1].time = c.time
            if head.read >= 0:
                vrs, values, n = self.buffers[head.read]
                self.mark("get_real")
                c.get_real(vrs, values, n)
                ctypes.memmove(mapping.slot_address(head.read), values, 8 * n)
            return None
        except BaseException as exc:  # noqa: BLE001 - sent to the master
            return exc




class _Forwarding(deque):
    """The component's log, each message also sent to the master as it is logged."""

    def __init__(self, messages, send):
        super().__init__(messages, messages.maxlen)
        self.send = send

    def append(self, text):
        super().append(text)
        self.send(text)


def main(argv):
    read_fd, write_fd, call_fd, parent, block = (int(a) for a in argv)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _die_with_parent(parent)
    call_byte = mmap.mmap(call_fd, 1)
    Host(p.Channel(read_fd, write_fd), call_byte, parent, block).serve()
    sys.stdout.flush()
    os._exit(0)   # no interpreter teardown with a pythonfmu library loaded (see cosim.cli.leave_process)


if __name__ == "__main__":
    main(sys.argv[1:])
