"""Test FMU: y = gain u + offset, direct feedthrough, no state."""
from cosimtest_fmi import TestSlave


class Gain(TestSlave):
    description = "static gain with offset"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain, self.offset = 1.0, 0.0
        self.u = 0.0
        self.real("gain", "parameter")
        self.real("offset", "parameter")
        self.real("u", "input")
        self.real("y", "output", getter=lambda: self.gain * self.u + self.offset, depends=("u",))

    def do_step(self, current_time, step_size):
        return True
