"""The wire between the master and an FMU's process: length-prefixed, typed frames with request ids.

A frame is a 4-byte little-endian length and a payload whose first byte says what it is.  Every
request of the master carries a 4-byte id, which its reply repeats: a reply that is not the one
awaited, a frame of unknown kind, too short or too long is a ``ProtocolError`` (the master kills
the process), never a shifted reply.  The hot path (inputs set, one step, outputs read) is one
frame each way, struct-packed: the inputs set since the last message travel with it, and the
outputs read after the step come back with its reply.  Nothing the FMU's process sends is
unpickled: its replies are raw values or JSON (``dumps``/``loads``: bytes as hex), its errors JSON;
only the master's requests to it are pickled.  The FMU's log messages travel as frames of their
own as they are logged, so they survive the process.
"""
import json
import os
import select
import struct
import time

from ...errors import ConfigError, CosimError, FmuError, OutputError, SimulationError, Terminated

HEADER = struct.Struct("<I")
ID = struct.Struct("<I")          # a request's id, repeated by its reply
REPLY_HEAD = struct.Struct("<IB")  # id, status
STEP = struct.Struct("<ddh")      # t, h, the buffer to read after the step (-1: none)
SLOT = struct.Struct("<H")
REGISTER = struct.Struct("<HI")   # buffer number, number of variables (their names follow)
MAX_FRAME = 64 << 20              # [bytes] a longer frame is a protocol error (values of 8 M doubles)
MAX_WAIT = 1e6                    # [s] one select() at most (longer timeouts wait in turns: no OverflowError)

# Frame kinds, master -> FMU process
REGISTER_BUFFER, SET_AND_STEP, SET_AND_GET, CALL, ATTRIBUTE = b"B", b"S", b"G", b"C", b"A"
ENTER_SHARED = b"H"               # serve values from the shared block (cosim.fmi.isolation.shared) until told
# FMU process -> master
REPLY, LOG_MESSAGE = b"r", b"L"
SHARED_FAILED = b"f"              # the error of a request made through the shared block (its sequence number)
# Reply status
OK, FAILED = 0, 1


class ProtocolError(Exception):
    """The FMU's process sent a frame that breaks the protocol (what it is, for the message)."""


def pack_names(names):
    """Variable names on the wire (NUL-separated UTF-8: FMI names hold no NUL)."""
    return "\0".join(names).encode("utf-8")


def unpack_names(data):
    return data.decode("utf-8").split("\0") if data else []


#: What a Component method calls in the FMU, for messages about a process that died in it.
FMI_CALLS = {
    "instantiate": "fmi2Instantiate", "enter_initialization": "fmi2EnterInitializationMode",
    "exit_initialization": "fmi2ExitInitializationMode", "set_start_values": "fmi2Set* (start values)",
    "set_real": "fmi2SetReal", "get_real": "fmi2GetReal", "do_step": "fmi2DoStep",
    "save_state": "fmi2GetFMUstate", "restore_state": "fmi2SetFMUstate", "free_state": "fmi2FreeFMUstate",
    "close": "fmi2Terminate", "free": "fmi2FreeInstance", "load": "loading the FMU's library",
    "call": "an FMI call",
}
#: The same calls of an FMI 3.0 FMU.
FMI3_CALLS = {**FMI_CALLS,
              "instantiate": "fmi3InstantiateCoSimulation", "enter_initialization": "fmi3EnterInitializationMode",
              "exit_initialization": "fmi3ExitInitializationMode", "set_start_values": "fmi3Set* (start values)",
              "set_real": "fmi3SetFloat64", "get_real": "fmi3GetFloat64", "do_step": "fmi3DoStep",
              "save_state": "fmi3GetFMUState", "restore_state": "fmi3SetFMUState", "free_state": "fmi3FreeFMUState",
              "close": "fmi3Terminate", "free": "fmi3FreeInstance"}
CALL_NAMES = list(FMI_CALLS)
#: Errors the FMU's process sends back, re-raised as the same class by the master.
ERRORS = {cls.__name__: cls for cls in (CosimError, ConfigError, FmuError, SimulationError, OutputError, Terminated)}


class Closed(Exception):
    """The other end closed the pipe, or its process ended (the process died)."""


class TimedOut(Exception):
    """No frame within the time allowed."""


