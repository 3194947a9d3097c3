"""The flight recorder of a run: where it is and its unwritten rows, in memory shared with a parent.

``cosim.supervisor`` maps an anonymous shared memory (``open_arena``) before it forks the process
that does the run; what the run writes there survives the death of that process, however it dies
(a segfault, abort() or _exit() in an FMU): the parent then names the component, the FMI call and
the time, and completes the CSV files from it.  Without an arena (a sweep worker, the tests,
COSIM_SUPERVISOR=off) every function here does nothing.

  * where: every FMI call made from Python (``FMI2CoSimulation._checked``) records its component,
    function and time (three stores); the compiled step loop keeps its own ``Where`` struct here.
  * log: the last LOG_LINES messages the FMUs logged (``log``), each with its component, for the
    parent's message (an FMU's last words before a crash, as an isolated one's are in its error).
  * epitaph: a line to append to a file if the process dies now (a serial sweep's failed row for
    the run in progress, ``epitaph``), its error cell the token CRASH for the parent's message.
  * rows: a CSV in progress is written through a ``Spill``: its rows go into a shared buffer and
    reach the file when the buffer is full or flushed; the parent writes what the buffer holds.
    The rows of the compiled loop's block in progress are in the shared ``rows`` region.
"""
import ctypes
import mmap
import os
import struct

NAME = 64                 # bytes of a component name (longer ones are cut)
MAX_NAMES = 256           # components named (later ones are "an FMU")
CALL = 40
MAX_CALLS = 128
MAX_PORTS = 256           # compiled loop ports mapped to components
PATH = 4096
SLOTS = 4                 # CSV files in progress at once
SLOT_BYTES = 1 << 20      # buffered rows per file before they go to the OS
ROW_BYTES = 8 << 20       # the compiled loop's block of rows (step_loop.MAX_ROW_VALUES doubles)
LOG_LINES = 16            # the last messages the FMUs logged
LOG_TEXT = 240            # bytes of one (longer ones are cut)
EPITAPH = 16384           # bytes of the epitaph line (a longer one is not kept)
CRASH = "@cosim-crash@"   # in the epitaph: the parent's message, as a CSV cell


FILL, PUSH, STEP, PULL = range(4)  # the phases of a step in the compiled loop (step_loop.c's enum)
#: ... and the FMI calls they make, per FMI version (an isolated host's phases are these: isolation.shared)
FUNCTIONS = {2: {PUSH: "fmi2SetReal", STEP: "fmi2DoStep", PULL: "fmi2GetReal"},
             3: {PUSH: "fmi3SetFloat64", STEP: "fmi3DoStep", PULL: "fmi3GetFloat64"}}


def function(fmi, phase):
    """The FMI call that ``phase`` of the compiled loop makes in an FMU of FMI version ``fmi``."""
    return FUNCTIONS.get(fmi, FUNCTIONS[2]).get(phase, "an FMI call")


class Where(ctypes.Structure):
    """Where the compiled step loop is (step_loop.c's struct Where; cosim.run.step_loop checks the layout):
    defined here, with the phases, so that the supervising parent reads it without the step loop's imports."""

    _fields_ = [("step", ctypes.c_long), ("port", ctypes.c_int), ("phase", ctypes.c_int), ("failed", ctypes.c_int),
                ("status", ctypes.c_int), ("errors_before", ctypes.c_int)]


class Slot(ctypes.Structure):
    _fields_ = [("active", ctypes.c_int), ("base", ctypes.c_long), ("used", ctypes.c_long),
                ("path", ctypes.c_char * PATH)]


class LogLine(ctypes.Structure):
    _fields_ = [("component", ctypes.c_int), ("text", ctypes.c_char * LOG_TEXT)]


