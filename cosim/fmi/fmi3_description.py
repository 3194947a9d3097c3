"""FMI 3.0 model descriptions as the master sees them: arrays as named elements, dimensions fixed by
structural parameters, output dependencies, and the clocks it refuses.

The master connects, records and sets scalars by name.  An FMI 3.0 array ``u`` of 3 elements is
seen as ``u[1]``, ``u[2]``, ``u[3]`` (a matrix ``K`` as ``K[1,1]``, ``K[1,2]``, ... in row-major
order, the order FMI 3.0 serializes arrays in): the names FMI 2.0's structured naming gives
vector elements, so a description, its connections and the CSV columns read the same in both
versions.  A dimension that refers to a structural parameter takes the value the description
sets for it, else its start value.  FMI 3.0 exchanges whole arrays; cosim.fmi.fmi3 gathers
and scatters the elements.
"""
import itertools
import math
from dataclasses import dataclass

from ..errors import ConfigError, FmuError

#: More elements than this in one array is a mistake in the description (a structural parameter).
MAX_ELEMENTS = 1_000_000


@dataclass(frozen=True)
class Element:
    """One scalar of an FMI 3.0 variable: the variable itself, or one element of an array.  Other
    attributes (type, causality, variability, valueReference, ...) are the variable's."""
    name: str
    variable: object          # fmpy's ModelVariable
    index: int                # position in the variable's row-major serialization (0 for a scalar)
    size: int                 # elements of the whole variable
    start: object             # the element's start value (text), or None
    unit: object              # the variable's unit, or its declared type's
    displayUnit: object

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.variable, name)


def elements(md, structural=None, where=""):
    """{name: Element} of every variable of an FMI 3.0 model description, arrays expanded with the
    dimensions that the structural parameter values ``structural`` ({name: value}) give."""
    structural = structural or {}
    found = {}
    for v in md.modelVariables:
        declared = v.declaredType
        unit = v.unit or (declared.unit if declared is not None else None)
        display = v.displayUnit or (declared.displayUnit if declared is not None else None)
        shape = [_extent(d, structural) for d in v.dimensions]
        size = math.prod(shape)
        if size > MAX_ELEMENTS:
            raise ConfigError(f"{where}variable '{v.name}' would have {size} elements (dimensions {shape}), over "
                              f"the limit of {MAX_ELEMENTS}; check its structural parameters")
        if not shape:
            found[v.name] = Element(v.name, v, 0, 1, v.start, unit, display)
            continue
        starts = v.start.split() if isinstance(v.start, str) and v.type not in ("String", "Binary") else []
        for k, index in enumerate(itertools.product(*[range(1, n + 1) for n in shape])):
            name = f"{v.name}[{','.join(map(str, index))}]"
            found[name] = Element(name, v, k, size, starts[k] if k < len(starts) else None, unit, display)
    return found


def _extent(dimension, structural):
    if dimension.start is not None:
        return int(dimension.start)
    variable = dimension.variable
    return int(structural.get(variable.name, variable.start))


def feedthrough(md, variables):
    """Names of the input elements that some output depends on directly (every input when an output
    declares no dependencies): FMI 3.0 declares them per variable, so every element of a
    dependent array depends on every element of the arrays it lists."""
    inputs = {name for name, e in variables.items() if e.causality == "input"}
    through = set()
    for unknown in md.outputs:
        if unknown.dependencies is None:
            return inputs
        references = {d.valueReference for d in unknown.dependencies}
        through |= {name for name in inputs if variables[name].valueReference in references}
    return through


def refuse_clocks(md, path):
    """One clear error for an FMU that needs clocks: an input or output Clock, or scheduled execution."""
    clocks = [v for v in md.modelVariables if v.type == "Clock" and v.causality in ("input", "output")]
    if clocks:
        v = clocks[0]
        more = f" (and {len(clocks) - 1} more)" if len(clocks) > 1 else ""
        raise FmuError(f"{path}: variable '{v.name}' is an {v.causality} Clock{more}: FMI 3.0 clocks and scheduled "
                       f"execution are not supported (this master runs co-simulation without event mode, and model "
                       f"exchange); export the model without clocks, e.g. with its sampling as a fixed step")
    if md.coSimulation is None and md.modelExchange is None and md.scheduledExecution is not None:
        raise FmuError(f"{path}: the FMU has only a ScheduledExecution interface, which is not supported; export "
                       f"it for co-simulation or model exchange")
