"""The values of an isolated component in memory shared with its process (``shared.c``, Linux).

One block per component, a memfd that the master makes before it starts the FMU's process (which
inherits it): the master lays the block out once from the buffers the connections use (a slot
each, at offsets only the master's own table holds) and sends the layout over the pipe; from then
on a step is the inputs written into the block, a futex wake, and the outputs copied out when the
host's reply (its sequence number and status) is there, with the FMU's log messages of that call
(the request's log area: ``write_log`` in the host, ``read_log`` of the master's copy).  The pipe
keeps everything else.  The master reads numbers and checked log records from the block and nothing
else: no offsets, counts, pointers or objects.

The library is built by the run floor (``cosim.run.execution`` through the kernel cache) and its
path handed down; ``load`` checks its layout against the declarations here.
"""
import ctypes
import mmap
import os
import struct
from pathlib import Path

from ...errors import SimulationError
from . import protocol

SOURCE = Path(__file__).with_name("shared.c")
MAX_SETS = 64
LOG_BYTES = 65536                 # the log area of one request in the block (shared.c)
LOG_KEEP = 4 * LOG_BYTES          # the master's copy of the messages the step loop has not handed to Python
RECORD = struct.Struct("<I")      # a log record's length, then its UTF-8 text
OP_STEP, OP_GET, OP_PIPE = 1, 2, 3
REPLY_OK, REPLY_FAILED = 0, 1
PUSH, STEP, PULL = 1, 2, 3
LIVE, DIED, TIMED_OUT, RUN_TIMED_OUT, PROTOCOL, FAILED_IN_HOST, INTERRUPTED, BAD_SLOT = range(8)
INTERRUPTED_STATUS = 6
PHASE_CALLS = {PUSH: "set_real", STEP: "do_step", PULL: "get_real"}

PYTHON = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_double)
_long_p, _void_p = ctypes.POINTER(ctypes.c_long), ctypes.c_void_p


class Head(ctypes.Structure):
    _fields_ = [("request", ctypes.c_uint32), ("reply", ctypes.c_uint32), ("master_sleeps", ctypes.c_uint32),
                ("host_sleeps", ctypes.c_uint32), ("op", ctypes.c_int32),
                ("read", ctypes.c_int32), ("t", ctypes.c_double), ("h", ctypes.c_double), ("status", ctypes.c_int32),
                ("n_sets", ctypes.c_int32), ("sets", ctypes.c_int32 * MAX_SETS), ("log_used", ctypes.c_uint32),
                ("log_dropped", ctypes.c_uint32), ("log", ctypes.c_char * LOG_BYTES)]


class Proxy(ctypes.Structure):
    _fields_ = [("head", _void_p), ("values", _void_p), ("n_values", ctypes.c_long), ("offsets", _long_p),
                ("counts", _long_p), ("n_slots", ctypes.c_int), ("pidfd", ctypes.c_int), ("timeout", ctypes.c_double),
                ("deadline", ctypes.c_double), ("interruptible", ctypes.c_int), ("seq", ctypes.c_uint32),
                ("after_step", ctypes.c_int), ("cached", ctypes.c_int), ("stepped", ctypes.c_int),
                ("n_pending", ctypes.c_int), ("pending", ctypes.c_int32 * MAX_SETS), ("broken", ctypes.c_int),
                ("flight_op", ctypes.c_int), ("target", _void_p), ("target_slot", ctypes.c_long),
                ("bad_reply", ctypes.c_uint32), ("bad_status", ctypes.c_int32), ("log", _void_p),
                ("log_room", ctypes.c_long), ("log_len", ctypes.c_long), ("log_dropped", ctypes.c_long),
                ("at_once", ctypes.c_int), ("in_flight", ctypes.c_int), ("flight_t", ctypes.c_double),
                ("failed_op", ctypes.c_int), ("failed_t", ctypes.c_double)]


class Host(ctypes.Structure):
    _fields_ = [("head", _void_p), ("values", _void_p), ("n_values", ctypes.c_long), ("offsets", _long_p),
                ("counts", _long_p), ("vrs", _void_p), ("n_slots", ctypes.c_int), ("instance", _void_p),
                ("set_real", _void_p), ("do_step", _void_p), ("get_real", _void_p), ("call_byte", _void_p),
                ("mark_set", ctypes.c_int), ("mark_step", ctypes.c_int), ("mark_get", ctypes.c_int),
                ("errors", _void_p), ("warnings", _void_p), ("seq", ctypes.c_uint32), ("parent", ctypes.c_int),
                ("time", ctypes.c_double), ("failed_phase", ctypes.c_int), ("status", ctypes.c_int),
                ("warned_phase", ctypes.c_int), ("errors_before", ctypes.c_int), ("fmi3", ctypes.c_int),
                ("nvrs", _void_p), ("event", _void_p), ("terminate", _void_p), ("early", _void_p), ("last", _void_p),
                ("refuse_step", ctypes.c_int)]


