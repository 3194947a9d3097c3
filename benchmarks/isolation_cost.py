"""What running FMUs in processes of their own costs, and what a crash loses with and without it:
``python benchmarks/isolation_cost.py [--stop 2] [--repeats 5] [--supervisor-repeats 9]``.

Printed, nothing asserted (docs/errors.md quotes the figures):
  round trip   one message each way on a pipe between two processes (the floor of the transport)
  floor        the handshake of shared memory alone (benchmarks/isolation_floor.c: two processes, the
               futex wake and wait of cosim/fmi/isolation/shared.c, nothing else), on one core (both
               pinned to this process's core) and on two: what the operating system takes per round
               trip; and four hosts woken one after the other against all at once (a Jacobi step)
  per step     the paper's NDO-PD loop (4 pythonfmu FMUs; also under Jacobi, where the isolated FMUs'
               steps are asked at once), the native-plant system, the paper's loop in FMI 3.0 and one
               C FMU that does nothing in its step (the transport alone; 10 times the steps, 3 times
               the repeats), in this process and isolated with the values
               in shared memory (cosim.fmi.isolation.shared) and on the pipe (COSIM_SHARED_VALUES=off),
               alternated in one run: the isolated / in-process wall-time ratio of the step loop, the
               extra time per FMU and communication step (wall and CPU), and the extra time to start
               (a process per FMU) and end a run, per FMU; results checked bit for bit the same.  The
               null C FMU also on one pinned core (its processes inherit the pinning), set against the
               floor on one core: the floor, and what cosim.fmi.isolation adds above it
  crash        the NDO-PD loop with a C FMU that segfaults at t = 1 s, in-process and isolated:
               the rows in the results file against the steps completed before the crash
  supervisor   the paper study (python -m cosim.master paper.json --no-figures) with crash
               containment (cosim.supervisor, the default) and without (COSIM_SUPERVISOR=off), in
               pairs of alternating order: wall time, CPU time and minor page faults (of the command
               and its children) medians, the median of the pairs' CPU ratios; and the fixed cost
               per command, from many pairs of one-step runs
The machine's load average is printed with the figures.  ``measure`` returns them for
``python -m studies.report --only isolation`` (docs/data/isolation.json), ``render`` the text of
docs/errors.md's region isolation-cost.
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

from benchmarks import isolation_floor  # noqa: E402
from cosim.description import config  # noqa: E402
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


def cpu_seconds():
    """CPU time of this process (every thread) and of its children still running (the FMUs' processes)."""
    import glob
    import resource

    own = resource.getrusage(resource.RUSAGE_SELF)
    total = own.ru_utime + own.ru_stime
    tick = os.sysconf("SC_CLK_TCK")
    for listing in glob.glob(f"/proc/{os.getpid()}/task/*/children"):
        try:
            for pid in open(listing).read().split():
                fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
                total += (int(fields[11]) + int(fields[12])) / tick
        except OSError:
            pass
    return total


class Stopwatch(Observer):
    """The wall time of the step loop alone (observers start after initialization), and its CPU time
    in this process and the FMUs' (the cost a loaded machine does not hide: no waits in it)."""

    def start(self, columns, n_samples):
        self.c0 = cpu_seconds()
        self.t0 = time.perf_counter()

    def end(self, status):
        self.wall = time.perf_counter() - self.t0
        self.cpu = cpu_seconds() - self.c0


class Rows(Stopwatch):
    """The step loop's wall time and every row (to compare the ways bit for bit)."""

    def start(self, columns, n_samples):
        self.rows = []
        super().start(columns, n_samples)

    def sample(self, k, row):
        self.rows.append(tuple(row))

    def samples(self, k, rows):
        self.rows.extend(map(tuple, rows))


MODES = ("in-process", "shared memory", "pipe")


def timed(system, mode, cpu=None):
    """One run of ``system`` in ``mode`` (on the core ``cpu`` with its FMUs' processes, if given)."""
    for spec in system.components.values():
        spec.isolated = mode != "in-process"
    execution._SHARED.clear()
    if mode == "pipe":
        execution._SHARED["path"] = None
    run = execution.Run(system)
    watch = Rows()
    allowed = os.sched_getaffinity(0)
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})      # the FMUs' processes inherit it
    try:
        t0 = time.perf_counter()
        result = run.execute([watch])
    finally:
        os.sched_setaffinity(0, allowed)
    execution._SHARED.clear()
    assert result.status == "ok", result.error
    return (watch.wall, watch.cpu), time.perf_counter() - t0 - watch.wall, result.steps, len(system.components), \
        watch.rows


