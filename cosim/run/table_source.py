"""An input table as a component: the outputs of a ``"table"`` component at each communication point.

The table (cosim.description.table) holds recorded signals; its values at time t are fmpy's
``input=`` values (``fmpy.simulation.Input.interpolate`` with ``after_event``, the arithmetic
copied so that results agree bit for bit): a column that feeds a continuous Real input (Float32,
Float64) is interpolated linearly, one that feeds a discrete input (Integer, Boolean, Enumeration,
a discrete Real) is held, the last value at or before t; where a time stamp is given twice (an
event), before it the first row's value holds, from it on the second's; before the first row and
after the last, the first and last values hold.  Time stamps within fmpy's closeness (relative
1e-9) count as equal to t, as fmpy counts them.

A column takes the value type of the inputs it feeds: a Boolean column holds 0 and 1, an integer
column integers of its type's range (a cell that is not is refused, line and column named); a
column that feeds both a continuous and a discrete input, or a String, is refused.

``TableSource`` has the interface ``algorithms.Exchange`` drives (buffers, get, do_step, the life
cycle): its outputs after ``do_step(t_k, h)`` are the table at t_k+1 = t_0 + (k+1) h, the grid time
the recorder writes (t_k + h may differ from it by an ulp), as an FMU's outputs are its values at the
end of the step.  Under Jacobi every FMU so steps from t_k with the table at t_k (fmpy's
``simulate_fmu(input=...)``); under Gauss-Seidel an FMU that steps after the table (one whose input
feeds through always does) gets the table at t_k+1, as it gets the outputs of any FMU before it.
The compiled step loop (cosim.run.step_loop) leaves it to Python.
"""
import bisect
import math
from collections import deque
from types import SimpleNamespace

import numpy as np

from ..description import table as tables
from ..errors import ConfigError
from ..fmi.value_types import BINARY, BOOLEAN, REAL, STRING, TYPES
from .system import resolve


def continuous(variable):
    """Whether fmpy interpolates an input: a Real (Float32, Float64) that is not discrete or tunable."""
    return variable.type in ("Real", "Float32", "Float64") and variable.variability not in ("discrete", "tunable")


class TableFile:
    """What the system structure reads of an FMU file, for a table: its columns as outputs."""

    fmi = 2

    def __init__(self, name, table):
        self.name, self.table, self.path = name, table, table.path
        self.variables = {column: SimpleNamespace(name=column, valueReference=i, causality="output",
                                                  variability="continuous", type="Real", unit=None, start=None,
                                                  declaredType=None, initial=None)
                          for i, column in enumerate(table.names)}
        self.md = SimpleNamespace(coSimulation=SimpleNamespace(canGetAndSetFMUstate=True), modelExchange=None,
                                  defaultExperiment=None, unitDefinitions=[], modelVariables=list(self.variables.values()),
                                  outputs=[], generationTool="cosim input table")
        self.warnings = []

    def configured(self, structural, where=""):
        return self

    def feedthrough(self):
        return set()

    def bind(self, column, targets, problems):
        """Type ``column`` by the inputs it feeds (FMU variables); the problems into ``problems``."""
        where = f"{self.path}, column '{column}' (component '{self.name}')"
        kinds = {(TYPES[v.type].name, continuous(v)) for v in targets}
        names = ", ".join(f"{v.name} ({v.type}, {'continuous' if continuous(v) else 'discrete'})" for v in targets)
        if len(kinds) > 1:
            problems.append(f"{where} feeds inputs that read it differently: {names}; give each kind of input a "
                            f"column of its own")
            return
        (vtype, interpolated), = kinds
        vtype = TYPES[vtype]
        if vtype in (STRING, BINARY):
            problems.append(f"{where} feeds a {vtype.name} input; an input table holds numbers only")
            return
        variable = self.variables[column]
        variable.type = vtype.name if 2 in vtype.fmi else vtype.fmi[3].name
        variable.variability = "continuous" if interpolated else "discrete"
        if vtype.values[0] == "int":
            values = self.table.values[variable.valueReference]
            low, high = vtype.values[1:]
            bad = np.flatnonzero((values != np.round(values)) | (values < low) | (values > high))
            if bad.size:
                kind = "0 or 1 (false or true)" if vtype is BOOLEAN else f"an integer from {low} to {high}"
                problems.append(f"{self.path}, line {self.table.line(bad[0])}, column "
                                f"{variable.valueReference + 2} ({column}): {float(values[bad[0]])!r} is not {kind}, "
                                f"as the {vtype.name} input it feeds needs ({names})")

    def component(self, name):
        return TableSource(name, self)


