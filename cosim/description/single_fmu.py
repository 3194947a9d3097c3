"""One FMU run on its own (``python -m cosim.master model.fmu``): a system description built in memory.

The description has one component, named after the file (``model.fmu`` -> ``model``), and is checked
and run as any other, so every check of the master applies.  What the command line (or cosim.api)
leaves out comes from the FMU, by these rules (``settings`` says which came from where):

  start, stop   the DefaultExperiment's, else 0 and start + 1 (fmpy's defaults)
  step          --step; else the co-simulation fixedInternalStepSize (FMI 3.0), else the DefaultExperiment's
                stepSize when it is > 0 (a StepSize 0 or none counts as missing), else --output-interval,
                else fmpy's auto_interval: 10^(round(log10(stop - start)) - 3), scaled to 500-1000 steps.
                A step from the FMU that does not divide stop - start (or the output interval) is shortened
                to the next one that does, with a warning; a step given with --step never is
  output        --output-interval (a whole multiple of the step that divides the run), else every step:
                a row per output interval, the FMU stepped at the step (model exchange: CVODE's own steps
                inside each)
  tolerance     --tolerance; else the DefaultExperiment's (co-simulation: passed to the FMU; model
                exchange: CVODE's relative tolerance), else none (CVODE: its default)
  recorded      every output, or the names given (``record``): a name the FMU lacks is a config error that
                lists the names it has, or, leniently, left out with a warning ("time" is always recorded)
  parameters    name=value text typed by the variable (Real, Integer, Boolean, String, ...), or values
  inputs        a CSV table (the input table component "table"), each column but time connected to the
                FMU's input of the same name; stepped by Jacobi, so that the step from t_k sees the
                table's values at t_k, as fmpy.simulate_fmu(input=...) does; an input no column feeds keeps
                its start value, said in one warning for all of them
"""
import csv
import math
import os
import re
import sys
from pathlib import Path

from ..errors import ConfigError, did_you_mean
from ..fmi.loader import FmuFile
from ..fmi.value_types import TYPES
from . import config

INTERFACES = ("co-simulation", "model-exchange")
_ELEMENT = re.compile(r"^(?P<base>.+)\[[0-9, ]+\]$")
MAX_LISTED = 40          # names listed in the message of a name the FMU lacks


def is_fmu(path):
    """Whether the master's argument names one FMU (by its suffix: the file itself is checked later)."""
    return Path(path).suffix.lower() == ".fmu"


def add_options(parser):
    """The command-line options of a one-FMU run (python -m cosim.master model.fmu)."""
    g = parser.add_argument_group("one FMU", "python -m cosim.master model.fmu: what is not given comes from the "
                                             "FMU's DefaultExperiment (README, Your own FMU)")
    g.add_argument("--start", type=float, help="start time [s]")
    g.add_argument("--output-interval", type=float, metavar="DT", help="a row every DT seconds (default: every step)")
    g.add_argument("--tolerance", type=float, help="relative tolerance (co-simulation: the FMU's; model exchange: CVODE's)")
    g.add_argument("--interface", choices=INTERFACES, help="the FMI interface to run (default: co-simulation if it has it)")
    g.add_argument("--set", action="append", metavar="NAME=VALUE", dest="set_values",
                   help="a start value, typed by the variable (repeatable)")
    g.add_argument("--record", action="append", metavar="NAME", help="record this variable (repeatable; default: every output)")
    g.add_argument("--record-lenient", action="store_true",
                   help="leave out, with a warning, a --record name the FMU lacks (a reference's columns as they are)")
    g.add_argument("--input", metavar="CSV", help="input table: a time column, then one column per FMU input")
    return parser


#: the options above, which only a one-FMU run takes
ONE_FMU_OPTIONS = {"start": "--start", "output_interval": "--output-interval", "tolerance": "--tolerance",
                   "interface": "--interface", "set_values": "--set", "record": "--record",
                   "record_lenient": "--record-lenient", "input": "--input"}


