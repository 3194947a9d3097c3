"""Command line of the co-simulation master: ``python -m cosim.master paper.json``.

Runs every variant of a system description (or those named with --variant), writes one CSV per
run, a metrics table and the figures, and prints a summary.  Its exit codes are the table
cosim.errors.EXIT_CODES (--help lists them).
"""
import argparse
import csv
import math
import signal
import sys
import time
from pathlib import Path

from paper_analysis import metrics

from .cli import add_common_options, run_and_leave, run_command
from .description import config
from .errors import ConfigError, Interrupted, OutputError, epilog
from .results.output import atomic_write, check_writable, lock_folder, result_path
from .results.recorder import CsvRecorder, Progress
from .run import execution
from .run.algorithms import ALGORITHMS


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m cosim.master", description=__doc__.split("\n\n")[0],
                                epilog=epilog(), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("config", help="JSON system description (see cosim/description/schema/system.schema.json), or an SSP: "
                                  "a .ssp, or a folder with SystemStructure.ssd and resources/")
    p.add_argument("-o", "--output", help="output folder (default: results/<config name>/ next to the config)")
    p.add_argument("-v", "--variant", action="append", help="run only this variant (repeatable)")
    p.add_argument("--stop", type=float, help="override the stop time [s]")
    p.add_argument("--step", type=float, help="override the communication step [s]")
    p.add_argument("--algorithm", choices=list(ALGORITHMS), help="override the master algorithm")
    p.add_argument("--isolate", action="store_true",
                   help="run every FMU in a process of its own: a crash or hang of an FMU stops only its run")
    p.add_argument("--validate", action="store_true", help="check the description and the FMUs, run nothing")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--fmu-logging", action="store_true", help="turn on every FMU's logging (default: per component)")
    e = p.add_argument_group("ensemble", "a chaotic result is a distribution: after the runs, N more runs per variant "
                                         "from perturbed initial states (analysis.ensemble), through cosim.sweep")
    e.add_argument("--ensemble", type=int, metavar="N", help="runs per variant (e.g. 32); median and 10-90 %% band")
    where = e.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run the ensemble on an existing dask cluster")
    where.add_argument("--serial", action="store_true", help="run the ensemble in this process (no dask)")
    e.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster (default: cores)")
    args = add_common_options(p).parse_args(argv)
    if args.ensemble is not None and args.ensemble < 2:
        p.error("--ensemble N needs N >= 2 runs")
    if (args.scheduler or args.serial or args.workers) and args.ensemble is None:
        p.error("--scheduler, --serial and --workers apply to --ensemble N only")
    return args


def main(argv=None):
    return run_command(run_study, parse_args(sys.argv[1:] if argv is None else argv))


#: Names the output folder uses for files of its own: no variant may take them.
RESERVED_NAMES = ("metrics", "observer_steps", "ensemble")


def load_description(path):
    """A JSON system description, or an SSP (its importer is imported only for a file that is not .json)."""
    if Path(path).suffix.lower() != ".json":
        from .description import ssp_import

        if ssp_import.is_ssp(path):
            return ssp_import.load(path)
    return config.load(path)


def run_study(args):
    study = load_description(args.config)
    overrides = {k: v for k, v in (("stop", args.stop), ("step", args.step), ("algorithm", args.algorithm))
                 if v is not None}
    variants = list(dict.fromkeys(args.variant or study.variant_names))
    for v in sorted({v for v in args.variant or () if args.variant.count(v) > 1}):
        print(f"warning: variant '{v}' is given twice with -v; it runs once", file=sys.stderr)
    systems = [study.system(v, overrides) for v in variants]
    for spec in (s for system in systems for s in system.components.values()):
        spec.logging = spec.logging or args.fmu_logging
    for system in systems if args.isolate else ():
        for spec in system.components.values():
            spec.isolated = True
    runs = [execution.Run(system) for system in systems]
    analysis = study.data.get("analysis")
    warnings = sorted({w for r in runs for w in r.structure.warnings} | set(analysis_warnings(runs, analysis)))
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    if args.validate:
        for r in runs:
            s = r.structure
            print(f"{r.system.variant}: {len(s.links)} connections, order {' -> '.join(s.order)}, "
                  f"algorithm {r.system.experiment.algorithm}, {r.system.experiment.n_steps} steps"
                  + (f", algebraic loops {s.loops}" if s.loops else ""))
            print(f"  tolerance: {tolerances(s)}")
        print(f"{study.path.name}: valid")
        return 0
    # absolute: an FMU that changes the working directory must not move the results
    out = (Path(args.output) if args.output else study.path.parent / "results" / study.path.stem).absolute()
    paths = {r.system.variant: result_path(out, r.system.variant, ".csv", RESERVED_NAMES) for r in runs}
    check_writable(out)
    with lock_folder(out):
        return _run_and_analyse(study, runs, paths, out, analysis, args)


