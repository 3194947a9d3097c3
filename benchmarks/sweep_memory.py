"""The driver's memory for a sweep of 10^6 runs: ``python benchmarks/sweep_memory.py [--runs 1000000]``.

Plans a sweep of the paper's system (a grid of n x n friction and observer-gain values, one
variant), then resumes it as a study whose runs.csv already holds every run: the plan is made,
every run id is made (the resume's pass), runs.csv (written here with those ids, a realistic
row each) is read, and rewritten in study order.  Prints the peak resident memory of this
process after each stage; nothing is asserted.
"""
import argparse
import json
import math
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim import sweep  # noqa: E402
from cosim.sweep.results import ResultsFile  # noqa: E402


def peak_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=10 ** 6)
    args = p.parse_args()
    n = math.isqrt(args.runs)
    print(f"start: peak {peak_mib():.0f} MiB")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "million.json"
        path.write_text(json.dumps({"system": str(ROOT / "paper.json"), "variants": ["NDO-PD"],
                                    "parameters": {"plant.mu_c": {"grid": {"linspace": [0, 20, n]}},
                                                   "observer.r": {"grid": {"linspace": [25, 1000, n]}}}}))
        t0 = time.perf_counter()
        plan = sweep.make_plan(sweep.load(path))
        print(f"planned {len(plan.runs)} runs in {time.perf_counter() - t0:.1f} s: peak {peak_mib():.0f} MiB")
        t0 = time.perf_counter()
        ids = 0
        results = Path(folder) / "runs.csv"
        with open(results, "w") as fh:
            fh.write(",".join(plan.columns) + "\n")
            for run in plan.runs:
                cells = {"run_id": run.run_id, "variant": run.variant, **run.point, "status": "ok", "error": "",
                         "steps": 10000, "wall_s": 1.234}
                fh.write(",".join(str(cells.get(c, 0.001234567890123)) for c in plan.columns) + "\n")
                ids += 1
        size = results.stat().st_size
        print(f"made {ids} run ids and a runs.csv of {size / 2 ** 20:.0f} MiB in {time.perf_counter() - t0:.1f} s: "
              f"peak {peak_mib():.0f} MiB")
        t0 = time.perf_counter()
        done = ResultsFile(results, plan.columns)
        todo = sum(1 for r in plan.runs if r.run_id not in done.done)
        print(f"resumed: {len(done.done)} runs done, {todo} to do, in {time.perf_counter() - t0:.1f} s: "
              f"peak {peak_mib():.0f} MiB")
        t0 = time.perf_counter()
        done.finish(r.run_id for r in plan.runs)
        done.close()
        print(f"rewrote runs.csv in study order in {time.perf_counter() - t0:.1f} s: peak {peak_mib():.0f} MiB")


if __name__ == "__main__":
    main()