class Channel:
    """Frames over a pair of pipe file descriptors, with an optional timeout per frame read; with
    ``pidfd`` (os.pidfd_open of the other process) its end is seen even while another process (a
    child it forked) holds the pipe open."""

    def __init__(self, read_fd, write_fd, pidfd=None):
        self.read_fd, self.write_fd, self.pidfd = read_fd, write_fd, pidfd
        self.buffer = bytearray()

    def send(self, payload):
        data = HEADER.pack(len(payload)) + payload
        while data:
            data = data[os.write(self.write_fd, data):]

    def recv(self, timeout=None):
        """The next frame's payload; Closed at end of file or when the process has ended with no
        whole frame left, TimedOut after ``timeout`` seconds, ProtocolError for a frame too long."""
        buffer = self.buffer
        end = time.monotonic() + timeout if timeout is not None else None
        watch = [self.read_fd] + ([self.pidfd] if self.pidfd is not None else [])
        while True:
            if len(buffer) >= 4:
                n = HEADER.unpack_from(buffer)[0]
                if n > MAX_FRAME:
                    raise ProtocolError(f"a frame of {n} bytes, more than {MAX_FRAME}")
                if len(buffer) >= 4 + n:
                    payload = bytes(buffer[4:4 + n])
                    del buffer[:4 + n]
                    return payload
            wait = MAX_WAIT if end is None else min(max(end - time.monotonic(), 0.0), MAX_WAIT)
            ready = select.select(watch, [], [], wait)[0]
            if not ready:
                if end is not None and time.monotonic() >= end:
                    raise TimedOut()
                continue
            if self.read_fd in ready:
                chunk = os.read(self.read_fd, 1 << 16)
                if not chunk:
                    raise Closed()
                buffer += chunk
            elif self.pidfd in ready:       # the process ended; what it wrote before is read first
                raise Closed()

    def close(self):
        for fd in (self.read_fd, self.write_fd, self.pidfd):
            try:
                if fd is not None:
                    os.close(fd)
            except OSError:
                pass


def _bytes_to_json(value):
    if isinstance(value, (bytes, bytearray)):
        return {"__bytes__": bytes(value).hex()}
    raise TypeError(f"{type(value).__name__} cannot cross the process boundary")


def _json_to_bytes(obj):
    return bytes.fromhex(obj["__bytes__"]) if set(obj) == {"__bytes__"} else obj


def dumps(value):
    """A value the FMU's process sends (None, numbers, strings, bytes, lists, dicts) as JSON."""
    return json.dumps(value, default=_bytes_to_json).encode("utf-8")


def loads(data):
    """The value of ``dumps``; ProtocolError for anything else."""
    try:
        return json.loads(data.decode("utf-8"), object_hook=_json_to_bytes)
    except (ValueError, RecursionError, TypeError, AttributeError) as exc:
        raise ProtocolError(f"a reply that is not JSON ({type(exc).__name__})") from None


def pack_error(exc):
    """A failure in the FMU's process, for the master to raise again."""
    if isinstance(exc, CosimError):
        kind = next((c.__name__ for c in type(exc).__mro__ if c.__name__ in ERRORS), "CosimError")
        return dumps(["cosim", kind, str(exc), [str(p) for p in exc.problems]])
    return dumps(["other", type(exc).__name__, str(exc), []])


def unpack_error(data):
    """The error the FMU's process sent; ProtocolError if it is not one."""
    value = loads(data)
    if not (isinstance(value, list) and len(value) == 4 and all(isinstance(v, str) for v in value[:3])
            and isinstance(value[3], list)):
        raise ProtocolError("an error reply of the wrong shape")
    origin, kind, message, problems = value
    if origin == "cosim" and kind in ERRORS:
        return ERRORS[kind](message, [str(p) for p in problems])
    return RuntimeError(f"{kind} in the FMU's process: {message}")


def parse_reply(frame, expected, kind=REPLY):
    """(status, payload) of a reply (of ``kind``) to request ``expected``; ProtocolError for any other frame."""
    if frame[:1] != kind or len(frame) < 1 + REPLY_HEAD.size:
        raise ProtocolError(f"a frame of kind {frame[:1]!r} and {len(frame)} bytes where a reply was due")
    rid, status = REPLY_HEAD.unpack_from(frame, 1)
    if rid != expected or status not in (OK, FAILED):
        raise ProtocolError(f"a reply to request {rid} with status {status} where the reply to {expected} was due")
    return status, frame[1 + REPLY_HEAD.size:]
