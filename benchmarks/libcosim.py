"""Section "libcosim": the same FMUs and step in libcosim (libcosimpy, from our SSP export) and in
our Jacobi master, each in a fresh process (timed_run.py) on the same core; and libcosim with the
FMUs' Linux binary as pythonfmu builds it (before fmus/pyloader), whose calls from libcosim's worker
threads each created and destroyed a Python thread state."""
import io
import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

from cosim.description import config
from cosim.description.ssp_export import FAST
from fmus.toolchain import PYTHONFMU_BINARY

from .timing import ROOT, Section, Timing, best_of, exported, us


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
    archive = exported(args.config, variant, args.stop, tmp)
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

    before = with_pythonfmus_binary(archive, tmp / f"{variant}_pythonfmu.ssp")
    t_ours, t_them, t_before = best_of(args.repeat, child("ours", args.config, variant, args.stop, h, "jacobi"),
                                       child("libcosim", archive, round(h * 1e9), n),
                                       child("libcosim", before, round(h * 1e9), n))
    final_ours, final_them = results["ours"]["final"], results["libcosim"]["final"]
    angles = [k for k in final_them if k.startswith("plant.q[") and k in final_ours]
    diff = max(abs(final_ours[k] - final_them[k]) for k in angles) if angles else math.nan
    s.line(f"{'master':10s} {'wall [s]':>9s} {'us/step':>8s} {'CPU [s]':>8s}")
    for name, t in (("ours", t_ours), ("libcosim", t_them)):
        s.line(f"{name:10s} {t.wall:9.3f} {us(t.wall, n):8.1f} {t.cpu:8.3f}")
    s.line(f"libcosim with pythonfmu's binary alone (before fmus/pyloader): {t_before.wall:.3f} s, CPU "
           f"{t_before.cpu:.3f} s, {(t_before / t_them).cpu:.2f} x the CPU time of now")
    r = t_ours / t_them
    s.line(f"ours / libcosim = {r.wall:.2f} in wall time, {r.cpu:.2f} in CPU time; final joint angles differ by "
           f"{diff:.2g} rad")
    s.line("(libcosim counts time in integer ns: ulp-sized differences of t grow in the sliding-mode loop,")
    s.line("see tests/test_ssp_libcosim.py, which checks both masters agree to 1e-9 at an exact step)")
    s.line("libcosim runs its fixed-step algorithm with its default worker threads, here all on one core;")
    s.line("pythonfmu FMUs hold the interpreter lock while they step, so they cannot step in parallel anyway")
    summary["libcosim"] = {"ours": t_ours, "libcosim": t_them, "ratio": r, "before": t_ours / t_before}


def with_pythonfmus_binary(ssp_export, target):
    """A copy of the archive ``ssp`` whose pythonfmu FMUs have pythonfmu's binary back as their Linux
    binary, as pythonfmu builds them (fmus.toolchain.embed_pyloader undone), deflated as fast as the export."""
    def undo(fmu):
        out = io.BytesIO()
        with zipfile.ZipFile(io.BytesIO(fmu)) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED,
                                                                    compresslevel=FAST) as zout:
            inner = f"binaries/linux64/{PYTHONFMU_BINARY}"
            if inner not in zin.namelist():
                return fmu
            model = ET.fromstring(zin.read("modelDescription.xml")).find("CoSimulation").get("modelIdentifier")
            for name in zin.namelist():
                if name != f"binaries/linux64/{model}.so":
                    zout.writestr(f"binaries/linux64/{model}.so" if name == inner else name, zin.read(name))
        return out.getvalue()

    with zipfile.ZipFile(ssp_export) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED,
                                                                         compresslevel=FAST) as zout:
        for name in zin.namelist():
            data = zin.read(name)
            zout.writestr(name, undo(data) if name.endswith(".fmu") else data)
    return target
