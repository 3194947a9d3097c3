"""Trajectory FMU: the reference q_d(t) of eq. (32) and its first two derivatives, per joint.

Two joints, or as many as the arm it was built for (fmus/arm_build.py bundles the arm).
"""
import math
from importlib import import_module

arm, chain, trajectory, fmi_support = (import_module(f"{__name__}_lib.{m}") for m in
                                       ("arm", "chain", "trajectory", "fmi_support"))
OUTPUT, PARAMETER = fmi_support.OUTPUT, fmi_support.PARAMETER


class SineTrajectory(fmi_support.ArmSlave):
    description = "Sinusoidal joint reference q_d = offset + amplitude sin(omega t + phase) (Guo et al., eq. 32)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        bundled = chain.bundled(self.resources)
        n = arm.N_JOINTS if bundled is None else bundled.n
        self.amplitude = [1.0] * n
        self.omega = [0.2 * math.pi] * n
        self.phase = [0.0] * n
        self.offset = [0.0] * n
        self.time = 0.0
        self._cache = None
        outputs = (self.vector("qd", OUTPUT, "rad", "desired joint angle", values=lambda: self._ref()[0], size=n)
                   + self.vector("dqd", OUTPUT, "rad/s", "desired joint angular velocity",
                                 values=lambda: self._ref()[1], size=n)
                   + self.vector("ddqd", OUTPUT, "rad/s2", "desired joint angular acceleration",
                                 values=lambda: self._ref()[2], size=n))
        self.depends(outputs, [])
        self.vector("amplitude", PARAMETER, "rad", "amplitude")
        self.vector("omega", PARAMETER, "rad/s", "angular frequency")
        self.vector("phase", PARAMETER, "rad", "phase")
        self.vector("offset", PARAMETER, "rad", "offset")

    def _ref(self):
        if self._cache is None or self._cache[0] != self.time:
            self._cache = (self.time, trajectory.reference(self.time, self.amplitude, self.omega, self.phase,
                                                           self.offset))
        return self._cache[1]

    def inputs_changed(self):
        self._cache = None

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):   # FMI 3.0 passes the start only
        self.time = start_time

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        return True

    def internal_state(self):
        return {"time": self.time}

    def restore_internal_state(self, state):
        self.time = state["time"]
