"""The command line of sweeps: ``python -m cosim.sweep SWEEP.json``.

Its exit codes are those of cosim.errors.EXIT_CODES but 4 (a failed run is a recorded result, not an
error); --help lists them.  This module parses the command line and stays light (as cosim.master);
what the command does is cosim.sweep.command.
"""
import argparse
import sys

from ..cli import add_common_options, check_workers, run_and_leave, run_command
from ..errors import code_of, epilog


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m cosim.sweep", description="Parameter sweeps and Monte Carlo studies of a system description, run on dask.distributed.",
                                epilog=epilog(leave_out=[code_of("simulation error")]),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep", help="JSON sweep file (see docs/sweeps.md)")
    p.add_argument("-o", "--output", help="output folder (default: results/<sweep file name>/ next to the sweep file)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing dask cluster, e.g. tcp://host:8786")
    where.add_argument("--serial", action="store_true", help="run in this process, one after another (no dask)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster (default: cores)")
    p.add_argument("--isolate", action="store_true",
                   help="run each FMU in a process of its own on the workers too (--serial always does)")
    p.add_argument("--in-process", action="store_true",
                   help="with --serial: run the FMUs in this process (faster; a crashing FMU ends the study)")
    p.add_argument("--retry-failed", action="store_true", help="run the runs recorded as failed again")
    p.add_argument("--validate", action="store_true", help="check the sweep, the system and the FMUs; run nothing")
    p.add_argument("--figures-only", action="store_true", help="draw the figures from runs.csv; run nothing")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    args = add_common_options(p).parse_args(argv)
    check_workers(p, args)
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from . import command      # here: a supervised study forks before its modules are imported (cosim.supervisor)

    return run_command(command.run_study, args, where="before the runs started", outcome="nothing was run")


def cli():
    """The command: ``main()``, then leave without finalizing the interpreter, where a pythonfmu
    library loaded by serial runs can abort the process (see cosim.cli.leave_process).  ``--serial
    --in-process`` runs under the supervisor (cosim.supervisor), as the master does: a run whose FMU
    kills the process is a failed row, every row before it kept, exit 4."""
    if "--serial" in sys.argv[1:] and "--in-process" in sys.argv[1:]:
        from ..supervisor import supervise

        supervise(main)
    run_and_leave(main)
