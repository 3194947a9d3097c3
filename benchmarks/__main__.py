"""``python -m benchmarks [--quick] [--record FILE]``: every section of the benchmark, in one process pinned to one
core; with --record, its figures saved as data (what ``python -m studies.report --only benchmarks`` writes into
docs/data/benchmarks.json and renders into docs/performance.md and README.md)."""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from cosim.cli import leave_process

from . import __doc__ as DOC, arms, c_host, floor, libcosim, masters, memory, paper, process, record, scaling, split, \
    startup, targets
from . import self_contained
from .bench_fmus import ensure_built
from .timing import ROOT, Section, machine, versions


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=DOC.split("\n\n")[0])
    p.add_argument("config", nargs="?", default=str(ROOT / "paper.json"), help="the paper study (default: paper.json)")
    p.add_argument("--quick", action="store_true", help="a short smoke run (CI): small stop times and step counts")
    p.add_argument("--stop", type=float, help="stop time of the study runs [s] (default 10, --quick 0.2)")
    p.add_argument("--repeat", type=int, help="runs per timing, the best is kept (default 3, --quick 1)")
    p.add_argument("--cpu", type=int, default=0, help="the core to pin this process (and its children) to")
    p.add_argument("--no-pin", action="store_true", help="do not pin to one core")
    p.add_argument("--skip", action="append", default=[],
                   choices=["split", "floor", "c_host", "masters", "scaling", "memory", "libcosim", "arms", "process",
                            "sweep", "self_contained", "startup"],
                   help="leave out a section (repeatable)")
    p.add_argument("--record", type=Path, metavar="FILE",
                   help="also write the figures to FILE as JSON: every section's lines, the targets table, the "
                        "machine, load average, date and commit (docs/data/benchmarks.json is written so by "
                        "python -m studies.report --only benchmarks)")
    args = p.parse_args(argv)
    args.argv = list(argv)
    args.stop = args.stop or (0.2 if args.quick else 10.0)
    args.repeat = args.repeat or (1 if args.quick else 3)
    args.chains = [1, 3] if args.quick else [1, 3, 10, 30]
    args.rings = [1] if args.quick else [1, 10, 50]
    args.chain_steps = 200 if args.quick else 10_000
    args.steps = [100, 1000] if args.quick else [1_000, 10_000, 100_000]
    args.memory_steps = 1000 if args.quick else 100_000
    return args


def main(argv=None):
    started = time.perf_counter()
    args = parse_args(sys.argv[1:] if argv is None else argv)
    args.commit = record.commit() if args.record else None      # what is measured: the checkout as it starts
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {args.cpu})
        except OSError as exc:
            sys.exit(f"benchmarks: cannot pin to CPU {args.cpu}: {exc.strerror}; choose --cpu or --no-pin")
    m = machine()
    s = Section("machine")
    s.line(f"{m['cpu']}, nproc {m['nproc']}, pinned to {m['affinity']}, load average {m['load']} at start")
    s.line(f"Python {m['python']} on {m['platform']}; {versions()}")
    s.line(f"{'quick smoke run' if args.quick else 'full run'}: best of {args.repeat}")
    bench_fmus = ensure_built()
    summary = {}
    with tempfile.TemporaryDirectory(prefix="benchmarks_") as folder:
        tmp = Path(folder)
        runs = paper.measure(args, tmp, summary)
        if "split" not in args.skip:
            split.measure(args, runs, tmp, summary)
        if "floor" not in args.skip:
            floor.measure(args, runs, bench_fmus, tmp, summary)
        if "c_host" not in args.skip:
            c_host.measure(args, runs, tmp, summary)
        if "self_contained" not in args.skip:
            self_contained.measure(args, runs, tmp, summary)
        if "masters" not in args.skip:
            masters.measure(args, bench_fmus, tmp, summary)
        if "scaling" not in args.skip:
            scaling.measure(args, bench_fmus, tmp, summary)
        if "memory" not in args.skip:
            memory.measure(args, tmp, summary)
        if "libcosim" not in args.skip:
            libcosim.measure(args, tmp, summary)
        if "arms" not in args.skip:
            arms.measure(args, tmp, summary)
        process.measure(args, tmp, summary)
        startup.measure(args, tmp, summary)
        table = targets.report(args, summary)
    if args.record:
        record.write(args.record, args, m, summary, table, time.perf_counter() - started)
    return 0


def cli():
    """``main()``, then leave without interpreter teardown while pythonfmu libraries are loaded
    (cosim.cli.leave_process); a failure is one line on stderr and exit code 1."""
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
    leave_process(code or 0)


if __name__ == "__main__":
    cli()
