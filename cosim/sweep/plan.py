"""The plan of a study: every run (variant x grid point x random draw), checked against the FMUs
of every variant before anything runs, each with a deterministic id.

The runs are never held in memory: ``Plan.runs`` makes them one at a time, in study order, from
the axes (a study of 10^6 runs is planned and resumed in a few tens of MB), and a run's system is
its variant's system with the run's parameters, built when the run starts.
"""
import copy
import hashlib
import itertools
import json
import random
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import ConfigError
from ..fmi.loader import load_fmus
from ..run import execution
from .spec import Sweep

#: The columns of a run's result row before its metrics (the analysis names those: its ``columns``).
RUN_COLUMNS = ["status", "error", "steps", "wall_s"]
PACING = ("real_time", "overrun", "max_lateness")   # experiment settings that change no result: not in run ids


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


class Runs:
    """The runs of a plan as a sequence made on demand: iterating makes each RunSpec in study order."""

    def __init__(self, sweep, variants, targets, digests):
        self.sweep, self.variants, self.targets, self.digests = sweep, variants, targets, digests
        # identical runs can only come from a choice axis (random draws that repeat); grid values are unique
        self.may_repeat = any(a.kind == "random" and a.distribution[0] == "choice" for a in sweep.axes)
        self._length = None

    def __iter__(self):
        seen = set() if self.may_repeat else None
        index = 0
        for point, sample in points(self.sweep):
            for variant in self.variants:
                parameters = {}
                for axis in self.sweep.axes:
                    for t in self.targets[variant, axis.name]:
                        value = point[axis.name] * t.nominal if axis.mode == "scale" else point[axis.name]
                        parameters.setdefault(t.component, {})[t.variable] = int(value) if t.integer else float(value)
                rid = _run_id(self.digests[variant], parameters)
                if seen is not None:
                    if rid in seen:
                        continue
                    seen.add(rid)
                yield RunSpec(index, rid, variant, point, sample, parameters)
                index += 1

    def __len__(self):
        if self._length is None:
            self._length = (sum(1 for _ in self) if self.may_repeat else
                            _product(len(a.values) for a in self.sweep.grid_axes)
                            * (self.sweep.samples if self.sweep.random_axes else 1) * len(self.variants))
        return self._length

    def __getitem__(self, item):
        if isinstance(item, slice):
            return list(itertools.islice(self, item.start, item.stop, item.step))
        return next(itertools.islice(self, item, None))

    @property
    def repeats(self):
        """The number of runs left out because they repeat an identical run (repeated values)."""
        given = _product(len(a.values) + a.repeated for a in self.sweep.grid_axes)
        return given * (self.sweep.samples if self.sweep.random_axes else 1) * len(self.variants) - len(self)


def _product(numbers):
    result = 1
    for n in numbers:
        result *= n
    return result


@dataclass
class Plan:
    sweep: Sweep
    runs: Runs
    bases: dict             # variant -> System as described (with the sweep's experiment)
    files: dict             # variant -> {component: FmuFile}
    metric_columns: list    # of the analysis (cosim.results.analysis), after RUN_COLUMNS
    units: dict             # axis name -> unit of its first target ("" for a scale factor)
    nominal: dict           # axis name -> the value that leaves the system as described
    warnings: list = field(default_factory=list)   # of the system structures (unconnected inputs ...)

    @property
    def columns(self):
        sample = ["sample"] if self.sweep.random_axes else []
        return ["run_id", "variant"] + [a.name for a in self.sweep.axes] + sample + RUN_COLUMNS + self.metric_columns

    def system(self, spec):
        """The runnable system of one run: its variant's system with the run's parameters."""
        return with_parameters(self.bases[spec.variant], spec.parameters)


def with_parameters(base, parameters):
    """A copy of the system ``base`` with ``parameters`` ({component: {variable: value}}) set."""
    system = copy.deepcopy(base)
    for comp, values in parameters.items():
        system.components[comp].parameters.update(values)
    return system


