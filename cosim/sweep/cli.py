"""The command line of sweeps: ``python -m cosim.sweep SWEEP.json``.

Its exit codes are those of cosim.errors.EXIT_CODES but 4 (a failed run is a recorded result, not an
error); --help lists them.
"""
import argparse
import signal
import sys
import time
from collections import Counter
from pathlib import Path

from ..cli import add_common_options, check_workers, run_and_leave, run_command
from ..errors import Interrupted, OutputError, code_of, epilog
from ..results.output import check_writable, lock_folder
from ..run import watchdog
from .executors import DaskExecutor, SerialExecutor
from .plan import make_plan
from .results import RESULTS_FILE, read_results
from .spec import load
from .study import run_plan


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
    return run_command(run_study, parse_args(sys.argv[1:] if argv is None else argv),
                       where="before the runs started", outcome="nothing was run")


def run_study(args):
    sweep = load(args.sweep)
    out = Path(args.output) if args.output else sweep.path.parent / "results" / sweep.path.stem
    plan = make_plan(sweep)
    for w in plan.warnings:
        print(f"warning: {w}", file=sys.stderr)
    if args.figures_only:
        return _figures(plan, out)
    if args.validate:
        sizes = " x ".join([f"{len(a.values)} {a.name}" for a in sweep.grid_axes]
                           + ([f"{sweep.samples} samples"] if sweep.random_axes else [])
                           + [f"{len(sweep.variants)} variant(s)"])
        print(f"{sweep.path.name}: valid; {len(plan.runs)} runs ({sizes}), "
              f"{next(iter(plan.bases.values())).experiment.n_steps} steps each; results would go to {out / RESULTS_FILE}")
        return 0
    check_writable(out)
    with lock_folder(out):
        return _run_into(args, sweep, plan, out)


def _run_into(args, sweep, plan, out):
    """The study's runs into out/runs.csv, then its summary and figures."""
    if args.isolate or (args.serial and not args.in_process):   # a crash or hang then fails one run only
        for base in plan.bases.values():
            for spec in base.components.values():
                spec.isolated = True
    if args.serial:
        executor = SerialExecutor(plan)
    else:
        executor = DaskExecutor(plan, args.scheduler, args.workers)
    t0 = time.perf_counter()
    with watchdog.afterword(f"interrupted: {resume_hint(out)}"):   # a run that ends the process (a hang, a signal)
        outcome = run_plan(plan, out, executor, args.retry_failed, progress=not args.quiet)
    wall = time.perf_counter() - t0
    print(f"\n{sweep.path.name}: {outcome.ran} run(s) in {wall:.1f} s on {getattr(executor, 'name', 'dask')}"
          + (f", {outcome.skipped} finished earlier (resumed)" if outcome.skipped else "")
          + f"; results in {out / RESULTS_FILE}")
    if not outcome.complete:
        left = outcome.planned - outcome.skipped - outcome.ran
        print(f"interrupted: {left} of {outcome.planned} runs not done; {resume_hint(out)}", file=sys.stderr)
        return outcome.exit_code or Interrupted.SIGNALS[signal.SIGINT][1]
    summary(plan, out)
    if not args.no_figures:
        _figures(plan, out)
    return 0


def resume_hint(out):
    return f"every finished run is in {out / RESULTS_FILE}; run the same command again to resume"


def summary(plan, out):
    """Per variant: runs, failures and the spread over the study of the columns the analysis picks
    (its ``summary_columns``); the commonest errors."""
    frame = read_results(out / RESULTS_FILE)
    frame = frame[frame["run_id"].isin({r.run_id for r in plan.runs})]   # the summary reads runs.csv whole
    analysis = plan.sweep.analysis
    spread = (analysis.plugin.summary_columns(analysis.settings, plan.metric_columns)
              if analysis and analysis.supports("summary_columns") else {})
    print(f"  {'variant':12s} {'runs':>5s} {'failed':>6s}" + "".join(f" {header:>36s}" for header in spread.values()))
    for variant in plan.sweep.variants:
        rows = frame[frame["variant"] == variant]
        ok = rows[rows["status"] == "ok"]
        cells = ""
        for c in spread:
            v = ok[c].astype(float)
            cells += (f" {v.min():11.3e} {v.median():11.3e} {v.max():11.3e} " if len(v) else f" {'-':>36s}")
        print(f"  {variant:12s} {len(rows):5d} {int((rows['status'] != 'ok').sum()):6d}{cells}")
    errors = Counter(frame.loc[frame["status"] != "ok", "error"])
    for text, n in errors.most_common(3):
        print(f"  {n} run(s) failed with: {text}")


def _figures(plan, out):
    """The analysis's figures of the study (its ``sweep_figures``), from runs.csv."""
    path = out / RESULTS_FILE
    if not path.exists():
        raise OutputError(f"no results to draw: {path} does not exist; run the sweep first")
    analysis = plan.sweep.analysis
    if not (analysis and analysis.supports("sweep_figures")):
        return 0
    frame = read_results(path)
    made = analysis.plugin.sweep_figures(analysis.settings, plan, frame[frame["run_id"].isin({r.run_id for r in plan.runs})],
                                         out)
    for f in made:
        print(f"  figure: {f}")
    return 0


def cli():
    """The command: ``main()``, then leave without finalizing the interpreter, where a pythonfmu
    library loaded by serial runs can abort the process (see cosim.cli.leave_process).  ``--serial
    --in-process`` runs under the supervisor (cosim.supervisor), as the master does: a run whose FMU
    kills the process is a failed row, every row before it kept, exit 4."""
    if "--serial" in sys.argv[1:] and "--in-process" in sys.argv[1:]:
        from ..supervisor import supervise

        supervise(main)
    run_and_leave(main)
