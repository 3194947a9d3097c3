"""Test FMU: a clock whose doStep fails from ``fail_time`` on.

mode 0: do_step returns False (pythonfmu reports it to the master as a failed step);
mode 1: do_step raises (pythonfmu reports an error with the exception text).
Either way the FMU first logs a message that the master must pass on to the user.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class CosimErrFailingStep(Fmi2Slave):
    description = "doStep fails from fail_time on (test FMU for the master's error handling)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.fail_time = 0.5
        self.mode = 0
        self.time = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=lambda: self.time + self.u))
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("fail_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_time - 1e-9:
            self.log(f"cosimerr: deliberate failure at t = {current_time:g}", Fmi2Status.error)
            if self.mode == 1:
                raise RuntimeError(f"cosimerr: deliberate exception at t = {current_time:g}")
            return False
        self.time = current_time + step_size
        return True
