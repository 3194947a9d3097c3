"""Test FMU: y = k u + c with direct feedthrough; two of them in a ring form an algebraic loop.

pythonfmu declares no output dependencies, so the master must treat y as depending on u.
The loop y_a = k_a y_b + c_a, y_b = k_b y_a + c_b converges by fixed-point iteration only
when |k_a k_b| < 1.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class CosimErrGain(Fmi2Slave):
    description = "y = k u + c, direct feedthrough (test FMU for the master's error handling)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.k = 1.0
        self.c = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=lambda: self.k * self.u + self.c))
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("c", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))

    def do_step(self, current_time, step_size):
        return True