def refuse_options(args, path):
    """A system description takes none of the one-FMU options: say so rather than ignore them."""
    given = [flag for key, flag in ONE_FMU_OPTIONS.items() if getattr(args, key, None) not in (None, False, [])]
    if given:
        raise ConfigError(f"{path}: {', '.join(given)} appl{'ies' if len(given) == 1 else 'y'} to one FMU "
                          f"(python -m cosim.master model.fmu) only; in a system description set these in the "
                          f"description (\"parameters\", \"outputs\", \"experiment\")")


def from_args(path, args, fmus=None):
    """The study of ``python -m cosim.master model.fmu [options]``; its warnings go to stderr; the FMU it
    read is added to ``fmus`` ({path: FmuFile}, cosim.fmi.loader.load_fmus), for the run."""
    return load(path, start=args.start, stop=args.stop, step=args.step, output_interval=args.output_interval,
                tolerance=args.tolerance, interface=args.interface, parameters=parse_settings(args.set_values),
                record=args.record, lenient=args.record_lenient, inputs=args.input,
                warn=lambda w: print(f"warning: {w}", file=sys.stderr), fmus=fmus)


def parse_settings(items):
    """['k=2', ...] -> {'k': '2', ...}: the text is typed by the variable it sets (``load``)."""
    values = {}
    for item in items or ():
        name, eq, text = item.partition("=")
        if not eq or not name.strip():
            raise ConfigError(f"--set {item}: expected NAME=VALUE, e.g. --set k=2.5")
        values[name.strip()] = text
    return values


def load(path, start=None, stop=None, step=None, output_interval=None, tolerance=None, interface=None,
         parameters=None, record=None, lenient=False, inputs=None, warn=None, fmus=None):
    """The checked Study of one FMU (``config.Study``, one variant "base"), by the module's rules."""
    warn = warn or (lambda w: None)
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{path}: is a directory, not an FMU file (an .fmu is a zip archive); give the .fmu itself")
    if not path.exists():
        raise ConfigError(f"{path}: FMU file not found (a relative path is taken from {Path.cwd()})")
    fmu = FmuFile(path)
    name = re.sub(r"\W", "_", path.stem) or "model"
    name = name if re.match(r"[A-Za-z_]", name) else f"_{name}"
    if interface is not None and interface not in INTERFACES:
        raise ConfigError(f"interface '{interface}': expected one of {', '.join(INTERFACES)}")
    me = interface == "model-exchange" or fmu.md.coSimulation is None
    experiment, origin = settings(fmu, me, start, stop, step, output_interval, warn)
    component = {"fmu": str(path.resolve()), "parameters": typed(fmu, parameters or {})}
    if fmus is not None:
        fmus[component["fmu"]] = fmu
    de = fmu.md.defaultExperiment
    if tolerance is None and me and de is not None and de.tolerance is not None:
        tolerance = float(de.tolerance)
    component.update({k: v for k, v in (("interface", interface), ("tolerance", tolerance)) if v is not None})
    data = {"name": path.name, "components": {name: component}, "experiment": experiment[0],
            "outputs": {"variables": [f"{name}.{v}" for v in recorded(fmu, record, lenient, warn)],
                        "decimation": experiment[1]}}
    if inputs is not None:
        data["components"]["in" if name != "in" else "in_table"] = {"table": str(Path(inputs).resolve())}
        data["connections"] = input_connections(fmu, name, inputs, "in" if name != "in" else "in_table")
        # Jacobi: the FMU's step from t_k sees the table at t_k, as fmpy.simulate_fmu(input=...) sets it
        data["experiment"]["algorithm"] = "jacobi"
    # made here from checked arguments, so the JSON Schema (and jsonschema's import) is left to the tests
    # (tests/test_single_fmu.py checks these descriptions against it); the semantic checks run
    problems = config.semantic_problems(data)
    if problems:
        raise ConfigError(f"{path} ({origin}): {len(problems)} problem(s)", problems)
    return config.Study(path.resolve(), data, left_open=_unfed_inputs(fmu, name, data, inputs, warn))


