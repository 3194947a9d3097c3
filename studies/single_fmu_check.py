"""docs/interop.md's one-FMU comparison with fmpy: ``python -m studies.report --only single-fmu``.

Every one-FMU run the tests compare with ``fmpy.simulate_fmu``, run here through ``cosim.simulate`` and fmpy
with the same settings and inputs, and the differences measured rather than bounded:

* tests/support/single_fmu_cases.py's CASES (tests/test_single_fmu.py asserts their bounds): the native
  plant CS and ME, the pythonfmu trajectory, the conformance C FMUs with their DefaultExperiment, a StepSize 0
  (fmpy's auto interval), none, the error test FMUs, the FMI 3.0 test FMU, an input ramp;
* the input table of tests/test_input_tables.py (ROWS: events at a stamp given twice and where a discrete
  column changes; a continuous, a discrete Real, an Integer and a Boolean input) into cosimerr_inputs,
  against that file's ``fmpy_run``;
* the flawed-but-runnable FMUs of tests/test_errors_model_checks.py (FLAWS: an Integer declared continuous, a
  calculated variable with a start value), the same table, against ``fmpy_run(validate=False)``.

Per case: rows and signals compared (ours's columns that fmpy records), the largest |difference| (and, divided
by the signal's largest |value|, the relative one), whether the rows' times are fmpy's bit for bit, the
events (the rows at which a discrete output changes: ours's, and whether fmpy's are the same rows), and the
reference importer ``fmusim`` (tests/support/fmi_tools.py; CVODE for model exchange) on fmpy's settings, with
``--input-file``, as a third opinion where it runs.  Seconds; the FMUs are built by the tests' builders.
"""
import csv
import functools
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _tests():
    """The tests' builders and case lists (tests/ is not a package: on sys.path, as pytest puts it)."""
    if str(ROOT / "tests") not in sys.path:
        sys.path.insert(0, str(ROOT / "tests"))
    from support import single_fmu_cases

    return single_fmu_cases


def cases():
    """{name: Case}: the tests' CASES, then the input-table and flawed-FMU runs of the table tests."""
    support = _tests()
    import test_input_tables as tables
    from test_errors_model_checks import FLAWS

    columns = [("u", float), ("ud", float), ("n", np.int32), ("b", np.bool_)]     # ROWS's, as fmpy_run types them
    ours = {"start": 0.0, "stop": tables.STOP, "step": tables.STEP, "record": list(tables.OUTPUTS)}
    found = dict(support.CASES)
    found["input_table_events"] = support.Case("cosimerr_inputs", ours, functools.partial(tables.fmpy_run),
                                               inputs=(columns, tables.ROWS))
    for flaw in FLAWS:        # fmpy's own validation refuses them: validate=False, as the test runs them
        found[f"flawed_{flaw}"] = support.Case(f"cosimerr_inputs+{flaw}", ours,
                                               functools.partial(tables.fmpy_run, validate=False),
                                               inputs=(columns, tables.ROWS))
    return found


def _fmu(support, case, folder):
    if "+" in case.fmu:                       # a flaw of test_errors_model_checks written into the FMU
        from errorfmus.cosimerr_builder import rewrite
        from test_errors_model_checks import FLAWS

        good, flaw = case.fmu.split("+")
        return rewrite(support.FMUS[good](folder, good), Path(folder) / f"{flaw}.fmu", xml=FLAWS[flaw][0])
    return support.fmu(case, folder)


def _discrete(md):
    """The names of the discrete (and non-Real) variables of a model description."""
    return {v.name for v in md.modelVariables
            if v.variability in ("discrete", "fixed", "constant") or v.type not in ("Real", "Float64", "Float32")}


def _events(times, column, names):
    """The times of the rows at which one of ``names`` (``column(name)``: its values) changes."""
    changed = np.zeros(len(times) - 1, dtype=bool)
    for name in names:
        v = np.asarray(column(name))
        changed |= v[1:] != v[:-1]
    return [float(t) for t in times[1:][changed]]