def null_system(folder):
    """A system of one C FMU whose step does nothing (cosimerr_crash, mode 0), 1 ms steps: the cost of
    isolation's transport alone."""
    from errorfmus import cosimerr_builder
    from errorfmus.cosimerr_harness import write_system

    fmu = cosimerr_builder.build_c("cosimerr_crash", "CosimErrCrash")
    return write_system(folder, {"f": {"fmu": str(fmu), "parameters": {"mode": 0, "at": 1e9}}},
                        experiment={"start": 0.0, "stop": 2.0, "step": 1e-3}, outputs={"variables": ["f.y"]})


def per_step(path, variant, stop, repeats, cpu=None, algorithm=None, between=None):
    """{mode: (step loop [s], set-up and end [s], CPU [s])} medians, steps, FMUs, whether every mode's rows are the
    same; the modes alternated (in-process, shared memory, pipe, in-process, ...), on the core ``cpu`` if given, with
    the ``algorithm`` given (default: the study's); ``between()`` is called before each repeat."""
    study = config.load(path)
    times, rows = {m: [] for m in MODES}, {}
    for _ in range(repeats):
        if between is not None:
            between()
        for mode in MODES:
            overrides = {"stop": stop, **({"algorithm": algorithm} if algorithm else {})}
            (stepping, used), setup, steps, n, rows[mode] = timed(study.system(variant, overrides), mode, cpu)
            times[mode].append((stepping, setup, used))
    medians = {m: tuple(map(statistics.median, zip(*times[m]))) for m in MODES}
    return medians, steps, n, all(rows[m] == rows["in-process"] for m in MODES), times


def report(path, variant, stop, repeats, cpu=None, name=None, algorithm=None, between=None):
    """The lines printed for one system (and its figures, for docs/data); on the core ``cpu`` if given."""
    medians, steps, n, same, times = per_step(path, variant, stop, repeats, cpu, algorithm, between)
    inside, setup_in, cpu_in = medians["in-process"]
    lines, figures = [], {"steps": steps, "fmus": n, "bit_identical": same, "in_process_s": inside,
                          "in_process_cpu_s": cpu_in}
    for mode in MODES[1:]:
        apart, setup, cpu = medians[mode]
        extra, extra_cpu = (apart - inside) / (steps * n), (cpu - cpu_in) / (steps * n)
        # each repeat's isolated run against the in-process run just before it (the load drifts less in between)
        pairs = [((a[0] - b[0]) / (steps * n), (a[2] - b[2]) / (steps * n)) for a, b in zip(times[mode],
                                                                                       times["in-process"])]
        paired, paired_cpu = (statistics.median(x) * 1e6 for x in zip(*pairs))
        best = (min(t[0] for t in times[mode]) - min(t[0] for t in times["in-process"])) / (steps * n) * 1e6
        figures[mode] = {"step_loop_s": apart, "ratio": apart / inside, "us_per_fmu_step": extra * 1e6,
                         "cpu_s": cpu, "cpu_us_per_fmu_step": extra_cpu * 1e6,
                         "start_end_s_per_fmu": (setup - setup_in) / n, "paired_us_per_fmu_step": paired,
                         "paired_cpu_us_per_fmu_step": paired_cpu, "best_us_per_fmu_step": best}
        lines.append(f"  isolated, values by {mode}: {apart:.3f} s, ratio {apart / inside:.2f}, "
                     f"+{extra * 1e6:.1f} us per FMU-step (CPU +{extra_cpu * 1e6:.1f} us; paired with the in-process "
                     f"run before it {paired:+.1f} us, CPU {paired_cpu:+.1f} us; best against best {best:+.1f} us); "
                     f"start and end +{(setup - setup_in) / n:.2f} s per FMU")
    name = name or f"{Path(path).name}{' ' + variant if variant else ''}"
    head = (f"{name}: {steps} steps x {n} FMUs, step loop in-process "
            f"{inside:.3f} s (CPU {cpu_in:.3f} s); "
            f"rows bit for bit the same in all {len(MODES)}: {'yes' if same else 'NO'}")
    return [head] + lines, figures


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


