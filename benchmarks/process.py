"""Sections "whole process" and "sweep throughput": what a user waits for, start-up included.

whole process  ``python -m cosim.master paper.json -v NDO-NTSMC --algorithm jacobi --no-figures`` (CSV,
               metrics) with the compiled and with the Python step loop, against libcosim running the
               variant's SSP export for the same time (timed_run.py: start Python, import libcosimpy,
               load, step), without recording and writing its results (its file observer), each a
               fresh process on the pinned core, timed from outside, after one warm-up run of each
sweep          runs per hour of ``python -m cosim.sweep sweeps/monte_carlo.json`` (one dask worker on the
               pinned core; --quick: 2 samples of 0.2 s, serial), with each step loop, and the worker's
               efficiency: its rate over the serial in-process rate (--serial --in-process)
"""
import json
import os
import resource
import subprocess
import sys
import time

from cosim.description import config
from cosim.run import step_loop

from .timing import ROOT, Section, Timing, best_of, exported

PYTHON_LOOP = {"COSIM_STEP_LOOP": "python"}


def child_env(env=None):
    """The environment of a timed child process: ours, plus ``env``, without PYTHONDONTWRITEBYTECODE (a
    user's default writes bytecode; with it set, every start-up would recompile the modules it imports)."""
    merged = {**os.environ, **(env or {})}
    merged.pop("PYTHONDONTWRITEBYTECODE", None)
    return merged


def warm_up(*runs):
    """Run each callable once, unmeasured (its bytecode written, its files in the page cache)."""
    for run in runs:
        run()


def children_cpu():
    """[s] of CPU the waited-for children used so far, to the microsecond (os.times counts clock ticks: 10 ms,
    5 % of a one-FMU run)."""
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    return used.ru_utime + used.ru_stime


def _process(argv, env=None):
    """Timing (wall, CPU of the children) of one command, from start to exit (environment: child_env)."""
    def go():
        before = children_cpu()
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, *map(str, argv)], cwd=ROOT, capture_output=True, text=True, timeout=3600,
                              env=child_env(env))
        wall = time.perf_counter() - t0
        cpu = children_cpu() - before
        if done.returncode != 0:
            raise SystemExit(f"benchmarks: {' '.join(map(str, argv))} failed:\n{done.stderr[-2000:]}")
        return Timing(wall, cpu)
    return go


def whole_process(args, tmp, summary):
    study = config.load(args.config)
    variant = study.variant_names[0]
    system = study.system(variant, {"stop": args.stop})
    h, n = system.experiment.step, system.experiment.n_steps
    s = Section(f"whole process: {variant}, {args.stop:g} s, Jacobi, start-up included, fresh processes")
    ours = ["-m", "cosim.master", args.config, "-v", variant, "--algorithm", "jacobi", "--no-figures", "-q",
            "--stop", str(args.stop), "-o", str(tmp / "process")]
    runs = [_process(ours), _process(ours, PYTHON_LOOP)]
    names = ["ours, compiled loop", "ours, Python loop"]
    try:
        import libcosimpy  # noqa: F401
        archive = exported(args.config, variant, args.stop, tmp)
        runs.append(_process(["-m", "benchmarks.timed_run", "libcosim", archive, round(h * 1e9), n]))
        written = tmp / "libcosim-results"
        written.mkdir(exist_ok=True)
        runs.append(_process(["-m", "benchmarks.timed_run", "libcosim", archive, round(h * 1e9), n, written]))
        names += ["libcosim", "libcosim, writing"]
    except ImportError:
        s.line("libcosim: not installed (pip install libcosimpy)")
    warm_up(*runs)
    times = dict(zip(names, best_of(args.repeat, *runs)))
    s.line(f"{'':22s} {'wall [s]':>9s} {'CPU [s]':>8s} {'/ libcosim':>10s} {'CPU':>6s} {'/ writing':>10s} {'CPU':>6s}")
    for name, t in times.items():
        cells = "".join(f" {r.wall:10.2f} {r.cpu:6.2f}" for r in (t / times[k] for k in names[2:] if k in times))
        s.line(f"{name:22s} {t.wall:9.3f} {t.cpu:8.3f}" + cells)
    s.line("ours: python -m cosim.master (load, run, CSV, metrics table); libcosim: python -m benchmarks.timed_run")
    s.line("libcosim (load the SSP, run, no recording; 'writing': with its file observer, every variable to CSV);")
    s.line("best of the repeats; CPU of the child processes")
    if "libcosim" in times:
        summary["process"] = {k: times[k] / times["libcosim"] for k in names[:2]}
        summary["process_writing"] = {k: times[k] / times["libcosim, writing"] for k in names[:2]}


def sweep_throughput(args, tmp, summary):
    source = json.loads((ROOT / "sweeps" / "monte_carlo.json").read_text())
    source["system"] = str(ROOT / "paper.json")
    if args.quick:
        source.update(samples=2, experiment={"stop": 0.2}, analysis={"from_time": 0.1})
    path = tmp / "monte_carlo.json"
    path.write_text(json.dumps(source))
    s = Section("sweep throughput: sweeps/monte_carlo.json, "
                + ("quick: 2 samples of 0.2 s, --serial" if args.quick else "one dask worker on the pinned core"))
    rates, cpu = {}, {}
    cases = [("compiled loop", None, ["--serial"] if args.quick else ["--workers", "1"]),
             ("Python loop", PYTHON_LOOP, ["--serial"] if args.quick else ["--workers", "1"]),
             ("serial", None, ["--serial", "--in-process"])]
    for name, env, where in cases:
        out = tmp / f"sweep-{name.split()[0]}"
        t = _process(["-m", "cosim.sweep", str(path), *where, "--no-figures", "-q", "-o", str(out)], env)()
        runs = sum(1 for _ in open(out / "runs.csv")) - 1
        rates[name], cpu[name] = 3600 * runs / t.wall, t.cpu / runs
        s.line(f"{name:14s} {runs} runs in {t.wall:7.2f} s (CPU {t.cpu:.2f} s): {rates[name]:8.0f} runs per hour")
    s.line(f"compiled / Python loop: {rates['compiled loop'] / rates['Python loop']:.2f}x the runs per hour "
           f"(cluster start-up and the metrics of each run included)")
    s.line(f"efficiency of one worker: {rates['compiled loop'] / rates['serial']:.2f} (its runs per hour over the "
           f"serial in-process rate, --serial --in-process), CPU per run {cpu['compiled loop'] / cpu['serial']:.2f}x "
           f"serial (whole commands: cluster start and stop included; N workers: python -m benchmarks.sweep_speedup)")
    summary["sweep"] = {k: rates[k] for k in ("compiled loop", "Python loop")}


def measure(args, tmp, summary):
    if "process" not in args.skip:
        whole_process(args, tmp, summary)
    if "sweep" not in args.skip:
        sweep_throughput(args, tmp, summary)
    if step_loop.library() is None:
        Section.line(f"(no compiled step loop here: {step_loop.why()}; both columns ran the Python loop)")
