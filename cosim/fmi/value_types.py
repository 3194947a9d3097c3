"""The value types of FMI signals: the one table that exchange buffers, parameters, recorders,
connection checks and SSP files read, for FMI 2.0 and FMI 3.0 alike.

A row is a value type: the values it holds, which description values it accepts and how they
become FMI values, what a recorded sample holds (the CSV writes it as it is), the text of a value
in an XML attribute (SSP) and its SSP 1.0 connector type.  How an FMI version exchanges it (its
type name there, the ctypes element of a buffer, fmpy's get and set functions) is the row's
binding for that version: FMI 2.0's Real is FMI 3.0's Float64, its Integer FMI 3.0's Int32.

Which output feeds which input follows from the values, with one rule: an output feeds an input
when every value of its type is exactly a value of the input's type (a Boolean as 0/1), so
widening is silent and exact, and nothing rounds, wraps or thresholds on the way; a String feeds
only a String, a Binary only a Binary.  A Boolean is recorded as 0/1 (numeric, so it plots), a
String as its text, a Binary as hexadecimal digits.
"""
import ctypes
from collections import namedtuple
from dataclasses import dataclass, field

#: How one FMI version exchanges a value type: its type name there, the element of an exchange
#: buffer (None: a Python list, for Binary), and fmpy's low-level get and set functions.
Binding = namedtuple("Binding", "name ctype get set")


@dataclass(frozen=True)
class ValueType:
    fmi: dict                 # FMI version (2, 3) -> Binding
    values: tuple             # ("float", mantissa bits) | ("int", min, max) | ("text",) | ("bytes",)
    accepts: object           # description (JSON) value -> whether it is a value of this type
    to_fmi: object            # accepted description value -> buffer element
    sample: object            # buffer element -> recorded value (CSV text via str)
    text: object              # description value -> XML attribute text (SSP)
    parse: object             # XML attribute text -> description value
    ssp: str = "Real"         # the SSP 1.0 type of a connector or parameter value
    names: tuple = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "names", tuple(b.name for b in self.fmi.values()))

    @property
    def name(self):
        return self.names[0]

    def buffer(self, n, fmi=2):
        """A buffer of n elements of this type for an FMU of FMI version ``fmi``."""
        ctype = self.fmi[fmi].ctype
        return [b""] * n if ctype is None else (ctype * n)()


def _number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _boolean_text(text):
    if text not in ("true", "false", "1", "0"):
        raise ValueError(f"'{text}' is not a Boolean (true or false)")
    return text in ("true", "1")


def _string(value):
    return value.decode("utf-8", "replace") if value is not None else ""


def _hex(value):
    try:
        bytes.fromhex(value)
        return True
    except (TypeError, ValueError):
        return False


def _float(mantissa, fmi):
    return ValueType(fmi, ("float", mantissa), _number, float, float, lambda v: repr(float(v)), float)


def _integer(fmi, bits, signed=True, ssp="Integer"):
    low, high = (-(1 << bits - 1), (1 << bits - 1) - 1) if signed else (0, (1 << bits) - 1)
    return ValueType(fmi, ("int", low, high),
                     lambda v: isinstance(v, int) and not isinstance(v, bool) and low <= v <= high,
                     int, int, lambda v: str(int(v)), int, ssp)


def _fmi3(name, ctype):
    return {3: Binding(name, ctype, f"fmi3Get{name}", f"fmi3Set{name}")}


REAL = _float(53, {2: Binding("Real", ctypes.c_double, "fmi2GetReal", "fmi2SetReal"),
                   3: Binding("Float64", ctypes.c_double, "fmi3GetFloat64", "fmi3SetFloat64")})
FLOAT32 = _float(24, _fmi3("Float32", ctypes.c_float))
INTEGER = _integer({2: Binding("Integer", ctypes.c_int, "fmi2GetInteger", "fmi2SetInteger"),
                    3: Binding("Int32", ctypes.c_int32, "fmi3GetInt32", "fmi3SetInt32")}, 32)
INT8, INT16, INT64 = (_integer(_fmi3(f"Int{b}", getattr(ctypes, f"c_int{b}")), b) for b in (8, 16, 64))
UINT8, UINT16, UINT32, UINT64 = (_integer(_fmi3(f"UInt{b}", getattr(ctypes, f"c_uint{b}")), b, signed=False)
                                 for b in (8, 16, 32, 64))
#: An Enumeration holds the values of FMI 2.0's Integer; FMI 3.0 exchanges it as Int64.
ENUMERATION = _integer({2: Binding("Enumeration", ctypes.c_int, "fmi2GetInteger", "fmi2SetInteger"),
                        3: Binding("Enumeration", ctypes.c_int64, "fmi3GetInt64", "fmi3SetInt64")}, 32)
BOOLEAN = ValueType({2: Binding("Boolean", ctypes.c_int, "fmi2GetBoolean", "fmi2SetBoolean"),
                     3: Binding("Boolean", ctypes.c_bool, "fmi3GetBoolean", "fmi3SetBoolean")},
                    ("int", 0, 1), lambda v: isinstance(v, bool), int, lambda v: 1 if v else 0,
                    lambda v: "true" if v else "false", _boolean_text, "Boolean")
STRING = ValueType({2: Binding("String", ctypes.c_char_p, "fmi2GetString", "fmi2SetString"),
                    3: Binding("String", ctypes.c_char_p, "fmi3GetString", "fmi3SetString")},
                   ("text",), lambda v: isinstance(v, str), lambda v: v.encode("utf-8"), _string, str, str, "String")
BINARY = ValueType(_fmi3("Binary", None), ("bytes",), _hex, bytes.fromhex, lambda v: bytes(v or b"").hex(), str, str,
                   "Binary")

#: Every value type, in the order messages list them.
VALUE_TYPES = (REAL, FLOAT32, INTEGER, INT8, INT16, INT64, UINT8, UINT16, UINT32, UINT64, ENUMERATION, BOOLEAN,
               STRING, BINARY)
#: Every value type by each FMI type name it has (both versions: "Real" and "Float64" are one row).
TYPES = {name: t for t in VALUE_TYPES for name in t.names}


def _within(a, b):
    """Whether every value of the value set a is a value of b."""
    if a[0] == "int" and b[0] == "int":
        return b[1] <= a[1] and a[2] <= b[2]
    if a[0] == "int" and b[0] == "float":
        return max(-a[1], a[2]) <= 1 << b[1]
    return a[0] == b[0] == "float" and a[1] <= b[1]


def can_feed(source, target):
    """Whether an output of FMI type ``source`` may feed an input of FMI type ``target``."""
    s, t = TYPES[source], TYPES[target]
    return s is t or _within(s.values, t.values)


def feeds(source):
    """The FMI type names an output of type ``source`` may feed, in table order (for messages)."""
    return list(dict.fromkeys(n for t in VALUE_TYPES for n in t.names if can_feed(source, n)))
