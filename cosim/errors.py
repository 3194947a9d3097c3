"""Errors the master reports to the user, each with its documented exit code."""
import difflib
import signal


def did_you_mean(word, candidates):
    """' (did you mean \'x\'?)' for the closest of candidates, or '': every unknown-name message's hint."""
    close = difflib.get_close_matches(str(word), list(candidates), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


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


class Terminated(CosimError):
    """An FMU asked to end the simulation (fmi2Terminated, terminateSimulation): the run ends there
    normally, with every communication point before it recorded."""

    exit_code = 0
    kind = "terminated"


class OutputError(CosimError):
    """Results cannot be written where asked."""

    exit_code = 5
    kind = "output error"


class Interrupted(BaseException):
    """SIGINT or SIGTERM stopped the work; what was computed before is written.

    A BaseException, as KeyboardInterrupt is, so that no ``except Exception`` that turns a
    failure into a result (a failed sweep run, say) swallows it."""

    kind = "interrupted"
    SIGNALS = {signal.SIGINT: ("SIGINT (Ctrl-C)", 130), signal.SIGTERM: ("SIGTERM", 143)}

    def __init__(self, signum, outcome="results computed so far are written", where=""):
        self.signum = signum
        self.signal_name, self.exit_code = self.SIGNALS[signum]
        self.problems = []
        super().__init__(f"stopped by {self.signal_name}{' ' + where if where else ''}; {outcome}")

    def report(self):
        return f"{self.kind}: {self}"
