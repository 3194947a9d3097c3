"""Section "libcosim": the same FMUs and step in libcosim (libcosimpy, from our SSP export) and in
our Jacobi master, each in a fresh process (timed_run.py) on the same core."""
import json
import math
import os
import subprocess
import sys

from cosim import config, ssp

from .timing import ROOT, Section, Timing, best_of, us


def measure(args, tmp, summary):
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
    archive = ssp.export(args.config, variant, str(tmp / f"{variant}.ssp"), {"stop": args.stop})
    results = {}

    def child(kind, *argv):
        def go():
            done = subprocess.run([sys.executable, "-m", "benchmarks.timed_run", kind, *map(str, argv)], cwd=ROOT,
                                  capture_output=True, text=True, timeout=3600)
            if done.returncode != 0:
                raise SystemExit(f"benchmarks: the {kind} run failed:\n{done.stderr[-2000:]}")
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