def load(system, files):
    """{component: TableFile} of the system's table components, each column typed by the inputs that it
    feeds (``files``: the system's FMU files).  Unknown names are left to the system structure to report."""
    found = {name: TableFile(name, tables.read(spec.table)) for name, spec in system.components.items()
             if spec.table is not None}
    if not found:
        return {}
    every = {**files, **found}
    feeds = {}
    for c in system.connections:
        if c.source.split(".", 1)[0] in found:
            sources = resolve(every, system.components, c.source, "", [])
            targets = resolve(every, system.components, c.target, "", [])
            for s, t in zip(sources, targets) if len(sources) == len(targets) else ():
                if t[0] in files and files[t[0]].variables[t[1]].causality == "input":
                    feeds.setdefault(s, []).append(files[t[0]].variables[t[1]])
    problems = []
    for (name, column), targets in feeds.items():
        found[name].bind(column, targets, problems)
    if problems:
        raise ConfigError(f"{system.name} [{system.variant}]: {len(problems)} problem(s) with the input tables",
                          problems)
    return found


class TableSource:
    """The running table: outputs by value reference (the column), evaluated at each grid time."""

    fmi = 2
    can_save_state = True

    def __init__(self, name, file):
        self.name, self.file, self.variables = name, file, file.variables
        self.md = file.md
        self.messages = deque(maxlen=20)
        self.time = None
        self.worst = 0
        self.errors_logged = 0
        table = file.table
        self._t = table.time.tolist()
        self._continuous = [v.valueReference for v in self.variables.values() if v.variability == "continuous"]
        self._discrete = [v.valueReference for v in self.variables.values() if v.variability != "continuous"]
        self._tables = table.values[self._continuous], table.values[self._discrete]
        self._convert = [TYPES[v.type].to_fmi if TYPES[v.type] is not REAL else float
                         for v in sorted(self.variables.values(), key=lambda v: v.valueReference)]
        self._values = [0.0] * len(self.variables)
        self._start = self._stop = 0.0

    # --- the values ------------------------------------------------------------------------
    def values_at(self, time):
        """Every column's value at ``time`` (fmpy's Input.interpolate, after_event=True)."""
        t, n = self._t, len(self._t)
        cont, disc = self._tables
        i0 = bisect.bisect_left(t, time)
        if n < 2 or i0 == 0:
            c, d = cont[:, 0], disc[:, 0]
        elif i0 == n:
            c, d = cont[:, -1], disc[:, -1]
        else:
            i = i0 - 1
            while i + 1 < n and (t[i + 1] < time or math.isclose(time, t[i + 1])):
                i += 1
            d = disc[:, i]
            if math.isclose(time, t[i0]) and i0 < n - 1 and math.isclose(t[i0], t[i0 + 1]):
                while i0 < n - 1 and math.isclose(t[i0], t[i0 + 1]):
                    i0 += 1
                c = cont[:, i0]
            elif time == t[i0]:     # on a stamp: its value (fmpy's 0 * v0 + 1 * v1, but keeping -0.0)
                c = cont[:, i0]
            else:
                t0, t1 = t[i0 - 1], t[i0]
                w0 = (t1 - time) / (t1 - t0)
                w1 = 1 - w0
                c = w0 * cont[:, i0 - 1] + w1 * cont[:, i0]
        values = self._values
        for j, v in zip(self._continuous, c.tolist()):
            values[j] = v
        for j, v in zip(self._discrete, d.tolist()):
            values[j] = self._convert[j](v)
        return values

    # --- the life cycle algorithms.Exchange and execution.Run drive ----------------------------
    def instantiate(self, start, stop, logging=False, tolerance=None):
        self._start, self._stop = start, stop
        self.values_at(start)

    def enter_initialization(self):
        pass

    def exit_initialization(self, start):
        self.time = start

    def set_start_values(self, values):
        if values:
            raise ConfigError(f"component '{self.name}': an input table has no parameters ({', '.join(values)})")

    def do_step(self, t, h):
        """To t_k+1 = t_0 + (k+1) h, as the recorder names it (the stop time at the end)."""
        end = t + h
        if end < self._stop:
            end = self._start + (round((t - self._start) / h) + 1) * h
        self.values_at(min(end, self._stop))
        self.time = t + h

    def buffer(self, vtype, names):
        n = len(names)
        return [self.variables[v].valueReference for v in names], vtype.buffer(n, 2 if 2 in vtype.fmi else 3), n

    def real_buffer(self, names):
        return self.buffer(REAL, names)

    def get_real(self, vrs, values, n):
        for i in range(n):
            values[i] = self._values[vrs[i]]

    def get_values(self, vtype, vrs, values, n):
        self.get_real(vrs, values, n)

    def set_real(self, *args):
        raise ConfigError(f"component '{self.name}': an input table has no inputs")

    set_values = set_real

    def save_state(self):
        return list(self._values), self.time

    def restore_state(self, state):
        self._values[:], self.time = state[0], state[1]

    def free_state(self, state):
        pass

    def close(self):
        pass

