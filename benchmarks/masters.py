"""Section "masters": rings of N native no-op FMUs (C, y -> u) stepped by Ecos, libcosim and our master
with its Python step loop (before issue 16) and its compiled one, each in a fresh process on the
pinned core (timed_run.py), no recording, only the stepping timed: the master's own cost per FMU-step."""
import importlib.util
import json
import os
import statistics
import subprocess
import sys

from cosim.description import ssp_export
from cosim.run import step_loop

from .timing import ROOT, Section, chain_config, us

MASTERS = ("ecos", "libcosim", "python", "compiled")


def _available(module):
    return importlib.util.find_spec(module) is not None


def child(kind, argv, env=None):
    """Seconds of stepping (wall, CPU) reported by one timed_run process."""
    done = subprocess.run([sys.executable, "-m", "benchmarks.timed_run", kind, *map(str, argv)], cwd=ROOT,
                          capture_output=True, text=True, timeout=3600, env={**os.environ, **(env or {})})
    if done.returncode != 0:
        raise SystemExit(f"benchmarks: the {kind} run failed:\n{done.stderr[-2000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    return result["seconds"], result["cpu_seconds"]


def measure(args, bench_fmus, tmp, summary):
    steps = args.chain_steps
    s = Section(f"masters: rings of N no-op C FMUs, {steps} steps of 1 ms, no recording, median of {args.repeat}")
    if bench_fmus.get("noop_c") is None:
        s.line("skipped: no C compiler to build the no-op C FMU")
        return
    have = {"ecos": _available("ecospy"), "libcosim": _available("libcosimpy"), "python": True,
            "compiled": step_loop.library() is not None}
    s.line(f"{'N':>4s} " + " ".join(f"{m:>9s}" for m in MASTERS) + "   [us per FMU per step, wall; CPU in brackets]")
    table = {}
    for n in args.rings:
        config_path = chain_config(tmp, bench_fmus["noop_c"], n, steps * 1e-3)
        archive = ssp_export.export(config_path, None, str(tmp / f"ring{n}.ssp"))
        runs = {"ecos": ("ecos", [archive, 1e-3, steps], None),
                "libcosim": ("libcosim", [archive, 1_000_000, steps], None),
                "python": ("ours", [config_path, "base", steps * 1e-3, 1e-3, "gauss-seidel"],
                           {"COSIM_STEP_LOOP": "python"}),
                "compiled": ("ours", [config_path, "base", steps * 1e-3, 1e-3, "gauss-seidel"], None)}
        times = {m: [] for m in MASTERS if have[m]}
        for _ in range(args.repeat):            # interleaved: load on the machine hits all alike
            for m in times:
                kind, argv, env = runs[m]
                times[m].append(child(kind, argv, env))
        row = {m: (us(statistics.median(w for w, _ in t), steps * n), us(statistics.median(c for _, c in t), steps * n))
               for m, t in times.items()}
        table[n] = row
        s.line(f"{n:4d} " + " ".join(f"{row[m][0]:9.3f}" if m in row else f"{'n/a':>9s}" for m in MASTERS))
        s.line(f"{'':4s} " + " ".join(f"{'(%.3f)' % row[m][1]:>9s}" if m in row else f"{'':9s}" for m in MASTERS))
    missing = [m for m in MASTERS if not have[m]]
    if missing:
        s.line(f"not available here: {', '.join(missing)} (ecospy + tbb, libcosimpy: the test extra; compiled: "
               f"{step_loop.why()})")
    s.line("Ecos and libcosim read the ring's SSP export; python: our master's Python step loop (as before issue 16),")
    s.line("compiled: cosim.run.step_loop; all Gauss-Seidel except libcosim (its fixed-step algorithm, Jacobi-like; a ring of")
    s.line("FMUs without feedthrough gives the same calls); each figure is the stepping time / (N x steps)")
    summary["masters"] = table
