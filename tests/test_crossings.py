"""The n-joint plant's crossing search (fmus/shared/plant.py, docs/equations.md section 2) for n = 3 and 6.

The n-joint path finds a velocity reversal on the RK4 step's continuous extension and reaches it by one
RK4 step and a Taylor step; the closed form's regula falsi (``dense_crossings = False``) solves the RK4
map to 1e-13 with about four RK4 trials.  Checked: a coasting Coulomb stop against its closed form
(constant deceleration, and with viscous friction the exponential), fourth order through stick events
against a converged reference (many sub-steps), and on a chattering load (reversals in most steps) the
same step as the regula falsi to round-off, far below either's distance from the converged step; where
several joints reverse within 1e-7 s, the dense search takes them in their order and the regula falsi does not.
"""
import copy
import math
from pathlib import Path

import pytest

from fmus import arms
from fmus.shared import chain, plant

ARMS = Path(__file__).resolve().parent.parent / "examples" / "arms"
LOCKED = 1e6   # a Coulomb level no torque here reaches: the joint stays stuck


def model(name, dense=True, gravity=True):
    normalized = arms.load(ARMS / f"{name}.json")
    if not gravity:
        normalized = dict(copy.deepcopy(normalized), gravity=[0.0, 0.0, 0.0])
    m = chain.Chain(normalized)
    m.dense_crossings = dense
    return m


def run(m, q, dq, tau, h, n_steps, n_substeps, eta, mu):
    out = []
    for _ in range(n_steps):
        q, dq, f = plant.step(q, dq, tau, h, n_substeps, m, eta, mu)
        out.append((q, dq, f))
    return out


@pytest.mark.parametrize("dense", [True, False], ids=["dense", "regula-falsi"])
@pytest.mark.parametrize("viscous", [False, True], ids=["coulomb", "coulomb+viscous"])
@pytest.mark.parametrize("outcome", ["stick", "reverse"])
@pytest.mark.parametrize("name, joint", [("planar3", 1), ("puma560", 3), ("puma560", 5)])
def test_a_coasting_coulomb_stop_matches_its_closed_form(name, joint, outcome, viscous, dense):
    """One joint slides against its friction, every other is locked, no gravity: M_ii ddq = d - mu sgn(dq) - eta dq
    with M_ii constant (it does not depend on q_i) and no velocity product on joint i.  The joint stops at a
    known time inside the step, then sticks (|d| < mu) or slides back (d < -mu)."""
    m = model(name, dense, gravity=False)
    n, h, i = m.n, 1e-3, joint
    q0 = [0.3 - 0.2 * k for k in range(n)]
    mii = m.inertia(q0)[i][i]
    mu, eta = m.coulomb[i], (m.viscous[i] if viscous else 0.0)
    d = 0.4 * mu if outcome == "stick" else -2.0 * mu
    c = mu - d                                          # the net decelerating torque while sliding forward
    t1 = 0.37 * h                                       # the stop time this v0 gives
    v0 = c / eta * math.expm1(eta * t1 / mii) if eta else c * t1 / mii
    dq0, tau = [0.0] * n, [0.0] * n
    dq0[i], tau[i] = v0, d
    etas, mus = [0.0] * n, [LOCKED] * n
    etas[i], mus[i] = eta, mu

    def slide(v, s, t, torque):
        """(position change, velocity) after t of sliding in direction s from v: M v' = torque - mu s - eta v."""
        if not eta:
            a = (torque - mu * s) / mii
            return v * t + 0.5 * a * t * t, v + a * t
        v_inf = (torque - mu * s) / eta
        decay = math.exp(-eta * t / mii)
        return v_inf * t + (v - v_inf) * mii / eta * (1.0 - decay), v_inf + (v - v_inf) * decay

    dx1, v1 = slide(v0, 1, t1, d)
    assert abs(v1) < 1e-15
    dx2, v2 = (0.0, 0.0) if outcome == "stick" else slide(0.0, -1, h - t1, d)
    q, dq, f = plant.step(q0, dq0, tau, h, 1, m, etas, mus)
    assert q[i] - q0[i] == pytest.approx(dx1 + dx2, rel=1e-12)
    assert dq[i] == pytest.approx(v2, rel=1e-12, abs=1e-300)
    assert [q[k] for k in range(n) if k != i] == [q0[k] for k in range(n) if k != i]
    assert [dq[k] for k in range(n) if k != i] == [0.0] * (n - 1)
    if outcome == "stick":
        assert dq[i] == 0.0 and f[i] == pytest.approx(-d, rel=1e-12)   # holding exactly what the motor pushes
    else:
        assert dq[i] < 0.0 and f[i] == pytest.approx(mu - eta * dq[i], rel=1e-12)


