"""Errors the master reports to the user, each with its documented exit code."""
import sys
import traceback


def report_internal(exc, debug):
    """A bug of ours: one line on stderr, the traceback only with --debug; exit code 1."""
    if debug:
        traceback.print_exc()
    print(f"internal error: {type(exc).__name__}: {exc} (run again with --debug for the traceback)", file=sys.stderr)
    return 1


class CosimError(Exception):
    """An error with a message for the user; ``exit_code`` is what the command returns."""

    exit_code = 1
    kind = "error"

    def __init__(self, message, problems=None):
        self.problems = list(problems or [])
        super().__init__(message)

    def report(self):
        lines = [f"{self.kind}: {self}"]
        lines += ["  - " + str(p).replace("\n", "\n    ") for p in self.problems]  # FMU logs may span lines
        return "\n".join(lines)


class ConfigError(CosimError):
    """The system description is malformed or inconsistent with the FMUs."""

    exit_code = 2
    kind = "config error"


class FmuError(CosimError):
    """An FMU could not be loaded, is invalid, or an FMI call failed outside the step loop."""

    exit_code = 3
    kind = "FMU error"


class SimulationError(CosimError):
    """The run failed: an FMU step failed, a value became NaN/Inf, a loop did not converge."""

    exit_code = 4
    kind = "simulation error"


class OutputError(CosimError):
    """Results cannot be written where asked."""

    exit_code = 5
    kind = "output error"


class Interrupted(CosimError):
    """The run was stopped by a signal; results so far are written."""

    kind = "interrupted"

    def __init__(self, signal_name, exit_code):
        self.exit_code = exit_code
        super().__init__(f"stopped by {signal_name}; results computed so far are written")
