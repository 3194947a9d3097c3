"""Observers of a run: they see the columns once, then every recorded sample, then the end.

``CsvRecorder`` streams rows to ``<name>.csv.part`` and renames it to ``<name>.csv`` when the
run ends, successfully or not: memory stays flat, a crash never leaves a truncated file under
the final name, and what was computed before a handled failure is kept.  Rows reach the file
at least every ``FLUSH_INTERVAL`` seconds of wall time, so a crash of the process loses at most
that much (none under cosim.supervisor: the rows not yet written are in memory it shares,
cosim.fmi.blackbox); a write that fails (a full disk, a file size limit) ends the run with an output
error, and the file keeps its whole rows only; a file without even its whole header line (a disk
full from the start) is removed, not left empty under the final name for an analysis to read.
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
    def __init__(self, path, lateness=False):
        self.path = Path(path)
        self.lateness, self._pacer = lateness, None   # a paced run's CSV may end with its lateness [s]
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
        self._guard(self._writer.writerow, ["time"] + list(columns) + (["lateness"] if self._pacer else []))

    def paced(self, pacer):
        self._pacer = pacer if self.lateness else None

    def sample(self, k, row):
        self._guard(self._writer.writerow, row + [self._pacer.lateness_of_sample(k)] if self._pacer else row)  # floats are written with repr: full precision, round-trip exact
        self.rows += 1
        if time.perf_counter() > self._next_flush:
            self._guard(self._out.flush)
            self._next_flush = time.perf_counter() + FLUSH_INTERVAL

    def samples(self, first, rows):
        """A block of rows (the compiled step loop's) at once, by the same csv writer's rules: no Python
        call per row; into the shared buffer (blackbox.Spill) as one text."""
        if self._pacer:
            rows = [row + [self._pacer.lateness_of_sample(k)] for k, row in enumerate(rows, first)]
        if self._spill is None:
            self._guard(self._writer.writerows, rows)
        else:
            block = io.StringIO(newline="")       # a new one: a reused one is slower to write
            csv.writer(block, lineterminator="\n").writerows(rows)
            self._guard(self._spill.write, block.getvalue())
        self.rows += len(rows)
        if time.perf_counter() > self._next_flush:
            self._guard(self._out.flush)
            self._next_flush = time.perf_counter() + FLUSH_INTERVAL

    def _guard(self, write, *args):
        try:
            write(*args)
        except OSError as exc:
            self._strerror = exc.strerror
            self.failure = OutputError(f"writing {self._file.partial} failed after {self.rows} row(s): "
                                       f"{exc.strerror}; the rows written so far are kept in {self.path}; free space "
                                       f"or choose another folder with -o")
            raise self.failure from None

    def flush(self):
        try:
            self._out.flush()
        except (AttributeError, OSError, ValueError):  # not started, ended, or the disk is full
            pass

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
