"""Read a JSON system description and check it: every problem at once, each with its JSON path.

The format is described by ``schema/system.schema.json``; a description may instead extend another one with
what differs from it (``schema/extension.schema.json``; the merge rules are ``merge``'s).  What needs the
FMUs themselves (variable names, causalities, units) is checked later, in ``system``.
"""
import copy
import json
import math
import os
from dataclasses import dataclass, field, fields
from pathlib import Path


from ..errors import ConfigError, did_you_mean
from ..fmi.loader import BUILTIN_PREFIX
from . import bounded, checks, merge, valid_cache
from .jsonfile import json_path, read_json, unknown_keys  # noqa: F401 (the sweep and SSP use them here)

SCHEMA_PATH = Path(__file__).with_name("schema") / "system.schema.json"
EXTENSION_SCHEMA_PATH = SCHEMA_PATH.with_name("extension.schema.json")
SCHEMA_ID = "system.schema.json"   # its $id: other schemas (the sweep's) refer to its definitions by it
DEFAULT_ALGORITHM = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))["$defs"]["experiment_settings"][
    "properties"]["algorithm"]["default"]


@dataclass
class Experiment:
    """The settings of ``$.experiment`` (schema ``$defs/experiment_settings``), defaults included."""
    stop: float
    step: float
    start: float = 0.0
    algorithm: str = DEFAULT_ALGORITHM
    loop_tolerance: float = 1e-10
    loop_max_iterations: int = 50
    order: list = None            # component names: Gauss-Seidel order where the dependencies leave a choice
    step_timeout: float = None    # [s] of wall time an FMI call may take (cosim.run.watchdog, cosim.fmi.isolation)
    run_timeout: float = None     # [s] of wall time a run may take
    max_steps: int = 10_000_000   # a larger run is refused: its CSV would fill a disk
    real_time: float = None       # pace against the wall clock at this factor (cosim.run.pacing); None: free
    overrun: str = "catch-up"     # or "fail" once a point is max_lateness late
    max_lateness: float = None    # [s] of wall time (default: one step at the real-time factor)

    @classmethod
    def from_settings(cls, settings):
        """The experiment of a checked ``experiment`` object (every key a field of this class)."""
        types = {f.name: f.type for f in fields(cls)}
        return cls(**{k: None if v is None else types[k](v) for k, v in settings.items()})

    @property
    def n_steps(self):
        return int(round((self.stop - self.start) / self.step))

    def time(self, k):
        """t_k = t_0 + k h: never accumulated; t_n is the stop time itself."""
        return self.start + k * self.step if k != self.n_steps else self.stop

    @property
    def last_step(self):
        """The last step: h, or the step from t_n-1 that lands exactly on stop where t_n-1 + h rounds
        past it (or short of it), as strict FMUs require (never past fmi2SetupExperiment's stop time)."""
        t = self.time(self.n_steps - 1)
        h = self.step if t + self.step == self.stop else self.stop - t
        while t + h > self.stop:
            h = math.nextafter(h, 0.0)
        while t + h < self.stop:
            h = math.nextafter(h, math.inf)
        return h


@dataclass
class ComponentSpec:
    """One component as the description gives it (``fmi2_cs.FMI2CoSimulation`` is a running instance)."""
    name: str
    fmu: str                      # "builtin:NAME" or an absolute path; None for an input table
    parameters: dict = field(default_factory=dict)   # FMU variable name -> value
    aliases: dict = field(default_factory=dict)      # name used in the config -> FMU variable name
    interface: str = None         # "model-exchange": integrated by the master (cosim.fmi.fmi2_me)
    tolerance: float = None       # relative tolerance: of CVODE (model exchange), fmi2SetupExperiment (co-simulation)
    logging: bool = None          # FMU logging on (default off; cosim.fmi.fmi2_cs)
    options: dict = field(default_factory=dict)      # build options of a builtin FMU, passed to its provider
    isolated: bool = False        # the FMU runs in a process of its own (cosim.fmi.isolation)
    step_timeout: float = None    # overrides the experiment's
    strict: bool = False          # any problem of the model description refuses the FMU (cosim.fmi.loader)
    table: str = None             # an input table instead of an FMU: its absolute path (cosim.description.table)

    @property
    def builtin(self):
        return self.fmu[len(BUILTIN_PREFIX):] if self.fmu and self.fmu.startswith(BUILTIN_PREFIX) else None