class Header(ctypes.Structure):
    _fields_ = [("finished", ctypes.c_int), ("cleaned", ctypes.c_int), ("component", ctypes.c_int), ("call", ctypes.c_int),
                ("time", ctypes.c_double), ("begun", ctypes.c_int), ("n_names", ctypes.c_int), ("n_calls", ctypes.c_int),
                ("names", (ctypes.c_char * NAME) * MAX_NAMES), ("calls", (ctypes.c_char * CALL) * MAX_CALLS),
                ("loop_owned", ctypes.c_int), ("loop_first", ctypes.c_long), ("loop_recorded", ctypes.c_long),
                ("loop_width", ctypes.c_long), ("loop_dec", ctypes.c_long), ("loop_slot", ctypes.c_int),
                ("loop_start", ctypes.c_double), ("loop_step", ctypes.c_double),
                ("loop_ports", ctypes.c_int * MAX_PORTS), ("loop_fmi", ctypes.c_int * MAX_PORTS), ("loop_where", Where),
                ("lock", ctypes.c_char * PATH), ("slots", Slot * SLOTS), ("n_logged", ctypes.c_long),
                ("log", LogLine * LOG_LINES), ("epitaph_path", ctypes.c_char * PATH),
                ("epitaph", ctypes.c_char * EPITAPH)]


HEADER_BYTES = (ctypes.sizeof(Header) + 4095) // 4096 * 4096
ROWS_AT = HEADER_BYTES
SLOTS_AT = ROWS_AT + ROW_BYTES
SIZE = SLOTS_AT + SLOTS * SLOT_BYTES

_WHERE, _WHERE_AT, _NAN = struct.Struct("@iid"), Header.component.offset, float("nan")
assert (Header.call.offset - _WHERE_AT, Header.time.offset - _WHERE_AT) == (4, 8), "Header: component, call, time"

ARENA = None              # the shared mmap, or None
HEADER = None             # its Header
_CALL_IDS = {}


def open_arena():
    """Map the shared memory (in the parent, before the fork); returns the Header."""
    global ARENA, HEADER
    ARENA = mmap.mmap(-1, SIZE, flags=mmap.MAP_SHARED)
    HEADER = Header.from_buffer(ARENA)
    HEADER.component = HEADER.call = HEADER.loop_slot = -1
    HEADER.time = float("nan")
    return HEADER


def close_arena():
    """Forget the arena (a process forked from a supervised one that is not the run: a sweep worker)."""
    global ARENA, HEADER
    ARENA = HEADER = None
    _CALL_IDS.clear()


def register(name):
    """The number under which component ``name`` is recorded (-1: none, or no arena)."""
    h = HEADER
    if h is None or h.n_names >= MAX_NAMES:
        return -1
    i = h.n_names
    h.names[i].value = name.encode("utf-8", "replace")[:NAME - 1]
    h.n_names = i + 1
    return i


def at(component, fname, t):
    """An FMI call from Python: component number ``component`` calls ``fname`` at time t (one store of
    the three fields, which are adjacent in the Header: ``_WHERE``)."""
    call = _CALL_IDS.get(fname)
    if call is None:
        call = _call_number(fname)
    _WHERE.pack_into(ARENA, _WHERE_AT, component, call, _NAN if t is None else t)


def _call_number(fname):
    h = HEADER
    call = _CALL_IDS[fname] = h.n_calls if h.n_calls < MAX_CALLS else -1
    if call >= 0:
        h.calls[call].value = fname.encode()[:CALL - 1]
        h.n_calls = call + 1
    return call


def log(component, text):
    """Component number ``component`` logged ``text`` (kept among the last LOG_LINES)."""
    h = HEADER
    if h is None or component < 0:
        return
    line = h.log[h.n_logged % LOG_LINES]
    line.component = -1                      # a line being written is nobody's
    line.text = text.encode("utf-8", "replace")[:LOG_TEXT - 1]
    line.component = component
    h.n_logged += 1


def logged(component):
    """The lines component number ``component`` logged among the last LOG_LINES, oldest first."""
    h = HEADER
    n = h.n_logged
    lines = [h.log[k % LOG_LINES] for k in range(max(0, n - LOG_LINES), n)]
    return [line.text.decode("utf-8", "replace") for line in lines if line.component == component >= 0]


def epitaph(path, line):
    """If the process dies before the next call, the parent appends ``line`` to ``path`` (None: nothing)."""
    h = HEADER
    if h is None:
        return
    data = line.encode("utf-8") if path is not None else b""
    h.epitaph_path = b""
    if path is not None and len(data) < EPITAPH and len(os.fsencode(str(path))) < PATH:
        h.epitaph = data
        h.epitaph_path = os.fsencode(str(path))


def begun():
    """The command's modules are imported and it begins (cosim.cli.run_command): a death from now on is
    the run's, not the start-up's."""
    if HEADER is not None:
        HEADER.begun = 1