def _run_and_analyse(study, runs, paths, out, analysis, args):
    """Run each variant into its CSV, then the metrics and figures of what this command wrote."""
    results, written, t0 = [], {}, time.perf_counter()
    for r in runs:
        name = r.system.variant
        recorder = CsvRecorder(paths[name])
        result = r.execute([recorder] + ([] if args.quiet else [Progress(name)]))
        results.append(result)
        if recorder.committed:
            written[name] = paths[name]
        for w in result.fmu_warnings:
            print(f"warning: {w}", file=sys.stderr)
        if result.error is not None:
            print(result.error.report(), file=sys.stderr)
        if result.status == "interrupted":
            break
    wall = time.perf_counter() - t0
    figures, codes = [], []
    if analysis and written:
        try:
            figures = analyse(study, results, out, analysis,
                              not args.no_figures and results[-1].status != "interrupted", written)
        except OutputError as exc:   # a full disk: the summary of the runs still follows
            print(exc.report(), file=sys.stderr)
            codes.append(exc.exit_code)
    print(f"\n{study.path.name}: {len(results)} run(s) in {wall:.2f} s; results in {out}")
    for res, r in zip(results, runs):
        n = r.system.experiment.n_steps
        print(f"  {res.variant:12s} {res.status:12s} {res.steps} steps" + ("" if res.status == "ok" else
                                                                           f" of {n} (unfinished)"))
        if any(value is not None for value, _ in r.structure.tolerances.values()):
            print(f"  {'':12s} tolerance: {tolerances(r.structure)}")
    codes += [res.error.exit_code for res in results if res.error is not None]
    if args.ensemble and not codes and results[-1].status == "ok":
        figures += run_ensemble(study, args, [r.system.variant for r in runs], out, analysis)
    elif analysis and analysis.get("ensemble") and written:
        print("  (one run per variant: where a law is chaotic, its RMS and TV are one sample of a distribution; "
              "--ensemble 32 gives the median and 10-90 % band over perturbed initial states)")
    for f in figures:
        print(f"  figure: {f}")
    return max(codes) if codes else 0


def tolerances(structure):
    """'plant 1e-05 (the FMU's DefaultExperiment), observer none ...': what each component is given."""
    return ", ".join(f"{name} {value:g} ({source})" if value is not None else f"{name} none"
                     for name, (value, source) in structure.tolerances.items())


def run_ensemble(study, args, variants, out, analysis):
    """The ensemble: runs, its summary table (ensemble.csv, printed) and its figure."""
    from paper_analysis import ensemble

    from .sweep import DaskExecutor, SerialExecutor

    executor = SerialExecutor if args.serial else (lambda plan: DaskExecutor(plan, args.scheduler, args.workers))
    overrides = {k: v for k, v in (("stop", args.stop), ("step", args.step), ("algorithm", args.algorithm))
                 if v is not None}
    plan, outcome = ensemble.run(study, out / "ensemble", executor, args.ensemble, variants, overrides,
                                 progress=not args.quiet)
    if not outcome.complete:
        signum = signal.SIGTERM if outcome.exit_code == Interrupted.SIGNALS[signal.SIGTERM][1] else signal.SIGINT
        raise Interrupted(signum, f"the finished ensemble runs are in {out / 'ensemble'}; the same command resumes",
                          "during the ensemble")
    frame = ensemble.results(out / "ensemble", plan)
    rows = ensemble.summary(frame, plan)
    write_table(out / "ensemble.csv", rows)
    spec = ensemble.settings(study)
    print(f"\nEnsemble: {args.ensemble} runs per variant, {', '.join(spec['perturb'])} x (1 +- {spec['relative']:g}); "
          f"median [10 %, 90 %]")
    print(f"  {'variant':12s} {'joint':>5s} {'RMS [rad]':>30s} {'TV(tau) [N.m/s]':>30s} {'failed':>6s}")
    cells = {(r["variant"], r["joint"], r["metric"]): r for r in rows}
    for variant in plan.sweep.variants:
        for j in range(1, plan.joints + 1):
            rms, tv = (cells.get((variant, j, m)) for m in ("rms", "torque_tv"))
            print(f"  {variant:12s} {j:5d} {ensemble.band(rms, 3) if rms else '-':>30s} "
                  f"{ensemble.band(tv, 3) if tv else '-':>30s} {rms['failed'] if rms else 0:6d}")
    if args.no_figures or not analysis:
        return []
    from paper_analysis import figures

    return [figures.ensemble(frame, plan, analysis, out / "ensemble.png")]


