"""Section "C host": our FMUs in a host that is not Python (tests/fmu_host.c, with its own Gauss-Seidel
loop) against the same calls through fmpy (the floor section's bare loop), per FMU and step: from the
host's main thread, from a worker thread, and with pythonfmu's own binary as the FMUs had it before
fmus/pyloader (libpython preloaded, PYTHONHOME set), where each call from a thread without a Python
thread state created and destroyed one.  The same for the FMI 3.0 blocks (pythonfmu3, Float64 arrays),
against the same loop through fmpy's FMI 3.0 calls (Fmi3PlanLoop)."""
import ctypes
import functools
import re
import sys
import sysconfig
import time
from collections import namedtuple
from pathlib import Path

from fmpy.fmi3 import FMU3Slave

from fmus.build import FMI3
from fmus.toolchain import PYTHONFMU_BINARY
from tests.support import c_host

from .floor import BareLoop
from .timing import Section, Timing, best_of, pc, us

#: tests/fmu_host.c compiled into a folder (None without a C compiler), once per process: this section and the
#: self-contained one run the same binary
host_in = functools.cache(c_host.build_host)

LOOP = re.compile(r"step loop: (\d+) steps x (\d+) FMUs, wall ([\d.]+) s, cpu ([\d.]+) s")


def libpython():
    """This Python's shared library, for LD_PRELOAD, or None."""
    name = sysconfig.get_config_var("INSTSONAME") or ""
    for folder in ("lib", f"lib/{sysconfig.get_config_var('MULTIARCH')}", "lib64"):
        path = Path(sys.base_prefix) / folder / name
        if name.endswith(".so.1.0") and path.exists():
            return path
    return None


#: One FMU of Fmi3PlanLoop: its fmpy calls and instance, its arrays (value references without the repeats
#: of an array's elements, and all elements) and its inputs' sources (element, source's outputs, index).
Port = namedtuple("Port", "set64 do_step get64 c in_vrs n_in_vrs inputs n_in out_vrs n_out_vrs outputs n_out copies")


def _runs(items):
    """Consecutive items grouped by their first field: an FMI 3.0 array's elements share one VR."""
    groups = []
    for item in items:
        if groups and groups[-1][0][0] == item[0]:
            groups[-1].append(item)
        else:
            groups.append([item])
    return groups


