"""Section "memory": the resident set size along a long recorded run (the results stream to disk,
so it must stay flat)."""
import gc
import os
from pathlib import Path

from cosim.description import config
from cosim.results import recorder
from cosim.run import execution

from .timing import Section, cosim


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


def measure(args, tmp, summary):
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
