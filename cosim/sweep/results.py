"""runs.csv: one row per finished run, appended as runs finish, so that a study can be resumed."""
import csv
import io
import os
from pathlib import Path

from ..errors import OutputError

RESULTS_FILE = "runs.csv"


class ResultsFile:
    """runs.csv: a header, then one row per finished run, appended and flushed as each arrives.

    Each row is written with one write call, so an interruption leaves whole rows; a row cut by a
    hard kill is dropped when the file is opened again.  ``done`` maps run id -> row of the runs
    already in the file.
    """

    def __init__(self, path, columns):
        self.path, self.columns = Path(path), columns
        self.done = {}
        self.dropped = 0          # rows cut by a hard kill, removed on opening
        if self.path.exists() and self.path.stat().st_size:
            self._read()
        else:
            self._write_all([])
        self._file = open(self.path, "a", newline="", encoding="utf-8")

    def _read(self):
        text = self.path.read_text(encoding="utf-8")
        whole = text[:text.rfind("\n") + 1]
        rows = list(csv.reader(io.StringIO(whole)))
        if not rows or rows[0] != self.columns:
            raise OutputError(f"{self.path} holds the results of another study (its columns differ from this "
                              f"sweep's); choose another folder with -o or delete the file")
        for row in rows[1:]:
            if len(row) != len(self.columns):
                self.dropped += 1
                continue
            self.done[row[0]] = dict(zip(self.columns, row))
        if whole != text or self.dropped:
            self.dropped += whole != text
            self._write_all(self.done.values())

    def _write_all(self, rows):
        """Replace the file atomically with the header and these rows."""
        partial = self.path.with_name(self.path.name + ".part")
        with open(partial, "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(self.columns)
            writer.writerows([[r.get(c, "") for c in self.columns] for r in rows])
        os.replace(partial, self.path)

    def append(self, row):
        line = io.StringIO()
        csv.writer(line, lineterminator="\n").writerow([_cell(row.get(c)) for c in self.columns])
        self._file.write(line.getvalue())
        self._file.flush()
        self.done[row["run_id"]] = {c: _cell(row.get(c)) for c in self.columns}

    def forget(self, ids):
        """Drop these runs from the file (to run them again)."""
        for i in ids:
            self.done.pop(i, None)
        self._file.close()
        self._write_all(self.done.values())
        self._file = open(self.path, "a", newline="", encoding="utf-8")

    def finish(self, order):
        """Rewrite the rows in study order (rows of runs not in the study go last)."""
        self._file.close()
        rank = {run_id: i for i, run_id in enumerate(order)}
        self._write_all(sorted(self.done.values(), key=lambda r: rank.get(r["run_id"], len(rank))))
        self._file = open(self.path, "a", newline="", encoding="utf-8")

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


