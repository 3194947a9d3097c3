"""Benchmark FMU: does nothing.  One Real input u, one Real output y (held at 0), no state.

Its fmi2SetReal / fmi2DoStep / fmi2GetReal cost is pythonfmu's call floor: the C++ wrapper
entering the interpreter and pythonfmu's dispatch, with no model code.
"""
from benchfmu_base import BenchSlave


class BenchNoop(BenchSlave):
    description = "no-op FMU for the benchmark: the cost of an FMI call into pythonfmu"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.real("u", "input")
        self.real("y", "output")

    def do_step(self, current_time, step_size):
        return True
