"""Benchmark of the master and the FMUs: ``python -m cosim.bench [--quick]``.

Prints, from one run so that the figures are comparable (docs/performance.md explains each):
  paper study       wall time of each controller run and of the whole study, with CSV recording;
                    the same equations in one Python loop without FMI (benchmarks/inprocess_paper.py),
                    whose results must be identical, and the ratio co-simulation / in-process
  per-step split    where a step of NDO-NTSMC goes: each FMU's doStep, setReal and getReal, the
                    master's copying of values, recording, and the rest of the master
  call floor        the same FMI calls made by a bare loop over fmpy, with no master around them,
                    for the paper FMUs and for chains of no-op FMUs (C and pythonfmu): the master's
                    overhead per FMU per step is ours minus that floor
  scaling           chains of 1..30 small FMUs, runs of 1e3..1e5 steps: cost per FMU and per step
  memory            resident memory along a long recorded run (results stream to disk)
  libcosim          the same FMUs and step in libcosim (libcosimpy, from our SSP export), against
                    our Jacobi master, each in a fresh process on the same core
  targets           the figures above next to the targets of issues 3 and 6
Every timing is the best of --repeat runs, measurement and reference interleaved; the process
pins itself to one core (--cpu, default 0) so that all figures share the same conditions.
Nothing about time is asserted: the figures are printed.  Needs the source tree (benchmarks/,
tests/bench_support/).
"""
import argparse
import gc
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from . import algorithm, config, execution, recorder
from .cli import leave_process
from .component import Component
from .model_exchange import make_component

ROOT = Path(__file__).resolve().parent.parent
TIMED_RUN = ROOT / "benchmarks" / "timed_run.py"
pc = time.perf_counter


# --- small helpers ---------------------------------------------------------------------------
def _source_tree():
    """Import the benchmark helpers that live in the source tree (not installed)."""
    if not (ROOT / "benchmarks" / "inprocess_paper.py").exists():
        sys.exit("cosim.bench: needs the source tree (benchmarks/ and tests/bench_support/ next to cosim/)")
    for folder in (ROOT, ROOT / "tests"):
        if str(folder) not in sys.path:
            sys.path.insert(0, str(folder))


class Timing:
    """Best wall-clock and best CPU time [s] over repeated runs of one thing.

    Wall time is what the targets are about; the process CPU time (all its threads) is printed
    beside it because it hardly changes when other processes load the machine."""

    def __init__(self, wall=math.inf, cpu=math.inf):
        self.wall, self.cpu = wall, cpu

    def keep_best(self, other):
        self.wall, self.cpu = min(self.wall, other.wall), min(self.cpu, other.cpu)
        return self

    def __truediv__(self, other):
        return Timing(self.wall / other.wall, self.cpu / other.cpu)


def best_of(repeat, *runs):
    """Run each callable (returning a Timing) ``repeat`` times, interleaved; the best of each."""
    best = [Timing() for _ in runs]
    for _ in range(repeat):
        for b, run in zip(best, runs):
            b.keep_best(run())
    return best


def timed(fn, *args):
    w0, c0 = pc(), time.process_time()
    fn(*args)
    return Timing(pc() - w0, time.process_time() - c0)


def us(seconds, per):
    return 1e6 * seconds / per


def machine():
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = "%.1f %.1f %.1f" % os.getloadavg()
    except OSError:
        load = "n/a"
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "n/a"
    return {"cpu": model, "nproc": os.cpu_count(), "affinity": affinity, "load": load,
            "python": platform.python_version(), "platform": platform.platform()}


def versions():
    from importlib import metadata

    found = []
    for name in ("fmpy", "pythonfmu", "libcosimpy"):
        try:
            found.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            found.append(f"{name} (not installed)")
    return ", ".join(found)


class Section:
    """Prints a titled block of aligned lines."""

    def __init__(self, title):
        print(f"\n== {title} " + "=" * max(0, 76 - len(title)))

    @staticmethod
    def line(text=""):
        print("  " + text, flush=True)


