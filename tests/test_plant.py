"""The plant integrator (fmus/shared/plant.py): RK4 order, sub-stepping, friction modes, events."""
import math

import numpy as np
import pytest

from fmus.shared import arm, plant

P = dict(arm.TABLE1)
ETA, MU = arm.FRICTION["eta_v"], arm.FRICTION["mu_c"]


def max_error(a, b):
    return max(abs(x - y) for x, y in zip(a[0] + a[1], b[0] + b[1]))


def run(q, dq, tau, h, n_steps, n_substeps, eta_v, mu_c, p=P):
    out = []
    for _ in range(n_steps):
        q, dq, f = plant.step(q, dq, tau, h, n_substeps, p, eta_v, mu_c)
        out.append((q, dq, f))
    return out


def test_rk4_is_fourth_order_on_a_smooth_case():
    """No Coulomb friction and no velocity reversal: halving the sub-step cuts the error ~16x."""
    q0, dq0, tau, eta, mu, horizon = [0.5, 0.5], [1.0, 2.0], [40.0, 10.0], [0.5, 0.5], [0.0, 0.0], 0.8
    fine = run(q0, dq0, tau, horizon / 1000, 1000, 1, eta, mu)
    assert all(v > 0.0 for _, dq, _ in fine for v in dq)  # smooth: sgn(dq) never changes
    ref = plant.step(q0, dq0, tau, horizon, 4096, P, eta, mu)
    errors = [max_error(plant.step(q0, dq0, tau, horizon, n, P, eta, mu), ref) for n in (20, 40, 80)]
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    assert errors[0] > 1e-8  # far above round-off, so the ratios measure truncation error
    for ratio in ratios:
        assert 13.0 < ratio < 19.0, (errors, ratios)


def test_rk4_stays_fourth_order_through_a_stick_event():
    """With Coulomb friction a joint stops inside a step; the stop is located by regula falsi, so the
    sub-steps either side remain smooth and the order stays ~4 (a naive sgn(dq) scheme is first order)."""
    q0, dq0 = [0.5, 0.5], [1.0, -1.0]
    g = arm.gravity(q0, P)
    tau = [g[0] + 15.0, g[1] + 5.0]  # joint 2 decelerates, stops near t = 0.4 s and sticks
    h, n_steps = 2e-2, 50
    ref = run(q0, dq0, tau, h, n_steps, 256, ETA, MU)
    stuck = [k for k, (_, dq, _) in enumerate(ref) if dq[1] == 0.0]
    assert stuck and stuck[0] > 5 and stuck == list(range(stuck[0], n_steps))
    errors = [max(max_error(a, b) for a, b in zip(run(q0, dq0, tau, h, n_steps, n, ETA, MU), ref)) for n in (1, 2, 4)]
    assert errors[0] > 1e-10
    for i in range(2):
        assert 12.0 < errors[i] / errors[i + 1] < 20.0, errors


@pytest.mark.parametrize("friction", [([0.0, 0.0], [0.0, 0.0]), (ETA, MU)])
def test_sub_steps_equal_repeated_steps_bit_for_bit(friction):
    q0, dq0, tau = [0.5, 0.5], [0.0, 0.0], [35.0, -2.0]
    h, n = 1e-2, 5
    q, dq = q0, dq0
    for _ in range(20):
        big = plant.step(q, dq, tau, h, n, P, *friction)
        small_q, small_dq = q, dq
        for _ in range(n):
            small_q, small_dq, small_f = plant.step(small_q, small_dq, tau, h / n, 1, P, *friction)
        assert (big[0], big[1], big[2]) == (small_q, small_dq, small_f)
        q, dq = big[0], big[1]
    assert dq != [0.0, 0.0]  # the case moved


