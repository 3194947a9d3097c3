"""The master's command, ``python -m cosim.master system.json`` (cosim.master is its light entry point).

Runs every variant of a system description (or those named with --variant), writes one CSV per
run and prints a summary; the analysis the description names (its ``analysis.plugin``,
cosim.results.analysis) then writes its tables and figures.  Its exit codes are the table
cosim.errors.EXIT_CODES (--help lists them).
"""
import argparse
import sys
import time
from functools import partial
from pathlib import Path

from .cli import add_common_options, check_workers, run_command
from .description import config, single_fmu
from .errors import ConfigError, OutputError, epilog
from .fmi.loader import load_fmus
from .results import analysis as analyses
from .results.output import check_writable, lock_folder, result_path
from .results.recorder import CsvRecorder, Progress
from .run import execution, pacing
from .run.algorithms import ALGORITHMS


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m cosim.master", description="Command line of the co-simulation master: "
                                "``python -m cosim.master system.json``.",
                                epilog=epilog(), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("config", help="JSON system description (see cosim/description/schema/system.schema.json), or an SSP: "
                                  "a .ssp, or a folder with SystemStructure.ssd and resources/; or one FMU, a .fmu")
    p.add_argument("-o", "--output", help="output folder (default: results/<config name>/ next to the config)")
    p.add_argument("-v", "--variant", action="append", help="run only this variant (repeatable)")
    p.add_argument("--stop", type=float, help="override the stop time [s]")
    p.add_argument("--step", type=float, help="override the communication step [s]")
    p.add_argument("--algorithm", choices=list(ALGORITHMS), help="override the master algorithm")
    p.add_argument("--isolate", action="store_true",
                   help="run every FMU in a process of its own: a crash or hang of an FMU stops only its run")
    p.add_argument("--validate", action="store_true", help="check the description and the FMUs, run nothing")
    p.add_argument("--strict", action="store_true", help="refuse an FMU for any flaw of its model description (by "
                                                         "default a flaw that does not stop a run is a warning)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--fmu-logging", action="store_true", help="turn on every FMU's logging (default: per component)")
    single_fmu.add_options(p)
    rt = p.add_argument_group("real time", "pace the runs against the wall clock (cosim.run.pacing) and watch them "
                                           "live in a browser (cosim.results.live)")
    rt.add_argument("--real-time", nargs="?", const=1.0, type=float, metavar="FACTOR",
                    help="pace each run: 1 wall clock (the default FACTOR), 0.5 half speed, 2 twice")
    rt.add_argument("--overrun", choices=["catch-up", "fail"], help="when late: catch up (default) or fail (exit 4)")
    rt.add_argument("--max-lateness", type=float, metavar="S", help="lateness [s] that fails (default: one step)")
    rt.add_argument("--lateness-column", action="store_true", help="a paced run's CSV gets a column 'lateness' [s]")
    rt.add_argument("--live", action="store_true", help="serve a live scope of the runs on 127.0.0.1")
    rt.add_argument("--live-port", type=int, default=0, metavar="PORT", help="its port (default: a free one)")
    rt.add_argument("--live-signals", metavar="A,B", help="signals it plots, e.g. plant.q,controller.tau "
                                                           "(default: the analysis's choice, else all)")
    e = p.add_argument_group("ensemble", "a chaotic result is a distribution: after the runs, N more runs per variant "
                                         "from perturbed initial states, through cosim.sweep (for an analysis that "
                                         "offers ensembles, as its settings say)")
    e.add_argument("--ensemble", type=int, metavar="N", help="runs per variant (e.g. 32); median and 10-90 %% band")
    where = e.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run the ensemble on an existing dask cluster")
    where.add_argument("--serial", action="store_true", help="run the ensemble in this process (no dask)")
    e.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster (default: cores)")
    args = add_common_options(p).parse_args(argv)
    if args.ensemble is not None and args.ensemble < 2:
        p.error("--ensemble N needs N >= 2 runs")
    for name in ("real_time", "max_lateness"):
        if getattr(args, name) is not None and not 0 < getattr(args, name) < float("inf"):
            p.error(f"--{name.replace('_', '-')} needs a number greater than 0")
    if (args.scheduler or args.serial or args.workers is not None) and args.ensemble is None:
        p.error("--scheduler, --serial and --workers apply to --ensemble N only")
    check_workers(p, args)
    return args