def _differences(mine, theirs_of, names):
    """{signal: (max |difference|, that divided by the signal's max |value| or None)}; strings: rows that differ."""
    found = {}
    for name in names:
        theirs = theirs_of(name)
        if mine[name].dtype == object or theirs.dtype.kind in "SUO":
            differ = sum(a != (b.decode() if isinstance(b, bytes) else b) for a, b in zip(mine[name], theirs))
            found[name] = (float(differ), None)
            continue
        a, b = mine[name].astype(float), np.asarray(theirs, float)
        d = float(np.max(np.abs(a - b)))
        scale = float(np.max(np.abs(b)))
        found[name] = (d, d / scale if scale > 0 and d > 0 else None)
    return found


def _fmusim(case, path, ref, folder, name):
    """fmusim on fmpy's run (its start, stop and row interval, start values, tolerance, the input CSV):
    (exit code, its last message, {column: texts} or None)."""
    from support.fmi_tools import FMUSIM

    if not FMUSIM.exists():
        return None
    t = ref["time"]
    me = case.ours.get("interface") == "model-exchange" or _md(path).coSimulation is None
    settings = case.fmpy if isinstance(case.fmpy, dict) else {}
    args = [str(FMUSIM), "--interface-type", "me" if me else "cs", "--start-time", repr(float(t[0])),
            "--stop-time", repr(float(t[-1])), "--output-interval", repr(float((t[-1] - t[0]) / (len(t) - 1)))]
    if me:
        args += ["--solver", "cvode"]
    tolerance = settings.get("relative_tolerance", case.ours.get("tolerance"))
    if tolerance is not None:
        args += ["--tolerance", repr(tolerance)]
    for key, value in settings.get("start_values", {}).items():
        args += ["--start-value", key, repr(value)]
    if case.inputs is not None:
        args += ["--input-file", str(Path(folder) / f"{name}_in.csv")]
    out = Path(folder) / f"{name}_fmusim.csv"
    out.unlink(missing_ok=True)
    r = subprocess.run(args + ["--output-file", str(out), str(path)], capture_output=True, text=True, timeout=120,
                       check=False)
    said = (r.stderr.strip() or r.stdout.strip()).splitlines()
    return r.returncode, said[-1] if said else "", _read_fmusim(out) if out.exists() else None


def _read_fmusim(path):
    """{column: [cell text]} of fmusim's CSV; an array variable's cell holds its elements, space-separated
    (returned as a list per row); a variable named like the time column after it is left out."""
    with open(path, newline="", encoding="utf-8") as fh:
        header, *body = list(csv.reader(fh))
    columns = {}
    for j, name in enumerate(header):
        if name not in columns:
            columns[name] = [r[j].split(" ") if " " in r[j] else r[j] for r in body]
    return columns


def _against_fmusim(mine, columns, every):
    """Ours against fmusim's columns (every every-th row; fmusim's rows when it stopped early): {rows, last_time,
    signals, strings, strings_differ, max_abs, worst, max_time_difference}."""
    columns = {n: v[::every] for n, v in columns.items()}
    n = len(columns["time"])
    found = {"rows": n, "last_time": float(columns["time"][-1]) if n else None, "signals": 0, "strings": 0,
             "strings_differ": 0, "max_abs": None, "worst": None, "max_time_difference": None}
    if n > len(mine) or n == 0:
        return found
    mine = mine[:n]
    found["max_time_difference"] = float(np.max(np.abs(mine["time"] - np.array(columns["time"], float))))
    cells = {}
    for name, values in columns.items():
        if values and isinstance(values[0], list):             # an array: ours's element columns, in order
            elements = [e for e in mine.dtype.names if e.startswith(name + "[")]
            if len(values[0]) == len(elements):
                cells.update({e: [v[k] for v in values] for k, e in enumerate(elements)})
        else:
            cells[name] = values
    for name in mine.dtype.names[1:]:
        if name not in cells:
            continue
        if mine[name].dtype == object:
            found["strings"] += 1
            found["strings_differ"] += sum(a != b for a, b in zip(mine[name], cells[name]))
            continue
        d = float(np.max(np.abs(mine[name].astype(float) - np.array(cells[name], float))))
        found["signals"] += 1
        if found["max_abs"] is None or d > found["max_abs"]:
            found["max_abs"], found["worst"] = d, name
    return found


