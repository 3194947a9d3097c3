"""Test FMU: a clock y = time whose output turns bad once the time reaches ``bad_time``.

kind 0: NaN, 1: +Inf, 2: -Inf.
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

BAD = (math.nan, math.inf, -math.inf)


class CosimErrNanOutput(Fmi2Slave):
    description = "output y = time, NaN or Inf from bad_time on (test FMU for the master's error handling)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.bad_time = 0.25
        self.kind = 0
        self.time = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=self._y))
        self.register_variable(Real("bad_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Integer("kind", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))

    def _y(self):
        return BAD[self.kind] if self.time >= self.bad_time - 1e-9 else self.time

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        return True