def max_error(a, b):
    return max(abs(x - y) for x, y in zip(a[0] + a[1], b[0] + b[1]))


@pytest.mark.parametrize("dense", [True, False], ids=["dense", "regula-falsi"])
@pytest.mark.parametrize("name", ["planar3", "puma560"])
def test_fourth_order_through_stick_events(name, dense):
    """No gravity, no torque: every joint coasts to a stop against its friction, at its own time inside some
    sub-step, and stays stuck.  Halving the sub-step cuts the error against 64 sub-steps about 16x."""
    m = model(name, dense, gravity=False)
    n, h, n_steps = m.n, 2e-2, 15
    q0, dq0 = [0.3 - 0.2 * k for k in range(n)], [0.3, -0.6, 0.7, -0.5, 0.9, -0.7][:n]
    zero = [0.0] * n
    ref = run(m, q0, dq0, zero, h, n_steps, 64, m.viscous, m.coulomb)
    stops = []
    for k in range(n):
        stuck = [s for s, (_, dq, _) in enumerate(ref) if dq[k] == 0.0]
        assert stuck and 1 <= stuck[0] and stuck == list(range(stuck[0], n_steps)), (k, stuck)   # one stop, inside
        stops.append(stuck[0])
    assert len(set(stops)) >= n - 1                                                           # at different times
    errors = [max(max_error(a, b) for a, b in zip(run(m, q0, dq0, zero, h, n_steps, s, m.viscous, m.coulomb), ref))
              for s in (1, 2, 4)]
    assert errors[0] > 1e-10
    for k in range(2):
        assert 13.0 < errors[k] / errors[k + 1] < 19.0, errors


def chattering(name, spread, steps=40):
    """Worst differences of one step from each state of a run under a bang-bang torque G(q) +- (3 + spread j) mu_j,
    its sign flipped every step (as the sampled switching law of (26) does), so that joints reverse inside most
    steps: (dense - regula falsi, dense - converged, regula falsi - converged, reversals); converged: 32 sub-steps."""
    dense, bracketed = model(name), model(name, dense=False)
    n, h = dense.n, 1e-3
    q, dq = [0.3 - 0.2 * k for k in range(n)], [0.0] * n
    eta, mu = dense.viscous, dense.coulomb
    worst, reversals = [0.0, 0.0, 0.0], 0
    for k in range(steps):
        tau = [g + (-1) ** k * (3.0 + spread * j) * c for j, (g, c) in enumerate(zip(dense.gravity(q), mu))]
        new, old = plant.step(q, dq, tau, h, 1, dense, eta, mu), plant.step(q, dq, tau, h, 1, bracketed, eta, mu)
        fine = plant.step(q, dq, tau, h, 32, bracketed, eta, mu)
        worst = [max(w, max_error(a, b)) for w, (a, b) in zip(worst, ((new, old), (new, fine), (old, fine)))]
        reversals += sum(1 for a, b in zip(dq, old[1]) if a * b < 0.0)
        q, dq = old[0], old[1]
    return worst + [reversals]


@pytest.mark.parametrize("name", ["planar3", "puma560"])
def test_on_a_chattering_load_the_dense_search_gives_the_regula_falsis_step(name):
    """Joints reversing at separate times inside a step: the dense search's step is the regula falsi's to
    round-off, which is far below their distance from the converged step (a break-away is decided at sub-step
    boundaries, which the 32 sub-steps place more finely)."""
    new_old, new_fine, old_fine, reversals = chattering(name, spread=0.7)
    assert reversals >= 40
    assert new_old <= 1e-14 and new_old <= 1e-3 * max(old_fine, 1e-10), (new_old, old_fine)
    assert new_fine == pytest.approx(old_fine, rel=1e-6, abs=1e-15)


def test_crossings_close_together_are_taken_in_their_order():
    """The PUMA's six joints reversing within 1e-7 s of each other in each step: the dense search orders them by
    the continuous extension and stays at the converged step; the regula falsi's linear estimate takes a later
    joint first, so that the earlier ones are stepped over (their friction switches late)."""
    new_old, new_fine, old_fine, reversals = chattering("puma560", spread=0.0)
    assert reversals >= 5 * 40
    assert new_fine <= 1e-12 and old_fine > 1e-7, (new_fine, old_fine)


def test_without_the_taylor_shortcut_newton_steps_reach_the_regula_falsis_root(monkeypatch):
    """TAYLOR_RESIDUAL = 0: each crossing is refined by Newton steps on the RK4 map until the step is negligible;
    the steps then equal the regula falsi's, which solves the same equation."""
    monkeypatch.setattr(plant, "TAYLOR_RESIDUAL", 0.0)
    new_old, _, _, reversals = chattering("puma560", spread=0.7, steps=10)
    assert reversals >= 10 and new_old <= 1e-14, new_old