def settings(case):
    """What a case runs, as JSON (recorded with its result: tests/test_single_fmu_study.py checks the data is
    the current case list's)."""
    fmpy = case.fmpy
    if not isinstance(fmpy, dict):
        fmpy = {"function": f"{fmpy.func.__module__}.{fmpy.func.__name__}", **fmpy.keywords}
    inputs = None if case.inputs is None else {"columns": [[n, np.dtype(t).name] for n, t in case.inputs[0]],
                                              "rows": [list(r) for r in case.inputs[1]]}
    return {"fmu": case.fmu, "ours": case.ours, "fmpy": fmpy, "every": case.every, "inputs": inputs}


def _md(path):
    from fmpy import read_model_description

    return read_model_description(str(path), validate=False)


def measure_case(support, name, case, folder):
    path = _fmu(support, case, folder)
    mine, ref, path = support.run_case(case, path, folder, name)
    md = _md(path)
    every = ref[::case.every]
    names = [n for n in mine.dtype.names[1:] if support.fmpy_column(ref, n) is not None]
    same_rows = len(every) == len(mine)
    diffs = _differences(mine, lambda n: support.fmpy_column(every, n), names) if same_rows else {}
    flagged = _discrete(md)
    discrete = [n for n in names if n in flagged or n.partition("[")[0] in flagged]
    events = _events(mine["time"], lambda n: mine[n], discrete)
    numeric = {n: d for n, d in diffs.items() if d[1] is not None or mine[n].dtype != object}
    worst = max(numeric, key=lambda n: numeric[n][0], default=None)
    relative = [d[1] for d in numeric.values() if d[1] is not None]
    me = case.ours.get("interface") == "model-exchange" or md.coSimulation is None
    result = {
        "fmu": case.fmu, "fmi": md.fmiVersion, "interface": "ME" if me else "CS", "rows": len(mine),
        "fmpy_rows": len(every), "signals": len(names), "strings": [n for n in names if mine[n].dtype == object],
        "max_abs": numeric[worst][0] if worst else None, "worst": worst, "max_rel": max(relative, default=0.0),
        "strings_differ": sum(int(diffs[n][0]) for n in names if mine[n].dtype == object and n in diffs),
        "times_equal": bool(same_rows and np.array_equal(mine["time"], every["time"])),
        "max_time_difference": float(np.max(np.abs(mine["time"] - every["time"]))) if same_rows else None,
        "events": events, "events_agree": bool(same_rows and events == _events(
            every["time"], lambda n: support.fmpy_column(every, n), discrete)),
        "bound": [case.rtol, case.atol], "settings": settings(case), "fmusim": None,
    }
    ran = _fmusim(case, path, ref, folder, name)
    if ran is not None:
        code, said, columns = ran
        result["fmusim"] = {"exit": code, "message": said if code else "",
                            **(_against_fmusim(mine, columns, case.every) if columns else {})}
    return result


def measure(echo=True):
    """{case: result}; ``echo``: the table on stdout too."""
    import json

    support = _tests()
    with tempfile.TemporaryDirectory() as folder:
        found = json.loads(json.dumps({name: measure_case(support, name, case, folder)
                                       for name, case in cases().items()}))
    if echo:
        print(render(found), flush=True)
    return found


def _g(x, digits=2):
    if x is None:
        return "-"
    return "0" if x == 0 else f"{x:.{digits}g}"


