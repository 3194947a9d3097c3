"""Plant FMU: the 2-DOF arm of Section 5 with joint friction (31), or any serial revolute arm.

Inputs: the applied joint torques.  Outputs: joint angles, velocities and the friction torque
acting (the truth the observer estimates).  Outputs depend on the state only, never directly on
an input.  The variables, their defaults and the parameter checks are the table of
plant_interface, which the native plant is generated from too.  Built for an arm description
(fmus/arm_build.py), the FMU bundles the arm and runs chain.Chain with n joints and no Table 1
parameters.  ``<module>_lib`` is fmus/shared, bundled under a name unique to this FMU.
"""
from importlib import import_module

arm, chain, plant, plant_interface, fmi_support = (import_module(f"{__name__}_lib.{m}") for m in
                                                   ("arm", "chain", "plant", "plant_interface", "fmi_support"))


class ManipulatorPlant(fmi_support.ArmSlave):
    description = "2-DOF manipulator with viscous and stick-slip Coulomb joint friction (Guo et al., Section 5)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._chain = chain.bundled(self.resources)
        self._table = plant_interface.VARIABLES if self._chain is None else plant_interface.CHAIN_VARIABLES
        n = arm.N_JOINTS if self._chain is None else self._chain.n
        for v in self._table:   # its order is the value-reference order
            if v.start is not None:
                setattr(self, v.name, list(v.start) if v.joints else v.start)
        if self._chain is not None:
            self.description = f"{self._chain.name}: {n}-joint serial arm with viscous and stick-slip Coulomb friction"
            self.tau, self.q0, self.dq0 = [0.0] * n, [0.0] * n, [0.0] * n
            self.eta_v, self.mu_c = list(self._chain.viscous), list(self._chain.coulomb)
        self.q, self.dq, self.tau_f = list(self.q0), list(self.dq0), [0.0] * n
        for v in self._table:
            causality = fmi_support.CAUSALITY[v.causality]
            if not v.joints:
                self.scalar(v.name, causality, v.unit, v.description, integer=v.type == "Integer")
            elif v.causality == "output":
                self.depends(self.vector(v.name, causality, v.unit, v.description), [])
            else:
                self.vector(v.name, causality, v.unit, v.description)

    def build_model(self):
        return arm.bind(self._chain, self)

    def inputs_changed(self):
        if not getattr(self, "_running", False):
            self.q, self.dq = list(self.q0), list(self.dq0)
            self.tau_f = arm.sliding_friction(self.dq, [(v > 0) - (v < 0) for v in self.dq], self.eta_v, self.mu_c)

    def exit_initialization_mode(self):
        parameters = [v for v in self._table if v.causality == "parameter"]
        self.require(plant_interface.problems({v.name: getattr(self, v.name) for v in parameters}, parameters,
                                              len(self.q)))
        self.inputs_changed()
        self._running = True

    def do_step(self, current_time, step_size):
        self.q, self.dq, self.tau_f = plant.step(self.q, self.dq, self.tau, step_size, self.n_substeps,
                                                 self.model(), self.eta_v, self.mu_c)
        return True

    def internal_state(self):
        return {"q": list(self.q), "dq": list(self.dq), "tau_f": list(self.tau_f),
                "running": getattr(self, "_running", False)}

    def restore_internal_state(self, state):
        self.q, self.dq, self.tau_f = list(state["q"]), list(state["dq"]), list(state["tau_f"])
        self._running = state["running"]
