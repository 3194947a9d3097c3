"""Benchmark FMU: a small model, the first-order lag dy/dt = (u - y) / T by one explicit Euler
step per communication step.  y depends on the state only (no direct feedthrough), so a ring of
copies has no algebraic loop.
"""
from benchfmu_base import BenchSlave


class BenchLag(BenchSlave):
    description = "first-order lag for the benchmark's chains of FMUs"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.T = 0.1
        self.y0 = 0.0
        self.u = 0.0
        self.y = 0.0
        self.real("T", "parameter")
        self.real("y0", "parameter")
        self.real("u", "input")
        self.real("y", "output")

    def exit_initialization_mode(self):
        self.y = self.y0

    def do_step(self, current_time, step_size):
        self.y += step_size / self.T * (self.u - self.y)
        return True