def _events_text(c):
    if not c["events"]:
        return "none"
    times = ", ".join(f"{t:g}" for t in c["events"][:4]) + (", ..." if len(c["events"]) > 4 else "")
    return f"{len(c['events'])} ({times}){'' if c['events_agree'] else ', fmpy: other rows'}"


def _plural(n, word):
    return f"{n} {word}{'' if n == 1 else 's'}"


def _fmusim_text(f, rows, notes):
    if f is None:
        return "-"
    text = ""
    if f.get("max_abs") is not None or f.get("strings"):
        strings = f" + {_plural(f['strings'], 'string')} {'equal' if not f['strings_differ'] else 'DIFFER'}" \
            if f["strings"] else ""
        text = f"{_g(f['max_abs'])} ({f['worst']}; {_plural(f['signals'], 'signal')}{strings}"
        text += f"; its {f['rows']} rows)" if f["rows"] < rows else ")"
    elif f.get("rows") is not None:
        text = f"{f['rows']} rows: not comparable"
    if f["exit"]:
        stopped = f" after its row of t = {f['last_time']:g}" if f.get("last_time") is not None else ""
        notes.append(f"exits with {f['exit']}{stopped}: " + (f["message"] or "no message"))
        text = (f"{text}; " if text else "") + f"exit {f['exit']} [{len(notes)}]"
    return text


def render(data):
    """The table of docs/interop.md (and of the study's stdout)."""
    header = ("| case | FMI | interface | rows | signals | max \\|difference\\| (signal) | relative | times | "
              "events: rows where a discrete output changes | fmusim: max \\|difference\\| (signal) |")
    lines = [header, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    notes = []
    for name, c in data.items():
        rows = f"{c['rows']}" if c["rows"] == c["fmpy_rows"] else f"{c['rows']} (fmpy {c['fmpy_rows']})"
        worst = f"{_g(c['max_abs'])} ({c['worst']})" if c["max_abs"] else _g(c["max_abs"])
        times = "equal" if c["times_equal"] else f"differ by {_g(c['max_time_difference'])}"
        lines.append(f"| {name.replace('_', ' ')} | {c['fmi']} | {c['interface']} | {rows} | {c['signals']} | "
                     f"{worst} | {_g(c['max_rel'])} | {times} | {_events_text(c)} | "
                     f"{_fmusim_text(c['fmusim'], c['rows'], notes)} |")
    worst = max(data.values(), key=lambda c: c["max_abs"] or 0)
    exact = [n for n, c in data.items() if not c["max_abs"]]
    agree = [n for n, c in data.items() if c["times_equal"] and c["events_agree"]]
    lines += ["", (f"Measured (`python -m studies.report --only single-fmu`, studies/single_fmu_check.py) against "
                  f"`fmpy.simulate_fmu` on the same settings and inputs: {len(data)} cases, {len(exact)} bit for bit, "
                  f"the largest \\|difference\\| {_g(worst['max_abs'])} ({worst['worst']} of "
                  f"{worst['fmu'].replace('_', ' ')}); the rows' times and events are fmpy's in {len(agree)} of "
                  f"{len(data)}. Relative: divided by the signal's largest \\|value\\|. Signals: the columns both "
                  f"record (fmpy records no String or Binary variable; fmusim's are compared). fmusim runs fmpy's "
                  f"settings (its output interval is its step; CVODE for model exchange).")]
    lines += [f"[{k}] fmusim {note.rstrip('.')}." + ("" if k == len(notes) else "  ")
              for k, note in enumerate(notes, 1)]
    return "\n".join(lines) + "\n"


def main():
    """``python -m studies.single_fmu_check``: measure and print the table (docs/data is left alone)."""
    data = measure()
    return 0 if all(math.isfinite(c["max_abs"] or 0) for c in data.values()) else 1


if __name__ == "__main__":
    from cosim.cli import leave_process

    leave_process(main())