def test_accelerations_solve_eq_2_for_sliding_joints():
    """Both joints sliding: ddq = M^-1 (tau + f - C - G) with f = -eta dq - mu sgn(dq)."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        q, dq, tau = (rng.uniform(-3, 3, 2).tolist() for _ in range(3))
        tau = [30 * t for t in tau]
        mode = [(v > 0) - (v < 0) for v in dq]
        ddq, f = plant.accelerations(q, dq, mode, tau, P, ETA, MU)
        f_ref = np.array([-e * v - m * s for v, s, e, m in zip(dq, mode, ETA, MU)])
        m = np.array(arm.inertia(q, P))
        rhs = np.array(tau) + f_ref - np.array(arm.coriolis(q, dq, P)) - np.array(arm.gravity(q, P))
        np.testing.assert_allclose(ddq, np.linalg.solve(m, rhs), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f, f_ref, rtol=1e-15)


@pytest.mark.parametrize("stuck", [0, 1])
def test_a_stuck_joint_has_zero_acceleration_and_friction_closing_eq_2(stuck):
    """Stuck joint: ddq = 0; the friction reported is what satisfies its row of eq. (2)."""
    q, dq, tau = [0.4, -0.9], [0.0, 0.0], [12.0, -7.0]
    other = 1 - stuck
    dq[other] = 0.8
    mode = [0, 0]
    mode[other] = 1
    ddq, f = plant.accelerations(q, dq, mode, tau, P, ETA, MU)
    assert ddq[stuck] == 0.0
    m = np.array(arm.inertia(q, P))
    lhs = m @ np.array(ddq) + np.array(arm.coriolis(q, dq, P)) + np.array(arm.gravity(q, P))
    np.testing.assert_allclose(lhs, np.array(tau) + np.array(f), rtol=1e-12, atol=1e-12)
    assert f[other] == -ETA[other] * dq[other] - MU[other]


def test_settle_modes_break_away_only_above_mu():
    q = [0.5, 0.5]
    g = arm.gravity(q, P)
    assert plant.settle_modes(q, [0.0, 0.0], [g[0] + 9.9, g[1] - 9.9], P, ETA, MU) == [0, 0]
    assert plant.settle_modes(q, [0.0, 0.0], [g[0] + 10.5, g[1]], P, ETA, MU) == [1, 0]
    assert plant.settle_modes(q, [0.0, 0.0], [g[0], g[1] - 10.5], P, ETA, MU) == [0, -1]
    assert plant.settle_modes(q, [0.3, -0.2], g, P, ETA, MU) == [1, -1]  # moving joints keep their direction


def test_velocity_reversal_is_located_and_not_stepped_over():
    """A joint driven against its motion harder than mu stops and reverses within one step: the stop is an
    event, so the velocity never jumps from + to - without the friction switching at the zero crossing.
    Joint 2 is locked (huge mu) and g = 0, so joint 1 obeys m11 ddq1 = d - mu sgn(dq1) exactly."""
    p = dict(P, g=0.0)
    v0, d, mu = 0.05, -30.0, 10.0
    q, dq, f = plant.step([0.0, 0.3], [v0, 0.0], [d, 0.0], 0.1, 1, p, [0.0, 0.0], [mu, 1e6])
    m11 = arm.inertia([0.0, 0.3], p)[0][0]
    t1 = v0 * m11 / (mu - d)  # stop time, well inside the step
    assert 0.0 < t1 < 0.1
    a2 = (d + mu) / m11
    assert dq[0] == pytest.approx(a2 * (0.1 - t1), rel=1e-12)
    assert q[0] == pytest.approx(0.5 * v0 * t1 + 0.5 * a2 * (0.1 - t1) ** 2, rel=1e-10)
    assert f[0] == mu  # sliding backwards: friction now pushes forwards
    # without the event the Coulomb term would have kept decelerating at (mu - d)/m11 over the whole step
    assert dq[0] != pytest.approx(v0 - (mu - d) / m11 * 0.1, rel=1e-3)


def test_friction_never_exceeds_its_bounds_under_an_oscillating_load():
    """Paper friction, torque G + 15 sin(7t): |tau_f| never exceeds eta |dq| + mu on a sliding joint,
    nor mu on a stuck one."""
    q, dq = [0.5, 0.5], [0.0, 0.0]
    for k in range(300):
        t = k * 1e-3
        tau = [g + 15.0 * math.sin(7.0 * t) for g in arm.gravity(q, P)]
        q, dq, f = plant.step(q, dq, tau, 1e-3, 1, P, ETA, MU)
        for i in range(2):
            bound = ETA[i] * abs(dq[i]) + MU[i]
            assert abs(f[i]) <= bound * (1 + 1e-12)
            if dq[i] == 0.0:
                assert abs(f[i]) <= MU[i] * (1 + 1e-12)