@dataclass
class Connection:
    source: str                   # "component.variable" as written (may be a vector name)
    target: str
    factor: float = 1.0
    offset: float = 0.0
    where: str = ""               # JSON path, for messages


@dataclass
class System:
    """One runnable system: a base description with one variant applied."""
    name: str
    variant: str
    components: dict
    connections: list
    experiment: Experiment
    record: list
    decimation: int
    base_dir: Path
    left_open: dict = field(default_factory=dict)   # input ("to" as written) -> why the variant left it unconnected


@dataclass
class Study:
    path: Path
    data: dict
    left_open: dict = None    # input ("to" as written) -> why its maker left it unconnected (a one-FMU run's)

    @property
    def variant_names(self):
        return list(self.data.get("variants") or {}) or ["base"]

    def system(self, variant=None, overrides=None):
        """The system of one variant (default: the first), with experiment overrides applied."""
        variants = self.data.get("variants") or {}
        name = variant or self.variant_names[0]
        if not variants and name != "base":
            raise ConfigError(f"{self.path}: no variant '{name}': this description has no variants (its one run "
                              f"is 'base'); leave out -v")
        if variants and name not in variants:
            raise ConfigError(f"{self.path}: no variant '{name}'{did_you_mean(name, variants)}; "
                              f"variants are {', '.join(variants)}")
        return _build_system(self, name, variants.get(name, {}), overrides or {})


def load(path):
    """Parse and check a system description; raise ConfigError listing every problem."""
    path = Path(path)
    data, problems = read_json(path, "system description")
    if isinstance(data, dict) and "extends" in data and not problems:
        data, problems = _extended(path, data)
        if problems:
            raise ConfigError(f"{path}: {len(problems)} problem(s) in the system description", problems)
    try:
        problems += schema_problems(data, system_schema(), _parameter_hint)
        if not problems:
            problems = semantic_problems(data)
    except RecursionError:
        raise ConfigError(f"{path}: the JSON is nested too deeply to be a system description") from None
    if problems:
        raise ConfigError(f"{path}: {len(problems)} problem(s) in the system description", problems)
    return Study(path.resolve(), data)


