"""Observers of a run: they see the columns once, then every recorded sample, then the end.

``CsvRecorder`` streams rows to ``<name>.csv.part`` and renames it to ``<name>.csv`` when the
run ends, successfully or not: memory stays flat, a crash never leaves a truncated file under
the final name, and what was computed before a handled failure is kept.  Rows reach the file
at least every ``FLUSH_INTERVAL`` seconds of wall time, so a crash of the process loses at most
that much (none under cosim.supervisor: the rows not yet written are in memory it shares,
cosim.fmi.blackbox); a write that fails (a full disk, a file size limit) ends the run with an output
error, and the file keeps its whole rows only; a file without even its whole header line (a disk
full from the start) is removed, not left empty under the final name for an analysis to read.
Asked to (``keep``), it also keeps the values it writes (``SeriesRecorder``): ``series()`` is then what
``read_csv`` would read back from the file, without writing, reading and parsing the text again.

A row is written as csv.writer writes it: a float by its repr (full precision, round-trip exact), any
other value by str; the compiled step loop's blocks of floats are joined into one text at once
(``csv_lines``, the same bytes, tests/test_recorder.py).
"""
import csv
import io
import time
from pathlib import Path

from ..errors import OutputError
from ..fmi import blackbox
from .output import AtomicFile
from .progress import ProgressLine

FLUSH_INTERVAL = 0.1   # [s] of wall time
NUMBERS = (float, int)  # the values whose repr is the text csv.writer writes (bool, a subclass of int, is not one)


def csv_lines(rows):
    """The CSV text of ``rows`` of numbers (``NUMBERS``), as csv.writer with lineterminator "\\n" writes
    them: it writes a float as its repr and an int as its str (= repr), and neither ever needs quotes."""
    return "\n".join([",".join(map(repr, row)) for row in rows]) + "\n"


def read_csv(path):
    """A results CSV as {column: float array} (every value exactly as written; numpy imported here only)."""
    import numpy as np

    with open(path, newline="", encoding="utf-8") as fh:
        header = next(csv.reader(fh), [])
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2) if header else np.empty((0, 0))
    if data.size == 0:
        data = np.empty((0, len(header)))
    return {name: data[:, i] for i, name in enumerate(header)}


class Observer:
    """Called in this order: ``paced`` (a paced run only), ``start``, ``sample``/``samples`` for every
    recorded row, ``end``; ``flush`` may come from another thread at any time."""

    def paced(self, pacer):
        """The run is paced by ``pacer`` (cosim.run.pacing.Pacer): before ``start``, when real time is on."""

    def start(self, columns, n_samples):
        pass

    def sample(self, k, row):
        pass

    def samples(self, first, rows):
        """Consecutive samples first, first + 1, ... at once (the compiled step loop records blocks)."""
        for k, row in enumerate(rows, first):
            self.sample(k, row)

    def end(self, status):
        pass

    def flush(self):
        """Write out what is buffered (called from the watchdog's thread while a step is slow)."""


