"""What every section uses: the machine's description, best-of timings, the report's layout, and
the workloads (a timed co-simulation run, a ring of copies of one FMU)."""
import functools
import json
import math
import os
import platform
import time
from pathlib import Path

from cosim.description import ssp_export
from cosim.results import recorder

ROOT = Path(__file__).resolve().parents[1]
pc = time.perf_counter


class Timing:
    """Best wall-clock and best CPU time [s] over repeated runs of one thing.

    Wall time is what the targets are about; the process CPU time (all its threads) is printed
    beside it because it hardly changes when other processes load the machine."""

    def __init__(self, wall=math.inf, cpu=math.inf):
        self.wall, self.cpu = wall, cpu

    def keep_best(self, other):
        self.wall, self.cpu = min(self.wall, other.wall), min(self.cpu, other.cpu)
        return self

    def __add__(self, other):
        return Timing(self.wall + other.wall, self.cpu + other.cpu)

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


#: every section printed in this process, in order: {"title", "lines"} (what ``--record`` stores)
PRINTED = []


class Section:
    """Prints a titled block of aligned lines, and keeps them in PRINTED."""

    def __init__(self, title):
        print(f"\n== {title} " + "=" * max(0, 76 - len(title)))
        PRINTED.append({"title": title, "lines": []})

    @staticmethod
    def line(text=""):
        """A line of the section printed last."""
        print("  " + text, flush=True)
        PRINTED[-1]["lines"].append(text)


def as_data(value):
    """A section's figures (``summary``) as JSON values: a Timing as {"wall", "cpu"} [s], a tuple key joined by ', '."""
    if isinstance(value, Timing):
        return {"wall": value.wall, "cpu": value.cpu}
    if isinstance(value, dict):
        return {(", ".join(map(str, k)) if isinstance(k, tuple) else str(k)): as_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [as_data(v) for v in value]
    return value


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


@functools.cache
def exported(config_path, variant, stop, folder):
    """The SSP archive of ``variant`` of ``config_path`` for ``stop`` s in ``folder``, exported once per process:
    the libcosim and the whole-process sections run the same archive (an export deflates four FMUs)."""
    return ssp_export.export(config_path, variant, str(Path(folder) / f"{variant}.ssp"), {"stop": stop})


def cosim(run, observers=()):
    """Timing of one execution of a prepared run."""
    w0, c0 = pc(), time.process_time()
    result = run.execute(list(observers))
    timing = Timing(pc() - w0, time.process_time() - c0)
    if result.status != "ok":
        raise SystemExit(f"benchmarks: the {run.system.variant} run failed:\n{result.error.report()}")
    return timing


def recorded(run, path):
    return lambda: cosim(run, [recorder.CsvRecorder(path)])


class StepClock(recorder.Observer):
    """Times the step loop only: from the first sample to the end of the run."""

    def start(self, columns, n_samples):
        self.t0 = (pc(), time.process_time())

    def samples(self, first, rows):
        pass

    def end(self, status):
        self.timing = Timing(pc() - self.t0[0], time.process_time() - self.t0[1])


def stepping(run):
    clock = StepClock()
    cosim(run, [clock])
    return clock.timing
