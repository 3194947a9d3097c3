"""Parameter sweeps and Monte Carlo studies of a system description, run on dask.distributed.

``python -m cosim.sweep sweeps/friction.json`` runs every combination of the sweep's grid values
and seeded random draws, for every variant (controller), and writes one row per run to
``runs.csv``: the swept values, the variant, the status, the error of a failed run and the metrics
of eq. (34).  Rows are appended as runs finish; an interrupted study is resumed by running the
same command again (finished runs, keyed by a hash of their definition, are not run again).
Runs go to a dask LocalCluster (one single-threaded worker process per core) or to an existing
cluster (--scheduler); the FMUs travel to the workers as bytes, so workers need this package
installed but no file of the client.  docs/sweeps.md describes the sweep file.
Exit codes: 0 the study completed (failed runs are recorded results, not errors), 1 internal
error, 2 config error, 3 FMU error, 5 output not writable, 6 cluster unreachable or unusable,
130 interrupted (SIGINT), 143 terminated (SIGTERM).
"""
import argparse
import atexit
import copy
import csv
import hashlib
import io
import itertools
import json
import logging
import math
import os
import random
import shutil
import signal
import statistics
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import jsonschema
import numpy as np

from . import config, execution, metrics
from .component import FmuFile
from .errors import ConfigError, CosimError, FmuError, OutputError, report_internal
from .recorder import Observer, check_writable

RESULTS_FILE = "runs.csv"
FMUS_FILE = "fmus.json"     # SHA-256 of the FMUs runs.csv was started with
CONNECT_TIMEOUT = "10s"     # to reach an existing dask scheduler
FIXED_COLUMNS = ["status", "error", "steps", "wall_s"]
_NUMBER = {"type": "number"}
_PAIR = {"type": "array", "items": _NUMBER, "minItems": 2, "maxItems": 2}
_TARGETS = {"type": "array", "items": {"type": "string", "pattern": r"^[^.]+\..+$"}, "minItems": 1}
SCHEMA = {
    "type": "object",
    "required": ["system", "parameters"],
    "additionalProperties": False,
    "properties": {
        "$schema": {"type": "string"},
        "name": {"type": "string"},
        "description": {"type": "string"},
        "system": {"type": "string", "description": "system description, relative to this file"},
        "variants": {"type": "array", "items": {"type": "string"}, "minItems": 1, "uniqueItems": True},
        "experiment": {"type": "object", "additionalProperties": False, "properties": {
            "start": _NUMBER, "stop": _NUMBER, "step": {"type": "number", "exclusiveMinimum": 0},
            "algorithm": {"enum": list(config.ALGORITHMS)}, "loop_tolerance": _NUMBER,
            "loop_max_iterations": {"type": "integer", "minimum": 1}}},
        "analysis": {"type": "object"},
        "samples": {"type": "integer", "minimum": 1},
        "seed": {"type": "integer"},
        "parameters": {"type": "object", "minProperties": 1, "additionalProperties": {
            "type": "object", "additionalProperties": False, "properties": {
                "grid": {"oneOf": [
                    {"type": "array", "items": _NUMBER, "minItems": 1},
                    {"type": "object", "additionalProperties": False, "minProperties": 1, "maxProperties": 1,
                     "properties": {"linspace": {"type": "array", "items": _NUMBER, "minItems": 3, "maxItems": 3},
                                    "logspace": {"type": "array", "items": _NUMBER, "minItems": 3,
                                                 "maxItems": 3}}}]},
                "random": {"type": "object", "additionalProperties": False, "minProperties": 1, "maxProperties": 1,
                           "properties": {"uniform": _PAIR, "log_uniform": _PAIR, "normal": _PAIR,
                                          "choice": {"type": "array", "items": _NUMBER, "minItems": 1}}},
                "set": _TARGETS,
                "scale": _TARGETS,
                "label": {"type": "string"},
                "description": {"type": "string"}}}},
    },
}


# --- the sweep file ------------------------------------------------------------------------
@dataclass
class Axis:
    """One swept quantity: its values (a grid, or a distribution to draw from) and what it sets."""
    name: str
    kind: str                  # "grid" or "random"
    values: list = None        # grid values
    distribution: tuple = None  # ("uniform", [a, b]) ...
    mode: str = "set"          # "set": the targets take the value; "scale": value x their nominal value
    targets: list = field(default_factory=list)   # "component.variable" as written (vector names allowed)
    label: str = ""
    log: bool = False          # a log-spaced axis (figures use a log x axis)

    def draw(self, u):
        """The value at quantile u in (0, 1) of the distribution."""
        kind, args = self.distribution
        if kind == "uniform":
            return args[0] + (args[1] - args[0]) * u
        if kind == "log_uniform":
            return math.exp(math.log(args[0]) + (math.log(args[1]) - math.log(args[0])) * u)
        if kind == "normal":
            return statistics.NormalDist(args[0], args[1]).inv_cdf(u)
        return args[min(int(u * len(args)), len(args) - 1)]  # choice