_LOADED = {}


def load(path):
    """The library at ``path`` with its functions declared, or None where its layout differs."""
    if path in _LOADED:
        return _LOADED[path]
    lib = ctypes.CDLL(str(path))
    lib.shared_layout.restype, lib.shared_layout.argtypes = ctypes.c_long, [ctypes.c_int]
    ours = [ctypes.sizeof(Head), ctypes.sizeof(Proxy), ctypes.sizeof(Host), Proxy.failed_t.offset,
            Host.refuse_step.offset, Head.log.offset, LOG_BYTES]
    if [lib.shared_layout(i) for i in range(len(ours))] != ours:
        lib = None
    else:
        proxy, host = ctypes.POINTER(Proxy), ctypes.POINTER(Host)
        for name, args in (("proxy_set_real", [proxy, _void_p, ctypes.c_size_t, _void_p]),
                           ("proxy_get_real", [proxy, _void_p, ctypes.c_size_t, _void_p]),
                           ("proxy_do_step", [proxy, ctypes.c_double, ctypes.c_double, ctypes.c_int]),
                           ("proxy_finish", [proxy]), ("proxy_to_pipe", [proxy]), ("host_serve", [host, PYTHON])):
            getattr(lib, name).restype, getattr(lib, name).argtypes = ctypes.c_int, args
        lib.host_publish.restype, lib.host_publish.argtypes = None, [host, ctypes.c_int]
    _LOADED[path] = lib
    return lib


def new_proxy():
    """The master's Proxy of one block, with its own copy of the log (kept alive by the proxy)."""
    proxy = Proxy(pidfd=-1, after_step=-1, cached=-1, interruptible=1)
    proxy._log_copy = ctypes.create_string_buffer(LOG_KEEP)
    proxy.log, proxy.log_room = ctypes.addressof(proxy._log_copy), LOG_KEEP
    return proxy


def read_log(proxy):
    """The messages the proxy copied out of the block since the last read, in order (the copy is
    emptied): records its C side checked, decoded as the pipe's are; a first line counts those dropped."""
    data = ctypes.string_at(proxy.log, proxy.log_len) if proxy.log and proxy.log_len > 0 else b""
    dropped, proxy.log_len, proxy.log_dropped = proxy.log_dropped, 0, 0
    texts, at = [], 0
    if dropped:
        texts.append(f"[status] {dropped} earlier log messages of the FMU were dropped (more than "
                     f"{LOG_BYTES // 1024} KiB in one call, or more than {LOG_KEEP // 1024} KiB unread)")
    while at + RECORD.size <= len(data):
        (n,) = RECORD.unpack_from(data, at)
        if n:                             # the host writes no empty record (each message has its status)
            texts.append(data[at + RECORD.size:at + RECORD.size + n].decode("utf-8", "replace"))
        at += RECORD.size + n
    return texts


def write_log(head, text):
    """The host's side: one message (str) appended to the log area of the request in progress; the
    oldest messages of the request go when it is full (counted), a message longer than the area is cut."""
    data = text.encode("utf-8", "replace")[:LOG_BYTES - RECORD.size]
    base, used = ctypes.addressof(head) + Head.log.offset, head.log_used
    while used + RECORD.size + len(data) > LOG_BYTES:
        first = RECORD.size + RECORD.unpack_from(ctypes.string_at(base, RECORD.size))[0]
        ctypes.memmove(base, base + first, used - first)
        used -= first
        head.log_dropped += 1
    ctypes.memmove(base + used, RECORD.pack(len(data)) + data, RECORD.size + len(data))
    head.log_used = used + RECORD.size + len(data)


def new_block():
    """The file descriptor of an empty block for one component (inherited by its process)."""
    return os.memfd_create("cosim-values", 0)


class Mapping:
    """The block mapped in this process with ``counts`` values per slot (laid out in order)."""

    def __init__(self, fd, counts, size=None):
        offsets, total = [], 0
        for n in counts:
            offsets.append(total)
            total += n
        data = ctypes.sizeof(Head)
        self.size = size or (data + 8 * max(total, 1) + mmap.PAGESIZE - 1) // mmap.PAGESIZE * mmap.PAGESIZE
        if size is None:
            os.ftruncate(fd, self.size)
        if self.size < data + 8 * total:
            raise ValueError(f"a block of {self.size} bytes for {total} values")
        self.map = mmap.mmap(fd, self.size)
        self._anchor = ctypes.c_char.from_buffer(self.map)
        self.address = ctypes.addressof(self._anchor)
        self.head = Head.from_address(self.address)
        self.values = self.address + data
        self.n_values = total
        self.offsets = (ctypes.c_long * max(len(counts), 1))(*offsets)
        self.counts = (ctypes.c_long * max(len(counts), 1))(*counts)
        self.n_slots = len(counts)

    def slot_address(self, slot):
        return self.values + 8 * self.offsets[slot]

    def fill(self, struct):
        """The block's fields of a Proxy or Host."""
        struct.head, struct.values, struct.n_values = self.address, self.values, self.n_values
        struct.offsets, struct.counts, struct.n_slots = self.offsets, self.counts, self.n_slots

    def close(self):
        del self.head, self._anchor
        self.map.close()