def main(argv=None):
    return run_command(run_study, parse_args(sys.argv[1:] if argv is None else argv))


#: Names the output folder uses for files of its own (an analysis adds those it writes): no variant may take them.
RESERVED_NAMES = ()


def load_description(path, args=None, fmus=None):
    """A JSON system description, an SSP (its importer is imported only for a file that is not .json), or
    one FMU with the command line's settings (cosim.description.single_fmu; ``fmus``: {path: FmuFile}, given
    the FMU it read)."""
    if single_fmu.is_fmu(path):
        return single_fmu.from_args(path, args, fmus)
    single_fmu.refuse_options(args, path)
    if Path(path).suffix.lower() != ".json":
        from .description import ssp_import

        if ssp_import.is_ssp(path):
            return ssp_import.load(path)
    return config.load(path)


def run_study(args):
    fmus = {}      # {path: FmuFile}: each FMU read once for every variant (cosim.fmi.loader.load_fmus)
    study = load_description(args.config, args, fmus)
    analysis = analyses.select(study.data.get("analysis"), study.path)
    if args.ensemble is not None and not (analysis and analysis.supports("ensemble")):
        raise ConfigError(f"{study.path}: --ensemble needs an analysis that runs ensembles; "
                          + (f"the analysis '{analysis.name}' does not" if analysis else
                             "the description names none ($.analysis.plugin)")
                          + "; leave out --ensemble")
    overrides = _overrides(args)
    variants = list(dict.fromkeys(args.variant or study.variant_names))
    for v in sorted({v for v in args.variant or () if args.variant.count(v) > 1}):
        print(f"warning: variant '{v}' is given twice with -v; it runs once", file=sys.stderr)
    systems = [study.system(v, overrides) for v in variants]
    for spec in (s for system in systems for s in system.components.values()):
        spec.logging = spec.logging or args.fmu_logging
        spec.isolated, spec.strict = spec.isolated or args.isolate, spec.strict or args.strict
    runs = [execution.Run(system, load_fmus(system, fmus)) for system in systems]
    checked = analysis.plugin.check(analysis.settings, runs) if analysis and analysis.supports("check") else []
    warnings = sorted({w for r in runs for w in r.structure.warnings} | set(checked))
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    if args.validate:
        for r in runs:
            s = r.structure
            print(f"{r.system.variant}: {len(s.links)} connections, order {' -> '.join(s.order)}, "
                  f"algorithm {r.system.experiment.algorithm}, {r.system.experiment.n_steps} steps"
                  + (f", algebraic loops {s.loops}" if s.loops else ""))
            print(f"  tolerance: {tolerances(s)}")
        if any(r.system.experiment.real_time for r in runs):
            print("  real time: --validate runs nothing, so nothing is paced")
        print(f"{study.path.name}: valid")
        return 0
    # absolute: an FMU that changes the working directory must not move the results
    out = (Path(args.output) if args.output else study.path.parent / "results" / study.path.stem).absolute()
    reserved = RESERVED_NAMES + (analysis.outputs if analysis else ())
    paths = {r.system.variant: result_path(out, r.system.variant, ".csv", reserved) for r in runs}
    check_writable(out)
    if args.live:
        from .results import live   # its web server (http.server) only for --live: start-up (issue 26)

        args.live = live.LiveServer(args.live_port), live.layouts(
            runs, args.live_signals and args.live_signals.split(","),
            analysis and analysis.supports("live_signals") and partial(analysis.plugin.live_signals, analysis.settings))
        print(f"live scope: {args.live[0].url}", file=sys.stderr, flush=True)
    with lock_folder(out):
        return _run_and_analyse(study, runs, paths, out, analysis, args)


