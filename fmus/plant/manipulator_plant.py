"""Plant FMU: the 2-DOF arm of Section 5 with joint friction (31).

Inputs: the applied joint torques.  Outputs: joint angles, velocities and the friction torque
acting (the truth the observer estimates).  Outputs depend on the state only, never directly on
an input.  ``manipulator_plant_lib`` is fmus/shared, bundled under a name unique to this FMU.
"""
import math

from manipulator_plant_lib import arm, plant
from manipulator_plant_lib.fmi_support import INPUT, OUTPUT, PARAMETER, ArmSlave


class ManipulatorPlant(ArmSlave):
    description = "2-DOF manipulator with viscous and stick-slip Coulomb joint friction (Guo et al., Section 5)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n = arm.N_JOINTS
        self.tau = [0.0] * n
        self.q0 = [0.5] * n
        self.dq0 = [0.0] * n
        self.q, self.dq, self.tau_f = list(self.q0), list(self.dq0), [0.0] * n
        self.eta_v = list(arm.FRICTION["eta_v"])
        self.mu_c = list(arm.FRICTION["mu_c"])
        self.n_substeps = 1
        for name, value in arm.TABLE1.items():
            setattr(self, name, value)

        self.vector("tau", INPUT, "N.m", "applied joint torque")
        outputs = (self.vector("q", OUTPUT, "rad", "joint angle")
                   + self.vector("dq", OUTPUT, "rad/s", "joint angular velocity")
                   + self.vector("tau_f", OUTPUT, "N.m", "friction torque acting on the joint at the end of the "
                                                        "last step (f of eq. 2; -rho of eq. 31)"))
        self.depends(outputs, [])
        for name in arm.TABLE1:
            self.scalar(name, PARAMETER, arm.PARAMETER_UNITS[name], arm.PARAMETER_DESCRIPTIONS[name])
        self.vector("eta_v", PARAMETER, "N.m.s/rad", "viscous friction coefficient (31)")
        self.vector("mu_c", PARAMETER, "N.m", "Coulomb friction torque (31), also the break-away torque")
        self.vector("q0", PARAMETER, "rad", "initial joint angle")
        self.vector("dq0", PARAMETER, "rad/s", "initial joint angular velocity")
        self.scalar("n_substeps", PARAMETER, None, "RK4 sub-steps per communication step", integer=True)

    def _parameters(self):
        return {name: getattr(self, name) for name in arm.TABLE1}

    def inputs_changed(self):
        if not getattr(self, "_running", False):
            self.q, self.dq = list(self.q0), list(self.dq0)
            self.tau_f = arm.sliding_friction(self.dq, [(v > 0) - (v < 0) for v in self.dq], self.eta_v, self.mu_c)

    def exit_initialization_mode(self):
        problems = arm.check_parameters(self._parameters())
        problems += [f"eta_v[{i + 1}] = {v} must be >= 0" for i, v in enumerate(self.eta_v) if not v >= 0.0]
        problems += [f"mu_c[{i + 1}] = {v} must be >= 0" for i, v in enumerate(self.mu_c) if not v >= 0.0]
        problems += [f"{name}[{i + 1}] = {v} must be finite" for name in ("q0", "dq0")
                     for i, v in enumerate(getattr(self, name)) if not math.isfinite(v)]
        if self.n_substeps < 1:
            problems.append(f"n_substeps = {self.n_substeps} must be >= 1")
        self.require(problems)
        self.inputs_changed()
        self._running = True

    def do_step(self, current_time, step_size):
        self.q, self.dq, self.tau_f = plant.step(self.q, self.dq, self.tau, step_size, self.n_substeps,
                                                 self._parameters(), self.eta_v, self.mu_c)
        return True

    def internal_state(self):
        return {"q": list(self.q), "dq": list(self.dq), "tau_f": list(self.tau_f),
                "running": getattr(self, "_running", False)}

    def restore_internal_state(self, state):
        self.q, self.dq, self.tau_f = list(state["q"]), list(state["dq"]), list(state["tau_f"])
        self._running = state["running"]
