"""What ``python -m cosim.sweep SWEEP.json`` does (cosim.sweep.cli is its light entry point, which parses
the command line and imports this): the study's runs into runs.csv, its summary and figures."""
import signal
import sys
import time
from collections import Counter
from pathlib import Path

from ..errors import Interrupted, OutputError
from ..results.output import check_writable, lock_folder
from ..run import watchdog
from .executors import DaskExecutor, SerialExecutor
from .plan import make_plan
from .results import RESULTS_FILE, read_results
from .spec import load
from .study import run_plan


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
