"""``python -m benchmarks.before_after OTHER``: one study's variants in another checkout and in this one, interleaved.

Each run is a fresh process pinned to one core, started in its checkout with that checkout's code
(``PYTHONPATH``), which runs one variant without recording and prints its CPU and wall time: other
checkout, this one, other, this one, ... per variant, ``--repeat`` rounds, the best of each kept.
OTHER is a clean checkout of the code to compare with (``git worktree add /tmp/before <commit>``);
its FMUs are built there on the first run, outside the timing.
"""
import argparse
import os
import subprocess
import sys
from pathlib import Path

from cosim.cli import leave_process

from .timing import ROOT, Timing, machine

TIMED = """
import sys, time
from cosim.description import config
from cosim.run import execution
run = execution.Run(config.load(sys.argv[1]).system(sys.argv[2], {"stop": float(sys.argv[3])}))
w, c = time.perf_counter(), time.process_time()
result = run.execute([])
print(time.perf_counter() - w, time.process_time() - c, result.status)
"""


def timed_run(checkout, config, variant, stop, cpu):
    """Timing of one variant run in a fresh process of ``checkout``, pinned to ``cpu``."""
    env = dict(os.environ, PYTHONPATH=str(checkout))
    out = subprocess.run([sys.executable, "-c", TIMED, config, variant, str(stop)], cwd=checkout, env=env,
                         capture_output=True, text=True, preexec_fn=lambda: os.sched_setaffinity(0, {cpu}))
    fields = out.stdout.split()
    if out.returncode or len(fields) != 3 or fields[2] != "ok":
        sys.exit(f"before_after: {variant} in {checkout} failed: {(out.stderr or out.stdout).strip()[-400:]}")
    return Timing(float(fields[0]), float(fields[1]))


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.before_after", description=__doc__.splitlines()[0])
    p.add_argument("other", help="the checkout to compare with (its root folder)")
    p.add_argument("--config", default="examples/puma560.json", help="the study, relative to each checkout")
    p.add_argument("--stop", type=float, default=10.0, help="stop time [s] (default 10)")
    p.add_argument("--repeat", type=int, default=2, help="rounds; the best of each is kept (default 2)")
    p.add_argument("--cpu", type=int, default=0, help="the core every run is pinned to (default 0)")
    args = p.parse_args(argv)
    from cosim.description import config

    checkouts = {"before": Path(args.other).resolve(), "after": ROOT}
    variants = config.load(ROOT / args.config).variant_names
    for checkout in checkouts.values():                 # builds the FMUs of each checkout, untimed
        timed_run(checkout, args.config, variants[0], 0.01, args.cpu)
    print(f"{args.config}, {args.stop:g} s per variant, pinned to CPU {args.cpu}, best of {args.repeat} "
          f"(load average {machine()['load']} at start); before: {checkouts['before']}, after: {ROOT}")
    best = {(v, k): Timing() for v in variants for k in checkouts}
    for _ in range(args.repeat):
        for v in variants:
            for k, checkout in checkouts.items():
                best[v, k].keep_best(timed_run(checkout, args.config, v, args.stop, args.cpu))
    total = {k: sum((best[v, k] for v in variants), Timing(0.0, 0.0)) for k in checkouts}
    print(f"{'variant':12s} {'before CPU':>11s} {'after CPU':>10s} {'before/after':>13s} {'(wall before, after)':>22s}")
    for v, b, a in [(v, best[v, 'before'], best[v, 'after']) for v in variants] + [("whole study", *total.values())]:
        print(f"{v:12s} {b.cpu:9.2f} s {a.cpu:8.2f} s {b.cpu / a.cpu:13.2f} {b.wall:12.2f} s, {a.wall:.2f} s")
    print(f"load average {machine()['load']} at the end")
    return 0


if __name__ == "__main__":
    leave_process(main())