@dataclass
class Sweep:
    path: Path
    name: str
    system_path: Path
    variants: list
    experiment: dict
    analysis: dict
    axes: list
    samples: int
    seed: int
    study: config.Study = None

    @property
    def grid_axes(self):
        return [a for a in self.axes if a.kind == "grid"]

    @property
    def random_axes(self):
        return [a for a in self.axes if a.kind == "random"]


def load(path):
    """Parse and check a sweep file and the system it names; raise ConfigError listing every problem."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"cannot read the sweep file {path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
    problems = _schema_problems(data)
    if problems:
        raise ConfigError(f"{path}: {len(problems)} problem(s) in the sweep file", problems)
    system_path = (path.parent / data["system"]).resolve()
    if not system_path.exists():
        raise ConfigError(f"{path}: $.system: no system description {system_path}; "
                          f"the path is relative to the sweep file")
    study = config.load(system_path)
    axes, problems = [], []
    for name, spec in data["parameters"].items():
        axis, more = _axis(name, spec, f"$.parameters.{name}")
        axes.append(axis)
        problems += more
    variants = data.get("variants") or study.variant_names
    for i, v in enumerate(variants):
        if v not in study.variant_names:
            problems.append(f"$.variants[{i}]: {system_path.name} has no variant '{v}'{config.did_you_mean(v, study.variant_names)}; "
                            f"its variants are {', '.join(study.variant_names)}")
    randoms = [a for a in axes if a.kind == "random"]
    if randoms and "samples" not in data:
        problems.append(f"$: random axes ({', '.join(a.name for a in randoms)}) need \"samples\": the number of draws")
    if not randoms and "samples" in data:
        problems.append("$.samples: there is no random axis to draw samples of; remove \"samples\" or add a \"random\" axis")
    if problems:
        raise ConfigError(f"{path}: {len(problems)} problem(s) in the sweep file", problems)
    analysis = {**(study.data.get("analysis") or {}), **(data.get("analysis") or {})}
    return Sweep(path.resolve(), data.get("name", path.stem), system_path, variants, dict(data.get("experiment") or {}),
                 analysis, axes, int(data.get("samples", 1)), int(data.get("seed", 0)), study)


def _schema_problems(data):
    problems = []
    validator = jsonschema.Draft202012Validator(SCHEMA)
    for error in sorted(validator.iter_errors(data), key=lambda e: list(map(str, e.absolute_path))):
        where = config.json_path(error.absolute_path)
        if error.validator == "additionalProperties" and isinstance(error.instance, dict):
            problems += config.unknown_keys(error, where)
        elif error.validator == "oneOf" and where.endswith(".grid"):
            problems.append(f"{where}: a grid is a list of numbers, {{\"linspace\": [first, last, n]}} or "
                            f"{{\"logspace\": [first, last, n]}} (got {json.dumps(error.instance)[:60]})")
        elif error.validator in ("minProperties", "maxProperties") and where.endswith(".random"):
            problems.append(f"{where}: give exactly one distribution: uniform, log_uniform, normal or choice")
        else:
            problems.append(f"{where}: {error.message}")
    return problems


def _axis(name, spec, where):
    problems = []
    kinds = [k for k in ("grid", "random") if k in spec]
    if len(kinds) != 1:
        return Axis(name, "grid", [0.0]), [f"{where}: give exactly one of \"grid\" (values) or \"random\" "
                                           f"(a distribution)"]
    if "set" in spec and "scale" in spec:
        problems.append(f"{where}: give \"set\" or \"scale\", not both")
    mode = "scale" if "scale" in spec else "set"
    targets = spec.get(mode) or [name]
    if mode == "set" and "set" not in spec and "." not in name:
        problems.append(f"{where}: the axis name '{name}' is not 'component.variable'; name the parameters it sets "
                        f"with \"set\": [\"component.variable\", ...] or \"scale\": [...]")
    axis = Axis(name, kinds[0], mode=mode, targets=list(targets), label=spec.get("label", ""))
    if axis.kind == "grid":
        grid = spec["grid"]
        if isinstance(grid, list):
            axis.values = list(grid)
        else:
            (how, (first, last, n)), = grid.items()
            if n != int(n) or n < 1:
                problems.append(f"{where}.grid.{how}[2]: the number of points must be a whole number >= 1 (got {n})")
                n = 1
            if how == "logspace" and not (first > 0 and last > 0):
                problems.append(f"{where}.grid.logspace: first and last must be > 0 (got {first}, {last})")
                first, last = 1.0, 1.0
            space = np.geomspace if how == "logspace" else np.linspace
            axis.values = [float(v) for v in space(first, last, int(n))]
            axis.log = how == "logspace"
    else:
        (how, args), = spec["random"].items()
        axis.distribution = (how, list(args))
        axis.log = how == "log_uniform"
        if how in ("uniform", "log_uniform") and not args[0] < args[1]:
            problems.append(f"{where}.random.{how}: the lower bound {args[0]} must be below the upper bound {args[1]}")
        if how == "log_uniform" and not args[0] > 0:
            problems.append(f"{where}.random.log_uniform: bounds must be > 0 (got {args[0]})")
        if how == "normal" and not args[1] > 0:
            problems.append(f"{where}.random.normal: the standard deviation must be > 0 (got {args[1]})")
    return axis, problems


# --- the runs of a study ---------------------------------------------------------------------
@dataclass
class RunSpec:
    index: int              # position in the study order
    run_id: str
    variant: str
    point: dict             # axis name -> value
    sample: int             # random draw number, or None
    parameters: dict        # component -> {FMU variable: value}: what this run changes


@dataclass
class Target:
    """One FMU parameter an axis sets, in one variant."""
    component: str
    variable: str
    integer: bool
    nominal: float          # the value the system gives it (None when it has none)


@dataclass
class Plan:
    sweep: Sweep
    runs: list
    bases: dict             # variant -> System as described (with the sweep's experiment)
    files: dict             # variant -> {component: FmuFile}
    joints: int
    metric_columns: list
    units: dict             # axis name -> unit of its first target ("" for a scale factor)
    nominal: dict           # axis name -> the value that leaves the system as described
    warnings: list = field(default_factory=list)   # of the system structures (unconnected inputs ...)

    @property
    def columns(self):
        sample = ["sample"] if self.sweep.random_axes else []
        return ["run_id", "variant"] + [a.name for a in self.sweep.axes] + sample + FIXED_COLUMNS + self.metric_columns

    def system(self, spec):
        """The runnable system of one run: its variant's system with the run's parameters."""
        system = copy.deepcopy(self.bases[spec.variant])
        for comp, values in spec.parameters.items():
            system.components[comp].parameters.update(values)
        return system


def points(sweep):
    """(point, sample number) in study order: the grid's product, each with every random draw.

    Draw k takes one number per random axis, in the file's order, from Python's Mersenne Twister
    (``random.random`` is guaranteed to give the same sequence for a seed on every Python version).
    Every variant gets the same draws: the controllers are compared on the same sampled plants.
    """
    rng = random.Random(sweep.seed)
    draws = []
    for _ in range(sweep.samples if sweep.random_axes else 0):
        draws.append({a.name: _plain(a.draw(rng.random() + 2.0 ** -54)) for a in sweep.random_axes})
    for values in itertools.product(*[a.values for a in sweep.grid_axes]):
        point = {a.name: _plain(v) for a, v in zip(sweep.grid_axes, values)}
        if draws:
            for k, draw in enumerate(draws):
                yield {**point, **draw}, k
        else:
            yield point, None


def _plain(value):
    """Python int or float (not numpy), as JSON and the FMI setters want."""
    value = value.item() if hasattr(value, "item") else value
    return int(value) if isinstance(value, int) and not isinstance(value, bool) else float(value)


def make_plan(sweep):
    """Check every axis against every variant's FMUs and list the runs; raise ConfigError on problems."""
    bases, files, structures = {}, {}, {}
    for variant in sweep.variants:
        bases[variant] = sweep.study.system(variant, sweep.experiment)
        files[variant] = execution.load_files(bases[variant])
        structures[variant] = execution.Run(bases[variant], files[variant]).structure
    problems, targets, units = [], {}, {}
    for axis in sweep.axes:
        for variant in sweep.variants:
            found, unit = _targets(sweep, axis, bases[variant], files[variant], structures[variant], problems)
            targets[variant, axis.name] = found
            units.setdefault(axis.name, unit)
    seen = {}
    for (variant, name), found in targets.items():
        for t in found:
            other = seen.setdefault((variant, t.component, t.variable), name)
            if other != name:
                problems.append(f"{sweep.path.name}: $.parameters: axes '{other}' and '{name}' both set "
                                f"{t.component}.{t.variable}")
    problems = list(dict.fromkeys(problems))
    if problems:
        raise ConfigError(f"{sweep.path}: {len(problems)} problem(s) with the swept parameters", problems)
    runs = []
    for point, sample in points(sweep):
        for variant in sweep.variants:
            parameters = {}
            for axis in sweep.axes:
                for t in targets[variant, axis.name]:
                    value = point[axis.name] * t.nominal if axis.mode == "scale" else point[axis.name]
                    parameters.setdefault(t.component, {})[t.variable] = int(value) if t.integer else float(value)
            runs.append(RunSpec(len(runs), run_id(bases[variant], parameters), variant, point, sample, parameters))
    unique = _first_of_each(runs)
    repeats = [f"{len(runs) - len(unique)} run(s) repeat an identical run (repeated values?); each is run once"
               ] if len(unique) < len(runs) else []
    runs = [RunSpec(i, r.run_id, r.variant, r.point, r.sample, r.parameters) for i, r in enumerate(unique)]
    nominal = {}
    for axis in sweep.axes:
        first = [found[0] for (v, name), found in targets.items() if name == axis.name and found]
        value = 1.0 if axis.mode == "scale" else (first[0].nominal if first else None)
        if value is not None:
            nominal[axis.name] = value
    analysis = sweep.analysis
    joints = 0
    if analysis.get("position"):
        joints = len(structures[sweep.variants[0]].resolve(analysis["position"], "$.analysis.position", []))
    warnings = sorted({w for st in structures.values() for w in st.warnings}) + repeats
    return Plan(sweep, runs, bases, files, joints, metric_columns(analysis, joints), units, nominal, warnings)