def _extended(path, data, chain=()):
    """A description that extends another (schema/extension.schema.json), at most bounded.MAX_EXTENDS deep: the
    other's data with the extension's components, parameters, variants, experiment (cosim.description.merge) and
    analysis settings merged over it; the extended file's relative paths made absolute (they stay relative to it)."""
    if len(chain) >= bounded.MAX_EXTENDS:
        return data, [f"$.extends: {path.name} is the description {len(chain) + 1} in a chain of extends; at most "
                      f"{bounded.MAX_EXTENDS} may extend one another"]
    chain = list(chain)
    schema = json.loads(EXTENSION_SCHEMA_PATH.read_text(encoding="utf-8"))
    problems = schema_problems(data, schema, _parameter_hint)
    if problems:
        return data, problems
    base_path = (path.parent / data["extends"]).resolve()
    if base_path in chain + [path.resolve()]:
        cycle = " -> ".join(p.name for p in chain + [path.resolve(), base_path])
        return data, [f"$.extends: the descriptions extend each other: {cycle}"]
    if not base_path.exists():
        return data, [f"$.extends: no system description {base_path}; the path is relative to {path.name}"]
    base, problems = read_json(base_path, "system description")
    if isinstance(base, dict) and "extends" in base and not problems:
        base, problems = _extended(base_path, base, chain + [path.resolve()])
    if problems or not isinstance(base, dict) or not isinstance(base.get("components"), dict):
        return base, [f"{base_path.name} (extended by {path.name}): {p}" for p in problems] or [
            f"$.extends: {base_path.name} is not a system description with components"]
    merged = copy.deepcopy(base)
    merge.absolute_paths(merged, base_path.parent)
    for where, changes in (("$.components", data.get("components") or {}),
                           ("$.parameters", {c: {"parameters": v} for c, v in (data.get("parameters") or {}).items()})):
        missing = [c for c in changes if c not in merged["components"]]
        problems += [f"{where}.{c}: {base_path.name} has no component '{c}'{did_you_mean(c, merged['components'])}; "
                     f"an extension changes only the components of the file it extends" for c in missing]
        merged["components"] = merge.components(merged["components"],
                                                {c: v for c, v in changes.items() if c not in missing})
    variants = merged.get("variants") if isinstance(merged.get("variants"), dict) else {}
    for name, change in (data.get("variants") or {}).items():
        if change is None and name not in variants:
            problems.append(f"$.variants.{name}: null removes a variant, and {base_path.name} has no variant "
                            f"'{name}'{did_you_mean(name, variants)}")
        elif change is None:
            del variants[name]
        else:
            variants[name] = merge.variant(variants[name], change) if name in variants else change
    if variants or "variants" in merged:
        merged["variants"] = variants
    for key in ("experiment", "outputs"):
        if key in data:
            merged[key] = {**(merged.get(key) or {}), **data[key]}
    if "connections" in data:
        merged["connections"] = data["connections"]
    merged.update({key: data[key] for key in ("name", "description") if key in data})
    if "analysis" in data and data["analysis"] is None:
        merged.pop("analysis", None)
    elif "analysis" in data:
        merged["analysis"] = merge.analysis(merged.get("analysis"), data["analysis"])
    return merged, problems


def system_schema():
    """The system description's JSON Schema.  Its algorithm names and default are those of the registry
    (cosim.run.algorithms), which a test checks: the description floor does not import the run floor."""
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def schema_problems(data, schema, hint=None, prefix=()):
    """Every violation of a JSON Schema, as 'path: message', with did-you-mean hints for unknown
    keys; ``hint(error, where)`` may give a clearer message for an error (None: the default one).
    ``prefix``: the keys above ``data`` in its file (an analysis plug-in checks ``$.analysis``)."""
    registered = system_schema()
    checked = valid_cache.key(data, schema, registered)
    if checked is not None and valid_cache.known(checked):
        return []          # found valid before (cosim.description.valid_cache): no jsonschema to import
    import jsonschema      # here, not at import: a description made by code (one FMU) needs no schema check
    from referencing import Registry, Resource

    registry = Registry().with_resource(SCHEMA_ID, Resource.from_contents(registered))
    validator = jsonschema.Draft202012Validator(schema, registry=registry)
    problems = []
    for error in sorted(validator.iter_errors(data), key=lambda e: list(map(str, e.absolute_path))):
        where = json_path([*prefix, *error.absolute_path])
        if error.validator == "additionalProperties" and isinstance(error.instance, dict):
            problems += unknown_keys(error, where)
        else:
            problems.append((hint and hint(error, where)) or f"{where}: {error.message}")
    if not problems and checked is not None:
        valid_cache.remember(checked)
    return problems


def _parameter_hint(error, where):
    if error.validator == "oneOf" and where.count(".parameters."):
        return (f"{where}: a value must be a number, boolean, string, list or list of lists "
                f"(got {json.dumps(error.instance)[:60]})")
    if error.validator == "enum" and error.schema.get("enum") == ["table"]:   # schema $defs/component
        return f"{where}: a \"table\" component takes no other key (got '{error.instance}'); its columns are its outputs"