class Fmi3PlanLoop:
    """The C host's loop (tests/fmu_host.c) over the FMI 3.0 FMUs of its plan, through fmpy's
    fmi3SetFloat64 / fmi3DoStep / fmi3GetFloat64 with arrays made once, and nothing else: the fmpy
    row of the FMI 3.0 table (the floor section's bare loop is FMI 2.0's).  ``final``: the last outputs."""

    def __init__(self, plan):
        self.fmus, self.order = {}, []
        for kind, *words in (line.split() for line in Path(plan).read_text().splitlines()):
            if kind == "fmu":
                self.fmus[words[0]] = {"dir": words[1], "binary": Path(words[2]), "guid": words[3], "set": [],
                                       "out": [], "in": []}
            elif kind == "set":
                self.fmus[words[0]]["set"].append((int(words[2]), words[1], float(words[3])))
            elif kind == "out":
                self.fmus[words[0]]["out"].append(int(words[1]))
            elif kind == "in":
                self.fmus[words[0]]["in"].append((int(words[1]), words[2], int(words[3]), int(words[4])))
            elif kind == "order":
                self.order = words
            elif kind == "run":
                self.start, stop, self.h = map(float, words)
                self.n_steps = int((stop - self.start) / self.h + 0.5)

    def _port(self, name, slave, outputs):
        m = self.fmus[name]
        in_vrs = [group[0][0] for group in _runs(m["in"])]
        out_vrs = [group[0][0] for group in _runs([(vr,) for vr in m["out"]])]
        copies = []
        for j, (vr, source, source_vr, element) in enumerate(m["in"]):
            index = [k for k, v in enumerate(self.fmus[source]["out"]) if v == source_vr][element]
            copies.append((j, outputs[source], index))
        return Port(slave.fmi3SetFloat64, slave.fmi3DoStep, slave.fmi3GetFloat64, slave.component,
                    (ctypes.c_uint * len(in_vrs))(*in_vrs), len(in_vrs), (ctypes.c_double * len(m["in"]))(),
                    len(m["in"]), (ctypes.c_uint * len(out_vrs))(*out_vrs), len(out_vrs), outputs[name],
                    len(m["out"]), copies)

    def __call__(self):
        slaves, outputs = {}, {name: (ctypes.c_double * len(m["out"]))() for name, m in self.fmus.items()}
        try:
            for name, m in self.fmus.items():
                slaves[name] = s = FMU3Slave(guid=m["guid"], unzipDirectory=m["dir"], instanceName=name,
                                             modelIdentifier=m["binary"].stem)
                s.instantiate()
                s.enterInitializationMode(startTime=self.start, stopTime=self.start + self.n_steps * self.h)
                for group in _runs(m["set"]):
                    values = [value for _, _, value in group]
                    if group[0][1] == "int":
                        s.setInt32([group[0][0]], [int(v) for v in values])
                    else:
                        s.setFloat64([group[0][0]], values)
            ports = [self._port(name, slaves[name], outputs) for name in self.fmus]
            order = [ports[list(self.fmus).index(name)] for name in self.order]
            self._propagate(ports, order)
            for s in slaves.values():
                s.exitInitializationMode()
            self._propagate(ports, order)
            w0, c0 = pc(), time.process_time()
            self._steps(order, self.start, self.h, self.n_steps)
            timing = Timing(pc() - w0, time.process_time() - c0)
            self.final = [v for name in self.fmus for v in outputs[name]]
            return timing
        finally:
            for s in slaves.values():
                s.terminate()
                s.freeInstance()

    @staticmethod
    def _propagate(ports, order):
        """Outputs consistent at the start, as the C host makes them: every FMU's, then in order."""
        def pull(p):
            if p.n_out:
                p.get64(p.c, p.out_vrs, p.n_out_vrs, p.outputs, p.n_out)

        for p in ports:
            pull(p)
        for p in order:
            for i, values, j in p.copies:
                p.inputs[i] = values[j]
            if p.n_in:
                p.set64(p.c, p.in_vrs, p.n_in_vrs, p.inputs, p.n_in)
            pull(p)

    @staticmethod
    def _steps(order, start, h, n):
        event, terminate, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()
        flags = ctypes.byref(event), ctypes.byref(terminate), ctypes.byref(early), ctypes.byref(last)
        for k in range(1, n + 1):
            t = start + (k - 1) * h
            for set64, do_step, get64, c, in_vrs, n_in_vrs, inputs, n_in, out_vrs, n_out_vrs, outputs, n_out, \
                    copies in order:
                for i, values, j in copies:
                    inputs[i] = values[j]
                if n_in:
                    set64(c, in_vrs, n_in_vrs, inputs, n_in)
                do_step(c, t, h, True, *flags)
                if n_out:
                    get64(c, out_vrs, n_out_vrs, outputs, n_out)


def host_run(host, path, thread, env=None):
    """A timing of the C host's step loop on ``path`` from its ``thread`` (main or worker)."""
    def go():
        done = c_host.run(host, path, "--thread", thread, "--time", "--print", "none", env=env, timeout=3600)
        found = LOOP.search(done.stderr)
        if done.returncode != 0 or not found:
            raise SystemExit(f"benchmarks: the C host failed ({thread} thread):\n{done.stderr[-2000:]}")
        return Timing(float(found[3]), float(found[4]))
    return go