def _first_of_each(runs):
    """The runs without repeats of an identical run (same id), in order."""
    seen = set()
    return [r for r in runs if not (r.run_id in seen or seen.add(r.run_id))]


def _targets(sweep, axis, system, files, structure, problems):
    """The parameters an axis sets in one variant, and the unit of the first; problems are appended."""
    where = f"{sweep.path.name}: $.parameters.{axis.name}"
    found, unit = [], ""
    values = axis.values if axis.kind == "grid" else (axis.distribution[1] if axis.distribution[0] == "choice" else None)
    for ref in axis.targets:
        comp = ref.split(".", 1)[0]
        if comp not in system.components:
            problems.append(f"{where}: variant '{system.variant}' has no component '{comp}' (for '{ref}'); "
                            f"leave '{system.variant}' out of \"variants\" or sweep another parameter")
            continue
        for comp, var in structure.resolve(ref, where, problems):
            v = files[comp].variables[var]
            nominal = _base(system, files, comp, var)
            if v.causality != "parameter" or v.variability not in ("fixed", "tunable"):
                problems.append(f"{where}: {comp}.{var} is a {v.variability} {v.causality}, not a parameter "
                                f"that can be set before a run")
            elif v.type not in ("Real", "Integer"):
                problems.append(f"{where}: {comp}.{var} is {v.type}; only Real and Integer parameters are swept")
            elif v.type == "Integer" and (values is None or any(float(x) != int(x) for x in values)):
                problems.append(f"{where}: {comp}.{var} is an Integer; give whole-number grid values "
                                f"or a \"choice\" of whole numbers")
            elif axis.mode == "scale" and nominal is None:
                problems.append(f"{where}: {comp}.{var} has no nominal value to scale; use \"set\"")
            if not found:
                unit = "" if axis.mode == "scale" else (v.unit or "")
            found.append(Target(comp, var, v.type == "Integer", nominal))
    return found, unit


