"""The sweep file: its schema (``cosim/description/schema/sweep.schema.json``, whose experiment and analysis
blocks are the system description's own definitions), its axes, and loading it with every
problem reported at once."""
import json
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..description import config, merge
from ..errors import ConfigError, did_you_mean
from ..results.analysis import select

SCHEMA_PATH = Path(__file__).resolve().parent.parent / "description" / "schema" / "sweep.schema.json"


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
    repeated: int = 0          # grid values given more than once (each runs once)
    replicate: bool = False    # a perturbation of the sweep's replicates (not a quantity studied)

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
    analysis: object           # cosim.results.analysis.Selected, or None: rows without metrics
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

    @property
    def replicates(self):
        """Replicates per grid point (``samples`` draws of the replicate axes), or 0 without them."""
        return self.samples if any(a.replicate for a in self.axes) else 0


def perturbation_axes(system, perturb, relative, where, replicate=False):
    """(axes, problems): one random axis per element of each parameter named in ``perturb``
    ("component.variable", a vector name for all its elements), that scales the element by 1 + u, u
    uniform in [-relative, relative] and drawn for each element independently.  Only elements the
    system description gives a value are perturbed; ``where`` names ``perturb`` in messages."""
    axes, problems = [], []
    for i, target in enumerate(perturb):
        comp, _, var = target.partition(".")
        given = system.components[comp].parameters if comp in system.components else {}
        elements = sorted((n for n in given if n == var or n.startswith(var + "[")), key=_element_order)
        if not elements:
            problems.append(f"{where}[{i}]: '{target}' has no value in the system description; give it in "
                            f"$.components.{comp}.parameters")
        axes += [Axis(f"{comp}.{name}", "random", distribution=("uniform", [1.0 - relative, 1.0 + relative]),
                      mode="scale", targets=[f"{comp}.{name}"], label=f"{comp}.{name} / nominal", replicate=replicate)
                 for name in elements]
    return axes, problems


def _element_order(name):
    return int(name[name.index("[") + 1:-1].split(",")[0]) if "[" in name else 0


def load(path):
    """Parse and check a sweep file and the system it names; raise ConfigError listing every problem."""
    path = Path(path)
    data, problems = config.read_json(path, "sweep file")
    problems += config.schema_problems(data, schema(), _hint)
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
            problems.append(f"$.variants[{i}]: {system_path.name} has no variant '{v}'{did_you_mean(v, study.variant_names)}; "
                            f"its variants are {', '.join(study.variant_names)}")
    randoms = [a for a in axes if a.kind == "random"]
    if randoms and "samples" not in data:
        problems.append(f"$: random axes ({', '.join(a.name for a in randoms)}) need \"samples\": the number of draws")
    if not randoms and "samples" in data:
        problems.append("$.samples: there is no random axis to draw samples of; remove \"samples\" or add a \"random\" axis")
    samples, seed, replicates = int(data.get("samples", 1)), int(data.get("seed", 0)), data.get("replicates")
    if replicates and randoms:
        problems.append("$.replicates: a sweep with random axes samples already; give \"replicates\" to a grid sweep "
                        "only (or make the perturbation a random axis)")
    elif replicates and not problems:
        more, wrong = perturbation_axes(study.system(variants[0]), replicates["perturb"], replicates["relative"],
                                        "$.replicates.perturb", replicate=True)
        axes, problems = axes + more, wrong
        samples, seed = int(replicates["samples"]), int(replicates.get("seed", seed))
    if problems:
        raise ConfigError(f"{path}: {len(problems)} problem(s) in the sweep file", problems)
    analysis = select(merge.analysis(study.data.get("analysis"), data.get("analysis")),
                      f"{path} (over the $.analysis of {system_path.name})" if data.get("analysis") else system_path)
    return Sweep(path.resolve(), data.get("name", path.stem), system_path, variants, dict(data.get("experiment") or {}),
                 analysis, axes, samples, seed, study)


def schema():
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def _hint(error, where):
    if error.validator == "oneOf" and where.endswith(".grid"):
        return (f"{where}: a grid is a list of numbers, {{\"linspace\": [first, last, n]}} or "
                f"{{\"logspace\": [first, last, n]}} (got {json.dumps(error.instance)[:60]})")
    if error.validator in ("minProperties", "maxProperties") and where.endswith(".random"):
        return f"{where}: give exactly one distribution: uniform, log_uniform, normal or choice"
    return None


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
        if len(set(axis.values)) < len(axis.values):   # each grid point runs once
            axis.repeated = len(axis.values) - len(set(axis.values))
            axis.values = list(dict.fromkeys(axis.values))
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