# --- workloads -------------------------------------------------------------------------------
def chain_config(folder, fmu, n, stop, step=1e-3, params=None):
    """A ring of n copies of a one-input one-output FMU: c1.y -> c2.u -> ... -> cn.y -> c1.u."""
    data = {"name": f"ring of {n}", "components": {}, "connections": [],
            "experiment": {"start": 0.0, "stop": stop, "step": step}}
    for i in range(n):
        data["components"][f"c{i + 1}"] = {"fmu": str(fmu), "parameters": params(i) if params else {}}
        data["connections"].append({"from": f"c{i + 1}.y", "to": f"c{(i + 1) % n + 1}.u"})
    path = Path(folder) / f"ring_{Path(fmu).stem}_{n}_{stop:g}.json"
    path.write_text(json.dumps(data))
    return path


def cosim(run, observers=()):
    """Timing of one execution of a prepared run."""
    w0, c0 = pc(), time.process_time()
    result = run.execute(list(observers))
    timing = Timing(pc() - w0, time.process_time() - c0)
    if result.status != "ok":
        raise SystemExit(f"cosim.bench: the {run.system.variant} run failed:\n{result.error.report()}")
    return timing


def recorded(run, path):
    return lambda: cosim(run, [recorder.CsvRecorder(path)])


class BareLoop:
    """The FMI calls of a Gauss-Seidel step through fmpy, with nothing else: the call floor.

    The FMUs are instantiated and initialized by the master's own code (not timed); the timed
    loop then calls fmpy's fmi2SetReal / fmi2DoStep / fmi2GetReal with the master's buffers and
    copies each input from its source by index.  No checks, no recording, no factor/offset
    (every connection in the benchmark systems is 1:1).  Only systems without algebraic loops.
    """

    def __init__(self, run):
        self.run = run

    def __call__(self):
        system, exp = self.run.system, self.run.system.experiment
        components = {}
        try:
            for name in system.components:
                components[name] = c = make_component(name, self.run.files[name], system.components[name])
                c.instantiate(exp.start, exp.stop)
                c.enter_initialization()
                c.set_start_values(self.run.structure.start_values[name])
                c.exit_initialization(exp.start)
            exchange = algorithm.Exchange(self.run.structure, components)
            algo = algorithm.GaussSeidel(self.run.structure, exchange, exp)
            algo.initialize(exp.start)
            plan = []
            for group in algo.groups:
                (port,) = group
                slave = port.component.fmu
                copies = [(i, src.out_values, j) for i, (src, j, _, _) in enumerate(port.plan)]
                plan.append((slave.fmi2SetReal, slave.fmi2DoStep, slave.fmi2GetReal, slave.component,
                             port.in_vrs, port.in_values, port.n_in, port.out_vrs, port.out_values, port.n_out,
                             copies))
            start, h, n = exp.start, exp.step, exp.n_steps
            w0, c0 = pc(), time.process_time()
            for k in range(1, n + 1):
                t = start + (k - 1) * h
                for set_real, do_step, get_real, c, in_vrs, in_values, n_in, out_vrs, out_values, n_out, copies in plan:
                    for i, values, j in copies:
                        in_values[i] = values[j]
                    if n_in:
                        set_real(c, in_vrs, n_in, in_values)
                    do_step(c, t, h, 1)
                    if n_out:
                        get_real(c, out_vrs, n_out, out_values)
            timing = Timing(pc() - w0, time.process_time() - c0)
            self.final = [v for port in algo.ports for v in port.out_values]
            return timing
        finally:
            for c in components.values():
                c.close()


class StepClock(recorder.Observer):
    """Times the step loop only: from the first sample to the end of the run."""

    def start(self, columns, n_samples):
        self.t0 = (pc(), time.process_time())

    def end(self, status):
        self.timing = Timing(pc() - self.t0[0], time.process_time() - self.t0[1])


def stepping(run):
    clock = StepClock()
    cosim(run, [clock])
    return clock.timing