def points(sweep):
    """(point, sample number) in study order: the grid's product, each with every random draw.

    Draw k takes one number per random axis, in the file's order, from Python's Mersenne Twister
    (``random.random`` is guaranteed to give the same sequence for a seed on every Python version).
    Every variant gets the same draws: the controllers are compared on the same sampled plants.
    """
    for values in itertools.product(*[a.values for a in sweep.grid_axes]):
        point = {a.name: _plain(v) for a, v in zip(sweep.grid_axes, values)}
        if sweep.random_axes:
            rng = random.Random(sweep.seed)        # the same draws at every grid point, made as needed
            for k in range(sweep.samples):
                yield {**point, **{a.name: _plain(a.draw(rng.random() + 2.0 ** -54)) for a in sweep.random_axes}}, k
        else:
            yield point, None


def _plain(value):
    """Python int or float (not numpy), as JSON and the FMI setters want."""
    value = value.item() if hasattr(value, "item") else value
    return int(value) if isinstance(value, int) and not isinstance(value, bool) else float(value)


def make_plan(sweep):
    """Check every axis against every variant's FMUs and list the runs; raise ConfigError on problems."""
    bases, files, runs = {}, {}, {}
    for variant in sweep.variants:
        bases[variant] = sweep.study.system(variant, sweep.experiment)
        if bases[variant].experiment.real_time:   # many runs at once: pacing them would measure nothing
            print(f"warning: {variant}: real time (experiment.real_time) is ignored by sweeps and ensembles: "
                  f"their runs go as fast as they can", file=sys.stderr)
            bases[variant].experiment.real_time = None
        files[variant] = load_fmus(bases[variant])
        runs[variant] = execution.Run(bases[variant], files[variant])
    structures = {variant: run.structure for variant, run in runs.items()}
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
    planned = Runs(sweep, sweep.variants, targets, {v: _definition_digest(bases[v]) for v in sweep.variants})
    repeats = [f"{planned.repeats} run(s) repeat an identical run (repeated values?); each is run once"
               ] if planned.repeats else []
    nominal = {}
    for axis in sweep.axes:
        first = [found[0] for (v, name), found in targets.items() if name == axis.name and found]
        value = 1.0 if axis.mode == "scale" else (first[0].nominal if first else None)
        if value is not None:
            nominal[axis.name] = value
    analysis = sweep.analysis
    columns = (list(analysis.plugin.columns(analysis.settings, list(runs.values())))
               if analysis and analysis.supports("columns") else [])
    warnings = sorted({w for st in structures.values() for w in st.warnings}) + repeats
    return Plan(sweep, planned, bases, files, columns, units, nominal, warnings)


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
            nominal = _base(structure, files, comp, var)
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


def _base(structure, files, comp, var):
    """The nominal value of a parameter: the system's, else the FMU's start value."""
    value = structure.start_values[comp].get(var)
    if value is None:
        start = files[comp].variables[var].start
        value = float(start) if start not in (None, "") else None
    return value


def run_id(system, parameters=None):
    """A hash of everything that defines a run except the FMU binaries: the variant, every component's
    FMU name and parameters, the connections, the experiment and the recorded variables, with
    ``parameters`` ({component: {variable: value}}) applied.  Paths are left out: a moved project
    keeps its ids."""
    return _run_id(_definition_digest(system), parameters or {})


def _definition_digest(system):
    """SHA-256 of a system's definition (computed once per variant; a run adds its parameters)."""
    exp = system.experiment
    definition = {
        "variant": system.variant,
        "components": {n: [c.fmu if c.builtin is not None else Path(c.fmu or c.table).name, sorted(c.parameters.items()),
                           sorted(c.aliases.items())]
                          + ([sorted((k, Path(v).name) for k, v in c.options.items())] if c.options else [])
                       for n, c in sorted(system.components.items())},
        "connections": [[c.source, c.target, c.factor, c.offset] for c in system.connections],
        "experiment": {k: v for k, v in asdict(exp).items() if k not in PACING},
        "record": [system.record, system.decimation],
    }
    return hashlib.sha256(json.dumps(definition, sort_keys=True, separators=(",", ":")).encode())


def _run_id(digest, parameters):
    h = digest.copy()
    h.update(repr(sorted((c, sorted(v.items())) for c, v in parameters.items())).encode())
    return h.hexdigest()[:16]