SYSTEMS = ("paper.json", "examples/native_plant.json", "examples/paper_fmi3.json")
JACOBI = "paper.json, Jacobi"     # the paper's loop under Jacobi: the isolated FMUs' steps asked at once
NULL = "null C FMU"


def _command_times(args, mode, folder):
    """(wall [s], CPU [s], minor page faults) of one ``python -m cosim.master ARGS`` with the supervisor
    ``mode`` "on" or "off": the command's and every process it waited for (the supervised child)."""
    import resource

    env = {**os.environ, "PYTHONPATH": str(ROOT), **({"COSIM_SUPERVISOR": "off"} if mode == "off" else {})}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "cosim.master", *args, "-o", str(folder)], cwd=ROOT, env=env,
                          capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert done.returncode == 0, done.stderr[-2000:]
    return (wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime,
            after.ru_minflt - before.ru_minflt)


STUDY = ("paper.json", "-q", "--no-figures")
STARTUP = ("paper.json", "-v", "NDO-NTSMC", "--algorithm", "jacobi", "--stop", "0.001", "-q", "--no-figures")


def supervisor_cost(repeats, startup_repeats=None):
    """{"on"/"off": {"wall_s", "cpu_s", "best_wall_s", "best_cpu_s", "minflt"}, "paired_cpu_ratio",
    "startup": {"on"/"off": {"cpu_s", "minflt"}, "cpu_ms"}}: the paper study with and without the
    supervisor, in pairs whose order alternates (on-off, off-on: a drift of the machine's speed cancels),
    medians and bests; the median of each pair's CPU ratio (this shared machine's speed varies by tens
    of percent from run to run, more than the cost measured: CPU time is what waits do not inflate, a
    pair's two runs are the nearest in time); and the fixed cost per command alone (a run of one step,
    many more pairs: what the supervisor adds is the fork and the start-up, nothing per step)."""
    times, ratios = {"on": [], "off": []}, []
    startup = {"on": [], "off": []}
    with tempfile.TemporaryDirectory() as folder:
        for k in range(startup_repeats or 3 * repeats):
            for mode in ("on", "off") if k % 2 == 0 else ("off", "on"):
                startup[mode].append(_command_times(STARTUP, mode, Path(folder) / f"s{mode}{k}"))
        for k in range(repeats):
            pair = {mode: _command_times(STUDY, mode, Path(folder) / f"{mode}{k}")
                    for mode in (("on", "off") if k % 2 == 0 else ("off", "on"))}
            for mode, figures in pair.items():
                times[mode].append(figures)
            ratios.append(pair["on"][1] / pair["off"][1])
    out = {m: {"wall_s": statistics.median(w for w, _, _ in v), "cpu_s": statistics.median(c for _, c, _ in v),
               "best_wall_s": min(w for w, _, _ in v), "best_cpu_s": min(c for _, c, _ in v),
               "minflt": statistics.median(f for _, _, f in v)} for m, v in times.items()}
    out["paired_cpu_ratio"] = statistics.median(ratios)
    out["startup"] = {m: {"cpu_s": statistics.median(c for _, c, _ in v), "minflt": statistics.median(f for _, _, f in v)}
                      for m, v in startup.items()}
    out["startup"]["cpu_ms"] = 1e3 * (out["startup"]["on"]["cpu_s"] - out["startup"]["off"]["cpu_s"])
    out["startup"]["repeats"] = len(startup["on"])
    return out


