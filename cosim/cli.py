"""What every command of the master shares: exit codes, signals, --debug, and leaving the process.

``run_command(body, args, where, outcome)`` runs ``body(args)`` and turns what it raises into one
message on stderr and its exit code (the table cosim.errors.EXIT_CODES): a CosimError its own
code, SIGINT and SIGTERM theirs (an ``Interrupted`` raised by the handler installed here),
anything else an internal error, with the traceback only under ``--debug``.  ``where`` and ``outcome`` say what an interruption
outside a run means for this command.

Signals, one rule: a command of this package ends on SIGINT and SIGTERM from its first import to
its exit, whatever disposition it inherited (a background job of a shell starts with SIGINT
ignored; ``kill -INT`` must still end it, as it ends a run).  Until ``run_command`` starts, a
signal is only recorded (``hold_signals``: no library's ``except`` clause can swallow it during the
imports), and ``run_command`` then ends the command with it at once; from there a signal raises
``Interrupted``, which a blocking call (``open()`` of a FIFO, a wait for a cluster) does not outlast.
A run records the first signal itself (cosim.run.execution) and the watchdog acts on a second.

A command's imports run without cyclic garbage collection (``start_command``): numpy and fmpy make
some 200,000 objects and no garbage, and the collections they would trigger cost about 3 % of a
one-FMU run.  ``run_command`` turns it back on, the imported objects frozen out of its way.
"""
import atexit
import gc
import os
import signal
import sys
import threading

from .errors import CosimError, Interrupted, code_of
from .fmi import blackbox

#: The processes that are commands of this package: ``python -m`` modules and console scripts
#: (pyproject.toml's [project.scripts] for cosim, checked by tests/test_errors_signals.py).
COMMANDS = {"cosim.master", "cosim.sweep", "cosim.description.ssp_export", "ndo-cosim", "ndo-sweep", "ndo-ssp"}
_HELD = []     # the signals received before run_command took over
_COLLECTION_PAUSED = []    # True while start_command keeps the garbage collector off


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
        import traceback      # only for a bug, shown: start-up (issue 26)

        traceback.print_exception(exc)
    print(f"internal error: {type(exc).__name__}: {exc} (run again with --debug for the traceback)", file=sys.stderr)
    return code_of("internal error")


def _raise_interrupted(signum, frame):
    raise Interrupted(signum)


def _hold(signum, frame):
    _HELD.append(signum)


def is_command():
    """Whether this process is one of COMMANDS: ``python -m NAME`` (read from the interpreter's own
    command line: runpy imports a package before its __main__ says what runs) or a console script."""
    argv = getattr(sys, "orig_argv", [])
    if "-m" in argv[1:-1]:
        return argv[argv.index("-m") + 1] in COMMANDS
    return os.path.basename(sys.argv[0] if sys.argv else "") in COMMANDS


def hold_signals():
    """SIGINT and SIGTERM are recorded from now on, until run_command acts on them (module docstring)."""
    if threading.current_thread() is threading.main_thread():
        for signum in Interrupted.SIGNALS:
            signal.signal(signum, _hold)


def held_signals():
    """The signals recorded so far and not yet acted on (a supervising parent counts them: its child,
    forked with them, acts on them)."""
    return list(_HELD)


def start_command():
    """In a process that is a command (called by cosim/__init__.py, on the first import): hold_signals(),
    and no garbage collection until run_command (see the module docstring)."""
    if is_command():
        hold_signals()
        if gc.isenabled():
            gc.disable()
            _COLLECTION_PAUSED.append(True)


def _resume_collection():
    """Garbage collection as before start_command, the objects made so far (the modules') left out of it."""
    if _COLLECTION_PAUSED:
        _COLLECTION_PAUSED.clear()
        gc.freeze()
        gc.enable()


def run_command(body, args, where="outside a run", outcome="finished runs are written"):
    """``body(args)``'s exit code, every failure reported as one message (see the module docstring)."""
    in_main = threading.current_thread() is threading.main_thread()
    previous = {signum: signal.signal(signum, _raise_interrupted) for signum in Interrupted.SIGNALS} if in_main else {}
    blackbox.begun()            # a supervising parent: what the process dies of from here is the command's
    _resume_collection()
    try:
        if _HELD:                   # a signal during the imports: the command ends before it starts
            raise Interrupted(_HELD.pop(0))
        return body(args)
    except CosimError as exc:
        print(exc.report(), file=sys.stderr)
        return exc.exit_code
    except (KeyboardInterrupt, Interrupted) as exc:
        said = isinstance(exc, Interrupted) and exc.where      # raised with its own place and outcome
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        print((exc if said else Interrupted(signum, outcome, where)).report(), file=sys.stderr)
        return Interrupted.SIGNALS[signum][1]
    except SystemExit as exc:   # leave through leave_process all the same (see install_exit_hook)
        return exc.code if isinstance(exc.code, int) else 1
    except Exception as exc:  # noqa: BLE001 - a bug of ours
        return report_internal(exc, getattr(args, "debug", False))
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)


def run_and_leave(main):
    """A console command: ``main()``, an FMU's exit() reported (cosim.run.watchdog), then leave_process; a
    failure before run_command took over (the command's modules, imported by ``main``, fail to import) is
    an internal error as one message too."""
    from .run.watchdog import install_exit_hook

    install_exit_hook()     # safe: leave_process ends the process with os._exit
    try:
        code = main()
    except SystemExit as exc:   # --help, an argparse error: still through leave_process
        code = exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1
    except Exception as exc:  # noqa: BLE001 - before run_command: an import of the command's modules failed
        code = report_internal(exc, "--debug" in sys.argv[1:])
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
    blackbox.finished(cleaned=True)     # a supervising parent (cosim.supervisor) passes the code on
    os._exit(code)

