"""runs.csv: one row per finished run, appended as runs finish, so that a study can be resumed.

The file is read and rewritten as a stream: memory holds the id and status of each finished run,
never the rows, so a study of 10^6 runs resumes in a few tens of MB.
"""
import csv
import io
import os
import re
from array import array
from pathlib import Path

from ..errors import OutputError

RESULTS_FILE = "runs.csv"
_RUN_ID = re.compile(r"^[0-9a-f]{16}$")
STATUSES = ("ok", "failed")


class ResultsFile:
    """runs.csv: a header, then one row per finished run, appended and flushed as each arrives.

    Each row is written with one write call, so an interruption leaves whole rows; a row cut by a
    hard kill, or damaged (a NUL byte, a run id or status that is not one), is dropped when the
    file is opened again, and its run is done again.  ``done`` maps run id -> status of the runs
    already in the file.
    """

    def __init__(self, path, columns):
        self.path, self.columns = Path(path), columns
        self.done = {}
        self.dropped = 0          # rows dropped on opening
        if self.path.is_dir():
            raise OutputError(f"{self.path} is a directory, not a results file; remove it or choose another folder "
                              f"with -o")
        if self.path.exists() and self.path.stat().st_size:
            self._read()
        else:
            self._rewrite(lambda row: True)
        self._open()

    def _open(self):
        self._file = open(self.path, "a", newline="", encoding="utf-8")

    def _rows(self):
        """(row, line) of every whole, valid row of the file; counts the others in ``dropped``."""
        try:
            with open(self.path, newline="", encoding="utf-8") as fh:
                header = fh.readline()
                if next(csv.reader([header]), None) != self.columns:
                    raise OutputError(f"{self.path} holds the results of another study (its columns differ from "
                                      f"this sweep's); choose another folder with -o or delete the file")
                for line in fh:
                    row = next(csv.reader([line]), []) if line.endswith("\n") and "\0" not in line else None
                    if (row is None or len(row) != len(self.columns) or not _RUN_ID.match(row[0])
                            or row[self.columns.index("status")] not in STATUSES):
                        self.dropped += 1
                        continue
                    yield row, line
        except UnicodeDecodeError as exc:
            raise OutputError(f"{self.path} is not UTF-8 text (byte {exc.start}): not a results file of this "
                              f"program; move it away or choose another folder with -o") from None
        except OSError as exc:
            raise OutputError(f"cannot read {self.path}: {exc.strerror}") from None

    def _read(self):
        status = self.columns.index("status")
        for row, _ in self._rows():
            self.done[row[0]] = row[status]
        if self.dropped:
            self.dropped = 0
            self._rewrite(lambda row: True)

    def _rewrite(self, keep, order=None):
        """Replace the file atomically with the header and its valid rows that ``keep(row)``; with
        ``order`` (run id -> rank), in that order (rows of no rank last)."""
        partial = self.path.with_name(self.path.name + ".part")
        lines = self._rows() if self.path.exists() and self.path.stat().st_size else iter(())
        with open(partial, "w", newline="", encoding="utf-8") as out:
            csv.writer(out, lineterminator="\n").writerow(self.columns)
            if order is None:
                out.writelines(line for row, line in lines if keep(row))
            else:   # sorted by rank through offsets into the old file: no row is held in memory
                ranks, offsets = array("q"), array("q")
                with open(self.path, "rb") as raw:
                    raw.readline()
                    position = raw.tell()
                    for line in raw:
                        row = next(csv.reader([line.decode("utf-8", "replace")]), [""])
                        if line.endswith(b"\n") and _RUN_ID.match(row[0]) and keep(row):
                            ranks.append(order.get(int(row[0], 16), len(order)))
                            offsets.append(position)
                        position += len(line)
                    import numpy as np

                    ranks = np.frombuffer(ranks, dtype=np.int64)
                    if np.all(ranks[1:] >= ranks[:-1]):        # already in study order (a serial study)
                        raw.seek(offsets[0] if len(offsets) else position)
                        out.writelines(line.decode("utf-8") for line in raw)
                    else:
                        for i in np.argsort(ranks, kind="stable"):
                            raw.seek(offsets[i])
                            out.write(raw.readline().decode("utf-8"))
        os.replace(partial, self.path)

    def line(self, row):
        """The text of ``row`` in the file."""
        line = io.StringIO()
        csv.writer(line, lineterminator="\n").writerow([_cell(row.get(c)) for c in self.columns])
        return line.getvalue()

    def append(self, row):
        self._file.write(self.line(row))
        self._file.flush()
        self.done[row["run_id"]] = _cell(row.get("status"))

    def forget(self, ids):
        """Drop these runs from the file (to run them again)."""
        ids = set(ids)
        for i in ids:
            self.done.pop(i, None)
        self._file.close()
        self._rewrite(lambda row: row[0] not in ids)
        self._open()

    def finish(self, order):
        """Rewrite the rows in study order (``order``: the run ids; rows of runs not in the study go last)."""
        self._file.close()
        self._rewrite(lambda row: True, {int(run_id, 16): i for i, run_id in enumerate(order)})
        self._open()

    def close(self):
        self._file.close()


def _cell(value):
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # round-trip exact
    return str(value)


def read_results(path):
    """runs.csv as a pandas DataFrame (for summaries and figures; compare runs on the text itself)."""
    import pandas as pd

    frame = pd.read_csv(path, dtype={"run_id": str, "variant": str, "error": str})
    frame["error"] = frame["error"].fillna("")
    return frame
