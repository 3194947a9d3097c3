"""The wire between the master and an FMU's process: length-prefixed frames on two pipes.

A frame is a 4-byte little-endian length and a payload whose first byte says what it is.  The
hot path (inputs set, one step, outputs read) is one frame each way, struct-packed: the inputs
set since the last message travel with it, and the outputs read after the step come back with
its reply.  Everything else is rare and pickled.  The FMU's log messages travel as frames of
their own as they are logged, so they survive the process.
"""
import os
import pickle
import select
import struct

from ...errors import ConfigError, CosimError, FmuError, OutputError, SimulationError

HEADER = struct.Struct("<I")
STEP = struct.Struct("<ddh")      # t, h, the buffer to read after the step (-1: none)
SLOT = struct.Struct("<H")
REGISTER = struct.Struct("<HI")   # buffer number, number of variables (their names follow)

# Frame kinds, master -> FMU process
REGISTER_BUFFER, SET_AND_STEP, SET_AND_GET, CALL, ATTRIBUTE = b"B", b"S", b"G", b"C", b"A"
# FMU process -> master
REPLY, LOG_MESSAGE = b"r", b"L"
# Reply status
OK, FAILED = 0, 1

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
CALL_NAMES = list(FMI_CALLS)
#: Errors the FMU's process sends back, re-raised as the same class by the master.
ERRORS = {cls.__name__: cls for cls in (CosimError, ConfigError, FmuError, SimulationError, OutputError)}


class Closed(Exception):
    """The other end closed the pipe (the process died)."""


class TimedOut(Exception):
    """No frame within the time allowed."""


class Channel:
    """Frames over a pair of pipe file descriptors, with an optional timeout per frame read."""

    def __init__(self, read_fd, write_fd):
        self.read_fd, self.write_fd = read_fd, write_fd
        self.buffer = bytearray()

    def send(self, payload):
        data = HEADER.pack(len(payload)) + payload
        while data:
            data = data[os.write(self.write_fd, data):]

    def recv(self, timeout=None):
        """The next frame's payload; Closed at end of file, TimedOut after ``timeout`` seconds."""
        buffer = self.buffer
        while True:
            if len(buffer) >= 4:
                n = HEADER.unpack_from(buffer)[0]
                if len(buffer) >= 4 + n:
                    payload = bytes(buffer[4:4 + n])
                    del buffer[:4 + n]
                    return payload
            if timeout is not None and not select.select([self.read_fd], [], [], timeout)[0]:
                raise TimedOut()
            chunk = os.read(self.read_fd, 1 << 16)
            if not chunk:
                raise Closed()
            buffer += chunk

    def close(self):
        for fd in (self.read_fd, self.write_fd):
            try:
                os.close(fd)
            except OSError:
                pass


def pack_error(exc):
    """A failure in the FMU's process, for the master to raise again."""
    if isinstance(exc, CosimError):
        kind = next((c.__name__ for c in type(exc).__mro__ if c.__name__ in ERRORS), "CosimError")
        return pickle.dumps(("cosim", kind, str(exc), [str(p) for p in exc.problems]))
    return pickle.dumps(("other", type(exc).__name__, str(exc), []))


def unpack_error(data):
    origin, kind, message, problems = pickle.loads(data)
    if origin == "cosim":
        return ERRORS[kind](message, problems)
    return RuntimeError(f"{kind} in the FMU's process: {message}")