def _base(system, files, comp, var):
    """The nominal value of a parameter: the system's, else the FMU's start value."""
    value = system.components[comp].parameters.get(var)
    if value is None:
        start = files[comp].variables[var].start
        value = float(start) if start not in (None, "") else None
    return value


def run_id(system, parameters=None):
    """A hash of everything that defines a run except the FMU binaries: the variant, every component's
    FMU name and parameters (with ``parameters``, {component: {variable: value}}, applied), the
    connections, the experiment and the recorded variables.  Paths are left out: a moved project
    keeps its ids."""
    exp, parameters = system.experiment, parameters or {}
    definition = {
        "variant": system.variant,
        "components": {n: [c.fmu if c.builtin is not None else Path(c.fmu).name,
                           sorted({**c.parameters, **parameters.get(n, {})}.items()), sorted(c.aliases.items())]
                       for n, c in sorted(system.components.items())},
        "connections": [[c.source, c.target, c.factor, c.offset] for c in system.connections],
        "experiment": [exp.start, exp.stop, exp.step, exp.algorithm, exp.loop_tolerance, exp.loop_max_iterations],
        "record": [system.record, system.decimation],
    }
    text = json.dumps(definition, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def metric_columns(analysis, joints):
    """Result columns of the metrics of cosim.metrics, per joint."""
    if not analysis.get("position") or not analysis.get("reference"):
        return []
    keys = ["rms", "max_error"] + (["torque_tv"] if analysis.get("torque") else [])
    if analysis.get("estimate") and analysis.get("disturbance"):
        keys += ["observer_steps", "observer_response_time", "observer_overshoot_percent"]
    return [f"{k}[{j}]" for k in keys for j in range(1, joints + 1)]


# --- one run: anywhere, in-process or on a worker ----------------------------------------------
class MetricsObserver(Observer):
    """Keeps the samples of a run in memory and computes the metrics of cosim.metrics at its end."""

    def __init__(self, analysis):
        self.analysis = analysis
        self.values = {}

    def start(self, columns, n_samples):
        self.columns = ["time"] + list(columns)
        self.data = np.empty((n_samples, len(self.columns)))
        self.n = 0

    def sample(self, k, row):
        self.data[k] = row
        self.n = k + 1

    def end(self, status):
        if status == "ok" and self.analysis.get("position") and self.analysis.get("reference"):
            import pandas as pd

            frame = pd.DataFrame(self.data[:self.n], columns=self.columns)
            for m in metrics.tracking(frame, self.analysis):
                j = m.pop("joint")
                self.values.update({f"{k}[{j}]": v for k, v in m.items()})
            for m in metrics.observer(frame, self.analysis):
                j = m.pop("joint")
                self.values.update({f"observer_{k}[{j}]": v for k, v in m.items()})
        self.data = None


def execute(system, files, analysis):
    """Run one system and return its result row {status, error, steps, wall_s, metrics...}.

    A failure of any kind is a row, never an exception: only a signal stopping the run raises _Stop.
    """
    t0 = time.perf_counter()
    observer = MetricsObserver(analysis)
    try:
        result = execution.Run(system, files).execute([observer])
        status, steps, error = result.status, result.samples, one_line(result.error) if result.error else ""
        if status == "interrupted":
            raise _Stop(result.error.exit_code)
    except CosimError as exc:
        status, steps, error = "failed", 0, one_line(exc)
    except Exception as exc:  # noqa: BLE001 - a bug here or in a library: recorded, the study goes on
        status, steps, error = "failed", 0, "internal error: " + one_line(exc)
    return {"status": status, "error": error, "steps": steps, "wall_s": round(time.perf_counter() - t0, 4),
            **observer.values}


def one_line(exc):
    """The error of a failed run as one line: message and the FMU's log, whitespace collapsed."""
    if isinstance(exc, CosimError):
        text = f"{exc.kind}: {exc}" + (" " + " | ".join(map(str, exc.problems)) if exc.problems else "")
    else:
        text = f"{type(exc).__name__}: {exc}"
    text = " ".join(text.split())
    return text if len(text) <= 500 else text[:497] + "..."


class _Stop(BaseException):
    """A signal stopped the study; ``exit_code`` is 130 (SIGINT) or 143 (SIGTERM)."""

    def __init__(self, exit_code):
        super().__init__(exit_code)
        self.exit_code = exit_code


@dataclass
class FmuBundle:
    """The FMU archives of a study as bytes, keyed by their SHA-256: what workers receive."""
    blobs: dict
    names: dict


def bundle(plan):
    """The bundle of every FMU the plan uses, and per variant {component: key}."""
    blobs, names, keys = {}, {}, {}
    for variant, files in plan.files.items():
        keys[variant] = {}
        for comp, f in files.items():
            data = f.path.read_bytes()
            key = hashlib.sha256(data).hexdigest()
            blobs[key], names[key] = data, f.path.name
            keys[variant][comp] = key
    return FmuBundle(blobs, names), keys


_WORKER_FILES = {}   # FMU key -> FmuFile, extracted once per worker process
_WORKER_MODELS = {}  # model identifier -> FMU key loaded under it in this process


def worker_files(keys, fmus):
    """The FmuFiles of a run in this process, written from the bundle's bytes (never the client's paths).

    A pythonfmu FMU imports its script into the process by module name, so a second build of the
    same model in one process would silently run the first build's code: that is refused.
    """
    for key in set(keys.values()) - set(_WORKER_FILES):
        folder = Path(tempfile.mkdtemp(prefix="cosim_sweep_"))
        atexit.register(shutil.rmtree, folder, True)
        archive = folder / fmus.names[key]
        archive.write_bytes(fmus.blobs[key])
        fmu = FmuFile(archive)
        model = (fmu.md.coSimulation or fmu.md.modelExchange).modelIdentifier
        if _WORKER_MODELS.setdefault(model, key) != key:
            raise FmuError(f"this worker process already ran another build of {fmus.names[key]} (model "
                           f"'{model}'); a process runs one build of a pythonfmu model: restart the "
                           f"workers (Client.restart()) after rebuilding FMUs")
        _WORKER_FILES[key] = fmu
    return {comp: _WORKER_FILES[key] for comp, key in keys.items()}


def run_on_worker(system, keys, fmus, analysis):
    """The task a worker executes: one run from the FMU bytes; every failure becomes a result row."""
    try:
        files = worker_files(keys, fmus)
    except CosimError as exc:
        return {"status": "failed", "error": one_line(exc), "steps": 0, "wall_s": 0.0}
    try:
        return execute(system, files, analysis)
    except _Stop:
        return {"status": "failed", "error": "a signal stopped the run on its worker", "steps": 0, "wall_s": 0.0}


# --- executors: where runs happen ---------------------------------------------------------------
class SerialExecutor:
    """Runs one after another in this process: the reference the cluster must reproduce."""

    name = "serial (in-process)"

    def __init__(self, plan):
        self.plan = plan

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def results(self, runs):
        for spec in runs:
            yield spec, execute(self.plan.system(spec), self.plan.files[spec.variant], self.plan.sweep.analysis)


class DaskExecutor:
    """Runs on dask.distributed: a LocalCluster of single-threaded worker processes, or a scheduler."""

    def __init__(self, plan, scheduler=None, workers=None):
        self.plan, self.scheduler, self.workers = plan, scheduler, workers
        self.cluster = self.client = None

    def __enter__(self):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ClusterError("dask.distributed is not installed: pip install \"dask[distributed]\", "
                               "or run with --serial") from None
        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ClusterError(f"cannot reach the dask scheduler at {self.scheduler}: {one_line(exc)}; "
                                   f"start one with 'dask scheduler' (workers: 'dask worker {self.scheduler}') "
                                   f"or leave out --scheduler for a local cluster") from None
            self._check_workers()
            self.name = f"dask scheduler {self.scheduler}"
        else:
            n = self.workers or os.cpu_count() or 1
            # processes: each pythonfmu FMU runs inside its host's Python interpreter, so every
            # worker gets an interpreter of its own; one thread, as FMU instances are not thread-safe.
            # Worker processes start with SIGINT ignored (the setting is inherited): Ctrl-C in the
            # terminal reaches the whole process group, and only the client should act on it.
            try:
                previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            except ValueError:  # not the main thread
                previous = None
            try:
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                            dashboard_address=":0", silence_logs=logging.CRITICAL)
            finally:
                if previous is not None:
                    signal.signal(signal.SIGINT, previous)
            self.client = Client(self.cluster)
            self.name = f"dask LocalCluster, {n} worker process(es)"
        fmus, self.keys = bundle(self.plan)
        self.fmus = self.client.scatter(fmus, broadcast=True)
        return self

    def _check_workers(self):
        import importlib.util

        info = self.client.scheduler_info()
        if not info.get("workers"):
            raise ClusterError(f"the dask scheduler at {self.scheduler} has no workers; start some with "
                               f"'dask worker {self.scheduler}'")
        for module in ("cosim", "fmpy", "pythonfmu"):
            found = self.client.run(importlib.util.find_spec, module)
            missing = sorted(w for w, spec in found.items() if spec is None)
            if missing:
                raise ClusterError(f"worker(s) {', '.join(missing)} cannot import '{module}': install this project "
                                   f"on every worker (pip install <this project>); the FMUs are sent to them")

    def __exit__(self, *exc):
        for closable in (self.client, self.cluster):
            if closable is not None:
                try:
                    closable.close()
                except Exception:  # noqa: BLE001 - closing after Ctrl-C may find things half gone
                    pass
        return False

    def results(self, runs):
        from dask.distributed import as_completed

        analysis = self.plan.sweep.analysis
        futures = {}
        for spec in runs:
            future = self.client.submit(run_on_worker, self.plan.system(spec), self.keys[spec.variant], self.fmus, analysis,
                                        key=f"cosim-run-{spec.run_id}", pure=False)
            futures[future.key] = (future, spec)
        try:
            for future in as_completed([f for f, _ in futures.values()]):
                _, spec = futures.pop(future.key)
                try:
                    row = future.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the FMU crashed its process
                    row = {"status": "failed", "error": "worker lost: " + one_line(exc), "steps": 0, "wall_s": 0.0}
                yield spec, row
        finally:
            if futures:
                self.client.cancel([f for f, _ in futures.values()])