def per_step_figures(stop, repeats, echo=print):
    """The floor, every system's per-step figures and the null C FMU's on one core, as a dict."""
    data = {}
    data["floor"] = floor(echo)
    data["systems"] = {}
    for path in SYSTEMS:
        lines, data["systems"][path] = report(ROOT / path, "NDO-PD", stop, repeats)
        echo("\n".join(lines))
    lines, data["systems"][JACOBI] = report(ROOT / SYSTEMS[0], "NDO-PD", stop, repeats, name=JACOBI,
                                            algorithm="jacobi")
    echo("\n".join(lines))
    with tempfile.TemporaryDirectory() as folder:
        null = null_system(folder)
        lines, data["systems"][NULL] = report(null, None, 10 * stop, 3 * repeats, name=NULL)
        echo("\n".join(lines))
        core, floors = data["floor"]["one core"]["cpus"][0], []
        lines, data["null_one_core"] = report(null, None, 10 * stop, 3 * repeats, core, f"{NULL} on core {core}",
                                              between=lambda: floors.append(isolation_floor.round_trip(20000, 1, False,
                                                                                                       core, core)))
        echo("\n".join(lines))
        # the floor beside it: measured before each of its repeats (the load drifts), medians
        data["null_one_core"]["floor"] = {k: statistics.median(f[k] for f in floors) for k in floors[0]}
    echo(above_floor(data))
    return data


