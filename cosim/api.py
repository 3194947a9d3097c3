"""The master from Python: ``cosim.simulate`` (one FMU or one variant of a description) and
``cosim.run_description`` (every variant), in the spirit of ``fmpy.simulate_fmu``.

Results come back as a numpy structured array (a pandas DataFrame with ``frame=True``), the very
values the command line writes to its CSV; nothing is written unless ``output_dir`` is given.  A
failure raises the master's error (cosim.errors: ConfigError, FmuError, SimulationError, ...) with
the command line's message; what was computed before it is on the exception as ``partial``.
Warnings go through Python's ``warnings``.  One FMU's columns are its variable names; a
description's are ``component.variable``, as in its CSV (and so is an FMU variable named time).
"""
import os
import tempfile
import warnings
from pathlib import Path

from .description import config, single_fmu
from .errors import ConfigError
from .results.output import check_writable, lock_folder, result_path
from .results.recorder import CsvRecorder, MemoryRecorder
from .run import execution


def simulate(fmu_or_description, start=None, stop=None, step=None, output_interval=None, inputs=None,
             parameters=None, record=None, variant=None, tolerance=None, interface=None, record_lenient=False,
             output_dir=None, frame=False):
    """Run one FMU (a .fmu, by the rules of cosim.description.single_fmu) or one variant of a system
    description (.json or SSP: default its first variant; ``parameters`` and ``record`` then name
    ``component.variable``).  ``inputs``: a CSV path, a numpy structured array or a DataFrame with a
    time column (one FMU only).  Returns the recorded rows (see the module docstring)."""
    path = Path(fmu_or_description)
    if single_fmu.is_fmu(path):
        with _input_table(inputs) as table:
            study = single_fmu.load(path, start, stop, step, output_interval, tolerance, interface, parameters,
                                    record, record_lenient, table, warn=_warn)
            system = study.system("base")
            strip = len(next(iter(system.components))) + 1
            return _run(system, output_dir, frame, strip)
    given = {k: v for k, v in (("start", start), ("output_interval", output_interval), ("inputs", inputs),
                               ("tolerance", tolerance), ("interface", interface)) if v is not None}
    if given or record_lenient:
        raise ConfigError(f"{path}: {', '.join(given) or 'record_lenient'} apply to one FMU (a .fmu) only; "
                          f"set them in the description")
    study = _description(path)
    system = study.system(variant, _overrides(stop, step))
    for key, value in (parameters or {}).items():
        comp, _, name = key.partition(".")
        if comp not in system.components:
            raise ConfigError(f"parameters: '{key}': no component '{comp}'; components are "
                              f"{', '.join(system.components)} (a key is component.variable)")
        system.components[comp].parameters[name] = value
    system.record += list(record or ())
    return _run(system, output_dir, frame, 0)


def run_description(description, variants=None, stop=None, step=None, output_dir=None, frame=False):
    """Every variant of a system description (or those named): {variant: recorded rows}."""
    study = _description(Path(description))
    return {v: _run(study.system(v, _overrides(stop, step)), output_dir, frame, 0)
            for v in dict.fromkeys(variants or study.variant_names)}


def _description(path):
    if Path(path).suffix.lower() != ".json":
        from .description import ssp_import

        if ssp_import.is_ssp(path):
            return ssp_import.load(path)
    return config.load(path)


def _overrides(stop, step):
    return {k: float(v) for k, v in (("stop", stop), ("step", step)) if v is not None}


def _warn(message):
    warnings.warn(message, stacklevel=4)


def _run(system, output_dir, frame, strip):
    """One run into memory (and a CSV in ``output_dir``); its rows, or its error raised with them."""
    run = execution.Run(system)
    for w in run.structure.warnings:
        _warn(w)
    memory = MemoryRecorder()
    observers = [memory]
    if output_dir is None:
        result = run.execute(observers)
    else:
        out = Path(output_dir).absolute()
        csv_path = result_path(out, system.variant, ".csv")
        check_writable(out)
        with lock_folder(out):
            result = run.execute(observers + [CsvRecorder(csv_path)])
    for w in result.fmu_warnings:
        _warn(w)
    rows = _rows(memory, strip, frame)
    if result.error is not None and result.status != "terminated":
        result.error.partial = rows
        raise result.error
    return rows


def _rows(memory, strip, frame):
    """The recorded samples as a structured array (float64, int64 or object columns), or a DataFrame."""
    import numpy as np

    columns = getattr(memory, "columns", ["time"])
    columns = ["time"] + [c if c[strip:] == "time" else c[strip:] for c in columns[1:]]   # an FMU's own "time" keeps its prefix
    rows = getattr(memory, "rows", [])
    if frame:
        import pandas as pd

        return pd.DataFrame(rows, columns=columns)
    first = rows[0] if rows else [0.0] * len(columns)
    kinds = [np.float64 if isinstance(x, float) else np.int64 if isinstance(x, int) else object for x in first]
    return np.array([tuple(r) for r in rows], dtype=list(zip(columns, kinds)))


class _input_table:
    """``inputs`` as a CSV path for the input table: a path as it is, an array or DataFrame written to a
    temporary CSV (removed afterwards), at full precision."""

    def __init__(self, inputs):
        self.inputs, self.temporary = inputs, None

    def __enter__(self):
        if self.inputs is None or isinstance(self.inputs, (str, os.PathLike)):
            return self.inputs
        names = list(getattr(self.inputs, "columns", None) or self.inputs.dtype.names)
        if "time" not in names:
            raise ConfigError(f"inputs: no 'time' column (columns: {', '.join(map(str, names))}); the first "
                              f"column of an input table is its time")
        columns = [self.inputs[n] for n in names]
        fd, self.temporary = tempfile.mkstemp(suffix=".csv", prefix="cosim_inputs_")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(",".join(map(str, names)) + "\n")
            for row in zip(*columns):
                f.write(",".join(repr(x.item() if hasattr(x, "item") else x) for x in row) + "\n")
        return self.temporary

    def __exit__(self, *exc):
        if self.temporary:
            os.unlink(self.temporary)
