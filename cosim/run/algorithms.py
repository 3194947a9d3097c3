"""How values move between FMUs and how they are stepped over one communication step.

Both algorithms use the exact grid and start from values consistent at t_0; Gauss-Seidel keeps
them consistent at every t_k.
  gauss-seidel (default)  FMUs step one after another in dependency order; each takes its
                          inputs from the freshest outputs, so a chain of direct feedthrough
                          sees no delay.  An algebraic loop (a cycle of direct feedthrough) is
                          iterated to a fixed point, rolling the FMUs of the loop back to t_k
                          (getFMUstate/setFMUstate), by Gauss-Seidel passes with Aitken
                          acceleration (cosim.run.loops).
  jacobi                  every FMU takes its inputs from the outputs at t_k, then all step;
                          each direct-feedthrough hop is delayed by one step, so there are no
                          loops to solve.  An output that feeds through is read after the step
                          with the inputs still at their t_k values (not made consistent at
                          t_k+1).  This is what libcosim's fixed-step algorithm does.
Before the first step, outputs are propagated in dependency order (loops iterated) at t_0.
"""
import math

from ..errors import SimulationError
from ..fmi.value_types import REAL, TYPES, VALUE_TYPES
from .loops import Loop


class Port:
    """One component's exchange buffers: the inputs it reads, the outputs it provides.

    Real signals (FMI 3.0: Float64) have buffers of their own, wired once (one FMI call each way
    per step: the path a compiled kernel can take over); the other value types of cosim.fmi.value_types
    have one buffer per type, on a generic path that only components with such signals take."""

    def __init__(self, component, inputs, outputs):
        self.component = component
        typeof = {name: TYPES[component.variables[name].type] for name in [t for t, _ in inputs] + list(outputs)}
        self.sources = [(t, l) for t, l in inputs if typeof[t] is REAL]   # (target name, link) per Real input
        self.input_names = [t for t, _ in self.sources]
        self.output_names = [o for o in outputs if typeof[o] is REAL]
        self.columns = list(outputs)
        self.in_vrs, self.in_values, self.n_in = component.real_buffer(self.input_names)
        self.out_vrs, self.out_values, self.n_out = component.real_buffer(self.output_names)
        self.plan = []                 # per Real input: (source buffer, index in it, factor, offset)
        typed = [vtype for vtype in VALUE_TYPES if vtype is not REAL]
        self.typed_in = [(vtype, [(t, l) for t, l in inputs if typeof[t] is vtype])
                         for vtype in typed if any(typeof[t] is vtype for t, _ in inputs)]
        self.typed_in = [(vtype, sources, *component.buffer(vtype, [t for t, _ in sources]), [])
                         for vtype, sources in self.typed_in]
        self.typed_out = [(vtype, *component.buffer(vtype, names), names) for vtype in typed
                          for names in [[o for o in outputs if typeof[o] is vtype]] if names]
        if self.typed_in:
            self.fill, self.push = self._fill_typed, self._push_typed
        if self.typed_out:
            self.pull = self._pull_typed
            where = {name: (self.out_values, j, None) for j, name in enumerate(self.output_names)}
            where.update({name: (values, j, vtype.sample) for vtype, _, values, _, names in self.typed_out
                          for j, name in enumerate(names)})
            self._sampled = [where[name] for name in self.columns]

    def source(self, name):
        """(buffer, index) of output ``name``, for the plans of the ports it feeds."""
        if name in self.output_names:
            return self.out_values, self.output_names.index(name)
        for _, _, values, _, names in self.typed_out:
            if name in names:
                return values, names.index(name)
        raise KeyError(name)

    def fill(self):
        values = self.in_values
        for i, (source, j, factor, offset) in enumerate(self.plan):
            values[i] = source[j] * factor + offset

    def push(self):
        if self.n_in:
            self.component.set_real(self.in_vrs, self.in_values, self.n_in)

    def pull(self):
        if self.n_out:
            self.component.get_real(self.out_vrs, self.out_values, self.n_out)
            if not math.isfinite(sum(self.out_values)):
                self._non_finite()

    def sample(self):
        """The recorded values of this port, in column order (cosim.fmi.value_types: what a sample holds)."""
        return [values[j] if convert is None else convert(values[j]) for values, j, convert in self._sampled]

    def _fill_typed(self):
        Port.fill(self)
        for _, _, _, values, _, plan in self.typed_in:
            for i, (source, j) in enumerate(plan):
                values[i] = source[j]

    def _push_typed(self):
        Port.push(self)
        for vtype, _, vrs, values, n, _ in self.typed_in:
            self.component.set_values(vtype, vrs, values, n)

    def _pull_typed(self):
        Port.pull(self)
        for vtype, vrs, values, n, _ in self.typed_out:
            self.component.get_values(vtype, vrs, values, n)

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
            port.plan = [(*self.ports[l.source[0]].source(l.source[1]), l.factor, l.offset) for _, l in port.sources]
            for _, sources, _, _, _, plan in port.typed_in:
                plan[:] = [self.ports[l.source[0]].source(l.source[1]) for _, l in sources]

    def columns(self):
        return [f"{name}.{var}" for name, port in self.ports.items() for var in port.columns]

    def row(self, t):
        row = [t]
        for port in self.ports.values():
            row += port.sample() if port.typed_out else port.out_values[:]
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
        self.loops = {id(g[0]): Loop(g, structure.loop_variables(names), experiment.loop_tolerance,
                                     experiment.loop_max_iterations)
                      for g, names in zip(self.groups, structure.groups) if names in structure.loops}

    def initialize(self, t):
        """Make all outputs consistent at t_0, in dependency order."""
        for port in self.ports:
            port.pull()
        for group in self.groups:
            if id(group[0]) in self.loops:
                self.loops[id(group[0])].solve(t, None)
            else:
                port = group[0]
                port.fill()
                port.push()
                port.pull()

    def step(self, t, h):
        raise NotImplementedError


class GaussSeidel(Algorithm):
    name = "gauss-seidel"
    default = True
    rolls_back_loops = True

    def step(self, t, h):
        for group in self.groups:
            self.step_group(group, t, h)

    def step_group(self, group, t, h):
        """One group's turn in a step: a component, or an algebraic loop (cosim.run.step_loop calls it too)."""
        if id(group[0]) in self.loops:
            self.loops[id(group[0])].solve(t, h)
            return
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
