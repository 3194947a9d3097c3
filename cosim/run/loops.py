"""Algebraic loops: a cycle of direct feedthrough, solved at each communication point.

A pass steps the loop's members once in their order, Gauss-Seidel style: each member takes the
outputs its predecessors in the pass just computed.  Only the inputs fed by the member itself or
by a later one (the tear signals) come from the iterate x; one pass maps x to the values those
sources then give, G(x), and the loop is solved when G(x) = x.  The iterate is accelerated with
Aitken's dynamic relaxation (x <- x + w (G(x) - x), w from the last two residuals), which solves
a linear loop exactly after two passes and converges for loop gains at or above 1 too.  With a
step, every pass but the first restores the members' FMU states saved at t_k first.
The tear signals are the loop's Real signals; other types are passed on as computed.
"""
import math

from ..errors import SimulationError

#: A change of the residual smaller than this, relative to the residual, is rounding: the relaxation
#: factor is kept (a loop without a fixed point, gain 1, then fails instead of jumping to 1e16).
RESOLUTION = 1e-10


class Loop:
    """One algebraic loop over its member ports (in step order) and its tear signals."""

    def __init__(self, ports, variables, tolerance, max_iterations):
        self.ports = ports
        self.variables = variables       # the connections that close it, for messages
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.passes = 0                  # passes made so far (all solves)
        position = {id(p.out_values): k for k, p in enumerate(ports)}
        for p in ports:
            for _, _, values, _, _ in p.typed_out:
                position[id(values)] = ports.index(p)
        self.tears = [(port, i, source, j, factor, offset)
                      for k, port in enumerate(ports) for i, (source, j, factor, offset) in enumerate(port.plan)
                      if position.get(id(source), -1) >= k]

    def solve(self, t, h):
        """Iterate the loop to its fixed point at t; with h, each pass repeats the step from t."""
        ports = self.ports
        states = [p.component.save_state() for p in ports] if h is not None else []
        x = None
        omega, previous, change = 1.0, None, math.inf
        try:
            for iteration in range(self.max_iterations):
                if iteration:
                    for port, state in zip(ports, states):
                        port.component.restore_state(state)
                x = self._pass(x, t, h)
                g = [source[j] * factor + offset for _, _, source, j, factor, offset in self.tears]
                residual = [a - b for a, b in zip(g, x)]
                change = max((abs(r) / (1.0 + abs(a)) for r, a in zip(residual, g)), default=0.0)
                if change <= self.tolerance:
                    return
                if previous is not None:
                    delta = [a - b for a, b in zip(residual, previous)]
                    norm = sum(d * d for d in delta)
                    if norm > RESOLUTION ** 2 * sum(p * p for p in previous):   # else no new information
                        omega = -omega * sum(p * d for p, d in zip(previous, delta)) / norm
                previous = residual
                x = [a + omega * r for a, r in zip(x, residual)]
        finally:
            for port, state in zip(ports, states):
                port.component.free_state(state)
        raise SimulationError(f"algebraic loop did not converge at t = {t:.9g} s after {self.max_iterations} "
                              f"iterations (relative change {change:.3g} > loop_tolerance {self.tolerance:g}); "
                              f"raise loop_max_iterations or loop_tolerance, or break the loop", self.variables)

    def _pass(self, x, t, h):
        """One Gauss-Seidel pass with the tear signals at x (None: as the outputs give them); returns x."""
        self.passes += 1
        tears = iter(enumerate(self.tears))
        taken = []
        pending = next(tears, None)
        for port in self.ports:
            port.fill()
            while pending is not None and pending[1][0] is port:
                k, (_, i, _, _, _, _) = pending
                if x is None:
                    taken.append(port.in_values[i])
                else:
                    port.in_values[i] = x[k]
                pending = next(tears, None)
            port.push()
            if h is not None:
                port.component.do_step(t, h)
            port.pull()
        return taken if x is None else x