# --- sections ----------------------------------------------------------------------------------
def paper_study(args, tmp, summary):
    from benchmarks import inprocess_paper

    s = Section(f"paper study: {Path(args.config).name}, every variant, stop {args.stop:g} s, "
                f"default step, CSV recording")
    study = config.load(args.config)
    s.line(f"{'run':12s} {'steps':>6s} {'load':>6s} {'co-sim':>7s} {'us/step':>8s} {'in-process':>10s} "
           f"{'ratio':>6s} {'ratio CPU':>9s}  results")
    total = {"cosim": Timing(0, 0), "inprocess": Timing(0, 0), "load": 0.0, "steps": 0}
    runs = {}
    for variant in study.variant_names:
        system = study.system(variant, {"stop": args.stop})
        t0 = pc()
        run = execution.Run(system)
        load = pc() - t0
        ours_csv, loop_csv = tmp / f"{variant}.csv", tmp / f"{variant}.inprocess.csv"

        def in_process():
            with open(loop_csv, "w", newline="", encoding="utf-8") as out:
                return timed(inprocess_paper.run, system, out)

        t_cosim, t_loop = best_of(args.repeat, recorded(run, ours_csv), in_process)
        same = "identical" if ours_csv.read_bytes() == loop_csv.read_bytes() else "DIFFERENT"
        n = system.experiment.n_steps
        r = t_cosim / t_loop
        s.line(f"{variant:12s} {n:6d} {load:6.3f} {t_cosim.wall:7.3f} {us(t_cosim.wall, n):8.1f} "
               f"{t_loop.wall:10.3f} {r.wall:6.2f} {r.cpu:9.2f}  {same}")
        for key, value in (("cosim", t_cosim), ("inprocess", t_loop)):
            total[key] = Timing(total[key].wall + value.wall, total[key].cpu + value.cpu)
        total["load"] += load
        total["steps"] += n
        runs[variant] = (run, t_cosim)
    r = total["cosim"] / total["inprocess"]
    s.line(f"{'whole study':12s} {total['steps']:6d} {total['load']:6.3f} {total['cosim'].wall:7.3f} "
           f"{us(total['cosim'].wall, total['steps']):8.1f} {total['inprocess'].wall:10.3f} {r.wall:6.2f} "
           f"{r.cpu:9.2f}")
    s.line(f"(whole study in CPU time: co-sim {total['cosim'].cpu:.3f} s, in-process {total['inprocess'].cpu:.3f} s)")
    s.line("times in s, best of the repeats; load: FMU extraction and structure checks; co-sim: Run.execute,")
    s.line("i.e. instantiate, initialize, step, record; in-process: the same equations in one loop writing")
    s.line("the same CSV; results: the two CSV files compared byte for byte")
    summary["study"] = total
    return runs


def _timing_wrapper(name, original, counters):
    """``original`` with its CPU time added to counters[(component name, name)] = [seconds, calls].

    CPU time of this thread (the FMUs run in it): wall-clock intervals of microseconds are
    inflated at random by other processes on a shared machine."""
    clock = time.thread_time

    def timed_method(self, *a):
        t0 = clock()
        result = original(self, *a)
        t1 = clock()
        key = (getattr(self, "name", None) or getattr(getattr(self, "component", None), "name", ""), name)
        entry = counters.setdefault(key, [0.0, 0])
        entry[0] += t1 - t0
        entry[1] += 1
        return result
    return timed_method


@contextmanager
def instrumented(counters):
    """Time Component.do_step/set_real/get_real, Port.fill and CsvRecorder.sample, per component."""
    patched = [(Component, "do_step"), (Component, "set_real"), (Component, "get_real"),
               (algorithm.Port, "fill"), (recorder.CsvRecorder, "sample")]
    originals = [(cls, name, getattr(cls, name)) for cls, name in patched]
    for cls, name, original in originals:
        setattr(cls, name, _timing_wrapper(name, original, counters))
    try:
        yield
    finally:
        for cls, name, original in originals:
            setattr(cls, name, original)


def wrapper_cost():
    """(seconds a timing wrapper adds to a run per call, seconds it adds to the timed interval itself),
    measured on an empty method."""
    class Empty:
        name = "x"

        def f(self):
            pass

    e, n = Empty(), 20000
    plain = min(timed(lambda: [e.f() for _ in range(n)]).cpu for _ in range(3))
    counters = {}
    Empty.f = _timing_wrapper("f", Empty.f, counters)
    wrapped = min(timed(lambda: [e.f() for _ in range(n)]).cpu for _ in range(3))
    inside, calls = counters[("x", "f")]
    return max(0.0, (wrapped - plain) / n), inside / calls


