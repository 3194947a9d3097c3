"""Section "FMI call floor": the FMI calls of a step made by a bare loop over fmpy, with no master
around them, against the master's step loop; the difference is the master's overhead."""
import gc
import time

from cosim.description import config
from cosim.fmi.factory import make_component
from cosim.run import algorithms, execution

from . import inprocess_paper
from .timing import Section, Timing, best_of, chain_config, pc, stepping, timed, us


class BareLoop:
    """The FMI calls of a Gauss-Seidel step through fmpy, with nothing else: the call floor.

    The FMUs are instantiated and initialized by the master's own code (not timed); the timed
    loop then calls fmpy's fmi2SetReal / fmi2DoStep / fmi2GetReal with the master's buffers and
    copies each input from its source by index.  No checks, no recording, no factor/offset
    (every connection in the benchmark systems is 1:1).  Only systems without algebraic loops.
    """

    def __init__(self, run):
        self.run = run

    def __call__(self):
        system, exp = self.run.system, self.run.system.experiment
        components = {}
        try:
            for name in system.components:
                components[name] = c = make_component(name, self.run.structure.files[name], system.components[name])
                c.instantiate(exp.start, exp.stop)
                c.enter_initialization()
                c.set_start_values(self.run.structure.start_values[name])
                c.exit_initialization(exp.start)
            exchange = algorithms.Exchange(self.run.structure, components)
            algo = algorithms.GaussSeidel(self.run.structure, exchange, exp)
            algo.initialize(exp.start)
            plan = [self._plan(port) for (port,) in algo.groups]
            w0, c0 = pc(), time.process_time()
            self._steps(plan, exp.start, exp.step, exp.n_steps)
            timing = Timing(pc() - w0, time.process_time() - c0)
            self.final = [v for port in algo.ports for v in port.out_values]
            return timing
        finally:
            for c in components.values():
                c.close()

    @staticmethod
    def _plan(port):
        slave = port.component.fmu
        copies = [(i, source, j) for i, (source, j, _, _) in enumerate(port.plan)]
        return (slave.fmi2SetReal, slave.fmi2DoStep, slave.fmi2GetReal, slave.component,
                port.in_vrs, port.in_values, port.n_in, port.out_vrs, port.out_values, port.n_out, copies)

    @staticmethod
    def _steps(plan, start, h, n):
        for k in range(1, n + 1):
            t = start + (k - 1) * h
            for set_real, do_step, get_real, c, in_vrs, in_values, n_in, out_vrs, out_values, n_out, copies in plan:
                for i, values, j in copies:
                    in_values[i] = values[j]
                if n_in:
                    set_real(c, in_vrs, n_in, in_values)
                do_step(c, t, h, 1)
                if n_out:
                    get_real(c, out_vrs, n_out, out_values)


class PythonApiLoop(BareLoop):
    """The same step with no FMI at all: each pythonfmu FMU's own Python methods (set_real, do_step,
    get_real of the Fmi2Slave that pythonfmu's C++ calls) called directly with lists, as its bridge
    passes them.  Ours minus this is what the FMI path (pythonfmu's C++, ctypes, the master) costs."""

    def _plan(self, port):
        slaves = [o for o in gc.get_objects() if any(c.__name__ == "Fmi2Slave" for c in type(o).__mro__)
                  and o.instance_name == port.component.name]
        copies = [(i, source, j) for i, (source, j, _, _) in enumerate(port.plan)]
        return slaves[-1], list(port.in_vrs), port.in_values, list(port.out_vrs), port.out_values, copies

    @staticmethod
    def _steps(plan, start, h, n):
        for k in range(1, n + 1):
            t = start + (k - 1) * h
            for slave, in_vrs, in_values, out_vrs, out_values, copies in plan:
                for i, values, j in copies:
                    in_values[i] = values[j]
                if in_vrs:
                    slave.set_real(in_vrs, in_values[:])
                slave.do_step(t, h)
                if out_vrs:
                    out_values[:] = slave.get_real(out_vrs)


def measure(args, runs, bench_fmus, tmp, summary):
    s = Section("FMI call floor: a bare loop over fmpy's calls vs the master (no recording)")
    s.line(f"{'system':28s} {'FMUs':>4s} {'steps':>6s} {'bare':>7s} {'ours':>7s} {'overhead':>9s} "
           f"{'overhead CPU':>12s} {'ours/bare':>9s}  [us per FMU per step]")
    rows = {}

    def compare(label, run, n_fmus, *others):
        t_bare, t_ours, *t_others = best_of(args.repeat, BareLoop(run), lambda: stepping(run), *others)
        n = run.system.experiment.n_steps * n_fmus
        b, o = us(t_bare.wall, n), us(t_ours.wall, n)
        oc = us(t_ours.cpu - t_bare.cpu, n)
        s.line(f"{label:28s} {n_fmus:4d} {run.system.experiment.n_steps:6d} {b:7.2f} {o:7.2f} {o - b:9.2f} "
               f"{oc:12.2f} {o / b:9.2f}")
        rows[label] = {"bare": b, "ours": o, "overhead": o - b, "overhead_cpu": oc}
        return t_bare, t_ours, t_others

    variant = next(iter(runs))
    run, _ = runs[variant]
    t_bare, t_ours, (t_loop, t_api) = compare(f"paper {variant}", run, len(run.system.components),
                                              lambda: timed(inprocess_paper.run, run), PythonApiLoop(run))
    n = run.system.experiment.n_steps
    s.line(f"  the same equations in-process, no recording: {us(t_loop.cpu, n):.1f} us/step CPU; bare / in-process "
           f"= {t_bare.cpu / t_loop.cpu:.2f}, ours / in-process = {t_ours.cpu / t_loop.cpu:.2f} (CPU)")
    s.line(f"  the FMUs' own Python methods called directly (no FMI, no pythonfmu C++): {us(t_api.cpu, n):.1f} us/step "
           f"CPU, / in-process = {t_api.cpu / t_loop.cpu:.2f}: per step, {us(t_api.cpu - t_loop.cpu, n):.1f} us are")
    s.line(f"  pythonfmu's Python side and our FMUs' getters, setters and step wrappers, "
           f"{us(t_ours.cpu - t_api.cpu, n):.1f} us the FMI path (pythonfmu's C++ bridge, the kernel or fmpy)")
    summary["python_api"] = {"inprocess": us(t_loop.cpu, n), "python_api": us(t_api.cpu, n), "ours": us(t_ours.cpu, n)}
    s.line("  the bare ratio is the least any master driving these FMUs through fmpy can reach")
    summary["floor_vs_inprocess"] = t_bare.cpu / t_loop.cpu
    for kind in ("noop_c", "noop"):
        if bench_fmus.get(kind) is None:
            s.line(f"{kind}: skipped (no C compiler to build it)")
            continue
        for n_fmus in args.chains:
            path = chain_config(tmp, bench_fmus[kind], n_fmus, args.chain_steps * 1e-3)
            label = f"ring of no-op ({'C' if kind == 'noop_c' else 'pythonfmu'})"
            compare(label, execution.Run(config.load(path).system()), n_fmus)
            rows[f"{label} x{n_fmus}"] = rows.pop(label)
    s.line("bare: the same fmi2SetReal/fmi2DoStep/fmi2GetReal calls through fmpy with preallocated buffers")
    s.line("and nothing else; ours: the master's step loop (timed from the first sample); overhead = ours - bare,")
    s.line("negative where the compiled step loop (cosim.run.step_loop) makes the calls for less than fmpy's ctypes calls cost")
    summary["floor"] = rows
