"""Observers of a run: they see the columns once, then every recorded sample, then the end.

``CsvRecorder`` streams rows to ``<name>.csv.part`` and renames it to ``<name>.csv`` when the
run ends, successfully or not: memory stays flat, a crash never leaves a truncated file under
the final name, and what was computed before a handled failure is kept.
"""
import csv
from pathlib import Path

from .output import AtomicFile
from .progress import ProgressLine


class Observer:
    def start(self, columns, n_samples):
        pass

    def sample(self, k, row):
        pass

    def end(self, status):
        pass


class CsvRecorder(Observer):
    def __init__(self, path):
        self.path = Path(path)
        self._file = None
        self.rows = 0

    def start(self, columns, n_samples):
        self._file = AtomicFile(self.path, "w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file.file, lineterminator="\n")
        self._writer.writerow(["time"] + list(columns))

    def sample(self, k, row):
        self._writer.writerow(row)  # floats are written with repr: full precision, round-trip exact
        self.rows += 1

    def end(self, status):
        if self._file is not None:   # also after a failure: what was computed is kept
            self._file.commit()
            self._file = None


class MemoryRecorder(Observer):
    """Keeps the samples in memory (for studies and tests); ``frame()`` returns them as a DataFrame."""

    def start(self, columns, n_samples):
        self.columns = ["time"] + list(columns)
        self.rows = []

    def sample(self, k, row):
        self.rows.append(row)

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

    def end(self, status):
        self.line.end(f"{status:<10s} in {self.line.elapsed:.2f} s")
