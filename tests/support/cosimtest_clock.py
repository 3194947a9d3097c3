"""Test FMU: reports the arguments of the last doStep, so a test sees the master's time grid.

Outputs (no inputs): t_step, the currentCommunicationPoint of the last doStep; h_step, its
communicationStepSize; steps, how many steps were taken.  Before the first step t_step is the
start time and h_step 0.
"""
from cosimtest_fmi import TestSlave


class Clock(TestSlave):
    description = "records the doStep arguments"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.t_step, self.h_step, self.steps = 0.0, 0.0, 0.0
        self.real("t_step", "output", "s")
        self.real("h_step", "output", "s")
        self.real("steps", "output")

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t_step = start_time

    def do_step(self, current_time, step_size):
        self.t_step, self.h_step = current_time, step_size
        self.steps += 1.0
        return True