def split(args, runs, tmp, summary):
    variant = next(iter(runs))
    run, plain = runs[variant]
    n = run.system.experiment.n_steps
    s = Section(f"per-step split: {variant}, {n} steps (one instrumented run, CPU time)")
    added, inside = wrapper_cost()
    counters = {}
    with instrumented(counters):
        total = cosim(run, [recorder.CsvRecorder(tmp / "split.csv")]).cpu
    calls = sum(c for _, c in counters.values())
    cost = {key: max(0.0, seconds - calls_ * inside) for key, (seconds, calls_) in counters.items()}
    s.line(f"{'component':12s} {'doStep':>8s} {'setReal':>8s} {'getReal':>8s}  [us per step]")
    fmus = 0.0
    for name in run.system.components:
        d, st, g = (cost.get((name, k), 0.0) for k in ("do_step", "set_real", "get_real"))
        fmus += d + st + g
        s.line(f"{name:12s} {us(d, n):8.1f} {us(st, n):8.1f} {us(g, n):8.1f}")
    fill = sum(v for (c, k), v in cost.items() if k == "fill")
    rec = sum(v for (c, k), v in cost.items() if k == "sample")
    rest = total - fmus - fill - rec - calls * added
    s.line(f"FMI calls (doStep + setReal + getReal) {us(fmus, n):8.1f}")
    s.line(f"master: copying values between FMUs   {us(fill, n):8.1f}")
    s.line(f"master: recording (CSV row)           {us(rec, n):8.1f}")
    s.line(f"master: the rest (loop, row, checks)  {us(rest, n):8.1f}")
    s.line(f"total {us(total, n):.1f} us/step instrumented, {us(plain.cpu, n):.1f} without (best run above); the")
    s.line(f"wrappers' own {us(calls * added, n):.1f} us/step are taken off 'the rest' and {1e6 * inside:.2f} us per "
           f"timed call off each figure")
    s.line("exchange = copying + setReal + getReal; the controller computes its torque when tau is read,")
    s.line("so its control law runs inside its getReal; pythonfmu's own cost of every call is in the FMI figures")
    summary["split"] = {"fmi": us(fmus, n), "copy": us(fill, n), "record": us(rec, n), "rest": us(rest, n)}


def call_floor(args, runs, bench_fmus, tmp, summary):
    s = Section("FMI call floor: a bare loop over fmpy's calls vs the master (no recording)")
    s.line(f"{'system':28s} {'FMUs':>4s} {'steps':>6s} {'bare':>7s} {'ours':>7s} {'overhead':>9s} "
           f"{'overhead CPU':>12s} {'ours/bare':>9s}  [us per FMU per step]")
    rows = {}

    def compare(label, run, n_fmus, *others):
        t_bare, t_ours, *t_others = best_of(args.repeat, BareLoop(run), lambda: stepping(run), *others)
        n = run.system.experiment.n_steps * n_fmus
        b, o = us(t_bare.wall, n), us(t_ours.wall, n)
        oc = us(t_ours.cpu - t_bare.cpu, n)
        s.line(f"{label:28s} {n_fmus:4d} {run.system.experiment.n_steps:6d} {b:7.2f} {o:7.2f} {o - b:9.2f} "
               f"{oc:12.2f} {o / b:9.2f}")
        rows[label] = {"bare": b, "ours": o, "overhead": o - b, "overhead_cpu": oc}
        return t_bare, t_ours, t_others

    from benchmarks import inprocess_paper

    variant = next(iter(runs))
    run, _ = runs[variant]
    t_bare, t_ours, (t_loop,) = compare(f"paper {variant}", run, len(run.system.components),
                                        lambda: timed(inprocess_paper.run, run.system))
    n = run.system.experiment.n_steps
    s.line(f"  the same equations in-process, no recording: {us(t_loop.cpu, n):.1f} us/step CPU; bare / in-process "
           f"= {t_bare.cpu / t_loop.cpu:.2f}, ours / in-process = {t_ours.cpu / t_loop.cpu:.2f} (CPU):")
    s.line("  the bare ratio is the least any master driving these FMUs through fmpy can reach")
    summary["floor_vs_inprocess"] = t_bare.cpu / t_loop.cpu
    for kind in ("noop_c", "noop"):
        if bench_fmus.get(kind) is None:
            s.line(f"{kind}: skipped (no C compiler to build it)")
            continue
        for n_fmus in args.chains:
            path = chain_config(tmp, bench_fmus[kind], n_fmus, args.chain_steps * 1e-3)
            label = f"ring of no-op ({'C' if kind == 'noop_c' else 'pythonfmu'})"
            compare(label, execution.Run(config.load(path).system()), n_fmus)
            rows[f"{label} x{n_fmus}"] = rows.pop(label)
    s.line("bare: the same fmi2SetReal/fmi2DoStep/fmi2GetReal calls through fmpy with preallocated buffers")
    s.line("and nothing else; ours: the master's step loop (timed from the first sample); overhead = ours - bare")
    summary["floor"] = rows


