"""Controller FMU: NTSMC (eqs. 22-26) or PD (eq. 33), with the observer feed-forward of Fig. 1.

Inputs: joint angles and velocities, the reference and its derivatives, the disturbance
estimate.  Output: the applied torque tau = tau_law - Kff f_hat, computed from the current
inputs whenever it is read (direct feedthrough from every input).  An unconnected f_hat (0) or
Kff = 0 gives plain NTSMC.  Built for an arm description (fmus/arm_build.py), its nominal model is
the bundled arm (chain.Chain, n joints) instead of the Table 1 parameters.  ``<module>_lib`` is
fmus/shared, bundled under a name unique to this FMU.
"""
from importlib import import_module

arm, chain, control, linalg, fmi_support = (import_module(f"{__name__}_lib.{m}") for m in
                                            ("arm", "chain", "control", "linalg", "fmi_support"))
INPUT, OUTPUT, PARAMETER = fmi_support.INPUT, fmi_support.OUTPUT, fmi_support.PARAMETER


class ArmController(fmi_support.ArmSlave):
    description = "NTSMC / PD joint-torque controller with disturbance feed-forward (Guo et al., Sections 3.2, 5)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._chain = chain.bundled(self.resources)
        self._nominal = arm.TABLE1 if self._chain is None else {}
        n = arm.N_JOINTS if self._chain is None else self._chain.n
        self.q, self.dq, self.qd, self.dqd, self.ddqd, self.f_hat = ([0.0] * n for _ in range(6))
        self._tau = None
        self._initialized = False
        self.law = control.NTSMC
        self.c1 = [0.9] * n
        self.beta, self.alpha = 5, 3
        self.chi0, self.chi1, self.chi2 = 10.0, 20.0, 30.0
        self.u2_eps = 1e-3
        self.u2_phi = 0.0
        self.u2_norm = 0
        self.kp, self.kd = 400.0, 100.0
        self.pd_compensation = 0
        self.Kff = linalg.identity(n)
        for name, value in self._nominal.items():
            setattr(self, name, value)

        inputs = (self.vector("q", INPUT, "rad", "measured joint angle")
                  + self.vector("dq", INPUT, "rad/s", "measured joint angular velocity")
                  + self.vector("qd", INPUT, "rad", "desired joint angle")
                  + self.vector("dqd", INPUT, "rad/s", "desired joint angular velocity")
                  + self.vector("ddqd", INPUT, "rad/s2", "desired joint angular acceleration")
                  + self.vector("f_hat", INPUT, "N.m", "disturbance estimate from the observer"))
        outputs = self.vector("tau", OUTPUT, "N.m", "joint torque to apply", values=self._torques, size=n)
        self.depends(outputs, inputs)
        self.scalar("law", PARAMETER, None, "control law: 0 = NTSMC (eqs. 22-26), 1 = PD (eq. 33)", integer=True)
        self.vector("c1", PARAMETER, None, "sliding-surface coefficient C1 (22)")
        self.scalar("beta", PARAMETER, None, "numerator beta of the exponent beta/alpha (odd)", integer=True)
        self.scalar("alpha", PARAMETER, None, "denominator alpha of the exponent beta/alpha (odd)", integer=True)
        self.scalar("chi0", PARAMETER, "N.m", "disturbance bound Gamma = chi0 + chi1 |q| + chi2 |dq|^2")
        self.scalar("chi1", PARAMETER, "N.m/rad", "disturbance bound coefficient of |q|")
        self.scalar("chi2", PARAMETER, "N.m.s2/rad2", "disturbance bound coefficient of |dq|^2")
        self.scalar("u2_eps", PARAMETER, None, "u2 regularization: caps |u2| at Gamma/(2 u2_eps) where the "
                                               "velocity error or s^T C1 diag M^-1 vanishes (R4)")
        self.scalar("u2_phi", PARAMETER, "rad", "u2 boundary layer: u2 scaled by min(1, |s|/u2_phi); 0 = off (R4)")
        self.scalar("u2_norm", PARAMETER, None, "matrix norm ||A|| in u2 (26), unspecified in the paper: "
                                                "0 = Frobenius, 1 = spectral (R4)", integer=True)
        self.scalar("kp", PARAMETER, "N.m/rad", "PD proportional gain kP (33)")
        self.scalar("kd", PARAMETER, "N.m.s/rad", "PD derivative gain kD (33)")
        self.scalar("pd_compensation", PARAMETER, None, "model terms added to PD: 0 none (as printed), "
                                                        "1 gravity G, 2 full C + G + M ddqd", integer=True)
        self.matrix("Kff", PARAMETER, None, "observer feed-forward gain (identity in the paper)")
        for name in self._nominal:
            self.scalar(name, PARAMETER, arm.PARAMETER_UNITS[name], "nominal model: " + arm.PARAMETER_DESCRIPTIONS[name])

    def inputs_changed(self):
        self._tau = None

    def build_model(self):
        return arm.bind(self._chain, self)

    def _torques(self):
        if not self._initialized:  # read in initialization mode: refuse bad parameters with the same message
            self._check()
        if self._tau is None:
            p = self.model()
            if self.law == control.PD:
                tau = control.pd(self.q, self.dq, self.qd, self.dqd, self.ddqd, p, self.kp, self.kd,
                                 self.pd_compensation)
            else:
                tau = control.ntsmc(self.q, self.dq, self.qd, self.dqd, self.ddqd, p, self.c1, self.beta,
                                    self.alpha, (self.chi0, self.chi1, self.chi2), self.u2_eps, self.u2_phi,
                                    self.u2_norm)
            self._tau = control.feedforward(tau, self.Kff, self.f_hat)
        return self._tau

    def exit_initialization_mode(self):
        self._check()
        self._initialized = True

    def _check(self):
        problems = arm.check_parameters({name: getattr(self, name) for name in arm.TABLE1}) if not self._chain else []
        problems += control.check_gains(self.law, self.beta, self.alpha, self.c1, self.pd_compensation,
                                        self.u2_eps, self.u2_phi, self.kp, self.kd,
                                        (self.chi0, self.chi1, self.chi2), self.Kff, self.u2_norm)
        self.require(problems)
        self._tau = None

    def do_step(self, current_time, step_size):
        return True