def _unfed_inputs(fmu, name, data, table, warn):
    """The FMU's inputs no column of the input table feeds -> why, said in one warning (they keep their
    start values, as in fmpy.simulate_fmu): the run's own check would warn once per input."""
    fed = {c["to"] for c in data.get("connections", [])}
    unfed = [v for v, var in fmu.variables.items() if var.causality == "input" and f"{name}.{v}" not in fed]
    if not unfed:
        return {}
    why = f"no column of --input {os.path.basename(table)} names it" if table else "no --input table is given"
    listed = ", ".join(unfed[:MAX_LISTED]) + (f", ... ({len(unfed) - MAX_LISTED} more)" if len(unfed) > MAX_LISTED else "")
    warn(f"{fmu.path.name}: input{'s' if len(unfed) > 1 else ''} {listed} keep{'' if len(unfed) > 1 else 's'} "
         f"{'their' if len(unfed) > 1 else 'its'} start value{'s' if len(unfed) > 1 else ''}: {why}")
    return {f"{name}.{v}": why for v in unfed}


def auto_interval(t):
    """fmpy's rule (fmpy.util.auto_interval) for an interval nobody gave: 500 to 1000 steps over t."""
    h = 10 ** (round(math.log10(t)) - 3)
    n = t / h
    for bound, scale in ((2500, 5), (2000, 4), (1000, 2)):
        if n >= bound:
            return h * scale
    for bound, scale in ((200, 5), (250, 4), (500, 2)):
        if n <= bound:
            return h / scale
    return h


def settings(fmu, me, start, stop, step, output_interval, warn):
    """({start, stop, step}, decimation), and where each came from (for messages), by the module's rules."""
    de = fmu.md.defaultExperiment
    origin = {}

    def pick(key, given, *defaults):
        for value, source in ((given, f"--{key.replace('_', '-')}"), *defaults):
            if value is not None:
                origin[key] = source
                return float(value)

    start = pick("start", start, (de and de.startTime, "the FMU's DefaultExperiment"), (0.0, "default"))
    stop = pick("stop", stop, (de and de.stopTime, "the FMU's DefaultExperiment"), (start + 1.0, "start + 1"))
    fixed = None if me or fmu.md.coSimulation is None else getattr(fmu.md.coSimulation, "fixedInternalStepSize", None)
    de_step = de.stepSize if de is not None and de.stepSize is not None and float(de.stepSize) > 0 else None
    span = stop - start
    step = pick("step", step, (fixed, "the FMU's fixedInternalStepSize"), (de_step, "the FMU's DefaultExperiment"),
                (output_interval, "--output-interval"),
                (auto_interval(span) if span > 0 and math.isfinite(span) else None, "fmpy's auto_interval"))
    where = "the experiment: " + ", ".join(f"{k} from {v}" for k, v in origin.items())
    exp = {"start": start, "stop": stop, "step": step if step is not None else 1.0}
    if output_interval is not None and not (math.isfinite(output_interval) and output_interval > 0):
        raise ConfigError(f"--output-interval {output_interval:g}: the interval between rows must be a positive "
                          f"number of seconds")
    interval = output_interval if output_interval is not None else step
    if origin["step"] != "--step" and step is not None and step > 0 and 0 < span < math.inf:
        whole = interval if output_interval is not None else span
        k = whole / step
        if round(k) < 1 or abs(k - round(k)) > 1e-9 * k:   # the FMU's step, shortened to divide the interval
            exp["step"] = whole / math.ceil(k - 1e-9)
            warn(f"the step {step:g} s ({origin['step']}) does not divide "
                 f"{'--output-interval' if output_interval is not None else 'stop - start'} = {whole:g} s; the run "
                 f"steps at {exp['step']:.12g} s ({math.ceil(k - 1e-9)} per interval); give --step to choose another")
    problems = config.experiment_problems(exp, where)
    if problems:
        raise ConfigError(problems[0])
    h = exp["step"]
    dec = round(interval / h) if output_interval is not None else 1
    n_steps = round((stop - start) / h)
    if dec < 1 or abs(dec * h - interval) > 1e-9 * interval:
        raise ConfigError(f"--output-interval {interval:g}: not a whole multiple of the step {h:g} s "
                          f"({origin['step']}); use e.g. --output-interval {max(1, round(interval / h)) * h:.12g} "
                          f"or a --step that divides it")
    if n_steps % dec:
        fits = [k * h for k in range(dec, 0, -1) if n_steps % k == 0][:1] or [h]
        raise ConfigError(f"--output-interval {interval:g}: does not divide the run from {start:g} s to {stop:g} s "
                          f"({n_steps} steps of {h:g} s into rows every {dec} steps); use e.g. --output-interval "
                          f"{fits[0]:.12g} or another --stop")
    return (exp, dec), where


