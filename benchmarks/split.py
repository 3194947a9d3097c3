"""Section "per-step split": one instrumented run, the CPU time of each FMU's doStep, setReal and
getReal, of the master's copying and recording, and of the rest of the master."""
import functools
import time
from contextlib import contextmanager

from cosim.fmi.fmi2_cs import FMI2CoSimulation
from cosim.fmi.fmi3 import FMI3CoSimulation
from cosim.results import recorder
from cosim.run import algorithms, step_loop

from .timing import Section, cosim, timed, us


def _timing_wrapper(name, original, counters):
    """``original`` with its CPU time added to counters[(component name, name)] = [seconds, calls].

    CPU time of this thread (the FMUs run in it): wall-clock intervals of microseconds are
    inflated at random by other processes on a shared machine."""
    clock = time.thread_time

    def timed_method(self, *a):
        t0 = clock()
        result = original(self, *a)
        t1 = clock()
        key = (getattr(self, "name", None) or getattr(getattr(self, "component", None), "name", ""), name)
        entry = counters.setdefault(key, [0.0, 0])
        entry[0] += t1 - t0
        entry[1] += 1
        return result
    return timed_method


@contextmanager
def instrumented(counters):
    """Time FMI2CoSimulation.do_step/set_real/get_real (and FMI3CoSimulation's own), Port.fill and
    CsvRecorder.sample, per component."""
    patched = [(cls, name) for cls in (FMI2CoSimulation, FMI3CoSimulation) for name in ("do_step", "set_real", "get_real")]
    patched += [(algorithms.Port, "fill"), (recorder.CsvRecorder, "sample")]
    originals = [(cls, name, getattr(cls, name)) for cls, name in patched]
    for cls, name, original in originals:
        setattr(cls, name, _timing_wrapper(name, original, counters))
    try:
        yield
    finally:
        for cls, name, original in originals:
            setattr(cls, name, original)


@functools.cache
def wrapper_cost():
    """(seconds a timing wrapper adds to a run per call, seconds it adds to the timed interval itself),
    measured on an empty method, once per process: every instrumented run (this section's, the arms' step
    costs) takes the same figures off (measuring them again for each run cost more than the runs)."""
    class Empty:
        name = "x"

        def f(self):
            pass

    e, n = Empty(), 20000
    plain = min(timed(lambda: [e.f() for _ in range(n)]).cpu for _ in range(3))
    counters = {}
    Empty.f = _timing_wrapper("f", Empty.f, counters)
    wrapped = min(timed(lambda: [e.f() for _ in range(n)]).cpu for _ in range(3))
    inside, calls = counters[("x", "f")]
    return max(0.0, (wrapped - plain) / n), inside / calls


def measure(args, runs, tmp, summary):
    variant = next(iter(runs))
    run, plain = runs[variant]
    n = run.system.experiment.n_steps
    s = Section(f"per-step split: {variant}, {n} steps (one instrumented run of the Python step loop, CPU time)")
    added, inside = wrapper_cost()
    counters = {}
    with instrumented(counters), step_loop.python_loop():   # the compiled loop makes its calls in C, unseen
        total = cosim(run, [recorder.CsvRecorder(tmp / "split.csv")]).cpu
    calls = sum(c for _, c in counters.values())
    cost = {key: max(0.0, seconds - calls_ * inside) for key, (seconds, calls_) in counters.items()}
    s.line(f"{'component':12s} {'doStep':>8s} {'setReal':>8s} {'getReal':>8s}  [us per step]")
    fmus = 0.0
    for name in run.system.components:
        d, st, g = (cost.get((name, k), 0.0) for k in ("do_step", "set_real", "get_real"))
        fmus += d + st + g
        s.line(f"{name:12s} {us(d, n):8.1f} {us(st, n):8.1f} {us(g, n):8.1f}")
    fill = sum(v for (c, k), v in cost.items() if k == "fill")
    rec = sum(v for (c, k), v in cost.items() if k == "sample")
    rest = total - fmus - fill - rec - calls * added
    s.line(f"FMI calls (doStep + setReal + getReal) {us(fmus, n):8.1f}")
    s.line(f"master: copying values between FMUs   {us(fill, n):8.1f}")
    s.line(f"master: recording (CSV row)           {us(rec, n):8.1f}")
    s.line(f"master: the rest (loop, row, checks)  {us(rest, n):8.1f}")
    s.line(f"total {us(total, n):.1f} us/step instrumented, {us(plain.cpu, n):.1f} uninstrumented with the compiled")
    s.line(f"loop (best run above); the wrappers' own {us(calls * added, n):.1f} us/step are taken off 'the rest' and "
           f"{1e6 * inside:.2f} us per timed call off each figure")
    s.line("exchange = copying + setReal + getReal; the controller computes its torque when tau is read,")
    s.line("so its control law runs inside its getReal; pythonfmu's own cost of every call is in the FMI figures")
    summary["split"] = {"fmi": us(fmus, n), "copy": us(fill, n), "record": us(rec, n), "rest": us(rest, n)}
