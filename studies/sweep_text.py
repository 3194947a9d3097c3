"""docs/sweeps.md's figures: the shipped studies' cost, from the recorded benchmark (docs/data/benchmarks.json).

The benchmark's section "sweep throughput" runs sweeps/monte_carlo.json (every variant, random plants) on one
dask worker; its CPU time per run, times each shipped study's number of runs (counted from its plan), is the
study's CPU time.  No run here.
"""
import re
from pathlib import Path

from cosim import sweep

ROOT = Path(__file__).resolve().parent.parent
#: shipped study -> (what varies, how its runs are made up)
SHIPPED = {
    "friction.json": ("Coulomb friction `plant.mu_c` 0 .. 20 N.m, both joints", "11 x 3 variants"),
    "mass_mismatch.json": ("plant `m2` and `J1`, `J2` scaled 0.5 .. 1.5 while the controller and observer keep "
                           "Table 1 (the Delta M, C, G of eq. 1)", "5 x 5 x 3"),
    "observer_gain.json": ("observer gain `r` 25 .. 1000, log-spaced; 8 replicates per point (q0 scaled by 1 + u, "
                           "\\|u\\| <= 2e-9: NDO-NTSMC is chaotic)", "12 x 8 x 2 (NDO variants)"),
    "ntsmc_gains.json": ("sliding-surface gain `c1` x u2 regularization `u2_eps`", "5 x 4 x 2 (NTSMC variants)"),
    "monte_carlo.json": ("40 random plants: m2, J mismatch +-50 %, mu_c 0 .. 20, eta_v 0 .. 1", "40 x 3"),
}
THROUGHPUT = re.compile(r"compiled loop\s+(?P<runs>\d+) runs in\s+[\d.]+ s \(CPU (?P<cpu>[\d.]+) s\)")


def cpu_per_run(benchmarks):
    """CPU seconds per run of the recorded sweep throughput (the default compiled loop, the whole command)."""
    section = next(s for s in benchmarks["sections"] if s["title"].startswith("sweep throughput"))
    match = next(m for m in map(THROUGHPUT.search, section["lines"]) if m)
    return float(match["cpu"]) / int(match["runs"])


def render_durations(benchmarks):
    """The table of shipped studies with each one's CPU time at the recorded rate."""
    per_run = cpu_per_run(benchmarks)
    lines = ["| file | what varies | runs | CPU time, estimated |", "| --- | --- | --- | --- |"]
    for name, (varies, made) in SHIPPED.items():
        runs = len(sweep.make_plan(sweep.load(ROOT / "sweeps" / name)).runs)
        lines.append(f"| `{name}` | {varies} | {made} = {runs} | {runs * per_run / 60:.1f} min |")
    lines += ["", f"The CPU time is the number of runs times {per_run:.2f} s, the CPU time per run of "
              f"`sweeps/monte_carlo.json` in the recorded benchmark ({benchmarks['date']}, commit "
              f"{benchmarks['commit']}; its section \"sweep throughput\" in [performance.md](performance.md)). "
              "A LocalCluster spreads it over the cores, plus a few seconds to start."]
    return "\n".join(lines)


# --- the driver's memory for 10^6 runs: benchmarks/sweep_memory.py ------------------------------------------------
STAGE = re.compile(r"^(?P<stage>start|planned|made|resumed|rewrote)\b.*?(?:runs\.csv of (?P<csv>\d+) MiB.*?)?"
                   r"peak (?P<peak>\d+) MiB$")


def measure_memory(runs=10 ** 6):
    """Run benchmarks/sweep_memory.py (about 1.5 min of CPU): its printed lines and the peak after each stage.

    The peak (ru_maxrss) a process starts with is its parent's: Linux keeps it across fork and exec, so the
    start line says what the stages' figures are above."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "sweep_memory.py"), "--runs", str(runs)],
                          capture_output=True, text=True, cwd=ROOT, check=True)
    lines = done.stdout.splitlines()
    stages = {m["stage"]: m for m in map(STAGE.match, lines) if m}
    return {"runs": runs, "lines": lines, "csv_mib": int(stages["made"]["csv"]),
            "peak_mib": {stage: int(m["peak"]) for stage, m in stages.items()}}


def render_memory(data):
    """docs/sweeps.md's paragraph on the driver's memory."""
    peak = data["peak_mib"]
    made = (f"was {peak['made']} MiB after planning and making every run id, " if peak["made"] > peak["start"] else
            f"did not rise above the {peak['start']} MiB it started with (its parent's, the report's) while planning "
            "and making every run id; it was ")
    return (f"`python benchmarks/sweep_memory.py` plans a grid of {data['runs']:,} runs of the paper's system and "
            f"resumes it from a `runs.csv` holding all of them ({data['csv_mib']} MiB): the driver's peak resident "
            f"memory {made}{peak['resumed']} MiB after reading `runs.csv` for the resume (the id and status of each "
            f"run), and {peak['rewrote']} MiB after rewriting it in study order at the end.")
