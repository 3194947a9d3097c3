"""The shared block between the master and an isolated FMU's process (cosim.fmi.isolation.shared)
as a boundary: a process on the other side that writes garbage values, wrong sequence numbers or
statuses, scribbles over the whole block, dies half-way through writing or never answers.  The
master's side (the C proxy the step loop calls) must answer each with the values copied by its own
offsets and counts only (never a byte outside the caller's array), or with the reason it failed.

The other side here is a forked child that writes the block as a hostile FMU's process could; the
end-to-end cases (an FMU scribbling over the block of its own process, one that dies in a step)
run the command line (in this process: the FMU's own is the one that misbehaves).
"""
import ctypes
import os
import random
import struct
import time

import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import main, write_system
from test_errors_runtime import CLOCK, assert_on_grid, read_csv

from cosim.fmi.isolation import shared as sh
from cosim.run import execution

COUNTS = [3, 2]                   # two slots: 3 inputs, 2 outputs
GUARD = 12345.678                 # around the caller's array: must never change


@pytest.fixture(scope="module")
def lib():
    path = execution.shared_values()
    if path is None:
        pytest.skip("no shared-values library here (no C compiler, not Linux or COSIM_SHARED_VALUES=off)")
    return sh.load(path)


class Block:
    """The master's side of one block: a mapping and a proxy, with a child as the FMU's process."""

    def __init__(self, lib, timeout=2.0):
        self.lib, self.fd = lib, sh.new_block()
        self.mapping = sh.Mapping(self.fd, COUNTS)
        self.proxy = sh.new_proxy()
        self.proxy.interruptible, self.proxy.timeout = 0, timeout
        self.mapping.fill(self.proxy)
        self.pid = None

    def other_side(self, act):
        """Fork the FMU's process: ``act(head, mapping)`` once the master's request is there, then exit."""
        self.pid = os.fork()
        if self.pid == 0:           # the child: plain Python on the mapping, then out
            try:
                head = self.mapping.head
                end = time.monotonic() + 5
                while head.request == 0 and time.monotonic() < end:
                    time.sleep(0.0002)
                act(head, self.mapping)
            finally:
                os._exit(0)
        self.proxy.pidfd = os.pidfd_open(self.pid)

    def get(self, slot=1):
        """proxy_get_real of ``slot`` into an array with guards around it -> (status, values, guards intact)."""
        n = COUNTS[slot]
        room = (ctypes.c_double * (n + 2))(GUARD, *[0.0] * n, GUARD)
        vrs = (ctypes.c_uint * n)(slot)
        status = self.lib.proxy_get_real(ctypes.byref(self.proxy), vrs, n, ctypes.addressof(room) + 8)
        return status, list(room[1:n + 1]), room[0] == GUARD and room[n + 1] == GUARD

    def close(self):
        if self.pid:
            try:
                os.kill(self.pid, 9)
                os.waitpid(self.pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass
            os.close(self.proxy.pidfd)
        self.mapping.close()
        os.close(self.fd)


def _reply(head, seq, status=sh.REPLY_OK):
    head.status = status
    head.reply = seq


def _outputs(mapping, values):
    ctypes.memmove(mapping.slot_address(1), (ctypes.c_double * len(values))(*values), 8 * len(values))


@pytest.fixture
def block(lib):
    b = Block(lib)
    yield b
    b.close()


def test_an_honest_reply_gives_the_values_bit_for_bit(block):
    odd = [float("nan"), -0.0, 5e-324, float("inf"), 1.0 / 3.0]

    def honest(head, mapping):
        assert head.op == sh.OP_GET and head.read == 1
        _outputs(mapping, odd[:2])
        _reply(head, head.request)

    block.other_side(honest)
    status, values, guards = block.get()
    assert status == 0 and guards
    assert struct.pack("<2d", *values) == struct.pack("<2d", *odd[:2])     # NaN's bits and -0.0 included


@pytest.mark.parametrize("reply, status, why", [(7, sh.REPLY_OK, sh.PROTOCOL), (2 ** 32 - 1, sh.REPLY_OK, sh.PROTOCOL),
                                                (1, 99, sh.PROTOCOL), (1, -1, sh.PROTOCOL),
                                                (1, sh.REPLY_FAILED, sh.FAILED_IN_HOST)])
def test_a_wrong_sequence_number_or_status_is_a_protocol_error(block, reply, status, why):
    block.other_side(lambda head, mapping: _reply(head, reply, status))
    got, values, guards = block.get()
    assert got == 3 and block.proxy.broken == why and guards and values == [0.0, 0.0]
    if why == sh.PROTOCOL:
        assert (block.proxy.bad_reply, block.proxy.bad_status) == (reply, status)


def test_a_writer_that_dies_mid_write_is_seen_dead(block):
    def half(head, mapping):
        _outputs(mapping, [1.0])            # one value of two, no reply: the process ends
        os._exit(0)

    block.other_side(half)
    status, values, guards = block.get()
    assert status == 3 and block.proxy.broken == sh.DIED and guards and values == [0.0, 0.0]


def test_a_process_that_never_answers_times_out(lib):
    b = Block(lib, timeout=0.2)
    try:
        b.other_side(lambda head, mapping: time.sleep(30))
        t0 = time.monotonic()
        status, _, guards = b.get()
        assert status == 3 and b.proxy.broken == sh.TIMED_OUT and guards and time.monotonic() - t0 < 5
    finally:
        b.close()


def test_the_run_timeout_ends_the_wait(lib):
    b = Block(lib, timeout=0)
    b.proxy.deadline = time.monotonic() + 0.2
    try:
        b.other_side(lambda head, mapping: time.sleep(30))
        assert b.get()[0] == 3 and b.proxy.broken == sh.RUN_TIMED_OUT
    finally:
        b.close()


def test_a_buffer_the_master_did_not_make_is_refused(block):
    values = (ctypes.c_double * 3)()
    for slot, n in ((2, 1), (1, 3), (-1 & 0xFFFFFFFF, 1)):     # beyond the table, the wrong length
        assert block.lib.proxy_set_real(ctypes.byref(block.proxy), (ctypes.c_uint * n)(slot), n, values) == 3
        assert block.proxy.broken == sh.BAD_SLOT


def test_fuzz_a_process_that_scribbles_over_the_block(lib):
    """Random bytes anywhere in the block (its head: sequence numbers, status, the request's fields;
    its values), with or without a right reply, then an exit or silence: every outcome is the values
    copied within bounds, or a protocol error, a death or a timeout, and the master's next call on a
    broken proxy fails at once."""
    rng = random.Random(24)
    size = ctypes.sizeof(sh.Head) + 8 * sum(COUNTS)
    log = sh.Head.log.offset                # half the writes in the head before the log area, half anywhere
    for example in range(40):
        b = Block(lib, timeout=0.05)
        writes = [(rng.randrange(log if rng.random() < 0.5 else size), rng.randbytes(rng.randrange(1, 24)))
                  for _ in range(rng.randrange(1, 6))]
        answer, leave = rng.random() < 0.5, rng.choice(["exit", "silence", "stay"])

        def scribble(head, mapping, writes=writes, answer=answer, leave=leave):
            seq = head.request
            for at, data in writes:
                ctypes.memmove(mapping.address + at, data, min(len(data), size - at))
            if answer:
                _reply(head, seq)
            if leave == "silence":
                time.sleep(30)
            elif leave == "stay":
                time.sleep(0.08)

        try:
            b.other_side(scribble)
            status, values, guards = b.get()
            assert guards, example
            assert status == 0 or b.proxy.broken in (sh.PROTOCOL, sh.DIED, sh.TIMED_OUT, sh.FAILED_IN_HOST), example
            if status == 0:                   # numbers read, whatever they are
                assert len(values) == 2
            elif b.proxy.broken != sh.FAILED_IN_HOST:
                assert b.lib.proxy_do_step(ctypes.byref(b.proxy), 0.0, 0.1, 1) == 3
            assert all(isinstance(m, str) for m in sh.read_log(b.proxy)) and b.proxy.log_len == 0
        finally:
            b.close()


# --- the log area: messages of the request, in order, read by the master's own bounds ---------------
def _records(*texts):
    return b"".join(sh.RECORD.pack(len(t)) + t for t in texts)


def _log_reply(head, seq, data, used=None, dropped=0):
    ctypes.memmove(ctypes.addressof(head) + sh.Head.log.offset, data, len(data))
    head.log_used = len(data) if used is None else used
    head.log_dropped = dropped
    _reply(head, seq)


def test_messages_logged_in_a_request_arrive_with_its_reply_in_order(block):
    def honest(head, mapping):
        seq = head.request
        for text in ("[OK] first", "[warning] second: é", "[status] fmi2DoStep returned warning at t = 0.5 s"):
            sh.write_log(head, text)        # the host's own writer
        _reply(head, seq)

    block.other_side(honest)
    assert block.get()[0] == 0
    assert sh.read_log(block.proxy) == ["[OK] first", "[warning] second: é",
                                        "[status] fmi2DoStep returned warning at t = 0.5 s"]
    assert sh.read_log(block.proxy) == []   # read once


@pytest.mark.parametrize("data, used, dropped, expected", [
    (_records(b"kept", b"cut") [:-1], None, 0, ["kept"]),                       # a record past what was written
    (_records(b"kept") + struct.pack("<I", 2 ** 32 - 1), None, 0, ["kept"]),    # a length past the area
    (_records(b"kept"), 2 ** 32 - 1, 0, ["kept"]),                              # log_used past the area
    (b"\xff\xfe\x00", None, 0, []),                                             # less than a length
    (_records(b"\xff\xfe not UTF-8"), None, 2 ** 32 - 1, None),                  # dropped: a huge count
])
def test_a_log_area_that_lies_is_read_within_bounds(block, data, used, dropped, expected):
    """Lengths past what was written or past the area, a huge log_used or dropped count, bytes that are
    not UTF-8: the values arrive, the messages are whole records of what was written, or dropped (counted)."""
    block.other_side(lambda head, mapping: _log_reply(head, head.request, data, used, dropped))
    status, values, guards = block.get()
    assert status == 0 and guards
    texts = sh.read_log(block.proxy)
    if expected is None:                   # the count is clamped to the area's size, the text replaced
        assert texts[0].startswith(f"[status] {sh.LOG_BYTES} earlier log messages")
        assert texts[1] == "\ufffd\ufffd not UTF-8"
    else:
        assert [t for t in texts if not t.startswith("[status]")] == expected


def test_the_masters_copy_keeps_the_newest_messages(lib):
    """More log than the master's copy holds before Python reads it (many steps of the compiled loop):
    the oldest messages go, counted; the newest stay, in order."""
    b = Block(lib)
    big = [bytes([65 + k]) * (sh.LOG_BYTES - 8) for k in range(6)]      # one full area per request

    def host(head, mapping):
        for k, text in enumerate(big):
            while head.request != k + 1:
                pass
            _log_reply(head, k + 1, _records(text))

    try:
        b.other_side(host)
        for k in range(len(big)):
            assert b.get()[0] == 0
        texts = sh.read_log(b.proxy)
        kept = sh.LOG_KEEP // sh.LOG_BYTES
        assert texts[0].startswith(f"[status] {len(big) - kept} earlier log messages")
        assert texts[1:] == [t.decode() for t in big[-kept:]]
    finally:
        b.close()



# --- a step asked at once (Jacobi: every FMU steps before any output is read) -----------------------
def _step_at_once(block, t=0.25, h=0.05):
    """proxy_do_step with at_once, the outputs (slot 1) read with the step: returns before the reply."""
    block.proxy.at_once, block.proxy.after_step = 1, 1
    return block.lib.proxy_do_step(ctypes.byref(block.proxy), t, h, 1)


def test_a_step_asked_at_once_returns_before_its_reply_and_the_read_waits_for_it(block):
    """The host replies only once the master, back from proxy_do_step, says so (a proxy_do_step that waited
    would time out instead); the read then waits for the reply and gets the step's outputs bit for bit."""
    go_r, go_w = os.pipe()
    odd = [5e-324, -0.0]

    def host(head, mapping):
        assert (head.op, head.read, head.t, head.h) == (sh.OP_STEP, 1, 0.25, 0.05)
        os.read(go_r, 1)
        _outputs(mapping, odd)
        _reply(head, head.request)

    block.proxy.timeout = 1.0
    block.other_side(host)
    assert _step_at_once(block) == 0 and block.proxy.in_flight == 1
    os.write(go_w, b"x")
    status, values, guards = block.get()
    assert status == 0 and guards and block.proxy.in_flight == 0
    assert struct.pack("<2d", *values) == struct.pack("<2d", *odd)
    os.close(go_r), os.close(go_w)


def test_inputs_set_while_a_step_is_in_flight_wait_for_its_reply(block):
    """The host reads a step's inputs from the block while it works: a set_real after a step asked at
    once waits for the reply before it writes (the step saw the values it was asked with)."""
    def host(head, mapping):
        time.sleep(0.2)               # the master's set_real comes meanwhile
        seen = (ctypes.c_double * 3).from_address(mapping.slot_address(0))
        _outputs(mapping, list(seen)[:2])
        _reply(head, head.request)

    first = (ctypes.c_double * 3)(1.0, 2.0, 3.0)
    assert block.lib.proxy_set_real(ctypes.byref(block.proxy), (ctypes.c_uint * 3)(0), 3, first) == 0
    block.other_side(host)
    assert _step_at_once(block) == 0
    later = (ctypes.c_double * 3)(7.0, 8.0, 9.0)
    assert block.lib.proxy_set_real(ctypes.byref(block.proxy), (ctypes.c_uint * 3)(0), 3, later) == 0
    assert block.proxy.in_flight == 0 and block.proxy.broken == sh.LIVE
    assert list((ctypes.c_double * 2).from_address(block.mapping.slot_address(1))) == [1.0, 2.0]


@pytest.mark.parametrize("act, why", [(lambda head, mapping: os._exit(0), sh.DIED),
                                      (lambda head, mapping: _reply(head, head.request, sh.REPLY_FAILED),
                                       sh.FAILED_IN_HOST),
                                      (lambda head, mapping: _reply(head, 99), sh.PROTOCOL)])
def test_a_step_asked_at_once_fails_where_its_reply_is_waited_for(block, act, why):
    """A host that dies, fails or breaks the protocol in a step asked at once: the read that waits fails,
    named as the step (failed_op, and the step's time for the message)."""
    block.other_side(act)
    assert _step_at_once(block, 0.5, 0.1) == 0
    status, values, guards = block.get()
    assert status == 3 and block.proxy.broken == why and guards and values == [0.0, 0.0]
    assert (block.proxy.failed_op, block.proxy.failed_t) == (sh.OP_STEP, 0.5)
    assert block.lib.proxy_finish(ctypes.byref(block.proxy)) == 0     # nothing in flight: nothing waited for

# --- end to end: the command line ----------------------------------------------------------------
SCRIBBLE = 11


@pytest.fixture(scope="module")
def crash_py():
    return cosimerr_builder.build("cosimerr_crash_py")


def test_an_fmu_that_scribbles_over_its_shared_block(crash_py, tmp_path, capsys, lib):
    """A pythonfmu FMU that finds the block in its process's memory and fills it with 0xff in
    fmi2DoStep: exit 4, the component, the call and the time named, the process killed, every
    completed step written."""
    path = write_system(tmp_path, {"f": {"fmu": str(crash_py), "parameters": {"mode": SCRIBBLE, "at": 0.5},
                                         "isolated": True}}, experiment=CLOCK, outputs={"variables": ["f.y"]})
    code, out, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == 4, err
    assert ("simulation error: component 'f': its process broke the protocol in fmi2DoStep at t = 0.5 s (a reply "
            "in shared memory numbered 4294967295 with status -1 where the reply to") in err
    header, rows = read_csv(tmp_path / "out" / "base.csv")
    assert_on_grid(rows, 0.0, 0.1)
    assert rows[-1][0] == pytest.approx(0.5)