class ClusterError(CosimError):
    """The dask cluster cannot be reached or used."""

    exit_code = 6
    kind = "cluster error"


# --- the results file ----------------------------------------------------------------------------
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


# --- progress -----------------------------------------------------------------------------------
class RunProgress:
    """A one-line progress bar over runs on stderr, refreshed at most every 0.2 s."""

    def __init__(self, total, already, stream=None, enabled=True):
        self.total, self.done, self.failed, self.new = total, already, 0, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.live = enabled and self.stream.isatty()   # a log file gets the last line only
        self.t0 = time.perf_counter()
        self._last = 0.0
        self.show(force=True)

    def update(self, status):
        self.done += 1
        self.new += 1
        self.failed += status != "ok"
        self.show()

    def show(self, force=False, end=""):
        now = time.perf_counter()
        if not self.enabled or (not force and (not self.live or now - self._last < 0.2)):
            return
        if not self.live and not end:
            return
        self._last = now
        elapsed = now - self.t0
        left = (self.total - self.done) * elapsed / self.new if self.new else math.nan
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac)
        eta = f", ~{left:.0f} s left" if left == left and self.done < self.total else ""
        self.stream.write(f"\rruns [{bar:<30s}] {self.done}/{self.total}"
                          + (f" ({self.failed} failed)" if self.failed else "") + f"  {elapsed:.1f} s{eta}   " + end)
        self.stream.flush()

    def close(self):
        self.show(force=True, end="\n")


