"""The value types of FMI signals: the one table that exchange buffers, parameters, recorders,
connection checks and SSP files read.

A row says how an FMU's values of the type are got and set (fmpy's FMI functions), which ctypes
element an exchange buffer holds, which description values it accepts and how they become FMI
values, what a recorded sample holds (the CSV writes it as it is), the text of a value in an
XML attribute (SSP), and which input types an output of it may feed.  FMI 3.0 (Float32,
Int8..UInt64, Binary, arrays) adds rows and a getter per FMI version, not a second model.

Conversions a control engineer expects, and no others: Integer, Enumeration and Boolean widen
exactly into Real inputs (Boolean as 0/1, factor and offset allowed), Boolean into Integer; a
Real never feeds an Integer or Boolean input (that would be a silent rounding), and a String only
a String.  A Boolean is recorded as 0/1 (numeric, so it plots), a String as its text.
"""
import ctypes
from dataclasses import dataclass


@dataclass(frozen=True)
class ValueType:
    name: str                 # the FMI type name, as fmpy's ScalarVariable.type gives it
    ctype: type               # element of an exchange buffer
    get: str                  # fmpy function: get(component, vrs, n, values)
    set: str                  # fmpy function: set(component, vrs, n, values)
    accepts: object           # description (JSON) value -> whether it is a value of this type
    to_fmi: object            # accepted description value -> buffer element
    sample: object            # buffer element -> recorded value (CSV text via str)
    text: object              # description value -> XML attribute text (SSP)
    parse: object             # XML attribute text -> description value
    feeds: frozenset = frozenset()   # other input types an output of this type may feed

    def buffer(self, n):
        """A ctypes array of n elements of this type."""
        return (self.ctype * n)()


def _number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _integer(value):
    return isinstance(value, int) and not isinstance(value, bool)


def _boolean_text(text):
    if text not in ("true", "false", "1", "0"):
        raise ValueError(f"'{text}' is not a Boolean (true or false)")
    return text in ("true", "1")


def _string(value):
    return value.decode("utf-8", "replace") if value is not None else ""


_INTEGER = dict(ctype=ctypes.c_int, get="fmi2GetInteger", set="fmi2SetInteger", accepts=_integer, to_fmi=int,
                sample=int, text=lambda v: str(int(v)), parse=int)
REAL = ValueType("Real", ctypes.c_double, "fmi2GetReal", "fmi2SetReal", _number, float, float,
                 lambda v: repr(float(v)), float)
INTEGER = ValueType("Integer", feeds=frozenset({"Real", "Enumeration"}), **_INTEGER)
ENUMERATION = ValueType("Enumeration", feeds=frozenset({"Real", "Integer"}), **_INTEGER)
BOOLEAN = ValueType("Boolean", ctypes.c_int, "fmi2GetBoolean", "fmi2SetBoolean",
                    lambda v: isinstance(v, bool), int, lambda v: 1 if v else 0,
                    lambda v: "true" if v else "false", _boolean_text, frozenset({"Real", "Integer"}))
STRING = ValueType("String", ctypes.c_char_p, "fmi2GetString", "fmi2SetString", lambda v: isinstance(v, str),
                   lambda v: v.encode("utf-8"), _string, str, str)

#: Every value type by its FMI name.
TYPES = {t.name: t for t in (REAL, INTEGER, ENUMERATION, BOOLEAN, STRING)}


def can_feed(source, target):
    """Whether an output of type ``source`` may feed an input of type ``target``."""
    return source == target or target in TYPES[source].feeds

