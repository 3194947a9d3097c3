"""The plan of a study: every run (variant x grid point x random draw), checked against the FMUs
of every variant before anything runs, each with a deterministic id."""
import copy
import hashlib
import itertools
import json
import random
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .. import execution, metrics
from ..errors import ConfigError
from ..loader import load_fmus
from .spec import Sweep

#: The columns of a run's result row before its metrics (cosim.metrics names those).
RUN_COLUMNS = ["status", "error", "steps", "wall_s"]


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
        return ["run_id", "variant"] + [a.name for a in self.sweep.axes] + sample + RUN_COLUMNS + self.metric_columns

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
        files[variant] = load_fmus(bases[variant])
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
    return Plan(sweep, runs, bases, files, joints, metrics.metric_columns(analysis, joints), units, nominal, warnings)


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
    FMU name and parameters (with ``parameters``, {component: {variable: value}}, applied), the
    connections, the experiment and the recorded variables.  Paths are left out: a moved project
    keeps its ids."""
    exp, parameters = system.experiment, parameters or {}
    definition = {
        "variant": system.variant,
        "components": {n: [c.fmu if c.builtin is not None else Path(c.fmu).name,
                           sorted({**c.parameters, **parameters.get(n, {})}.items()), sorted(c.aliases.items())]
                          + ([sorted((k, Path(v).name) for k, v in c.options.items())] if c.options else [])
                       for n, c in sorted(system.components.items())},
        "connections": [[c.source, c.target, c.factor, c.offset] for c in system.connections],
        "experiment": asdict(exp),
        "record": [system.record, system.decimation],
    }
    text = json.dumps(definition, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]
