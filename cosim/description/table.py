"""Input tables: a CSV file of recorded signals as a source of a system (``"table": "path.csv"``).

The format is fmpy's ``input=`` and the FMI cross-check's ``_in.csv``: a header line of names, the
first ``time``, then one row per time stamp, every cell a finite number; time never decreases (a
stamp given twice is an event: cosim.run.table_source says what each side of it holds).  The
other columns are the table's outputs, named as written (``q[1]``).  ``read`` checks a file before
anything runs and names the line and column of every bad cell (exit 2); ``source`` makes the
component and connections of a table that feeds the inputs of one component by their names
(the single-FMU command line and ``cosim.simulate``).
"""
import csv
import io
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

MAX_TABLE_BYTES = 512 * 2 ** 20     # a table is read up to this size (10^6 rows of 20 columns fit)
MAX_LINE_BYTES = 2 ** 20            # one line: a header of 10^4 names fits, a file without newlines does not
MAX_COLUMNS = 10_000


@dataclass
class Table:
    """A checked input table: ``time`` (n,) and ``values`` (columns, n), both float64."""
    path: str
    names: list           # the output columns, as written (time left out)
    time: np.ndarray
    values: np.ndarray

    def line(self, row):
        """The line of the file that holds data row ``row`` (0: the first after the header)."""
        return row + 2


def read(path):
    """The table of a CSV file, checked; ConfigError (exit 2) naming the file, line and column."""
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_TABLE_BYTES + 1)     # /dev/zero would never end
    except OSError as exc:
        raise ConfigError(f"cannot read the input table {path}: {exc.strerror}") from None
    if len(data) > MAX_TABLE_BYTES:
        raise ConfigError(f"{path}: larger than {MAX_TABLE_BYTES // 2 ** 20} MiB (or endless): not an input table; "
                          f"shorten it or resample it")
    _check_lines(path, data)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"{path}, line {line}: not UTF-8 text (byte {exc.start}: {exc.reason}); save the file "
                          f"as UTF-8") from None
    header, _, body = text.partition("\n")
    names = _header(path, header)
    if not body.strip():
        raise ConfigError(f"{path}: the table has a header but no rows; add at least one row of values")
    try:
        table = np.loadtxt(io.StringIO(body), delimiter=",", dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        table = None
    if table is None or table.shape[1] != len(names) + 1:
        _bad_cell(path, body, len(names) + 1)      # says where, else the fast parser's doubt was unfounded
        table = np.array([[float(c) for c in row] for row in csv.reader(io.StringIO(body)) if row], np.float64)
    bad = np.argwhere(~np.isfinite(table))
    if bad.size:
        row, col = bad[0]
        raise ConfigError(f"{path}, line {_line_of(body, row)}, column {col + 1} ({(['time'] + names)[col]}): "
                          f"{float(table[row, col])} is not a finite number; an input table holds finite numbers only")
    t = table[:, 0]
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        i = back[0]
        raise ConfigError(f"{path}, line {_line_of(body, i + 1)}, column 1 (time): time goes back from "
                          f"{float(t[i])!r} to {float(t[i + 1])!r}; the rows must be in order of time (a time given twice "
                          f"is an event)")
    return Table(str(path), names, np.ascontiguousarray(t), np.ascontiguousarray(table[:, 1:].T))


def _check_lines(path, data):
    if not data.strip():
        raise ConfigError(f"{path}: the file is empty; an input table has a header line (time, then the names of "
                          f"the signals) and rows of values")
    lengths = [len(line) for line in data.split(b"\n")]
    if max(lengths) > MAX_LINE_BYTES:
        number = next(i for i, n in enumerate(lengths, 1) if n > MAX_LINE_BYTES)
        raise ConfigError(f"{path}, line {number}: longer than {MAX_LINE_BYTES} bytes; not a line of an input table")


def _header(path, line):
    names = next(csv.reader([line.rstrip("\r")]), [])
    names = [n.strip() for n in names]
    if not names or names[0] != "time":
        first = f"'{names[0][:40]}'" if names else "nothing"
        raise ConfigError(f"{path}, line 1, column 1: the first column must be 'time' (found {first}); the "
                          f"header names time, then each signal, separated by commas")
    if len(names) < 2:
        raise ConfigError(f"{path}, line 1: the table has a time column only; add a column per signal")
    if len(names) > MAX_COLUMNS:
        raise ConfigError(f"{path}, line 1: {len(names)} columns exceed the limit of {MAX_COLUMNS}")
    seen = set()
    for i, name in enumerate(names):
        if not name:
            raise ConfigError(f"{path}, line 1, column {i + 1}: the column has no name; name every column")
        if name in seen:
            raise ConfigError(f"{path}, line 1, column {i + 1}: '{name[:40]}' names two columns; names must be "
                              f"unique")
        seen.add(name)
    return names[1:]


def _bad_cell(path, body, width):
    """Raise for the first row of ``body`` that is not ``width`` numbers (line 2 is its first)."""
    for number, row in enumerate(csv.reader(io.StringIO(body)), 2):
        if not row:
            continue
        if len(row) != width:
            raise ConfigError(f"{path}, line {number}: {len(row)} cells, but the header names {width} columns")
        for col, cell in enumerate(row):
            try:
                float(cell)
            except ValueError:
                raise ConfigError(f"{path}, line {number}, column {col + 1}: '{cell.strip()[:40]}' is not a "
                                  f"number") from None


def _line_of(body, row):
    """The file line of data row ``row``, blank lines counted."""
    number = 1
    for number, line in enumerate(body.split("\n"), 2):
        if line.strip():
            if row == 0:
                return number
            row -= 1
    return number


def source(path, target, inputs, name="input"):
    """A table feeding the inputs of component ``target`` by their names: ``(components, connections,
    warnings)`` for a description, ``components`` {name: {"table": path}}, ``connections`` the
    description's {"from", "to"} objects (a column per named input), ``warnings`` the columns that
    name no input (left unconnected, as fmpy leaves them).  ``inputs``: the names of target's inputs."""
    table = read(path)
    inputs = set(inputs)
    connections = [{"from": f"{name}.{column}", "to": f"{target}.{column}"} for column in table.names
                   if column in inputs]
    warnings = [f"{path}: column '{column}' names no input of {target}; it is not used" for column in table.names
                if column not in inputs]
    return {name: {"table": str(path)}}, connections, warnings

