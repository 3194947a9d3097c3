"""Observer FMU: the nonlinear disturbance observer (NDO) of Section 3.1.

Inputs: joint angles, velocities and the applied torque.  Output: the estimate f_hat of the
disturbance torque f of eq. (2), which feeds through directly from the joint velocities
(f_hat = z + r dq).  A step takes q, dq as the state at its end and tau as the torque applied
during it (the master's Gauss-Seidel order); the velocity of the previous step is kept.  Built for an arm description (fmus/arm_build.py), its nominal model is the
bundled arm (chain.Chain, n joints) instead of the Table 1 parameters.  ``<module>_lib`` is
fmus/shared, bundled under a name unique to this FMU.
"""
from importlib import import_module

arm, chain, ndo, fmi_support = (import_module(f"{__name__}_lib.{m}") for m in ("arm", "chain", "ndo", "fmi_support"))
INPUT, OUTPUT, PARAMETER = fmi_support.INPUT, fmi_support.OUTPUT, fmi_support.PARAMETER


class DisturbanceObserver(fmi_support.ArmSlave):
    description = "Nonlinear disturbance observer, L = r M(q)^-1, p = r dq (Guo et al., eqs. 5-10)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._chain = chain.bundled(self.resources)
        self._nominal = arm.TABLE1 if self._chain is None else {}
        n = arm.N_JOINTS if self._chain is None else self._chain.n
        self.q, self.dq, self.tau = [0.0] * n, [0.0] * n, [0.0] * n
        self.f_hat0 = [0.0] * n
        self.z = None  # observer state of eq. (7); set when initialization ends
        self.dq_start = None  # dq at the start of the next step: the input of the last step
        self.r = 250.0
        self.n_substeps = 1
        for name, value in self._nominal.items():
            setattr(self, name, value)

        inputs = (self.vector("q", INPUT, "rad", "measured joint angle")
                  + self.vector("dq", INPUT, "rad/s", "measured joint angular velocity")
                  + self.vector("tau", INPUT, "N.m", "torque applied to the joint"))
        outputs = self.vector("f_hat", OUTPUT, "N.m", "estimated disturbance torque (f_hat of eq. 7)",
                              values=self._estimates, size=n)
        self.depends(outputs, [name for name in inputs if name.startswith("dq[")])
        self.scalar("r", PARAMETER, "kg.m2/s", "observer gain r of eqs. (9)-(10)")
        self.vector("f_hat0", PARAMETER, "N.m", "initial disturbance estimate")
        for name in self._nominal:
            self.scalar(name, PARAMETER, arm.PARAMETER_UNITS[name], "nominal model: " + arm.PARAMETER_DESCRIPTIONS[name])
        self.scalar("n_substeps", PARAMETER, None, "RK4 sub-steps per communication step", integer=True)

    def build_model(self):
        return arm.bind(self._chain, self)

    def _estimates(self):
        if self.z is None:  # initialization mode: the initial estimate
            return self.f_hat0
        return ndo.estimate(self.z, self.dq, self.r)

    def exit_initialization_mode(self):
        problems = [] if self._chain else arm.check_parameters(self.model().p)
        if not self.r > 0.0:
            problems.append(f"r = {self.r} must be > 0")
        if self.n_substeps < 1:
            problems.append(f"n_substeps = {self.n_substeps} must be >= 1")
        self.require(problems)
        self.z = ndo.initial_state(self.dq, self.f_hat0, self.r)  # dq(t0) as set in initialization mode
        self.dq_start = list(self.dq)

    def do_step(self, current_time, step_size):
        self.z = ndo.step(self.z, self.q, self.dq, self.dq_start, self.tau, step_size, self.n_substeps,
                          self.model(), self.r)
        self.dq_start = list(self.dq)
        return True

    def internal_state(self):
        return {"z": None if self.z is None else list(self.z),
                "dq_start": None if self.dq_start is None else list(self.dq_start)}

    def restore_internal_state(self, state):
        self.z = None if state["z"] is None else list(state["z"])
        self.dq_start = None if state["dq_start"] is None else list(state["dq_start"])