def semantic_problems(data):
    problems = []
    problems += experiment_problems(data["experiment"], "$.experiment")
    components = set(data["components"])
    variants = data.get("variants") or {}
    specs = [(f"$.components.{n}", c) for n, c in data["components"].items()]
    for v, d in variants.items():
        for n, change in d.get("components", {}).items():
            where = f"$.variants.{v}.components.{n}"
            if n in components or "fmu" in change or "table" in change:   # a change merged over the base's component, or a new one
                specs.append((where, merge.component(data["components"][n], change) if n in components else change))
            else:
                problems.append(f"{where}: the base system has no component '{n}'{did_you_mean(n, components)}; "
                                f"a component that a variant adds needs an \"fmu\"")
    for where, spec in specs:
        if "build" in spec and not spec.get("fmu", "").startswith(BUILTIN_PREFIX):
            problems.append(f"{where}.build: only a builtin FMU takes build options; '{spec['fmu']}' is a file")
    for i, c in enumerate(data.get("connections") or []):
        problems += _reference_problems(c, f"$.connections[{i}]", components)
    problems += _order_problems(data["experiment"], "$.experiment.order", components)
    problems += checks.value_shape_problems(data, variants) + checks.variant_name_problems(variants)
    for name, v in variants.items():
        where = f"$.variants.{name}"
        for j, r in enumerate(v.get("remove", [])):
            if r not in components:
                problems.append(f"{where}.remove[{j}]: no component '{r}'{did_you_mean(r, components)}")
        for comp in v.get("parameters", {}):
            if comp not in components and comp not in v.get("components", {}):
                problems.append(f"{where}.parameters.{comp}: no component '{comp}'{did_you_mean(comp, components)}")
            elif comp in v.get("remove", []):
                problems.append(f"{where}.parameters.{comp}: component '{comp}' is removed by this variant")
        merged = {**data["experiment"], **v.get("experiment", {})}
        if v.get("experiment"):
            problems += experiment_problems(merged, f"{where}.experiment")
        known = (components | set(v.get("components", {}))) - set(v.get("remove", []))
        problems += _order_problems(v.get("experiment", {}), f"{where}.experiment.order", known | components)
        for j, c in enumerate(v.get("connections", [])):
            problems += _reference_problems(c, f"{where}.connections[{j}]", known)
        problems += checks.variant_change_problems(data, v, where, did_you_mean)
    return problems


def _order_problems(experiment, where, components):
    return [f"{where}[{i}]: no component '{c}'{did_you_mean(c, components)}"
            for i, c in enumerate(experiment.get("order") or []) if c not in components]


def _reference_problems(connection, where, components):
    return [f"{where}.{end}: no component '{comp}'{did_you_mean(comp, components)} in '{connection[end]}'"
            for end in ("from", "to") for comp in [connection[end].split(".", 1)[0]] if comp not in components]


def experiment_problems(exp, where):
    try:
        start, stop, step = float(exp.get("start", 0.0)), float(exp["stop"]), float(exp["step"])
    except (TypeError, ValueError, OverflowError):
        start, stop, step = math.nan, math.nan, math.nan
    if not all(math.isfinite(x) for x in (start, stop, step)):
        return [f"{where}: start, stop and step must be finite numbers within the range of a double (got start = "
                f"{str(exp.get('start', 0.0))[:20]}, stop = {str(exp['stop'])[:20]}, step = {str(exp['step'])[:20]})"]
    if not stop > start:
        return [f"{where}: stop = {stop} must be greater than start = {start}"]
    if not step > 0:
        return [f"{where}: step = {step} must be greater than 0"]
    n = (stop - start) / step
    if not math.isfinite(n):
        return [f"{where}: (stop - start) / step = {n} steps is not a number of steps; use a larger step"]
    ulp = math.ulp(max(abs(start), abs(stop)))
    if step < 64 * ulp:
        return [f"{where}: step = {step:g} is below the resolution of a double at t = {max(abs(start), abs(stop)):g} "
                f"(one ulp is {ulp:g} s): the grid points start + k step cannot be told apart; move start towards 0 "
                f"or use a larger step"]
    exact = round(n) >= 1 and abs(start + round(n) * step - stop) <= 4 * ulp   # divides exactly in doubles
    if not exact and (abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1):
        k = max(1, math.floor(n))
        return [f"{where}: step = {step} does not divide stop - start = {stop - start} into whole steps "
                f"({n:.6g} steps); the master never shortens the last step: use e.g. step = "
                f"{(stop - start) / k:.12g} ({k} steps) or {(stop - start) / (k + 1):.12g} ({k + 1} steps)"]
    return []


