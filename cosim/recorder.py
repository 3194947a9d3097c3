"""Observers of a run: they see the columns once, then every recorded sample, then the end.

``CsvRecorder`` streams rows to ``<name>.csv.part`` and renames it to ``<name>.csv`` when the
run ends, successfully or not: memory stays flat, a crash never leaves a truncated file under
the final name, and what was computed before a handled failure is kept.
"""
import csv
import os
import sys
import time
from pathlib import Path

from .errors import OutputError


def check_writable(folder):
    """Refuse an output folder that cannot be written, before any run starts."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"cannot write results to {folder}: {exc.strerror}; choose another folder with -o") from None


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
        self.partial = self.path.with_name(self.path.name + ".part")
        self._file = None
        self.rows = 0

    def start(self, columns, n_samples):
        self._file = open(self.partial, "w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file, lineterminator="\n")
        self._writer.writerow(["time"] + list(columns))

    def sample(self, k, row):
        self._writer.writerow(row)  # floats are written with repr: full precision, round-trip exact
        self.rows += 1

    def end(self, status):
        if self._file is not None:
            self._file.close()
            self._file = None
            os.replace(self.partial, self.path)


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
    """A one-line progress display on stderr, refreshed at most every 0.2 s."""

    def __init__(self, label, stream=None):
        self.label = label
        self.stream = stream or sys.stderr
        self._last = 0.0

    def start(self, columns, n_samples):
        self.n = max(n_samples - 1, 1)
        self.t0 = time.perf_counter()

    def sample(self, k, row):
        now = time.perf_counter()
        if now - self._last >= 0.2:
            self._last = now
            self._show(k, row[0], now)

    def _show(self, k, t, now):
        done = k / self.n
        bar = "#" * int(30 * done)
        self.stream.write(f"\r{self.label:>12s} [{bar:<30s}] {100 * done:5.1f}%  t = {t:8.4f} s  "
                          f"{now - self.t0:6.1f} s wall")
        self.stream.flush()

    def end(self, status):
        self.stream.write(f"\r{self.label:>12s} {status:<10s} in {time.perf_counter() - self.t0:.2f} s"
                          + " " * 40 + "\n")
        self.stream.flush()
