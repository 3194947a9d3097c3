"""Test FMU with vector variables and units, for connection checks.

Parameters p[1..3] [m]; outputs x[1..3] = p [m] (no feedthrough), w[1..2] = p[1..2] [mm]
(no feedthrough), y[1..3] = u [mm] (direct feedthrough); inputs u[1..3] [mm].
"""
from cosimtest_fmi import TestSlave


class Vector(TestSlave):
    description = "vectors with units"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.p = [1.0, 2.0, 3.0]
        self.u = [0.0, 0.0, 0.0]
        for i in range(3):
            self.real(f"p[{i + 1}]", "parameter", "m")
        for i in range(3):
            self.real(f"u[{i + 1}]", "input", "mm")
        for i in range(3):
            self.real(f"x[{i + 1}]", "output", "m", getter=lambda i=i: self.p[i])
        for i in range(2):
            self.real(f"w[{i + 1}]", "output", "mm", getter=lambda i=i: self.p[i])
        for i in range(3):
            self.real(f"y[{i + 1}]", "output", "mm", getter=lambda i=i: self.u[i], depends=(f"u[{i + 1}]",))

    def do_step(self, current_time, step_size):
        return True
