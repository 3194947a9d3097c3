"""Section "C host": our FMUs in a host that is not Python (tests/fmu_host.c, with its own Gauss-Seidel
loop) against the same calls through fmpy (the floor section's bare loop), per FMU and step: from the
host's main thread, from a worker thread, and with pythonfmu's own binary as the FMUs had it before
fmus/pyloader (libpython preloaded, PYTHONHOME set), where each call from a thread without a Python
thread state created and destroyed one."""
import re
import sys
import sysconfig
from pathlib import Path

from fmus.toolchain import PYTHONFMU_BINARY
from tests.support import c_host

from .floor import BareLoop
from .timing import Section, Timing, best_of, us

LOOP = re.compile(r"step loop: (\d+) steps x (\d+) FMUs, wall ([\d.]+) s, cpu ([\d.]+) s")


def libpython():
    """This Python's shared library, for LD_PRELOAD, or None."""
    name = sysconfig.get_config_var("INSTSONAME") or ""
    for folder in ("lib", f"lib/{sysconfig.get_config_var('MULTIARCH')}", "lib64"):
        path = Path(sys.base_prefix) / folder / name
        if name.endswith(".so.1.0") and path.exists():
            return path
    return None


def measure(args, runs, tmp, summary):
    variant = next(iter(runs))
    run, _ = runs[variant]
    n_fmus, n_steps = len(run.system.components), run.system.experiment.n_steps
    s = Section(f"C host: {variant}, {n_steps} steps, per FMU and step, C host (env -i) vs fmpy")
    host = c_host.build_host(tmp)
    if host is None:
        s.line("skipped: no C compiler to build tests/fmu_host.c")
        return
    fmus = c_host.extract_fmus(list(run.system.components), tmp / "c_host_fmus")
    plan = c_host.write_plan(tmp / "c_host.plan", variant, fmus, args.stop)
    before = c_host.write_plan(tmp / "c_host_before.plan", variant, fmus, args.stop,
                               binary=lambda d, md: d / "binaries" / "linux64" / PYTHONFMU_BINARY)
    preload = libpython()

    def host_run(path, thread, env=None):
        def go():
            done = c_host.run(host, path, "--thread", thread, "--time", "--print", "none", env=env, timeout=3600)
            found = LOOP.search(done.stderr)
            if done.returncode != 0 or not found:
                raise SystemExit(f"benchmarks: the C host failed ({thread} thread):\n{done.stderr[-2000:]}")
            return Timing(float(found[3]), float(found[4]))
        return go

    cases = {"fmpy (bare loop, Python main thread)": BareLoop(run),
             "C host, main thread": host_run(plan, "main"),
             "C host, worker thread": host_run(plan, "worker")}
    if preload:
        env = {"LD_PRELOAD": str(preload), "PYTHONHOME": sys.base_prefix}
        cases["before: pythonfmu's binary, main thread"] = host_run(before, "main", env)
        cases["before: pythonfmu's binary, worker thread"] = host_run(before, "worker", env)
    timings = dict(zip(cases, best_of(args.repeat, *cases.values())))
    n = n_steps * n_fmus
    s.line(f"{'host':44s} {'wall':>7s} {'CPU':>7s}  [us per FMU per step: set inputs, doStep, get outputs]")
    for name, t in timings.items():
        s.line(f"{name:44s} {us(t.wall, n):7.2f} {us(t.cpu, n):7.2f}")
    fmpy, main, worker = (timings[k] for k in list(cases)[:3])
    r = main / fmpy
    s.line(f"C host main thread / fmpy = {r.wall:.2f} (CPU {r.cpu:.2f}); worker / main thread = "
           f"{(worker / main).cpu:.2f} (CPU)")
    if preload:
        b = timings["before: pythonfmu's binary, worker thread"] / worker
        s.line(f"before / now, worker thread = {b.cpu:.2f} (CPU): a Python thread state per call, "
               f"{us(timings[list(cases)[4]].cpu - worker.cpu, n * 3):.0f} us each (3 calls per FMU step)")
    else:
        s.line("before: skipped (this Python has no shared libpython to preload)")
    s.line("the same FMU binaries and Python code in each row; the C host records every step in memory")
    summary["c_host"] = {"ratio": r, **{k: us(t.cpu, n) for k, t in timings.items()}}
