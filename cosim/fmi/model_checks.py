"""Which problems of a model description refuse an FMU, and which are warnings.

fmpy's validation (``fmpy.validation.validate_model_description``, run by ``read_model_description``)
finds the flaws that tool exports of every era carry.  A flaw that does not stop a simulation (an
Integer declared continuous, a calculated variable with a start value, an undefined unit) is a
warning that names the FMI rule and the variable, and the FMU runs, as it does in fmpy with
``validate=False``; a component with ``"strict": true`` (every component with --strict) is refused
for it (exit 3).  A problem that makes the FMU unusable stays an error: a variable name or value
reference given twice (which variable a name or a reference means is then a guess), and any
problem not listed here.  The XML Schema's problems are errors too (``read``).

A model description without a flaw is remembered between runs (``folder()/models/``, cosim.fmi.fmu_cache),
as fmpy read it, under the SHA-256 of its XML, the interpreter and the files of fmpy's reader and of lxml:
the next run of the same FMU needs no XML Schema check and no lxml import (COSIM_VALID_CACHE=off: no
cache).  A description with flaws is read and checked, its warnings given, every time.
"""
import importlib.util
import os
import pickle
import sys

import fmpy
from fmpy import read_model_description
from fmpy.model_description import ModelDescription, ValidationError

from ..errors import FmuError
from . import digest, fmu_cache

KEEP = 256           # remembered model descriptions; the oldest beyond are removed when one is added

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
    key = _key(xml)
    if key is not None and (md := _recalled(key)) is not None:
        return md, []
    md, warnings = _read(path, xml)
    if key is not None and not warnings:
        fmu_cache.remember("models", key, pickle.dumps((key, md), pickle.HIGHEST_PROTOCOL), KEEP)
    return md, warnings


def _key(xml):
    """The key of reading the model description ``xml`` here (module docstring), or None (no cache)."""
    if not fmu_cache.enabled("COSIM_VALID_CACHE"):
        return None
    try:
        with open(xml, "rb") as f:
            seen = [f.read(), sys.version.encode(), fmpy.__version__.encode()]
        readers = (fmpy.model_description.__file__,
                   *(importlib.util.find_spec(module).origin for module in ("fmpy.validation", "lxml")))
        for origin in readers:
            st = os.stat(origin)
            seen.append(f"{origin}:{st.st_size}:{st.st_mtime_ns}".encode())
    except (OSError, AttributeError, ImportError, ValueError):
        return None
    return digest.sha256(b"\0".join(seen))


def _recalled(key):
    """The model description remembered under ``key``, or None (a file that does not hold it is not believed)."""
    data = fmu_cache.recall("models", key)
    try:
        found, md = pickle.loads(data)
    except Exception:  # noqa: BLE001 - whatever the file holds, it is not believed
        return None
    return md if found == key and isinstance(md, ModelDescription) else None


def _read(path, xml):
    """``read`` without the cache."""
    from fmpy.validation import validate_model_description     # a description not read before: start-up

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
