"""Which problems of a model description refuse an FMU, and which are warnings.

fmpy's validation (``fmpy.validation.validate_model_description``, run by ``read_model_description``)
finds the flaws that tool exports of every era carry.  A flaw that does not stop a simulation (an
Integer declared continuous, a calculated variable with a start value, an undefined unit) is a
warning that names the FMI rule and the variable, and the FMU runs, as it does in fmpy with
``validate=False``; a component with ``"strict": true`` (every component with --strict) is refused
for it (exit 3).  A problem that makes the FMU unusable stays an error: a variable name or value
reference given twice (which variable a name or a reference means is then a guess), and any
problem not listed here.  The XML Schema's problems are errors too (``read``).
"""
from fmpy import read_model_description
from fmpy.model_description import ValidationError
from fmpy.validation import validate_model_description

from ..errors import FmuError

#: (words of fmpy's message, the FMI rule it breaks, what the master does about it)
WARNINGS = (
    ('must have variability != "continuous"',
     'FMI 2.0 section 2.2.7, FMI 3.0 section 2.4.7.4: only a Real (Float32, Float64) variable may be continuous',
     "it is exchanged as a discrete variable (an input table holds its value)"),
    ('has initial="calculated" but provides a start value',
     "FMI 2.0.2 section 2.2.7: a variable with initial=\"calculated\" has no start value",
     "the start value is not used"),
    ('has causality="independent" but provides a start value',
     "FMI 2.0 section 2.2.7: the independent variable has no start value", "the start value is not used"),
    ("has no start value",
     "FMI 2.0 section 2.2.7: an input, and a variable with initial=\"exact\" or \"approx\", has a start value",
     "the FMU's own initial value is used unless the description sets one"),
    ("is not allowed",
     "FMI 2.0 section 2.2.7, table of the combinations of causality, variability and initial",
     "the variable is used as its causality says"),
    ("The unit ", "FMI 2.0 section 2.2.2: a variable's unit is one of the UnitDefinitions",
     "its connections' units are compared by name only"),
    ("The display unit ", "FMI 2.0 section 2.2.2: a display unit is one of its unit's DisplayUnits",
     "display units are not used"),
    ("Exactly one independent variable must be defined",
     "FMI 3.0 section 2.4.7: exactly one variable has causality=\"independent\"", "the master keeps the time"),
)


def warning(problem):
    """The warning for one of fmpy's problems, or None when the problem makes the FMU unusable."""
    for words, rule, action in WARNINGS:
        if words in problem:
            return f"{problem.rstrip('.')} ({rule}); {action}"
    return None


def read(path, xml):
    """The model description of an extracted FMU and the warnings of its flaws; FmuError (exit 3) for
    an XML Schema violation or a problem that makes the FMU unusable."""
    try:
        return read_model_description(str(xml)), []
    except ValidationError as exc:
        problems = list(exc.problems)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions for inconsistent descriptions
        raise FmuError(f"{path}: invalid modelDescription.xml: {exc}") from None
    try:
        md = read_model_description(str(xml), validate=False)
        found = validate_model_description(md, validate_variable_names=False)
    except Exception:  # noqa: BLE001 - what the schema refused does not read either
        found = []
    warnings = [warning(p) for p in problems]
    if set(problems) - set(found) or None in warnings:   # the XML Schema's, or an unusable FMU
        raise FmuError(f"{path}: the model description is invalid (fmpy validation)", problems)
    return md, warnings


def strict_failure(name, fmu_file):
    """The error of a strict component whose FMU has flaws (None without)."""
    if not fmu_file.warnings:
        return None
    return FmuError(f"component '{name}': {fmu_file.path}: the model description is invalid (fmpy validation); "
                    f"the component is strict (\"strict\": true or --strict): leave it out to run the FMU with "
                    f"warnings", fmu_file.warnings)
