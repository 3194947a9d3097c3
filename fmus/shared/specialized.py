"""Straight-line code for one arm, traced from chain.Chain's own RNEA and CRBA.

The generic algorithms multiply by every entry of the fixed rotations, offsets and inertias, and a
DH arm's are mostly exact zeros and ones (a quarter turn about x, an offset along one axis, a
principal inertia tensor).  ``compile_function`` runs an algorithm once on symbols instead of floats:
each operation writes one statement, except where an operand is an exact 0 or +-1, where the result
is known (x * 0 = 0, x + 0 = x, x * -1 = -x), and where both operands are constants, which are
combined now.  The statements that remain are compiled into a plain function.  It performs the
generic code's operations in the generic code's order, less the dropped ones, so its results equal
the generic code's: the same floats, where a zero may differ in sign (tests/test_chain.py).
"""
import math


class Symbol:
    """A float of the traced function: a local variable of the code being written."""

    __slots__ = ("code", "name")

    def __init__(self, code, name):
        self.code, self.name = code, name

    def __add__(self, other):
        return self if _is(other, 0.0) else self.code.let(f"{self.name} + {_term(other)}")

    def __radd__(self, other):
        return self if _is(other, 0.0) else self.code.let(f"{_term(other)} + {self.name}")

    def __sub__(self, other):
        return self if _is(other, 0.0) else self.code.let(f"{self.name} - {_term(other)}")

    def __rsub__(self, other):
        return -self if _is(other, 0.0) else self.code.let(f"{_term(other)} - {self.name}")

    def __mul__(self, other):
        if isinstance(other, Symbol):
            return self.code.let(f"{self.name} * {other.name}")
        return _scaled(self, other, f"{self.name} * {other!r}")

    def __rmul__(self, other):
        return _scaled(self, other, f"{other!r} * {self.name}")

    def __neg__(self):
        return self.code.let(f"-{self.name}")


def _is(x, value):
    return not isinstance(x, Symbol) and x == value


def _term(x):
    return x.name if isinstance(x, Symbol) else repr(float(x))


def _scaled(symbol, factor, expression):
    if factor == 0.0:
        return 0.0
    if factor == 1.0:
        return symbol
    if factor == -1.0:
        return -symbol
    return symbol.code.let(expression)


class _Code:
    def __init__(self):
        self.lines = []

    def let(self, expression):
        name = f"x{len(self.lines)}"
        self.lines.append(f"    {name} = {expression}")
        return Symbol(self, name)


def _source(value):
    if isinstance(value, (list, tuple)):
        inner = ", ".join(_source(v) for v in value)
        return f"[{inner}]" if isinstance(value, list) else f"({inner},)"
    return _term(value)


def compile_function(name, arguments, algorithm):
    """``def name(*arguments)`` returning what ``algorithm`` returns for them, specialized.

    ``arguments``: {argument name: length of the list it is}; ``algorithm`` gets, per argument, a list
    of symbols and ``cos``, ``sin`` (which take and give symbols), and returns floats and symbols in
    nested lists and tuples."""
    code = _Code()
    symbols = [[code.let(f"{a}[{i}]") for i in range(n)] for a, n in arguments.items()]
    result = algorithm(*symbols, cos=lambda x: code.let(f"cos({x.name})"), sin=lambda x: code.let(f"sin({x.name})"))
    source = "\n".join([f"def {name}({', '.join(arguments)}):", *code.lines, f"    return {_source(result)}", ""])
    namespace = {"cos": math.cos, "sin": math.sin}
    exec(compile(source, f"<{name}, specialized>", "exec"), namespace)   # noqa: S102 (code of floats and names)
    return namespace[name]
