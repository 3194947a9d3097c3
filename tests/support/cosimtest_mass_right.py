"""Test FMU: the coupling spring kc and damper cc, and mass m2 on a wall spring k2 and damper c2.

    m2 x2'' = -k2 x2 - c2 x2' - F,   F = kc (x2 - x1) + cc (x2' - x1')

Inputs x1, v1 (the other mass); outputs x2, v2 (states) and F, the force the coupling puts on
the other mass, which feeds through directly from x1 and v1.  A step integrates with x1, v1
held, by ``n_substeps`` RK4 substeps.
"""
from cosimtest_fmi import TestSlave, rk4


class MassRight(TestSlave):
    description = "coupling spring-damper and a second mass; outputs the coupling force"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m2, self.k2, self.c2, self.kc, self.cc = 2.0, 5.0, 0.1, 8.0, 0.3
        self.x0, self.v0 = -0.5, 0.0
        self.n_substeps = 8.0
        self.x1 = self.v1 = 0.0
        self.x2, self.v2 = self.x0, self.v0
        for name, unit in (("m2", "kg"), ("k2", "N/m"), ("c2", "N.s/m"), ("kc", "N/m"), ("cc", "N.s/m"),
                           ("x0", "m"), ("v0", "m/s"), ("n_substeps", None)):
            self.real(name, "parameter", unit)
        self.real("x1", "input", "m")
        self.real("v1", "input", "m/s")
        self.real("x2", "output", "m")
        self.real("v2", "output", "m/s")
        self.real("F", "output", "N", getter=self.force, depends=("x1", "v1"))

    def force(self, x2=None, v2=None):
        x2 = self.x2 if x2 is None else x2
        v2 = self.v2 if v2 is None else v2
        return self.kc * (x2 - self.x1) + self.cc * (v2 - self.v1)

    def exit_initialization_mode(self):
        self.x2, self.v2 = self.x0, self.v0

    def do_step(self, current_time, step_size):
        accel = lambda x, v: (-self.k2 * x - self.c2 * v - self.force(x, v)) / self.m2  # noqa: E731
        self.x2, self.v2 = rk4(accel, self.x2, self.v2, step_size, int(self.n_substeps))
        return True
