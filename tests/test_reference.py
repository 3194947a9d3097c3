"""The co-simulation of paper.json against an independent in-process reference of the same loop.

studies/reference.py shares no code with the FMUs: numpy model with Christoffel-derived Coriolis
terms, exact matrix-exponential observer, event-driven DOP853 plant.  Where the control law is
Lipschitz the two must agree to the plant's RK4/event-location accuracy; the printed NTSMC
switching law amplifies round-off (|du2/dx| ~ Gamma/|w_hat|^2), so there only the first
milliseconds are compared tightly.
"""
from pathlib import Path

import numpy as np
import pytest

from cosim.description import config
from cosim.results.recorder import MemoryRecorder
from cosim.run import execution
from studies import reference

ROOT = Path(__file__).resolve().parent.parent


def cosim(variant, stop, controller=None):
    system = config.load(ROOT / "paper.json").system(variant, {"stop": stop})
    system.components["controller"].parameters.update(controller or {})
    rec = MemoryRecorder()
    result = execution.Run(system).execute([rec])
    assert result.status == "ok", result.error and result.error.report()
    return rec.frame()


def max_difference(frame, ref):
    q = frame[["plant.q[1]", "plant.q[2]"]].to_numpy()
    return np.max(np.abs(q - ref["q"]))


@pytest.mark.parametrize("variant, controller, stop, bound", [
    ("NDO-PD", {}, 1.0, 1e-8),
    ("NTSMC", {"u2_phi": 0.05, "u2_eps": 0.1}, 1.0, 1e-6),
    ("NTSMC", {"u2_phi": 0.5, "u2_eps": 0.1}, 1.0, 1e-6),             # paper_boundary_layer.json
    ("NDO-NTSMC", {"u2_phi": 0.5, "u2_eps": 0.1}, 1.0, 1e-6),
    ("NTSMC", {"u2_phi": 0.05, "u2_eps": 0.1, "u2_norm": 1}, 1.0, 1e-6),
    ("NDO-NTSMC", {}, 0.01, 1e-11),
])
def test_cosimulation_matches_independent_reference(variant, controller, stop, bound):
    ref = reference.simulate(variant, stop=stop, controller=controller)
    frame = cosim(variant, stop, controller)
    assert np.array_equal(frame["time"].to_numpy(), ref["time"])
    assert max_difference(frame, ref) < bound
    tau = frame[["controller.tau[1]", "controller.tau[2]"]].to_numpy()
    assert np.max(np.abs(tau - ref["tau"])) < 1e3 * bound * (1 + np.max(np.abs(ref["tau"])))


def test_reference_detects_a_real_difference():
    """The comparison can fail: a 1 % heavier link 2 in the reference is far outside the bound."""
    ref = reference.simulate("NDO-PD", stop=0.5, plant={"m2": 1.515})
    assert max_difference(cosim("NDO-PD", 0.5), ref) > 1e-5
