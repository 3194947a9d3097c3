"""Errors the master reports to the user, and the one table of the exit codes every command returns.

``EXIT_CODES`` owns the codes: the error classes take their ``exit_code`` from it, the commands'
``--help`` epilogs are made from it (``epilog``), and so are the tables of README.md and
docs/errors.md (``render_table``, written by ``python -m studies.report``).
"""
import signal
import textwrap
from typing import NamedTuple


class ExitCode(NamedTuple):
    """One exit code: its number, the first words of its message (its name) and what it means."""

    code: int
    name: str
    meaning: str


#: Every exit code of the commands (python -m cosim.master, python -m cosim.sweep, ...).
EXIT_CODES = (
    ExitCode(0, "success", "success (a run that an FMU ended early included; a sweep's failed runs are recorded "
                           "results, not errors)"),
    ExitCode(1, "internal error", "a bug in the master; run again with `--debug` for the traceback"),
    ExitCode(2, "config error", "the system description (or a command-line override) is wrong or does not fit "
                                "the FMUs"),
    ExitCode(3, "FMU error", "an FMU file cannot be used, or an FMI call failed outside the step loop "
                             "(instantiation, initialization)"),
    ExitCode(4, "simulation error", "an FMU step failed, a value became NaN or Inf, an algebraic "
                                    "loop did not converge, an FMU's process died, a call did not return within "
                                    "`step_timeout`, the run took longer than `run_timeout`"),
    ExitCode(5, "output error", "the output folder cannot be written (checked before the run starts), another run "
                                "is writing to it, or the disk filled up during the run"),
    ExitCode(6, "cluster error", "the dask cluster of a sweep or an ensemble cannot be reached or used (a "
                                 "worker lacks a package)"),
    ExitCode(130, "interrupted", "SIGINT (Ctrl-C); the results so far are written"),
    ExitCode(143, "interrupted", "SIGTERM; the results so far are written"),
)


def code_of(name, meaning=""):
    """The code named ``name`` (and, for "interrupted", whose meaning starts with ``meaning``)."""
    codes = [e.code for e in EXIT_CODES if e.name == name and e.meaning.startswith(meaning)]
    if len(codes) != 1:
        raise KeyError(f"{len(codes)} exit codes are named {name!r} with a meaning starting {meaning!r}")
    return codes[0]


def _said(e):
    """'name: meaning', or the meaning alone where it starts with the name (success, the signals)."""
    return e.meaning if e.name in ("success", "interrupted") else f"{e.name}: {e.meaning}"


def epilog(leave_out=()):
    """The --help text of a command's exit codes, all but ``leave_out`` (for argparse.RawDescriptionHelpFormatter)."""
    lines = ["exit codes:"]
    for e in (e for e in EXIT_CODES if e.code not in leave_out):
        lines += textwrap.wrap(_said(e).replace("`", ""), 100, initial_indent=f"  {e.code:<5d}",
                               subsequent_indent=" " * 7)
    return "\n".join(lines)


def render_table(kinds=True):
    """EXIT_CODES as a Markdown table; with ``kinds`` a column of each message's first words."""
    if kinds:
        return "".join(["| exit code | kind (first word of the message) | meaning |\n| --- | --- | --- |\n"]
                       + [f"| {e.code} | {'' if e.code == 0 else f'`{e.name}:`'} | {e.meaning} |\n" for e in EXIT_CODES])
    return "".join(["| exit code | meaning |\n| --- | --- |\n"] + [f"| {e.code} | {_said(e)} |\n" for e in EXIT_CODES])


def did_you_mean(word, candidates):
    """' (did you mean \'x\'?)' for the closest of candidates, or '': every unknown-name message's hint."""
    import difflib      # only for a message: start-up (issue 26)

    close = difflib.get_close_matches(str(word), list(candidates), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def describe_exit(code):
    """'died of SIGSEGV (segmentation fault)' or 'exited with code 0': a process's end (a wait status
    as os.waitstatus_to_exitcode gives it, None: it stopped answering), as an isolated FMU's or a
    supervised run's process is reported."""
    if code is None:
        return "stopped answering"
    if code < 0:
        try:
            sig = signal.Signals(-code)
            return f"died of {sig.name} ({signal.strsignal(sig).lower()})"
        except ValueError:
            return f"died of signal {-code}"
    return f"exited with code {code}"


class CosimError(Exception):
    """An error with a message for the user; ``exit_code`` is what the command returns."""

    exit_code = code_of("internal error")
    kind = "error"
    #: Most problems a report lists; the rest are counted (10^5 bad connections would print 30 MB).
    MAX_LISTED = 50

    def __init__(self, message, problems=None):
        self.problems = list(problems or [])
        super().__init__(message)

    def report(self):
        lines = [f"{self.kind}: {self}"]
        listed = self.problems[:self.MAX_LISTED]
        lines += ["  - " + str(p).replace("\n", "\n    ") for p in listed]  # FMU logs may span lines
        if len(self.problems) > len(listed):
            lines.append(f"  ... and {len(self.problems) - len(listed)} more problem(s), not listed: fix these first")
        return "\n".join(lines)


class ConfigError(CosimError):
    """The system description is malformed or inconsistent with the FMUs."""

    exit_code = code_of("config error")
    kind = "config error"


class FmuError(CosimError):
    """An FMU could not be loaded, is invalid, or an FMI call failed outside the step loop."""

    exit_code = code_of("FMU error")
    kind = "FMU error"


class SimulationError(CosimError):
    """The run failed: an FMU step failed, a value became NaN/Inf, a loop did not converge."""

    exit_code = code_of("simulation error")
    kind = "simulation error"


class Terminated(CosimError):
    """An FMU asked to end the simulation (fmi2Terminated, terminateSimulation): the run ends there
    normally, with every communication point before it recorded."""

    exit_code = code_of("success")
    kind = "terminated"


class OutputError(CosimError):
    """Results cannot be written where asked."""

    exit_code = code_of("output error")
    kind = "output error"


class Interrupted(BaseException):
    """SIGINT or SIGTERM stopped the work; what was computed before is written.

    A BaseException, as KeyboardInterrupt is, so that no ``except Exception`` that turns a
    failure into a result (a failed sweep run, say) swallows it."""

    kind = "interrupted"
    #: signal -> (its name in messages, its exit code: 128 + the signal number, as shells report it)
    SIGNALS = {s: (label, code_of("interrupted", label))
               for s, label in ((signal.SIGINT, "SIGINT (Ctrl-C)"), (signal.SIGTERM, "SIGTERM"))}

    def __init__(self, signum, outcome="results computed so far are written", where=""):
        self.signum, self.where = signum, where
        self.signal_name, self.exit_code = self.SIGNALS[signum]
        self.problems = []
        super().__init__(f"stopped by {self.signal_name}{' ' + where if where else ''}; {outcome}")

    def report(self):
        return f"{self.kind}: {self}"