# --- the study ----------------------------------------------------------------------------------
@dataclass
class Outcome:
    planned: int
    skipped: int           # finished before this call (resume)
    ran: int
    failed: int
    complete: bool
    exit_code: int = 0
    warnings: list = field(default_factory=list)


def fmu_digests(plan):
    """{FMU file name: SHA-256} of every FMU the plan uses."""
    return {f.path.name: hashlib.sha256(f.path.read_bytes()).hexdigest()
            for files in plan.files.values() for f in files.values()}


def _fmu_warnings(out, plan, resumed):
    """Record the FMUs a new results file is started with; on resume, say which ones changed since."""
    path, now = out / FMUS_FILE, fmu_digests(plan)
    if not resumed or not path.exists():
        path.write_text(json.dumps(now, indent=1, sort_keys=True) + "\n")
        return []
    before = json.loads(path.read_text())
    changed = sorted(n for n in set(before) | set(now) if before.get(n) != now.get(n))
    if not changed:
        return []
    return [f"{', '.join(changed)} changed since the runs in {out / RESULTS_FILE} were made ({path}); finished "
            f"runs are kept as they are: use another -o, or delete the folder, to run them with these FMUs"]


def run_plan(plan, out, executor, retry_failed=False, progress=True, log=None):
    """Run the plan's unfinished runs with ``executor``, appending rows to out/runs.csv.

    ``log(message)`` receives the warnings before the runs start (default: print to stderr)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log = log or (lambda message: print(f"warning: {message}", file=sys.stderr))
    results = ResultsFile(out / RESULTS_FILE, plan.columns)
    warnings = _fmu_warnings(out, plan, bool(results.done))
    if results.dropped:
        warnings.append(f"{results.dropped} row(s) of {out / RESULTS_FILE} were cut short (a hard kill?) and are "
                        f"dropped; those runs are done again")
    for w in warnings:
        log(w)
    try:
        planned = {r.run_id for r in plan.runs}
        if retry_failed:
            results.forget([i for i, r in results.done.items() if r["status"] != "ok" and i in planned])
        todo = [r for r in plan.runs if r.run_id not in results.done]
        skipped = len(plan.runs) - len(todo)
        bar = RunProgress(len(plan.runs), skipped, enabled=progress)
        failed, exit_code = 0, 0
        if todo:
            try:
                with executor:
                    for spec, row in executor.results(todo):
                        results.append({"run_id": spec.run_id, "variant": spec.variant, **spec.point,
                                        "sample": spec.sample, **row})
                        failed += row["status"] != "ok"
                        bar.update(row["status"])
            except _Stop as stop:
                exit_code = stop.exit_code
            except KeyboardInterrupt:
                exit_code = 130
        bar.close()
        complete = all(r.run_id in results.done for r in plan.runs)
        if complete:
            results.finish([r.run_id for r in plan.runs])
        return Outcome(len(plan.runs), skipped, bar.new, failed, complete, exit_code, warnings)
    finally:
        results.close()


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m cosim.sweep", description=__doc__.split("\n\n")[0],
                                epilog="Exit codes: 0 study complete (failed runs are recorded), 1 internal error, "
                                       "2 config error, 3 FMU error, 5 output not writable, 6 cluster error, "
                                       "130 SIGINT, 143 SIGTERM.")
    p.add_argument("sweep", help="JSON sweep file (see docs/sweeps.md)")
    p.add_argument("-o", "--output", help="output folder (default: results/<sweep file name>/ next to the sweep file)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing dask cluster, e.g. tcp://host:8786")
    where.add_argument("--serial", action="store_true", help="run in this process, one after another (no dask)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster (default: cores)")
    p.add_argument("--retry-failed", action="store_true", help="run the runs recorded as failed again")
    p.add_argument("--validate", action="store_true", help="check the sweep, the system and the FMUs; run nothing")
    p.add_argument("--figures-only", action="store_true", help="draw the figures from runs.csv; run nothing")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show Python tracebacks of internal errors")
    args = p.parse_args(argv)
    if args.workers is not None and (args.workers < 1 or args.scheduler or args.serial):
        p.error("--workers N needs N >= 1 and applies to the local cluster only")
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    previous = signal.signal(signal.SIGTERM, _raise_stop)
    try:
        return run_study(args)
    except CosimError as exc:
        print(exc.report(), file=sys.stderr)
        return exc.exit_code
    except (KeyboardInterrupt, _Stop) as exc:
        print("\ninterrupted before the runs started; nothing was run", file=sys.stderr)
        return getattr(exc, "exit_code", 130)
    except Exception as exc:  # noqa: BLE001 - a bug of ours
        return report_internal(exc, args.debug)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _raise_stop(signum, frame):
    raise _Stop(143)


def run_study(args):
    sweep = load(args.sweep)
    out = Path(args.output) if args.output else sweep.path.parent / "results" / sweep.path.stem
    plan = make_plan(sweep)
    for w in plan.warnings:
        print(f"warning: {w}", file=sys.stderr)
    if args.figures_only:
        return _figures(plan, out)
    if args.validate:
        sizes = " x ".join([f"{len(a.values)} {a.name}" for a in sweep.grid_axes]
                           + ([f"{sweep.samples} samples"] if sweep.random_axes else [])
                           + [f"{len(sweep.variants)} variant(s)"])
        print(f"{sweep.path.name}: valid; {len(plan.runs)} runs ({sizes}), "
              f"{next(iter(plan.bases.values())).experiment.n_steps} steps each; results would go to {out / RESULTS_FILE}")
        return 0
    check_writable(out)
    if args.serial:
        executor = SerialExecutor(plan)
    else:
        executor = DaskExecutor(plan, args.scheduler, args.workers)
    t0 = time.perf_counter()
    outcome = run_plan(plan, out, executor, args.retry_failed, progress=not args.quiet)
    wall = time.perf_counter() - t0
    print(f"\n{sweep.path.name}: {outcome.ran} run(s) in {wall:.1f} s on {getattr(executor, 'name', 'dask')}"
          + (f", {outcome.skipped} finished earlier (resumed)" if outcome.skipped else "")
          + f"; results in {out / RESULTS_FILE}")
    if not outcome.complete:
        left = outcome.planned - outcome.skipped - outcome.ran
        print(f"interrupted: {left} of {outcome.planned} runs not done; every finished run is in "
              f"{out / RESULTS_FILE}; run the same command again to resume", file=sys.stderr)
        return outcome.exit_code or 130
    summary(plan, out)
    if not args.no_figures:
        _figures(plan, out)
    return 0


def summary(plan, out):
    """Per variant: runs, failures and the spread of the RMS error over the study; the commonest errors."""
    frame = read_results(out / RESULTS_FILE)
    frame = frame[frame["run_id"].isin({r.run_id for r in plan.runs})]
    rms = [c for c in plan.metric_columns if c.startswith("rms[")]
    print(f"  {'variant':12s} {'runs':>5s} {'failed':>6s}" + "".join(f" {c + ' min/median/max [rad]':>36s}" for c in rms))
    for variant in plan.sweep.variants:
        rows = frame[frame["variant"] == variant]
        ok = rows[rows["status"] == "ok"]
        cells = ""
        for c in rms:
            v = ok[c].astype(float)
            cells += (f" {v.min():11.3e} {v.median():11.3e} {v.max():11.3e} " if len(v) else f" {'-':>36s}")
        print(f"  {variant:12s} {len(rows):5d} {int((rows['status'] != 'ok').sum()):6d}{cells}")
    errors = Counter(frame.loc[frame["status"] != "ok", "error"])
    for text, n in errors.most_common(3):
        print(f"  {n} run(s) failed with: {text}")


def _figures(plan, out):
    from . import sweep_figures

    path = out / RESULTS_FILE
    if not path.exists():
        raise OutputError(f"no results to draw: {path} does not exist; run the sweep first")
    frame = read_results(path)
    made = sweep_figures.all_figures(plan, frame[frame["run_id"].isin({r.run_id for r in plan.runs})], out)
    for f in made:
        print(f"  figure: {f}")
    return 0


def cli():
    """The command: ``main()``, then leave without finalizing the interpreter, where a pythonfmu
    library loaded by serial runs can abort the process (see cosim.component.leave_process)."""
    from .component import leave_process

    leave_process(main())


if __name__ == "__main__":
    cli()