class CsvRecorder(Observer):
    """Writes the run's CSV; with ``keep``, also keeps its values for ``series()`` (an analysis that reads the
    file in this process: memory grows by 8 bytes per value then, and stays flat without)."""

    def __init__(self, path, lateness=False, keep=False):
        self.path = Path(path)
        self.lateness, self._pacer = lateness, None   # a paced run's CSV may end with its lateness [s]
        self.kept = SeriesRecorder() if keep else None
        self._file = None
        self.rows = 0
        self.committed = False     # the file is under its final name
        self.failure = None        # the OutputError of a failed write

    def start(self, columns, n_samples):
        self._file = AtomicFile(self.path, "w", newline="", encoding="utf-8")
        self._spill = blackbox.Spill.open(self._file.file, self.path)   # under a supervisor: rows in shared memory
        self._out = self._spill or self._file.file
        self._writer = csv.writer(self._out, lineterminator="\n")
        self._next_flush = time.perf_counter() + FLUSH_INTERVAL
        columns = list(columns) + (["lateness"] if self._pacer else [])
        if self.kept is not None:
            self.kept.start(columns, n_samples)
        self._guard(self._writer.writerow, ["time"] + columns)

    def paced(self, pacer):
        self._pacer = pacer if self.lateness else None

    def sample(self, k, row):
        if self._pacer:
            row = row + [self._pacer.lateness_of_sample(k)]
        if self.kept is not None:
            self.kept.sample(k, row)
        self._guard(self._writer.writerow, row)
        self.rows += 1
        if time.perf_counter() > self._next_flush:
            self._guard(self._out.flush)
            self._next_flush = time.perf_counter() + FLUSH_INTERVAL

    def samples(self, first, rows):
        """A block of rows (the compiled step loop's) at once, as csv.writer writes them, as one text (into
        the file's buffer, or the shared one: blackbox.Spill): rows of numbers by ``csv_lines`` (checked on
        the first row; the compiled loop's are floats), any others by csv.writer."""
        if not rows:
            return
        if self._pacer:
            rows = [row + [self._pacer.lateness_of_sample(k)] for k, row in enumerate(rows, first)]
        if self.kept is not None:
            self.kept.samples(first, rows)
        if all(type(v) in NUMBERS for v in rows[0]):
            text = csv_lines(rows)
        else:
            block = io.StringIO(newline="")
            csv.writer(block, lineterminator="\n").writerows(rows)
            text = block.getvalue()
        self._guard(self._out.write, text)
        self.rows += len(rows)
        if time.perf_counter() > self._next_flush:
            self._guard(self._out.flush)
            self._next_flush = time.perf_counter() + FLUSH_INTERVAL

    def _guard(self, write, *args):
        try:
            write(*args)
        except OSError as exc:
            self._strerror = exc.strerror
            self.kept = None          # the file keeps fewer rows than were computed: it is what an analysis reads
            self.failure = OutputError(f"writing {self._file.partial} failed after {self.rows} row(s): "
                                       f"{exc.strerror}; the rows written so far are kept in {self.path}; free space "
                                       f"or choose another folder with -o")
            raise self.failure from None

    def flush(self):
        try:
            self._out.flush()
        except (AttributeError, OSError, ValueError):  # not started, ended, or the disk is full
            pass

    def series(self):
        """{column: float array} of what the CSV holds, as ``read_csv`` reads it back, when ``keep`` was asked
        and kept it all (the file is whole under its name, every value a number); else None: read the file."""
        if self.kept is None or not self.committed or self.failure is not None:
            return None
        return self.kept.frame()

    @property
    def blackbox_slot(self):
        """The slot of cosim.fmi.blackbox this file's rows are buffered in, for the compiled loop's rows
        (-1: none; also for a file with a lateness column, which the loop's rows lack)."""
        spill = getattr(self, "_spill", None)
        return spill.slot if spill is not None and not self._pacer else -1

    def end(self, status):
        if self._file is not None:   # also after a failure: what was computed is kept, in whole rows
            if self._spill is not None:
                try:
                    self._spill.close()
                except OSError:      # the disk is full: what reached it stays, in whole rows
                    pass
                self._spill = None
            self._file_partial = self._file.partial
            kept = self._file.commit(whole_lines=True, keep_empty=self.failure is None)
            self._file = None
            self.committed = kept
            if not kept:             # say so in the error the run reports
                self.failure.args = (f"writing {self._file_partial} failed before its header line was whole: "
                                     f"{self._strerror}; no {self.path.name} is left; free space or choose another "
                                     f"folder with -o",)


class SeriesRecorder(Observer):
    """The recorded values in one float array, made for the run's samples at ``start`` and filled as they
    come (no Python object kept per value): ``frame()`` is {column: float array}, "time" first, the
    values a CSV of the same rows reads back as (repr round-trips a float; every NaN reads back as the one
    NaN numpy parses, and is made that one).  A row of values that are not all numbers (a Boolean or String
    signal, which a CSV holds as text) or more rows than announced end the keeping: ``frame()`` is None.
    A column's values are of its signal's type: the types are checked on the run's first row and on the
    first row of each block."""

    def start(self, columns, n_samples):
        import numpy as np

        self.columns = ["time"] + list(columns)
        self.data = np.empty((n_samples, len(self.columns)))   # pages reach memory as rows fill them
        self.n = 0

    def sample(self, k, row):
        if self.data is not None:
            if self.n < len(self.data) and (self.n or all(type(v) in NUMBERS for v in row)):
                try:
                    self.data[self.n] = row
                    self.n += 1
                    return
                except (TypeError, ValueError):       # not numbers, or another length
                    pass
            self.data = None

    def samples(self, first, rows):
        """A block of rows, as one assignment."""
        n = self.n + len(rows)
        if self.data is not None and rows:
            if n <= len(self.data) and all(type(v) in NUMBERS for v in rows[0]):
                try:
                    self.data[self.n:n] = rows
                    self.n = n
                    return
                except (TypeError, ValueError):
                    pass
            self.data = None

    def frame(self):
        if getattr(self, "data", None) is None:
            return None
        import numpy as np

        data = self.data[:self.n]
        data[np.isnan(data)] = np.nan
        return {name: data[:, i] for i, name in enumerate(self.columns)}


class MemoryRecorder(Observer):
    """Keeps the samples in memory (for studies and tests); ``frame()`` returns them as a DataFrame."""

    def start(self, columns, n_samples):
        self.columns = ["time"] + list(columns)
        self.rows = []

    def sample(self, k, row):
        self.rows.append(row)

    def samples(self, first, rows):
        self.rows.extend(rows)

    def frame(self):
        import pandas as pd

        return pd.DataFrame(self.rows, columns=self.columns)


class Progress(Observer):
    """The run's progress on stderr: a bar over the communication points, then how the run ended."""

    def __init__(self, label, stream=None):
        self.label, self.stream = label, stream

    def start(self, columns, n_samples):
        self.line = ProgressLine(self.label, n_samples - 1, self.stream)

    def sample(self, k, row):
        self.line.update(k, f"t = {row[0]:8.4f} s")

    def samples(self, first, rows):
        self.sample(first + len(rows) - 1, rows[-1])

    def end(self, status):
        self.line.end(f"{status:<10s} in {self.line.elapsed:.2f} s")