def _overrides(args):
    return {k: v for k, v in (("stop", args.stop), ("step", args.step), ("algorithm", args.algorithm),
                              ("real_time", args.real_time), ("overrun", args.overrun),
                              ("max_lateness", args.max_lateness)) if v is not None}


def _run_and_analyse(study, runs, paths, out, analysis, args):
    """Run each variant into its CSV, then the summary, and the analysis of what this command wrote."""
    results, written, t0 = [], {}, time.perf_counter()
    if args.live:
        from .results import live
    keep = bool(analysis and analysis.supports("report"))    # its values, for the analysis: not read back
    series = {}
    for r in runs:
        name = r.system.variant
        recorder = CsvRecorder(paths[name], lateness=args.lateness_column, keep=keep)
        scope = [live.LiveScope(args.live[0], name, args.live[1][name])] if args.live else []
        result = r.execute([recorder] + ([] if args.quiet else [Progress(name)]) + scope)
        results.append(result)
        if recorder.committed:
            written[name], series[name] = paths[name], recorder.series()
        for w in result.fmu_warnings:
            print(f"warning: {w}", file=sys.stderr)
        if result.error is not None:
            print(result.error.report(), file=sys.stderr)
        if result.status == "interrupted":
            break
    wall = time.perf_counter() - t0
    figures, notes, codes = [], [], []
    if analysis and analysis.supports("report") and written:
        finished = [analyses.Finished(res.variant, written.get(res.variant), res.status, res.steps, series.get(res.variant))
                    for res in results]
        try:
            figures, notes = analysis.plugin.report(analysis.settings, finished, out,
                                                    not args.no_figures and results[-1].status != "interrupted")
        except OutputError as exc:   # a full disk: the summary of the runs still follows
            print(exc.report(), file=sys.stderr)
            codes.append(exc.exit_code)
    print(f"\n{study.path.name}: {len(results)} run(s) in {wall:.2f} s; results in {out}")
    for res, r in zip(results, runs):
        n = r.system.experiment.n_steps
        print(f"  {res.variant:12s} {res.status:12s} {res.steps} steps" + ("" if res.status == "ok" else
                                                                           f" of {n} (unfinished)"))
        for line in pacing.summary(res.pacing):
            print(f"  {'':12s} {line}")
        if any(value is not None for value, _ in r.structure.tolerances.values()):
            print(f"  {'':12s} tolerance: {tolerances(r.structure)}")
    if written:
        print(f"  files: {', '.join(p.name for p in written.values())}")
    codes += [res.error.exit_code for res in results if res.error is not None]
    if args.ensemble and not codes and results[-1].status == "ok":
        figures += run_ensemble(study, args, [r.system.variant for r in runs], out, analysis)
    else:
        for line in notes:
            print(line)
    for f in figures:
        print(f"  figure: {f}")
    return max(codes) if codes else 0


def tolerances(structure):
    """'plant 1e-05 (the FMU's DefaultExperiment), observer none ...': what each component is given."""
    return ", ".join(f"{name} {value:g} ({source})" if value is not None else f"{name} none"
                     for name, (value, source) in structure.tolerances.items())


def run_ensemble(study, args, variants, out, analysis):
    """The analysis's ensemble (--ensemble N) through cosim.sweep: in this process, or on dask."""
    from .sweep import DaskExecutor, SerialExecutor

    executor = SerialExecutor if args.serial else (lambda plan: DaskExecutor(plan, args.scheduler, args.workers))
    request = analyses.Ensemble(args.ensemble, variants, _overrides(args), executor, not args.quiet,
                                not args.no_figures)
    return analysis.plugin.ensemble(analysis.settings, study, request, out)

