"""This project's FMUs as the master's ``builtin:NAME`` FMUs (entry point ``cosim.builtin_fmus``).

The master knows nothing of this package: it finds ``BUILTINS`` through the entry point declared
in pyproject.toml and asks it for paths; an FMU is built here when it is missing or stale.  The
one build option is ``arm`` (an arm description or a URDF, fmus/arm_build.py): without it the
FMUs are the paper's 2-DOF arm.  fmus.build is imported only where fmus/stamp.py cannot tell that the FMUs
asked for are fresh.
"""
from . import stamp


class Builtins:
    """The provider interface of cosim.fmi.loader: ``names()`` and ``paths(requests)``."""

    def names(self):
        known = stamp.names()
        if known is None:
            from . import build
            known = list(build.FMUS)
        return known

    def paths(self, requests):
        """One path (or the exception that says why not) per (name, options) request, in order."""
        results = [None] * len(requests)
        plain = [i for i, (_, options) in enumerate(requests) if not options]
        if plain:
            wanted = sorted({requests[i][0] for i in plain})
            built = stamp.fresh(wanted)
            if built is None:
                from . import build
                built = build.ensure_built(wanted)
            for i in plain:
                results[i] = built[requests[i][0]]
        by_arm = {}
        if len(plain) < len(requests):
            from . import arm_build      # the arm machinery only for FMUs built for an arm
        for i, (name, options) in enumerate(requests):
            if options:
                unknown = sorted(set(options) - {arm_build.OPTION})
                if unknown:
                    results[i] = ValueError(f"unknown build option '{unknown[0]}' (builtin FMUs take only "
                                            f"'{arm_build.OPTION}')")
                elif name not in arm_build.ARM_FMUS:
                    results[i] = ValueError(arm_build.refusal(name))
                else:
                    by_arm.setdefault(options[arm_build.OPTION], []).append(i)
        for arm, indices in by_arm.items():
            try:
                built = arm_build.ensure_built(sorted({requests[i][0] for i in indices}), arm)
                for i in indices:
                    results[i] = built[requests[i][0]]
            except Exception as exc:  # noqa: BLE001 - reported for each component that asked for it
                for i in indices:
                    results[i] = exc
        return results


BUILTINS = Builtins()