def floor(echo, n=20000):
    """The floor (isolation_floor): per placement, one host's round trip and four hosts' in turn and at once."""
    out = {}
    for place, (master, host) in isolation_floor.placements().items():
        one = isolation_floor.round_trip(n, 1, False, master, host)
        turn = isolation_floor.round_trip(n // 4, 4, False, master, host)
        once = isolation_floor.round_trip(n // 4, 4, True, master, host)
        out[place] = {"cpus": [master, host], "one": one, "four_in_turn": turn, "four_at_once": once}
        echo(f"floor, {place} (master on core {master}, host on {host}): round trip {one['wall_us']:.1f} us wall, "
             f"{one['cpu_us']:.1f} us CPU of both, futex waits per round trip {one['master_waits']:.2f} (master) "
             f"{one['host_waits']:.2f} (host); 4 hosts per step, in turn {turn['wall_us']:.1f} us wall "
             f"{turn['cpu_us']:.1f} us CPU per host, all woken at once {once['wall_us']:.1f} us wall "
             f"{once['cpu_us']:.1f} us CPU per host")
    return out


def above_floor(data):
    """The line that splits the null C FMU's cost on one core into the floor and what isolation adds."""
    f, mine = data["null_one_core"]["floor"], data["null_one_core"][MODES[1]]
    wall, cpu = mine["paired_us_per_fmu_step"], mine["paired_cpu_us_per_fmu_step"]
    return (f"null C FMU on one core, isolated (shared memory), paired medians: {wall:+.1f} us wall, {cpu:+.1f} us "
            f"CPU per FMU-step = the floor (measured before each repeat, medians) {f['wall_us']:.1f} us wall, "
            f"{f['cpu_us']:.1f} us CPU + ours {wall - f['wall_us']:+.1f} us wall, {cpu - f['cpu_us']:+.1f} us CPU")


def supervisor_lines(sup):
    """The lines printed of ``supervisor_cost``'s figures."""
    on, off, st = sup["on"], sup["off"], sup["startup"]
    return [f"paper study, supervised: {on['wall_s']:.2f} s wall, {on['cpu_s']:.2f} s CPU; COSIM_SUPERVISOR=off: "
            f"{off['wall_s']:.2f} s wall, {off['cpu_s']:.2f} s CPU; supervised / off: wall "
            f"{on['wall_s'] / off['wall_s']:.3f}, CPU {on['cpu_s'] / off['cpu_s']:.3f} (median of the pairs' CPU "
            f"ratios {sup['paired_cpu_ratio']:.3f}); best CPU {on['best_cpu_s']:.2f} / {off['best_cpu_s']:.2f} s; "
            f"minor page faults {on['minflt']:.0f} / {off['minflt']:.0f}",
            f"one step ({st['repeats']} pairs), the fixed cost per command: CPU {st['on']['cpu_s'] * 1e3:.0f} / "
            f"{st['off']['cpu_s'] * 1e3:.0f} ms ({st['cpu_ms']:+.1f} ms, {st['cpu_ms'] / 10 / off['cpu_s']:+.2f} % of "
            f"the study's CPU time), minor page faults {st['on']['minflt']:.0f} / {st['off']['minflt']:.0f}"]


def measure(stop=2.0, repeats=5, supervisor_repeats=12, echo=print):
    """Every figure of the module's docstring, as a dict (``echo`` gets the lines as they are measured)."""
    data = {"load_before": os.getloadavg()[0], "stop": stop, "repeats": repeats}
    echo(f"load average before: {data['load_before']:.2f} ({os.cpu_count()} cores)")
    data["round_trip_us"] = round_trip() * 1e6
    echo(f"pipe round trip: {data['round_trip_us']:.1f} us")
    data.update(per_step_figures(stop, repeats, echo))
    data["crash"] = {}
    for isolated, (n, final) in crash_rows(2.0).items():
        data["crash"]["isolated" if isolated else "in-process"] = {"rows": n, "final_name": final}
        echo(f"crash at t = 1 s ({'isolated' if isolated else 'in-process'}): {n} rows of the 1001 completed "
             f"(t = 0 .. 1 s) in {'NDO-PD.csv' if final else 'NDO-PD.csv.part'}: {1001 - n} lost")
    data["supervisor"] = sup = supervisor_cost(supervisor_repeats)
    data["supervisor_repeats"] = supervisor_repeats
    echo("\n".join(supervisor_lines(sup)))
    data["load_after"] = os.getloadavg()[0]
    echo(f"load average after: {data['load_after']:.2f}")
    return data


def floor_text(data):
    """The floor and what isolation adds above it, for the docs."""
    one, two = data["floor"]["one core"], data["floor"].get("two cores")
    mine, f = data["null_one_core"][MODES[1]], data["null_one_core"]["floor"]
    wall, cpu = mine["paired_us_per_fmu_step"], mine["paired_cpu_us_per_fmu_step"]
    return (f"The floor (`benchmarks/isolation_floor.c`: two processes doing shared memory's futex handshake and "
            f"nothing else) took {f['wall_us']:.1f} us wall and {f['cpu_us']:.1f} us CPU per round trip on one core "
            f"(medians, measured before each repeat of the null C FMU on that core)"
            + (f", {two['one']['wall_us']:.1f} us wall and {two['one']['cpu_us']:.1f} us CPU with the host on the "
               f"other core" if two else "")
            + f".  The null C FMU pinned to one core cost {wall:+.1f} us wall and {cpu:+.1f} us CPU per FMU-step "
            f"(each run against the in-process run before it, medians): the operating system's {f['wall_us']:.1f} us "
            f"and {f['cpu_us']:.1f} us, and isolation's own {wall - f['wall_us']:+.1f} us wall and "
            f"{cpu - f['cpu_us']:+.1f} us CPU.  Four hosts woken at once and then waited for (a Jacobi step) took "
            f"{one['four_at_once']['wall_us']:.1f} us wall per host on one core against "
            f"{one['four_in_turn']['wall_us']:.1f} us one after the other (the Gauss-Seidel order).")


def render(data):
    """docs/errors.md's region isolation-cost from ``measure``'s figures."""
    names = {"paper.json": "the paper's pythonfmu FMUs (paper.json)",
             JACOBI: "the paper's pythonfmu FMUs under Jacobi (`--algorithm jacobi`: isolated, every FMU's step "
                     "asked before any reply is waited for)",
             "examples/native_plant.json": "the native C plant with the pythonfmu controller, observer and "
                                           "trajectory (examples/native_plant.json)",
             "examples/paper_fmi3.json": "the FMI 3.0 FMUs (examples/paper_fmi3.json: in-process the Python step "
                                         "loop; isolated, the compiled loop and C in the FMU's process)",
             NULL: f"one C FMU whose step does nothing (the transport alone; "
                   f"{data['systems'][NULL]['steps']} steps x 1 FMU)" if NULL in data["systems"] else NULL}
    out = [f"Measured by `python benchmarks/isolation_cost.py` ({data['stop']:g} s of NDO-PD, "
           f"{next(iter(data['systems'].values()))['steps']} steps x 4 FMUs; in-process, isolated with the values "
           f"in shared memory and isolated with the values on the pipe alternated in one run, medians of "
           f"{data['repeats']}; load average {data['load_before']:.1f} to {data['load_after']:.1f} on the "
           f"{os.cpu_count()} cores while other work ran); a pipe round trip between two processes took "
           f"{data['round_trip_us']:.0f} us.  Per FMU-step: the extra wall time of the step loop, then the extra CPU "
           f"time of the master and the FMUs' processes together (what a loaded machine's waits do not "
           f"inflate).", ""]
    out.append("| system | in-process step loop | isolated, shared memory | isolated, pipe | start and end per "
               "isolated FMU | rows bit for bit |")
    out.append("|---|---|---|---|---|---|")
    for path, f in data["systems"].items():
        cells = [f"{f[m]['step_loop_s']:.3f} s ({f[m]['ratio']:.2f}x, {f[m]['us_per_fmu_step']:+.0f} us per FMU-step; "
                 f"CPU {f[m]['cpu_us_per_fmu_step']:+.0f} us)" for m in MODES[1:]]
        out.append(f"| {names.get(path, path)} | {f['in_process_s']:.3f} s | {' | '.join(cells)} | "
                   f"+{f[MODES[1]]['start_end_s_per_fmu']:.2f} s | {'yes' if f['bit_identical'] else 'NO'} |")
    if "floor" in data:           # recorded since the floor was measured
        out += ["", floor_text(data)]
    c, sup = data["crash"], data["supervisor"]
    out += ["", f"A C FMU that segfaults at t = 1 s (1001 rows completed): {c['in-process']['rows']} rows written "
                f"in-process (supervised), {c['isolated']['rows']} isolated.  The paper study (`python -m cosim.master "
                f"paper.json --no-figures`, medians of {data['supervisor_repeats']} alternated runs) took "
                f"{sup['on']['wall_s']:.2f} s wall and {sup['on']['cpu_s']:.2f} s CPU supervised (the default) and "
                f"{sup['off']['wall_s']:.2f} s wall and {sup['off']['cpu_s']:.2f} s CPU with `COSIM_SUPERVISOR=off`: "
                f"{100 * (sup['on']['cpu_s'] / sup['off']['cpu_s'] - 1):+.1f} % CPU, "
                f"{100 * (sup['on']['wall_s'] / sup['off']['wall_s'] - 1):+.1f} % wall"
                + (f"; the best runs {sup['on']['best_cpu_s']:.2f} s against {sup['off']['best_cpu_s']:.2f} s CPU "
                   f"({100 * (sup['on']['best_cpu_s'] / sup['off']['best_cpu_s'] - 1):+.1f} %)."
                   if "best_cpu_s" in sup["on"] else ".")
                + (f"  Pair by pair (the order alternating), the median CPU ratio was {sup['paired_cpu_ratio']:.3f}; "
                   f"the fixed cost per command (a run of one step, medians of {sup['startup']['repeats']} pairs): "
                   f"{sup['startup']['cpu_ms']:+.0f} ms CPU, "
                   f"{100 * sup['startup']['cpu_ms'] / 1e3 / sup['off']['cpu_s']:+.2f} % of the study's, "
                   f"{sup['startup']['on']['minflt'] - sup['startup']['off']['minflt']:+.0f} minor page faults "
                   f"(the fork before the command's imports: cosim.supervisor)."
                   if "startup" in sup else "")]
    return "\n".join(out) + "\n"


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--stop", type=float, default=2.0)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--supervisor-repeats", type=int, default=12)
    only = p.add_mutually_exclusive_group()
    only.add_argument("--per-step", action="store_true", help="only the floor and the per-step figures")
    only.add_argument("--only-supervisor", action="store_true", help="the supervisor's figures alone")
    args = p.parse_args()
    if args.per_step or args.only_supervisor:
        print(f"load average before: {os.getloadavg()[0]:.2f}")
        if args.per_step:
            per_step_figures(args.stop, args.repeats)
        else:
            print("\n".join(supervisor_lines(supervisor_cost(args.supervisor_repeats))))
        print(f"load average after: {os.getloadavg()[0]:.2f}")
        return
    measure(args.stop, args.repeats, args.supervisor_repeats)


if __name__ == "__main__":
    main()