def analysis_warnings(runs, analysis):
    """Analysis settings that cannot give metrics: signals no run records, a window after the stop time.
    The signals the metrics need (position, reference) are a config error when a run lacks them."""
    if not analysis:
        return []
    warnings = []
    for key, name in analysis.items():
        if not isinstance(name, str):
            continue
        missing = [r.system.variant for r in runs if not _records(r, name)]
        if missing and key in ("position", "reference"):
            raise ConfigError(f"$.analysis.{key}: '{name}' is not a signal of variant(s) {', '.join(missing)}; "
                              f"name a connected or recorded vector, e.g. plant.q")
        if missing and len(missing) == len(runs):
            warnings.append(f"$.analysis.{key}: '{name}' is recorded by no run; its metrics are left out")
    for r in runs:
        exp = r.system.experiment
        if analysis.get("from_time", exp.start) > exp.stop:
            warnings.append(f"$.analysis.from_time = {analysis['from_time']:g} s is after the stop time {exp.stop:g} s "
                            f"of variant '{r.system.variant}': its metrics are NaN; lower from_time or raise the stop time")
    return warnings


def _records(run, name):
    recorded = {f"{c}.{v}" for c, v in run.structure.recorded}
    return name in recorded or any(c.startswith(name + "[") for c in recorded)


def analyse(study, results, out, analysis, make_figures, written):
    """Metrics table (CSV and printed next to the paper's Table 2) and figures, from the CSV files this
    command wrote (never an earlier run's); a run that did not finish is marked "unfinished"."""
    frames = {variant: metrics.read_csv(path) for variant, path in written.items()}
    unfinished = {res.variant: f"{res.status} after {res.steps} steps" for res in results if res.status != "ok"}
    paper = analysis.get("paper_rms", {})
    paper_obs = analysis.get("paper_observer", {})
    rows = []
    for variant, frame in frames.items():
        for m in metrics.run_metrics(frame, analysis):
            j = m.pop("joint")
            ref = paper.get(variant, [math.nan] * j)[j - 1] if j <= len(paper.get(variant, [])) else math.nan
            tracking = {k: m.pop(k) for k in metrics.TRACKING if k in m}
            rows.append({"variant": variant, "joint": j, **tracking, "paper_rms": ref,
                         "rms_relative_difference": (tracking["rms"] - ref) / ref if ref == ref and ref else math.nan,
                         **m, **({"unfinished": unfinished[variant]} if variant in unfinished else {})})
    write_table(out / "metrics.csv", rows)
    steps = [{"variant": variant, **metrics.flat_step(r)} for variant, frame in frames.items()
             for r in metrics.observer_steps(frame, analysis)]
    if steps:
        write_table(out / "observer_steps.csv", steps)
    print_table(rows, analysis, paper_obs)
    if not make_figures:
        return []
    from paper_analysis import figures

    return figures.all_figures(frames, analysis, out)


def write_table(path, rows):
    """Rows of dicts as CSV, every key a column (atomic: never a truncated file)."""
    with atomic_write(path, newline="") as fh:
        keys = list(dict.fromkeys(k for r in rows for k in r))
        writer = csv.DictWriter(fh, keys, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def print_table(rows, analysis, paper_obs):
    start = analysis.get("from_time", 0.0)
    print(f"\nTracking error, eq. (34), t >= {start:g} s  (ours vs. the paper's Table 2)")
    print(f"  {'variant':12s} {'joint':>5s} {'RMS [rad]':>11s} {'paper':>8s} {'ours/paper':>10s} "
          f"{'max|e| [rad]':>12s} {'TV(tau) [N.m/s]':>15s}")
    for r in rows:
        ratio = r["rms"] / r["paper_rms"] if r["paper_rms"] == r["paper_rms"] and r["paper_rms"] else math.nan
        print(f"  {r['variant']:12s} {r['joint']:5d} {r['rms']:11.3e} {r['paper_rms']:8.4f} {ratio:10.3g} "
              f"{r['max_error']:12.3e} {r.get('torque_tv', math.nan):15.4g}")
    obs = [r for r in rows if "observer_steps" in r]
    if obs:
        print(f"\nObserver after each friction step (paper: {paper_obs.get('response_time', math.nan)} s, "
              f"{paper_obs.get('overshoot_percent', math.nan)} % overshoot); means over the settled steps, "
              f"each measured until the next change of the friction; chattering: not measurable, the estimate "
              f"overshoots by more than the step (observer_steps.csv gives each step's outcome)")
        print(f"  {'variant':12s} {'joint':>5s} {'steps':>5s} {'settled':>7s} {'chattering':>10s} {'t90 [s]':>8s} "
              f"{'t2% [s]':>8s} {'overshoot [%]':>13s} {'coupling [N.m]':>14s}")
        for r in obs:
            print(f"  {r['variant']:12s} {r['joint']:5d} {r['observer_steps']:5d} {r['observer_settled']:7d} "
                  f"{r['observer_chattering']:10d} {r['observer_response_time']:8.3f} {r['observer_settling_time']:8.3f} "
                  f"{r['observer_overshoot_percent']:13.2f} {r['observer_coupling']:14.3g}")


def cli():
    """The command: ``main()``, then leave without finalizing the interpreter (see leave_process)."""
    run_and_leave(main)


if __name__ == "__main__":
    cli()
