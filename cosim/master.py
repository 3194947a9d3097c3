"""Command line of the co-simulation master: ``python -m cosim.master system.json``.

Runs every variant of a system description (or those named with --variant), writes one CSV per
run and prints a summary; the analysis the description names (its ``analysis.plugin``,
cosim.results.analysis) then writes its tables and figures.  Its exit codes are the table
cosim.errors.EXIT_CODES (--help lists them).

This module is the command's entry point and stays light (cosim.cli and cosim.supervisor, the
standard library): the command forks its supervised child (cosim.supervisor) before fmpy, numpy
and the FMU code are imported, so that the parent stays a small process and the child shares no
heap with it (whose pages it would copy as it writes them).  What the command does is
cosim.command, imported by ``main``.
"""
import sys


def main(argv=None):
    """The command in this process: its exit code (what in-process callers and the tests use)."""
    from . import command

    return command.main(sys.argv[1:] if argv is None else argv)


def __getattr__(name):
    """The command's other names (parse_args, run_study, load_description, ...): cosim.command's, imported
    when first asked for (a dunder name is never the command's: asked by tools, it imports nothing)."""
    if not name.startswith("__"):
        from . import command

        if hasattr(command, name):
            return getattr(command, name)
    raise AttributeError(f"module 'cosim.master' has no attribute '{name}'")


def cli():
    """The command: ``main()`` in a process its parent outlives (cosim.supervisor), then leave without
    finalizing the interpreter (see cosim.cli.leave_process)."""
    from .supervisor import supervise

    supervise(main)


if __name__ == "__main__":
    cli()