class SharedValues:
    """ProcessComponent's side of the block (mixed into it: its pipe, process and messages)."""

    @property
    def messages(self):
        """The FMU's log: what came on the pipe and, in order after it, what the proxy copied out of the
        block with each reply (so a message is here once the step that logged it has returned)."""
        if self._proxy is not None and (self._proxy.log_len or self._proxy.log_dropped):
            self._messages.extend(read_log(self._proxy))
        return self._messages

    def _enter(self):
        """The host serves values from the shared block (laid out anew when buffers were added)."""
        if self._in_shared:
            return
        if self._mapping is None or self._mapping.n_slots != len(self._slots):
            mapping = Mapping(self._block, self._slots)
            self._call("shared_attach", self._library, mapping.size, list(self._slots))
            if self._mapping is not None:
                self._mapping.close()
            self._mapping = mapping
            mapping.fill(self._proxy)
            self._proxy.pidfd = self.channel.pidfd if self.channel.pidfd is not None else -1
            self._proxy.timeout = self.timeout or 0.0
            self._proxy.deadline = self.deadline or 0.0
        self._send(protocol.ENTER_SHARED, b"", "do_step")
        self._in_shared = True

    def compiled_functions(self, at_once=False):
        """(instance, fmi2SetReal, fmi2DoStep, fmi2GetReal) addresses for the compiled step loop, or None.
        ``at_once`` (Jacobi: every FMU steps before any output is read): a step returns once asked, its
        reply is waited for when its outputs are read (shared.c, proxy_do_step)."""
        if self._lib is None or self._dead is not None:
            return None
        self._enter()
        self._proxy.interruptible = 0     # the run's watchdog answers signals while the kernel waits
        self._proxy.at_once = int(at_once)
        address = ctypes.cast
        return (ctypes.addressof(self._proxy), *(address(getattr(self._lib, f), ctypes.c_void_p).value
                                                 for f in ("proxy_set_real", "proxy_do_step", "proxy_get_real")))

    def _shared_status(self, status, method):
        """Nothing for status 0; else raise the error of the call (a signal lets Python's handlers run
        and the call is waited for again)."""
        while status == INTERRUPTED_STATUS:
            try:
                status = self._lib.proxy_finish(self._proxy)
            except BaseException:     # Interrupted by a second signal: the call is abandoned
                self._kill()
                self._dead = SimulationError(f"component '{self.name}': its process was stopped by the interruption")
                raise
        if status:
            raise self._shared_error(method)

    def _shared_error(self, method):
        """The error for a call through the block that failed (the proxy's ``broken`` says why)."""
        proxy = self._proxy
        why = proxy.broken
        if proxy.failed_op == OP_STEP:    # a step asked at once fails where its reply is waited for
            method, self.time = "do_step", proxy.failed_t
        if why == FAILED_IN_HOST:  # the FMU's error, sent on the pipe
            proxy.broken = LIVE
            try:
                while True:
                    frame = self.channel.recv(self.timeout or 10.0)
                    if frame[:1] != protocol.LOG_MESSAGE:
                        break
                    self.messages.append(frame[1:].decode("utf-8", "replace"))
                return protocol.unpack_error(protocol.parse_reply(frame, proxy.seq, protocol.SHARED_FAILED)[1])
            except (protocol.Closed, protocol.TimedOut):
                return self._lost(method, drain=True)
            except protocol.ProtocolError as exc:
                return self._lost(method, broken=exc)
        if why in (TIMED_OUT, RUN_TIMED_OUT):
            return self._lost(method, timed_out=(self.timeout if why == TIMED_OUT else 0,
                                                 "step_timeout" if why == TIMED_OUT else "run_timeout"))
        if why == PROTOCOL:
            return self._lost(method, broken=protocol.ProtocolError(
                f"a reply in shared memory numbered {proxy.bad_reply} with status {proxy.bad_status} "
                f"where the reply to {proxy.seq} was due"))
        if why == BAD_SLOT:
            return RuntimeError(f"component '{self.name}': {method} of a buffer it did not make")
        return self._lost(method, drain=True)

    def step_failed(self, exc, t, errors):
        """The error of a step the compiled loop made through the block (as FMI2CoSimulation.step_failed)."""
        return self._shared_error("do_step")

    def call_failed(self, exc, error=SimulationError):
        return self._shared_error("get_real" if getattr(exc, "function", "") == "fmi2GetReal" else "set_real")
