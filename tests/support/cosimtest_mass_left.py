"""Test FMU: mass m1 on a wall spring k1 and damper c1, pushed by the coupling force F.

    m1 x1'' = -k1 x1 - c1 x1' + F

Outputs x1, v1 are states (no direct feedthrough).  A step integrates with F held, by
``n_substeps`` classical RK4 substeps, so the integration error is negligible next to the
O(h) coupling error the tests measure.
"""
from cosimtest_fmi import TestSlave, rk4


class MassLeft(TestSlave):
    description = "mass on a wall spring-damper, driven by a force input"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m1, self.k1, self.c1 = 1.0, 10.0, 0.1
        self.x0, self.v0 = 1.0, 0.0
        self.n_substeps = 8.0
        self.F = 0.0
        self.x1, self.v1 = self.x0, self.v0
        for name, unit in (("m1", "kg"), ("k1", "N/m"), ("c1", "N.s/m"), ("x0", "m"), ("v0", "m/s"),
                           ("n_substeps", None)):
            self.real(name, "parameter", unit)
        self.real("F", "input", "N")
        self.real("x1", "output", "m")
        self.real("v1", "output", "m/s")

    def exit_initialization_mode(self):
        self.x1, self.v1 = self.x0, self.v0

    def do_step(self, current_time, step_size):
        accel = lambda x, v: (-self.k1 * x - self.c1 * v + self.F) / self.m1  # noqa: E731
        self.x1, self.v1 = rk4(accel, self.x1, self.v1, step_size, int(self.n_substeps))
        return True