# --- building one runnable system ------------------------------------------------------------
def expand_value(name, value):
    """A list sets name[1..n], a list of lists name[i,j]; anything else sets name itself."""
    if isinstance(value, list):
        if value and isinstance(value[0], list):
            return {f"{name}[{i + 1},{j + 1}]": x for i, row in enumerate(value) for j, x in enumerate(row)}
        return {f"{name}[{i + 1}]": x for i, x in enumerate(value)}
    return {name: value}


def _component(name, spec, base_dir):
    if "table" in spec:   # an input table (cosim.run.table_source)
        return ComponentSpec(name, None, table=os.path.abspath(base_dir / spec["table"]))
    fmu = spec["fmu"]
    if not fmu.startswith(BUILTIN_PREFIX):
        try:
            fmu = str((base_dir / fmu).resolve())
        except (RuntimeError, OSError):   # a loop of symbolic links: the loader says so
            fmu = os.path.abspath(base_dir / fmu)
    params = {}
    for key, value in (spec.get("parameters") or {}).items():
        params.update(expand_value(key, value))
    options = {key: str((base_dir / path).resolve()) for key, path in (spec.get("build") or {}).items()}
    return ComponentSpec(name, fmu, params, dict(spec.get("variables") or {}), spec.get("interface"),
                         spec.get("tolerance"), spec.get("logging"), options, bool(spec.get("isolated", False)),
                         spec.get("step_timeout"), bool(spec.get("strict", False)))


def _build_system(study, variant_name, variant, overrides):
    data = copy.deepcopy(study.data)
    base_dir = study.path.parent
    specs = merge.components(data["components"], variant.get("components", {}))
    removed = set(variant.get("remove", []))
    components = {n: _component(n, s, base_dir) for n, s in specs.items() if n not in removed}
    for comp, params in variant.get("parameters", {}).items():
        for key, value in params.items():
            components[comp].parameters.update(expand_value(key, value))
    disconnected = set(variant.get("disconnect", []))
    connections, left_open = [], dict(study.left_open or {})
    for where, items in (("$.connections", data.get("connections") or []),
                         (f"$.variants.{variant_name}.connections", variant.get("connections", []))):
        for i, c in enumerate(items):
            ends = (c["from"].split(".", 1)[0], c["to"].split(".", 1)[0])
            if ends[1] in removed:
                continue
            if ends[0] in removed or c["to"] in disconnected:
                left_open[c["to"]] = (f"its source component '{ends[0]}' is removed" if ends[0] in removed
                                      else "it is in the variant's \"disconnect\"")
                continue
            connections.append(Connection(c["from"], c["to"], c.get("factor", 1.0), c.get("offset", 0.0),
                                          f"{where}[{i}]"))
    exp = {**data["experiment"], **variant.get("experiment", {}), **overrides}
    problems = experiment_problems(exp, "experiment (with command-line overrides)") if overrides else []
    if problems:
        raise ConfigError(problems[0])
    experiment = Experiment.from_settings(exp)
    outputs = data.get("outputs") or {}
    decimation = int(outputs.get("decimation", 1))
    checks.run_size(experiment, decimation, 1 + len(connections) + len(outputs.get("variables", [])), variant_name)
    record = [v for v in outputs.get("variables", []) if v.split(".", 1)[0] in components]
    return System(data.get("name", study.path.stem), variant_name, components, connections, experiment, record,
                  decimation, base_dir, left_open)
