"""Checks of a system description that its schema cannot express: matrices of rows of one
length, variants that change only what exists and whose names can name files, and runs whose results a disk
can hold."""
import math

from ..errors import ConfigError
from . import bounded


def ragged(parameters, where):
    """A list of lists whose rows differ in length is not a matrix."""
    return [f"{where}.{key}: the rows of a matrix must have the same length (got {[len(r) for r in value]})"
            for key, value in parameters.items() if isinstance(value, list) and value
            and isinstance(value[0], list) and len({len(r) for r in value}) > 1]


def value_shape_problems(data, variants):
    """Ragged matrices among the parameters of every component and variant."""
    problems = []
    for name, spec in data["components"].items():
        problems += ragged(spec.get("parameters") or {}, f"$.components.{name}.parameters")
    for v, variant in variants.items():
        for name, spec in variant.get("components", {}).items():
            problems += ragged(spec.get("parameters") or {}, f"$.variants.{v}.components.{name}.parameters")
        for comp, params in variant.get("parameters", {}).items():
            problems += ragged(params, f"$.variants.{v}.parameters.{comp}")
    return problems


def variant_name_problems(variants):
    """Variant names that cannot name their files (too long: the CSV could not be opened after the run)."""
    return [p for p in (bounded.file_name_problem(name, "$.variants: the variant name") for name in variants) if p]


def variant_change_problems(data, variant, where, did_you_mean):
    """A variant that removes and adds one component, or disconnects an input nothing feeds
    (``did_you_mean(word, candidates)``: the hint of cosim.description.config)."""
    problems = [f"{where}: component '{comp}' is both removed and added by this variant; to replace it, give it "
                f"under \"components\" only" for comp in sorted(set(variant.get("remove", []))
                                                               & set(variant.get("components", {})))]
    targets = {c["to"] for c in data.get("connections") or []}
    problems += [f"{where}.disconnect[{j}]: no connection of the base system goes to '{t}'{did_you_mean(t, targets)}"
                 for j, t in enumerate(variant.get("disconnect", [])) if t not in targets]
    return problems


def run_size(experiment, decimation, columns, variant):
    """Refuse a run above ``max_steps`` (its CSV would fill a disk) or a decimation that loses the last
    point; ``columns`` is a lower bound of the CSV's columns, for the estimate."""
    n = experiment.n_steps
    if n > experiment.max_steps:
        rows = n // decimation + 1
        raise ConfigError(f"$.experiment: variant '{variant}' has {n:.3g} steps, more than max_steps = "
                          f"{experiment.max_steps}: its CSV would have {rows:.3g} rows of {columns} or more values, "
                          f"about {rows * columns * 20:.2g} bytes; use a larger step or decimation, or raise "
                          f"\"max_steps\" in the experiment if you mean it")
    if n % decimation:
        fits = max(d for d in divisors(n) if d <= decimation)
        raise ConfigError(f"$.outputs.decimation: {decimation} does not divide the {n} steps of variant '{variant}', "
                          f"so the last communication point would not be recorded; use e.g. {fits}")


def divisors(n):
    """Every divisor of n, in O(sqrt(n))."""
    small = [d for d in range(1, math.isqrt(n) + 1) if n % d == 0]
    return small + [n // d for d in small]
