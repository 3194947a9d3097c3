"""Test FMU: y = gain u + bias + z, with the state z' = slope (so z = slope (t - t0)).

The output feeds through directly from u.  z is not an FMI variable; it is kept in the FMU
state, so a master that repeats a step after restoring the state sees z advance only once.
"""
from cosimtest_fmi import TestSlave


class Affine(TestSlave):
    description = "affine direct feedthrough with a ramp state"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain, self.bias, self.slope = 0.5, 1.0, 0.0
        self.u = 0.0
        self.z = 0.0
        self.internal = ["z"]
        for name in ("gain", "bias", "slope"):
            self.real(name, "parameter")
        self.real("u", "input")
        self.real("y", "output", getter=lambda: self.gain * self.u + self.bias + self.z, depends=("u",))

    def do_step(self, current_time, step_size):
        self.z += self.slope * step_size
        return True