def compare(s, args, host, fmpy, plan, before, n):
    """Time fmpy's loop, the C host from its main and a worker thread, and (where this Python's libpython
    can be preloaded) the C host with pythonfmu's binary alone; print the table; the timings by row."""
    cases = {fmpy[0]: fmpy[1], "C host, main thread": host_run(host, plan, "main"),
             "C host, worker thread": host_run(host, plan, "worker")}
    preload = libpython()
    if preload:
        env = {"LD_PRELOAD": str(preload), "PYTHONHOME": sys.base_prefix}
        cases["before: pythonfmu's binary, main thread"] = host_run(host, before, "main", env)
        cases["before: pythonfmu's binary, worker thread"] = host_run(host, before, "worker", env)
    timings = dict(zip(cases, best_of(args.repeat, *cases.values())))
    s.line(f"{'host':44s} {'wall':>7s} {'CPU':>7s}  [us per FMU per step: set inputs, doStep, get outputs]")
    for name, t in timings.items():
        s.line(f"{name:44s} {us(t.wall, n):7.2f} {us(t.cpu, n):7.2f}")
    fmpy_t, main, worker = (timings[k] for k in list(cases)[:3])
    r = main / fmpy_t
    s.line(f"C host main thread / fmpy = {r.wall:.2f} (CPU {r.cpu:.2f}); worker / main thread = "
           f"{(worker / main).cpu:.2f} (CPU)")
    if preload:
        b = timings["before: pythonfmu's binary, worker thread"] / worker
        s.line(f"before / now, worker thread = {b.cpu:.2f} (CPU): a Python thread state per call, "
               f"{us(timings[list(cases)[4]].cpu - worker.cpu, n * 3):.0f} us each (3 calls per FMU step)")
    else:
        s.line("before: skipped (this Python has no shared libpython to preload)")
    s.line("the same FMU binaries and Python code in each row; the C host records every step in memory")
    return {"ratio": r, **{k: us(t.cpu, n) for k, t in timings.items()}}


def measure(args, runs, tmp, summary):
    variant = next(iter(runs))
    run, _ = runs[variant]
    n_fmus, n_steps = len(run.system.components), run.system.experiment.n_steps
    s = Section(f"C host: {variant}, {n_steps} steps, per FMU and step, C host (env -i) vs fmpy")
    host = host_in(tmp)
    if host is None:
        s.line("skipped: no C compiler to build tests/fmu_host.c")
        return
    fmus = c_host.extract_fmus(list(run.system.components), tmp / "c_host_fmus")
    plan = c_host.write_plan(tmp / "c_host.plan", variant, fmus, args.stop)
    before = c_host.write_plan(tmp / "c_host_before.plan", variant, fmus, args.stop,
                               binary=lambda d, md: d / "binaries" / "linux64" / PYTHONFMU_BINARY)
    summary["c_host"] = compare(s, args, host, ("fmpy (bare loop, Python main thread)", BareLoop(run)), plan, before,
                                n_steps * n_fmus)

    s = Section(f"C host, FMI 3.0 blocks (examples/paper_fmi3.json): {variant}, {n_steps} steps, per FMU and step, "
                f"C host (env -i) vs fmpy")
    fmus3 = {name[:-len(FMI3)]: found for name, found in
             c_host.extract_fmus([c + FMI3 for c in run.system.components], tmp / "c_host_fmus3").items()}
    study = "examples/paper_fmi3.json"
    plan3 = c_host.write_plan(tmp / "c_host3.plan", variant, fmus3, args.stop, study=study)
    before3 = c_host.write_plan(tmp / "c_host3_before.plan", variant, fmus3, args.stop, study=study,
                                binary=lambda d, md: d / "binaries" / c_host.platform(md) / PYTHONFMU_BINARY)
    loop = Fmi3PlanLoop(plan3)
    summary["c_host_fmi3"] = compare(s, args, host, ("fmpy (the same loop, FMI 3.0 calls)", loop), plan3, before3,
                                     n_steps * n_fmus)
    last = c_host.rows(c_host.run(host, plan3, "--print", "last").stdout)[1][-1][1:]
    s.line(f"last outputs, C host vs fmpy's loop: {'identical' if last == loop.final else 'DIFFERENT'}")
