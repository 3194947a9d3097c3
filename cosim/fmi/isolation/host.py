"""The FMU's own process: ``python -m cosim.fmi.isolation.host READ_FD WRITE_FD CALL_FD``.

It loads one component (co-simulation or model exchange, as in the master) and answers the
master's frames until the master closes the pipe.  It ignores SIGINT and SIGTERM (the master
decides when a run stops) and dies with the master (PR_SET_PDEATHSIG).  Before each call into
the FMU it writes the call's number into the shared byte CALL_FD, so that the master can name
the call a crash or a hang happened in.
"""
import ctypes
import mmap
import os
import pickle
import signal
import sys
from collections import deque

from . import protocol as p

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
    def __init__(self, channel, call_byte):
        self.channel, self.call_byte = channel, call_byte
        self.component = None
        self.buffers = {}     # number -> (value references, values, n)
        self.states = {}      # number -> FMU state of the component
        self.next_state = 1

    def mark(self, method):
        self.call_byte[0] = p.CALL_NAMES.index(method)

    def log(self, text):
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


class _Forwarding(deque):
    """The component's log, each message also sent to the master as it is logged."""

    def __init__(self, messages, send):
        super().__init__(messages, messages.maxlen)
        self.send = send

    def append(self, text):
        super().append(text)
        self.send(text)


def main(argv):
    read_fd, write_fd, call_fd, parent = (int(a) for a in argv)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _die_with_parent(parent)
    call_byte = mmap.mmap(call_fd, 1)
    Host(p.Channel(read_fd, write_fd), call_byte).serve()
    sys.stdout.flush()
    os._exit(0)   # no interpreter teardown with a pythonfmu library loaded (see cosim.cli.leave_process)


if __name__ == "__main__":
    main(sys.argv[1:])
