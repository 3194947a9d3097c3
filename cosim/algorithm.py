"""How values move between FMUs and how they are stepped over one communication step.

Both algorithms use the exact grid and start from values consistent at t_0; Gauss-Seidel keeps
them consistent at every t_k.
  gauss-seidel (default)  FMUs step one after another in dependency order; each takes its
                          inputs from the freshest outputs, so a chain of direct feedthrough
                          sees no delay.  An algebraic loop (a cycle of direct feedthrough) is
                          iterated to a fixed point, rolling the FMUs of the loop back to t_k
                          (getFMUstate/setFMUstate) until its inputs change by less than the
                          loop tolerance.
  jacobi                  every FMU takes its inputs from the outputs at t_k, then all step;
                          each direct-feedthrough hop is delayed by one step, so there are no
                          loops to solve.  An output that feeds through is read after the step
                          with the inputs still at their t_k values (not made consistent at
                          t_k+1).  This is what libcosim's fixed-step algorithm does.
Before the first step, outputs are propagated in dependency order (loops iterated) at t_0.
"""
import math

from .errors import SimulationError


class Port:
    """One component's exchange buffers: inputs it reads, outputs it provides."""

    def __init__(self, component, inputs, outputs):
        self.component = component
        self.input_names = [t for t, _ in inputs]
        self.output_names = outputs
        self.in_vrs, self.in_values, self.n_in = component.real_buffer(self.input_names)
        self.out_vrs, self.out_values, self.n_out = component.real_buffer(outputs)
        self.sources = inputs          # (target name, link)
        self.plan = []                 # per input: (source port, index in its outputs, factor, offset)

    def fill(self):
        values = self.in_values
        for i, (port, j, factor, offset) in enumerate(self.plan):
            values[i] = port.out_values[j] * factor + offset

    def push(self):
        if self.n_in:
            self.component.set_real(self.in_vrs, self.in_values, self.n_in)

    def pull(self):
        if self.n_out:
            self.component.get_real(self.out_vrs, self.out_values, self.n_out)
            if not math.isfinite(sum(self.out_values)):
                self._non_finite()

    def _non_finite(self):
        for name, value in zip(self.output_names, self.out_values):
            if not math.isfinite(value):
                c = self.component
                when = f"at t = {c.time:.9g} s" if c.time is not None else "during initialization"
                raise SimulationError(f"{c.name}.{name} = {value} {when}: the run diverged or the FMU failed; "
                                      f"try a smaller step or check the parameters", list(c.messages))


class Exchange:
    """All ports of a system, wired once: value references and buffers are never rebuilt per step."""

    def __init__(self, structure, components):
        self.structure = structure
        outputs = {name: [] for name in structure.system.components}
        for comp, var in structure.recorded:
            outputs[comp].append(var)
        links = {name: [(l.target[1], l) for l in structure.inputs[name]] for name in outputs}
        self.ports = {name: Port(components[name], links[name], outputs[name]) for name in outputs}
        for port in self.ports.values():
            port.plan = [(self.ports[l.source[0]], self.ports[l.source[0]].output_names.index(l.source[1]),
                          l.factor, l.offset) for _, l in port.sources]

    def columns(self):
        return [f"{name}.{var}" for name, port in self.ports.items() for var in port.output_names]

    def row(self, t):
        row = [t]
        for port in self.ports.values():
            row += port.out_values[:]
        return row


class Algorithm:
    """Exchange and stepping over the ports, in the structure's dependency order.

    The interface ``execution.Run`` drives, in this order (as libcosim documents its algorithms):
      1. every component is instantiated (fmi2SetupExperiment with t_0 and the stop time),
         enters initialization mode and gets its start values;
      2. ``initialize(t_0)`` in initialization mode: the inputs at t_0 are propagated in
         dependency order, so an FMU initializes with its inputs known;
      3. every component exits initialization mode;
      4. ``initialize(t_0)`` again, in step mode: the outputs at t_0 as the initialized FMUs give them;
      5. ``step(t_k, h)`` for k = 0 .. n-1, with t_k = t_0 + k h computed by the caller (never
         accumulated); afterwards the ports hold the outputs at t_k+1, which observers record.
    A subclass sets the class attributes and implements ``step``.
    """

    name = None               # as written in "algorithm" and on the command line
    default = False           # the algorithm of a description that names none
    rolls_back_loops = False  # iterates algebraic loops with getFMUstate/setFMUstate (members must save state)

    def __init__(self, structure, exchange, experiment):
        self.ports = list(exchange.ports.values())
        self.groups = [[exchange.ports[c] for c in group] for group in structure.groups]
        self.loops = {id(g[0]): structure.loop_variables(names)
                      for g, names in zip(self.groups, structure.groups) if names in structure.loops}
        self.tolerance = experiment.loop_tolerance
        self.max_iterations = experiment.loop_max_iterations

    def initialize(self, t):
        """Make all outputs consistent at t_0, in dependency order."""
        for port in self.ports:
            port.pull()
        for group in self.groups:
            if id(group[0]) in self.loops:
                self._solve(group, t, None)
            else:
                port = group[0]
                port.fill()
                port.push()
                port.pull()

    def step(self, t, h):
        raise NotImplementedError

    def _solve(self, group, t, h):
        """Fixed-point iteration of one algebraic loop; with h, each pass repeats the step from t."""
        states = [p.component.save_state() for p in group] if h is not None else []
        previous, change = None, float("inf")
        try:
            for _ in range(self.max_iterations + 1):
                for port in group:
                    port.fill()
                current = [v for port in group for v in port.in_values]
                if previous is not None:
                    change = max((abs(a - b) / (1.0 + abs(a)) for a, b in zip(current, previous)), default=0.0)
                    if change <= self.tolerance:
                        return
                    for port, state in zip(group, states):
                        port.component.restore_state(state)
                previous = current
                for port in group:
                    port.push()
                if h is not None:
                    for port in group:
                        port.component.do_step(t, h)
                for port in group:
                    port.pull()
        finally:
            for port, state in zip(group, states):
                port.component.free_state(state)
        raise SimulationError(f"algebraic loop did not converge at t = {t:.9g} s after {self.max_iterations} "
                              f"iterations (relative change {change:.3g} > loop_tolerance {self.tolerance:g}); "
                              f"raise loop_max_iterations or loop_tolerance, or break the loop",
                              self.loops[id(group[0])])


class GaussSeidel(Algorithm):
    name = "gauss-seidel"
    default = True
    rolls_back_loops = True

    def step(self, t, h):
        for group in self.groups:
            if id(group[0]) in self.loops:
                self._solve(group, t, h)
                continue
            port = group[0]
            port.fill()
            port.push()
            port.component.do_step(t, h)
            port.pull()


class Jacobi(Algorithm):
    name = "jacobi"

    def step(self, t, h):
        ports = self.ports
        for port in ports:
            port.fill()
        for port in ports:
            port.push()
        for port in ports:
            port.component.do_step(t, h)
        for port in ports:
            port.pull()


#: Every algorithm by name (the one registry: the schema, the config and the command lines read it).
ALGORITHMS = {cls.name: cls for cls in (GaussSeidel, Jacobi)}
DEFAULT_ALGORITHM = next(name for name, cls in ALGORITHMS.items() if cls.default)