def finished(cleaned=False):
    """The run's process ends as it meant to (its exit code and message are its own); ``cleaned``: its
    exit handlers have run (its extracted FMUs are removed: the parent need not look for them)."""
    if HEADER is not None:
        HEADER.cleaned = int(cleaned)
        HEADER.finished = 1


def locked(folder):
    """The output folder the run holds the lock of (None: released), for the parent to clean up after."""
    if HEADER is not None:
        HEADER.lock = os.fsencode(str(folder))[:PATH - 1] if folder is not None else b""


def name_of(index, table):
    return table[index].value.decode("utf-8", "replace") if 0 <= index < len(table) else None


# --- the compiled step loop's block ---------------------------------------------------------------
def attach_loop(rows_type, width, decimation, experiment, observers, ports, versions):
    """(Header, its Where and a ``rows_type`` (or None) in the arena) for a compiled step loop,
    whose ports step the components numbered ``ports`` (-1: stepped from Python), of the FMI ``versions``;
    None where there is no arena, another loop holds it (runs in threads) or the rows do not fit."""
    h = HEADER
    if h is None or h.loop_owned or (rows_type is not None and ctypes.sizeof(rows_type) > ROW_BYTES):
        return None
    h.loop_owned, h.loop_first, h.loop_recorded = 1, -1, 0
    h.loop_width, h.loop_dec, h.loop_start, h.loop_step = width, decimation, experiment.start, experiment.step
    h.loop_slot = next((o.blackbox_slot for o in observers if getattr(o, "blackbox_slot", -1) >= 0), -1)
    for i, (number, fmi) in enumerate(zip(ports[:MAX_PORTS], versions)):
        h.loop_ports[i], h.loop_fmi[i] = number, fmi
    rows = rows_type.from_buffer(ARENA, ROWS_AT) if rows_type is not None else None
    return h, h.loop_where, rows


class _NoLoop:
    """What a compiled loop records into where no arena holds its block (the records go nowhere)."""

    loop_first = loop_recorded = 0


NO_LOOP = _NoLoop()


def loop_release(box):
    """The loop that holds the arena (``box`` is its Header) has ended."""
    if box is HEADER and box is not None:
        box.loop_owned, box.loop_first = 0, -1


# --- CSV files in progress -------------------------------------------------------------------------
class Spill:
    """A text file's writer whose unwritten part is in the arena (``file``: the open .part file;
    ``path`` its final name).  ``write`` appends to the shared buffer; ``flush`` hands it to the OS:
    the slot's ``base`` is the file's length the buffer continues, so that the parent, truncating
    to it and appending the buffer (or, the buffer empty, keeping the file as it is), writes every
    row once whatever moment the process died at."""

    def __init__(self, file, path, slot):
        self.file, self.slot = file, slot
        self.buffer = memoryview(ARENA)[SLOTS_AT + slot * SLOT_BYTES:SLOTS_AT + (slot + 1) * SLOT_BYTES]
        s = HEADER.slots[slot]
        s.path = os.fsencode(str(path))[:PATH - 1]
        s.base, s.used = 0, 0
        s.active = 1
        self.s = s

    @classmethod
    def open(cls, file, path):
        """A Spill for ``file``, or None when there is no arena or no free slot (write ``file`` then)."""
        if HEADER is None or len(os.fsencode(str(path))) >= PATH:
            return None
        for i, s in enumerate(HEADER.slots):
            if not s.active:
                return cls(file, path, i)
        return None

    def write(self, text):
        data = memoryview(text.encode("utf-8"))
        s = self.s
        while data:                               # a text longer than the room left: in parts
            if s.used == SLOT_BYTES:
                self.flush()
            used = s.used
            part = data[:SLOT_BYTES - used]
            self.buffer[used:used + len(part)] = part
            s.used = used + len(part)
            data = data[len(part):]
        return len(text)

    def flush(self):
        """The buffer to the OS (through the file's binary layer: its text layer holds nothing).  Then
        ``used`` is 0 before ``base`` is the new length: a process that dies in between leaves a slot
        with nothing in its buffer and every byte in the file, which the parent keeps as it is."""
        s = self.s
        if s.used:
            raw = self.file.buffer
            raw.write(self.buffer[:s.used])
            raw.flush()
            s.used = 0
            s.base = raw.tell()

    def close(self):
        """Flush and free the slot (the caller then commits the file)."""
        try:
            self.flush()
        finally:
            self.s.active = 0
            self.buffer.release()