def _names(fmu):
    """The names a user may give: every variable, and every FMI 3.0 array (or structured vector) by its name."""
    return {**{_ELEMENT.match(v)["base"]: None for v in fmu.variables if _ELEMENT.match(v)}, **fmu.variables}


def _lacks(fmu, missing, what):
    names = list(_names(fmu))
    listed = ", ".join(names[:MAX_LISTED]) + (f", ... ({len(names)} in all)" if len(names) > MAX_LISTED else "")
    return ConfigError(f"{what}: {fmu.path.name} has no variable{'s' if len(missing) > 1 else ''} "
                       f"{', '.join(repr(m) for m in missing)}{did_you_mean(missing[0], names)}; its variables "
                       f"are {listed}")


def recorded(fmu, record, lenient, warn):
    """The FMU variables to record: every output, or ``record``'s names the FMU has (see the module docstring)."""
    if record is None:
        outputs = [v for v, var in fmu.variables.items() if var.causality == "output"]
        if not outputs:
            warn(f"{fmu.path.name} declares no outputs: only time is recorded; name variables with --record")
        return outputs
    names = _names(fmu)
    wanted = [r for r in dict.fromkeys(record) if r != "time"]
    missing = [r for r in wanted if r not in names]
    if missing and not lenient:
        raise _lacks(fmu, missing, "--record")
    if missing:
        warn(f"--record: {fmu.path.name} has no variable{'s' if len(missing) > 1 else ''} "
             f"{', '.join(missing)}; left out (--record-lenient)")
    return [r for r in wanted if r in names]


def typed(fmu, parameters):
    """{name: value}: a text value (from --set) typed by its variable; other values as they are."""
    values = {}
    for key, value in parameters.items():
        var = fmu.variables.get(key)
        if var is None:
            raise _lacks(fmu, [key], f"--set {key}")
        vtype = TYPES[var.type]
        if isinstance(value, str) and vtype.values[0] != "text":
            try:
                value = vtype.parse(value.strip().lower() if vtype.values == ("int", 0, 1) else value.strip())
            except ValueError:
                raise ConfigError(f"--set {key}={value}: '{key}' is {var.type}; '{value}' is not a value of it "
                                  f"(e.g. {_example(vtype)})") from None
        if not vtype.accepts(value):
            raise ConfigError(f"--set {key}={value}: '{key}' is {var.type}; {value!r} is not a value of it "
                              f"(e.g. {_example(vtype)})")
        values[key] = value
    return values


def _example(vtype):
    kind = vtype.values[0]
    return {"float": "1.5", "int": "true or false" if vtype.values == ("int", 0, 1) else "3", "text": "abc",
            "bytes": "0a1b"}[kind]


def input_connections(fmu, name, table, table_name):
    """Every column of the input table but time -> the FMU's input of the same name."""
    try:
        with open(table, newline="", encoding="utf-8") as f:
            header = next(csv.reader(f), [])
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"--input {table}: cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    columns = [c.strip() for c in header if c.strip() and c.strip() != "time"]
    inputs = [v for v, var in fmu.variables.items() if var.causality == "input"]
    missing = [c for c in columns if c not in inputs]
    if missing:
        raise ConfigError(f"--input {os.path.basename(table)}: column{'s' if len(missing) > 1 else ''} "
                          f"{', '.join(missing)} name{'s' if len(missing) == 1 else ''} no input of {fmu.path.name}"
                          f"{did_you_mean(missing[0], inputs)}; its inputs are {', '.join(inputs) or '(none)'}")
    return [{"from": f"{table_name}.{c}", "to": f"{name}.{c}"} for c in columns]
