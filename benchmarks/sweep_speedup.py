"""Speed-up of a dask LocalCluster over serial runs for a sweep of 64 short runs, next to the
machine's own parallel capacity: ``python -m benchmarks.sweep_speedup [--runs 64] [--stop 1.0] [--dask-defaults]``.

Three measurements, printed, nothing asserted:
  capacity   one CPU-bound Python process alone, then two at once: 2 t(one) / t(two) is the most
             any two-way parallelism can gain here (2.0 on two free cores, less on a busy or
             hyper-threaded machine)
  serial     the sweep's runs one after another in this process (cosim.sweep.SerialExecutor)
  cluster    the same runs on a LocalCluster with one single-threaded worker process per core,
             timed with and without starting and stopping the cluster; its efficiency (issue 26) is the
             runs per hour on N workers over N times the serial in-process rate, and its CPU per run
             (the worker processes' CPU over the runs, from inside them) over the serial CPU per run;
             --dask-defaults: the same cluster again with dask's worker defaults (profiler, monitors:
             cosim.sweep.executors.QUIET_WORKERS left out), the figures before that change
The cluster's results are compared with the serial ones (they must be identical).
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cosim import sweep
from cosim.sweep import executors

ROOT = Path(__file__).resolve().parents[1]

BUSY = "import time\nt = time.perf_counter()\nx = 0\nfor i in range({n}):\n    x += i * i\n"


def parallel_capacity(n=15_000_000, repeat=5):
    """2 t(one) / t(two) for a CPU-bound pure-Python loop run as independent processes (best of ``repeat``)."""
    command = [sys.executable, "-c", BUSY.format(n=n)]

    def wall(k):
        t0 = time.perf_counter()
        procs = [subprocess.Popen(command) for _ in range(k)]
        for p in procs:
            p.wait()
        return time.perf_counter() - t0

    ones, twos = [], []
    for _ in range(repeat):            # interleaved, so that other load on the machine hits both alike
        ones.append(wall(1))
        twos.append(wall(2))
    one, two = min(ones), min(twos)
    return one, two, 2.0 * one / two


def study(folder, runs, stop):
    path = Path(folder) / "bench.json"
    path.write_text(json.dumps({
        "system": str(ROOT / "paper.json"), "variants": ["NDO-NTSMC"],
        "experiment": {"stop": stop}, "analysis": {"from_time": stop / 2},
        "parameters": {"plant.mu_c": {"grid": {"linspace": [0, 20, runs]}}}}))
    return sweep.make_plan(sweep.load(path))


def rows(path):
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=64)
    p.add_argument("--stop", type=float, default=1.0, help="simulated seconds per run (default 1.0: 1000 steps)")
    p.add_argument("--workers", type=int, default=os.cpu_count())
    p.add_argument("--dask-defaults", action="store_true", help="also run the cluster with dask's worker defaults")
    args = p.parse_args()

    print(f"machine: {os.cpu_count()} core(s), load average {os.getloadavg()[0]:.2f} before starting "
          f"(other work on the machine lowers every figure below)")
    one, two, capacity = parallel_capacity()
    print(f"capacity: one CPU-bound process {one:.2f} s, two at once {two:.2f} s -> "
          f"parallel capacity {capacity:.2f}x (ideal {min(2, os.cpu_count())}.00x)")

    with tempfile.TemporaryDirectory(prefix="sweep_bench_") as tmp:
        plan = study(tmp, args.runs, args.stop)
        t0, c0 = time.perf_counter(), time.process_time()
        sweep.run_plan(plan, Path(tmp) / "serial", sweep.SerialExecutor(plan), progress=False)
        serial, serial_cpu = time.perf_counter() - t0, time.process_time() - c0
        clusters = [("quiet workers", executors.QUIET_WORKERS)] + ([("dask defaults", {})] if args.dask_defaults else [])
        measured = [(name, cluster(plan, Path(tmp) / f"dask{i}.csv", args.workers, quiet))
                    for i, (name, quiet) in enumerate(clusters)]
        identical = all(rows(Path(tmp) / "serial" / "runs.csv") == rows(Path(tmp) / f"dask{i}.csv")
                        for i in range(len(clusters)))

    n = args.workers
    print(f"sweep: {args.runs} runs of {args.stop:g} s simulated ({int(round(args.stop / 1e-3))} steps), "
          f"variant NDO-NTSMC")
    print(f"serial (in-process):            {serial:7.2f} s  ({serial / args.runs:.3f} s per run, "
          f"CPU {serial_cpu / args.runs:.3f} s per run)")
    for name, m in measured:
        print(f"LocalCluster, {n} workers, {name}:")
        print(f"  runs:  {m['runs']:7.2f} s  -> speed-up {serial / m['runs']:.2f}x, efficiency "
              f"{serial / (n * m['runs']):.2f} (runs per hour over {n} x the serial rate)")
        print(f"  with cluster start {m['start']:.2f} s and stop {m['stop']:.2f} s: {m['total']:7.2f} s  -> "
              f"speed-up {serial / m['total']:.2f}x, efficiency {serial / (n * m['total']):.2f}")
        print(f"  CPU per run on the workers {m['worker_cpu'] / args.runs:.3f} s = "
              f"{m['worker_cpu'] / serial_cpu:.3f}x serial; client and scheduler "
              f"{m['client_cpu'] / args.runs:.3f} s per run")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    print(f"cluster results identical to serial: {'yes' if identical else 'NO'}")


def cluster(plan, csv_path, workers, quiet):
    """The plan on a LocalCluster of ``workers`` with ``quiet`` as QUIET_WORKERS: wall times of start, runs
    and stop, CPU of the worker processes over the runs and of this process (client, scheduler)."""
    saved, executors.QUIET_WORKERS = executors.QUIET_WORKERS, quiet
    try:
        executor = sweep.DaskExecutor(plan, workers=workers)
        t0 = time.perf_counter()
        executor.__enter__()
    finally:
        executors.QUIET_WORKERS = saved
    up, c0 = time.perf_counter(), time.process_time()
    before = executor.client.run(time.process_time)
    results = sweep.ResultsFile(csv_path, plan.columns)
    for spec, row in executor.results(plan.runs):
        results.append({"run_id": spec.run_id, "variant": spec.variant, **spec.point, **row})
    after = executor.client.run(time.process_time)
    done, client_cpu = time.perf_counter(), time.process_time() - c0
    results.finish([r.run_id for r in plan.runs])
    results.close()
    executor.__exit__(None, None, None)
    closed = time.perf_counter()
    return {"start": up - t0, "runs": done - up, "stop": closed - done, "total": closed - t0,
            "worker_cpu": sum(after[w] - before[w] for w in after), "client_cpu": client_cpu}

if __name__ == "__main__":
    main()