def scaling(args, bench_fmus, tmp, summary):
    s = Section("scaling: rings of a small pythonfmu FMU (first-order lag), CSV recording")
    lag = bench_fmus["lag"]
    params = lambda i: {"T": 0.05 + 0.01 * i, "y0": 1.0 if i == 0 else 0.0}  # noqa: E731

    def measure(n_fmus, steps):
        run = execution.Run(config.load(chain_config(tmp, lag, n_fmus, steps * 1e-3, params=params)).system())
        (t,) = best_of(args.repeat if steps <= 10_000 else 1, recorded(run, tmp / "ring.csv"))
        s.line(f"{n_fmus:5d} {steps:7d} {t.wall:8.3f} {t.cpu:8.3f} {us(t.cpu, steps):9.1f} "
               f"{us(t.cpu, steps * n_fmus):12.2f}")
        return t.cpu

    s.line(f"{'FMUs':>5s} {'steps':>7s} {'wall':>8s} {'CPU':>8s} {'us/step':>9s} {'us/FMU/step':>12s}  (CPU time)")
    by_fmus = {n: measure(n, args.chain_steps) for n in args.chains}
    by_steps = {n: measure(3, n) for n in args.steps}

    def increments(times, per):
        keys = sorted(times)
        return [(a, b, us(times[b] - times[a], (b - a) * per)) for a, b in zip(keys, keys[1:])]

    fmu_inc = increments(by_fmus, args.chain_steps)
    step_inc = increments(by_steps, 3)
    s.line("marginal cost of one more FMU [us/FMU/step]: " + ", ".join(f"{a}->{b}: {c:.2f}" for a, b, c in fmu_inc))
    s.line("marginal cost of one more step [us/FMU/step]: " + ", ".join(f"{a:.0e}->{b:.0e}: {c:.2f}"
                                                                      for a, b, c in step_inc))
    s.line("linear = the marginal costs are equal; the first FMU also pays the per-step cost of the master")
    s.line("(loop, row, CSV line), the first steps the instantiation")
    summary["scaling"] = {"fmus": fmu_inc[-1][2] / fmu_inc[0][2], "steps": step_inc[-1][2] / step_inc[0][2]}


class Memory(recorder.Observer):
    """Resident set size along the run, sampled every ``every`` samples (Linux /proc)."""

    def __init__(self, every):
        self.every, self.trace = every, []

    @staticmethod
    def rss():
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

    def sample(self, k, row):
        if k % self.every == 0:
            self.trace.append((k, self.rss()))


