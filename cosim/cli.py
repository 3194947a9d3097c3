"""What every command of the master shares: exit codes, signals, --debug, and leaving the process.

``run_command(body, args, where, outcome)`` runs ``body(args)`` and turns what it raises into one
message on stderr and its exit code (the table cosim.errors.EXIT_CODES): a CosimError its own
code, SIGINT and SIGTERM theirs (an ``Interrupted`` raised by the handler installed here),
anything else an internal error, with the traceback only under ``--debug``.  ``where`` and ``outcome`` say what an interruption
outside a run means for this command.
"""
import atexit
import os
import signal
import sys
import threading
import traceback

from .errors import CosimError, Interrupted, code_of
from .fmi import blackbox


def add_common_options(parser, progress=True):
    """--debug, and -q/--quiet for a command that shows progress."""
    if progress:
        parser.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks of internal errors")
    return parser


def check_workers(parser, args):
    """--workers N: at least one worker, and only for the local cluster (exit 2 through argparse)."""
    if args.workers is not None and (args.workers < 1 or args.scheduler or args.serial):
        parser.error(f"--workers {args.workers}: --workers N needs N >= 1 and applies to the local cluster only")


def report_internal(exc, debug):
    """A bug of ours: one line on stderr, the traceback only with --debug; the internal error's exit code."""
    if debug:
        traceback.print_exception(exc)
    print(f"internal error: {type(exc).__name__}: {exc} (run again with --debug for the traceback)", file=sys.stderr)
    return code_of("internal error")


def _raise_interrupted(signum, frame):
    raise Interrupted(signum)


def run_command(body, args, where="outside a run", outcome="finished runs are written"):
    """``body(args)``'s exit code, every failure reported as one message (see the module docstring)."""
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_interrupted) if in_main else None
    try:
        return body(args)
    except CosimError as exc:
        print(exc.report(), file=sys.stderr)
        return exc.exit_code
    except (KeyboardInterrupt, Interrupted) as exc:
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        print(Interrupted(signum, outcome, where).report(), file=sys.stderr)
        return Interrupted.SIGNALS[signum][1]
    except SystemExit as exc:   # leave through leave_process all the same (see install_exit_hook)
        return exc.code if isinstance(exc.code, int) else 1
    except Exception as exc:  # noqa: BLE001 - a bug of ours
        return report_internal(exc, getattr(args, "debug", False))
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)


def run_and_leave(main):
    """A console command: ``main()``, an FMU's exit() reported (cosim.run.watchdog), then leave_process."""
    from .run.watchdog import install_exit_hook

    install_exit_hook()     # safe: leave_process ends the process with os._exit
    try:
        code = main()
    except SystemExit as exc:   # --help, an argparse error: still through leave_process
        code = exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1
    leave_process(code)


def leave_process(code):
    """Exit with ``code`` without finalizing the interpreter.

    A pythonfmu FMU's library, loaded into this process, can corrupt the heap after the
    interpreter is finalized (glibc aborts with 134 instead of the documented exit code, about
    one run in sixteen here).  Output is flushed and our exit handlers (removal of the extracted
    FMUs) still run; only the interpreter's and the libraries' own teardown is skipped."""
    sys.stdout.flush()
    sys.stderr.flush()
    atexit._run_exitfuncs()
    blackbox.finished()     # a supervising parent (cosim.supervisor) passes the code on
    os._exit(code)
