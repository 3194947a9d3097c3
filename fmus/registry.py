"""This project's FMUs as the master's ``builtin:NAME`` FMUs (entry point ``cosim.builtin_fmus``).

The master knows nothing of this package: it finds ``BUILTINS`` through the entry point declared
in pyproject.toml and asks it for paths; an FMU is built here when it is missing or stale.
"""
from . import build


class Builtins:
    """The provider interface of cosim.loader: ``names()`` and ``paths(names) -> {name: path}``."""

    def names(self):
        return list(build.FMUS)

    def paths(self, names):
        return build.ensure_built(list(names))


BUILTINS = Builtins()
