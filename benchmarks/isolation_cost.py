"""What running FMUs in processes of their own costs, and what a crash loses with and without it:
``python benchmarks/isolation_cost.py [--stop 2] [--repeats 3]``.

Printed, nothing asserted (docs/errors.md quotes the figures):
  round trip   one message each way on a pipe between two processes (the floor of the transport)
  per step     the paper's NDO-PD loop (4 pythonfmu FMUs) and the native-plant system in this
               process and isolated, alternated in one run: the isolated / in-process wall-time
               ratio of the step loop, the extra time per FMU and communication step, and the
               extra time to start (a process per FMU) and end a run, per FMU
  crash        the NDO-PD loop with a C FMU that segfaults at t = 1 s, in-process and isolated:
               the rows in the results file against the steps completed before the crash
The machine's load average is printed with the figures.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from cosim.description import config
from cosim.results.recorder import Observer  # noqa: E402
from cosim.run import execution  # noqa: E402

PING = ("import os, sys\nr, w = int(sys.argv[1]), int(sys.argv[2])\nwhile True:\n    d = os.read(r, 65536)\n"
        "    if not d: break\n    os.write(w, d)\n")


def round_trip(n=20000):
    to_child, child_in = os.pipe()[::-1]
    child_out, to_parent = os.pipe()
    proc = subprocess.Popen([sys.executable, "-c", PING, str(child_in), str(to_parent)],
                            pass_fds=(child_in, to_parent))
    os.close(child_in), os.close(to_parent)
    t0 = time.perf_counter()
    for _ in range(n):
        os.write(to_child, b"x" * 40)
        os.read(child_out, 65536)
    dt = (time.perf_counter() - t0) / n
    os.close(to_child)
    proc.wait()
    os.close(child_out)
    return dt


class Stopwatch(Observer):
    """The wall time of the step loop alone (observers start after initialization)."""

    def start(self, columns, n_samples):
        self.t0 = time.perf_counter()

    def end(self, status):
        self.wall = time.perf_counter() - self.t0


def timed(system, isolated):
    for spec in system.components.values():
        spec.isolated = isolated
    run = execution.Run(system)
    watch = Stopwatch()
    t0 = time.perf_counter()
    result = run.execute([watch])
    assert result.status == "ok", result.error
    return watch.wall, time.perf_counter() - t0 - watch.wall, result.steps, len(system.components)


def per_step(path, variant, stop, repeats):
    study = config.load(path)
    times = {False: [], True: []}
    for _ in range(repeats):
        for isolated in (False, True):
            stepping, setup, steps, n = timed(study.system(variant, {"stop": stop}), isolated)
            times[isolated].append((stepping, setup))
    (inside, setup_in), (apart, setup_apart) = [tuple(map(statistics.median, zip(*times[k]))) for k in (False, True)]
    return inside, apart, (apart - inside) / (steps * n), steps, n, (setup_apart - setup_in) / n


def crash_rows(stop):
    from errorfmus import cosimerr_builder

    fmu = cosimerr_builder.build_c("cosimerr_crash", "CosimErrCrash")
    data = json.loads((ROOT / "paper.json").read_text())
    data["components"]["crash"] = {"fmu": str(fmu), "parameters": {"mode": 1, "at": 1.0}}
    data["outputs"]["variables"].append("crash.y")
    data["experiment"]["stop"] = stop
    out = {}
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "crash.json"
        path.write_text(json.dumps(data))
        for flag in ([], ["--isolate"]):
            target = Path(folder) / ("isolated" if flag else "in-process")
            subprocess.run([sys.executable, "-m", "cosim.master", str(path), "-v", "NDO-PD", "-q", "--no-figures",
                            "-o", str(target), *flag], cwd=ROOT, capture_output=True)
            csv = target / "NDO-PD.csv"
            text = (csv if csv.exists() else target / "NDO-PD.csv.part").read_text()
            out[bool(flag)] = (text.count("\n") - 1, csv.exists())
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--stop", type=float, default=2.0)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores)")
    print(f"pipe round trip: {round_trip() * 1e6:.1f} us")
    for path, variant in ((ROOT / "paper.json", "NDO-PD"), (ROOT / "examples" / "native_plant.json", "NDO-PD")):
        inside, apart, extra, steps, n, start = per_step(path, variant, args.stop, args.repeats)
        print(f"{path.name} {variant}: {steps} steps x {n} FMUs, step loop: in-process {inside:.3f} s, isolated "
              f"{apart:.3f} s, ratio {apart / inside:.2f}, +{extra * 1e6:.1f} us per FMU-step; start and end "
              f"+{start:.2f} s per FMU")
    rows = crash_rows(2.0)
    for isolated, (n, final) in rows.items():
        print(f"crash at t = 1 s ({'isolated' if isolated else 'in-process'}): {n} rows of the 1001 completed "
              f"(t = 0 .. 1 s) in {'NDO-PD.csv' if final else 'NDO-PD.csv.part'}: {1001 - n} lost")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