def memory(args, tmp, summary):
    study = config.load(args.config)
    variant = study.variant_names[0]
    n = args.memory_steps
    system = study.system(variant, {"stop": n * 1e-3, "step": 1e-3})
    s = Section(f"memory: {variant}, {n} steps with CSV recording, resident set size along the run")
    if not Path("/proc/self/statm").exists():
        s.line("skipped: needs Linux /proc")
        return
    run = execution.Run(system)
    gc.collect()
    probe = Memory(max(1, n // 20))
    before = probe.rss()
    t = cosim(run, [recorder.CsvRecorder(tmp / "long.csv"), probe])
    trace = probe.trace
    mib = lambda b: b / 2 ** 20  # noqa: E731
    at = lambda f: next(r for k, r in trace if k >= f * n)  # noqa: E731
    s.line(f"before the run {mib(before):.1f} MiB; at 10 % {mib(at(0.1)):.1f}; at 50 % {mib(at(0.5)):.1f}; "
           f"at the end {mib(trace[-1][1]):.1f}; peak {mib(max(r for _, r in trace)):.1f}")
    growth = mib(trace[-1][1] - at(0.1))
    csv_size = mib((tmp / "long.csv").stat().st_size)
    s.line(f"growth from 10 % to the end: {growth:+.2f} MiB over {n - n // 10} steps, while {csv_size:.1f} MiB "
           f"of CSV were written; run time {t.wall:.1f} s")
    summary["memory"] = {"growth_mib": growth, "csv_mib": csv_size, "steps": n}


def libcosim(args, tmp, summary):
    study = config.load(args.config)
    variant = study.variant_names[0]
    system = study.system(variant, {"stop": args.stop})
    h, n = system.experiment.step, system.experiment.n_steps
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "?"
    s = Section(f"libcosim: {variant}, {n} steps of {h:g} s, Jacobi, no recording, fresh processes on CPU {cpus}")
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        s.line("skipped: libcosimpy is not installed (pip install libcosimpy)")
        return
    from . import ssp

    archive = ssp.export(args.config, variant, str(tmp / f"{variant}.ssp"), {"stop": args.stop})
    results = {}

    def child(kind, *argv):
        def go():
            done = subprocess.run([sys.executable, str(TIMED_RUN), kind, *map(str, argv)], capture_output=True,
                                  text=True, timeout=3600)
            if done.returncode != 0:
                raise SystemExit(f"cosim.bench: the {kind} run failed:\n{done.stderr[-2000:]}")
            results[kind] = json.loads(done.stdout.strip().splitlines()[-1])
            return Timing(results[kind]["seconds"], results[kind]["cpu_seconds"])
        return go

    t_ours, t_them = best_of(args.repeat, child("ours", args.config, variant, args.stop, h, "jacobi"),
                             child("libcosim", archive, round(h * 1e9), n))
    final_ours, final_them = results["ours"]["final"], results["libcosim"]["final"]
    angles = [k for k in final_them if k.startswith("plant.q[") and k in final_ours]
    diff = max(abs(final_ours[k] - final_them[k]) for k in angles) if angles else math.nan
    s.line(f"{'master':10s} {'wall [s]':>9s} {'us/step':>8s} {'CPU [s]':>8s}")
    for name, t in (("ours", t_ours), ("libcosim", t_them)):
        s.line(f"{name:10s} {t.wall:9.3f} {us(t.wall, n):8.1f} {t.cpu:8.3f}")
    r = t_ours / t_them
    s.line(f"ours / libcosim = {r.wall:.2f} in wall time, {r.cpu:.2f} in CPU time; final joint angles differ by "
           f"{diff:.2g} rad")
    s.line("(libcosim counts time in integer ns: ulp-sized differences of t grow in the sliding-mode loop,")
    s.line("see tests/test_ssp_libcosim.py, which checks both masters agree to 1e-9 at an exact step)")
    s.line("libcosim runs its fixed-step algorithm with its default worker threads, here all on one core;")
    s.line("pythonfmu FMUs hold the interpreter lock while they step, so they cannot step in parallel anyway")
    summary["libcosim"] = {"ours": t_ours, "libcosim": t_them, "ratio": r}


def targets(args, summary):
    s = Section("targets (issues 3 and 6)")
    s.line(f"{'figure':62s} {'wall':>7s} {'CPU':>7s} {'target':>7s}  wall / CPU")

    def row(what, wall, cpu, target, ok):
        verdict = " / ".join("met" if ok(v) else "NOT met" for v in (wall, cpu) if v is not None)
        cells = [f"{v:7.2f}" if v is not None else f"{'':7s}" for v in (wall, cpu)]
        s.line(f"{what:62s} {cells[0]} {cells[1]} {target:>7s}  {verdict}")

    floor = summary.get("floor", {})
    for label, what in ((next((k for k in floor if k.startswith("paper")), None), "paper FMUs"),
                        (next((k for k in reversed(list(floor)) if k.startswith("ring of no-op (C)")), None),
                         "largest C no-op ring")):
        if label:
            f = floor[label]
            row(f"master overhead above the fmpy floor, {what} [us/FMU/step]", f["overhead"], f["overhead_cpu"],
                "<= 10", lambda v: v <= 10)
    if "libcosim" in summary:
        r = summary["libcosim"]["ratio"]
        row("ours / libcosim, same FMUs and step, one core", r.wall, r.cpu, "<= 0.8", lambda v: v <= 0.8)
    study = summary["study"]
    r = study["cosim"] / study["inprocess"]
    row("co-simulated study / in-process loop of the same equations", r.wall, r.cpu, "<= 1.5", lambda v: v <= 1.5)
    if "floor_vs_inprocess" in summary:
        s.line(f"{'  (the FMI call floor alone, no master, no recording: bare loop / in-process)':62s} "
               f"{'':7s} {summary['floor_vs_inprocess']:7.2f}")
    full = study["steps"] == 30_000
    row(f"whole study, co-simulation time [s]{'' if full else ' (shorter: --stop)'}", study["cosim"].wall,
        study["cosim"].cpu, "< 5", lambda v: v < 5)
    if "scaling" in summary:
        sc = summary["scaling"]
        row("linear in FMUs: marginal cost per FMU, last / first increment", None, sc["fmus"], "~ 1",
            lambda v: 0.7 <= v <= 1.3)
        row("linear in steps: marginal cost per step, last / first increment", None, sc["steps"], "~ 1",
            lambda v: 0.7 <= v <= 1.3)
    if "memory" in summary:
        g = summary["memory"]["growth_mib"]
        row(f"flat memory: RSS growth over {summary['memory']['steps']} recorded steps [MiB]", None, g, "~ 0",
            lambda v: abs(v) < 2.0)
    s.line("'~ 1' is counted as met within 30 %, '~ 0' within 2 MiB.  Wall time is what the targets name; on")
    s.line("a machine loaded by other work it exceeds the CPU time, which then is the figure to trust")
    s.line("(docs/performance.md)")


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m cosim.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("config", nargs="?", default=str(ROOT / "paper.json"), help="the paper study (default: paper.json)")
    p.add_argument("--quick", action="store_true", help="a short smoke run (CI): small stop times and step counts")
    p.add_argument("--stop", type=float, help="stop time of the study runs [s] (default 10, --quick 0.2)")
    p.add_argument("--repeat", type=int, help="runs per timing, the best is kept (default 3, --quick 1)")
    p.add_argument("--cpu", type=int, default=0, help="the core to pin this process (and its children) to")
    p.add_argument("--no-pin", action="store_true", help="do not pin to one core")
    p.add_argument("--skip", action="append", default=[], choices=["split", "floor", "scaling", "memory", "libcosim"],
                   help="leave out a section (repeatable)")
    args = p.parse_args(argv)
    args.stop = args.stop or (0.2 if args.quick else 10.0)
    args.repeat = args.repeat or (1 if args.quick else 3)
    args.chains = [1, 3] if args.quick else [1, 3, 10, 30]
    args.chain_steps = 200 if args.quick else 10_000
    args.steps = [100, 1000] if args.quick else [1_000, 10_000, 100_000]
    args.memory_steps = 1000 if args.quick else 100_000
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    _source_tree()
    from bench_support.build_bench_fmus import ensure_built

    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {args.cpu})
        except OSError as exc:
            sys.exit(f"cosim.bench: cannot pin to CPU {args.cpu}: {exc.strerror}; choose --cpu or --no-pin")
    m = machine()
    s = Section("machine")
    s.line(f"{m['cpu']}, nproc {m['nproc']}, pinned to {m['affinity']}, load average {m['load']} at start")
    s.line(f"Python {m['python']} on {m['platform']}; {versions()}")
    s.line(f"{'quick smoke run' if args.quick else 'full run'}: best of {args.repeat}")
    bench_fmus = ensure_built()
    summary = {}
    with tempfile.TemporaryDirectory(prefix="cosim_bench_") as folder:
        tmp = Path(folder)
        runs = paper_study(args, tmp, summary)
        if "split" not in args.skip:
            split(args, runs, tmp, summary)
        if "floor" not in args.skip:
            call_floor(args, runs, bench_fmus, tmp, summary)
        if "scaling" not in args.skip:
            scaling(args, bench_fmus, tmp, summary)
        if "memory" not in args.skip:
            memory(args, tmp, summary)
        if "libcosim" not in args.skip:
            libcosim(args, tmp, summary)
        targets(args, summary)
    return 0


def cli():
    """``main()``, then leave without interpreter teardown while pythonfmu libraries are loaded
    (cosim.component.leave_process); a failure is one line on stderr and exit code 1."""
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
    leave_process(code or 0)


if __name__ == "__main__":
    cli()
