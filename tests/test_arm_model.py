"""The 2-DOF arm of Section 5 (fmus/shared/arm.py) and its physics as integrated by plant.step.

Every reference value here is derived in the test, independently of the model code: M(q) from the
Jacobians of the two point masses, the Coriolis vector from the Christoffel symbols of that M,
G(q) as the gradient of the potential energy of the point masses, and closed-form motions of a
single joint under Coulomb friction.
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.shared import arm, plant

P = dict(arm.TABLE1)
ANGLE = st.floats(-2.0 * math.pi, 2.0 * math.pi, allow_nan=False)
SPEED = st.floats(-5.0, 5.0, allow_nan=False)
NO_FRICTION = ([0.0, 0.0], [0.0, 0.0])


# --- independent reference model -------------------------------------------------------------
def tip_positions(q, p=P):
    """Cartesian positions of the point masses m1 (tip of link 1) and m2 (tip of link 2)."""
    x1, y1 = p["l1"] * math.cos(q[0]), p["l1"] * math.sin(q[0])
    return (x1, y1), (x1 + p["l2"] * math.cos(q[0] + q[1]), y1 + p["l2"] * math.sin(q[0] + q[1]))


def inertia_from_jacobians(q, p=P):
    """M = m1 J1^T J1 + m2 J2^T J2 + diag(J1, J2): point masses at the tips plus the printed joint inertias."""
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    jac1 = np.array([[-p["l1"] * s1, 0.0], [p["l1"] * c1, 0.0]])
    jac2 = np.array([[-p["l1"] * s1 - p["l2"] * s12, -p["l2"] * s12], [p["l1"] * c1 + p["l2"] * c12, p["l2"] * c12]])
    return p["m1"] * jac1.T @ jac1 + p["m2"] * jac2.T @ jac2 + np.diag([p["J1"], p["J2"]])


def potential_from_heights(q, p=P):
    (_, y1), (_, y2) = tip_positions(q, p)
    return p["g"] * (p["m1"] * y1 + p["m2"] * y2)


def coriolis_from_christoffel(q, dq, p=P, d=1e-6):
    """C_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) dq_j dq_k, with dM/dq by central differences."""
    dm = []
    for k in range(2):
        qp, qm = list(q), list(q)
        qp[k] += d
        qm[k] -= d
        dm.append((inertia_from_jacobians(qp, p) - inertia_from_jacobians(qm, p)) / (2.0 * d))
    return np.array([sum((dm[k][i, j] - 0.5 * dm[i][j, k]) * dq[j] * dq[k] for j in range(2) for k in range(2))
                     for i in range(2)])


def printed_coriolis(q, dq, p=P):
    """The Coriolis vector exactly as printed in Section 5 (dq1^2 and dq2^2 swapped w.r.t. Lagrange)."""
    h = p["m2"] * p["l1"] * p["l2"] * math.sin(q[1])
    return np.array([-h * dq[0] ** 2 - 2.0 * h * dq[0] * dq[1], h * dq[1] ** 2])


def m_dot(q, dq, p=P):
    """dM/dt = dM/dq2 dq2 (M depends on q2 only)."""
    return -p["m2"] * p["l1"] * p["l2"] * math.sin(q[1]) * dq[1] * np.array([[2.0, 1.0], [1.0, 0.0]])


def total_energy(q, dq, p=P):
    return arm.kinetic_energy(q, dq, p) + arm.potential_energy(q, p)


def simulate(q, dq, tau, h, n_steps, p=P, eta_v=(0.0, 0.0), mu_c=(0.0, 0.0), n_substeps=1):
    """plant.step repeated; returns lists of q, dq, friction after every step (index 0: initial)."""
    qs, dqs, fs = [list(q)], [list(dq)], [None]
    for _ in range(n_steps):
        q, dq, f = plant.step(q, dq, tau, h, n_substeps, p, list(eta_v), list(mu_c))
        qs.append(q)
        dqs.append(dq)
        fs.append(f)
    return qs, dqs, fs


def gravity_from_potential(q, p=P, d=1e-6):
    """G = dV/dq of the point masses, by central differences."""
    return np.array([(potential_from_heights(q + e, p) - potential_from_heights(q - e, p)) / (2.0 * d)
                     for e in (np.array([d, 0.0]), np.array([0.0, d]))])


def rk4_reference(coriolis, q, dq, h, n_steps, p=P, gravity=lambda q, p: np.array(arm.gravity(list(q), p))):
    """Independent fixed-step RK4 of M q'' + coriolis(q, dq) + G(q) = 0 with numpy; returns the states."""
    def f(x):
        qq, v = x[:2], x[2:]
        return np.concatenate([v, np.linalg.solve(inertia_from_jacobians(qq, p), -coriolis(qq, v, p) - gravity(qq, p))])

    x = np.array([*q, *dq], dtype=float)
    states = [x]
    for _ in range(n_steps):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        states.append(x)
    return np.array(states)


# --- M, C, G -----------------------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(q1=ANGLE, q2=ANGLE)
def test_inertia_is_symmetric_positive_definite_and_matches_point_mass_jacobians(q1, q2):
    m = np.array(arm.inertia([q1, q2], P))
    assert m[0, 1] == m[1, 0]
    assert np.all(np.linalg.eigvalsh(m) > 0.0)
    np.testing.assert_allclose(m, inertia_from_jacobians([q1, q2]), rtol=1e-13, atol=1e-13)


def test_inertia_positive_definite_on_a_grid_and_for_other_parameters():
    grid = np.linspace(-math.pi, math.pi, 41)
    for p in (P, dict(P, J1=0.0, J2=0.0), dict(P, m1=0.1, m2=20.0, l1=0.3, l2=2.0, J1=0.0, J2=0.0)):
        for q1 in grid[::10]:
            for q2 in grid:
                m = np.array(arm.inertia([q1, q2], p))
                assert m[0, 1] == m[1, 0]
                assert np.linalg.eigvalsh(m)[0] > 0.0
                assert np.linalg.det(m) > 0.0


@settings(max_examples=200, deadline=None)
@given(q1=ANGLE, q2=ANGLE)
def test_gravity_is_the_gradient_of_the_potential_of_the_point_masses(q1, q2):
    q = [q1, q2]
    assert arm.potential_energy(q, P) == pytest.approx(potential_from_heights(q), rel=1e-12, abs=1e-12)
    d = 1e-6
    grad = [(potential_from_heights([q1 + d, q2]) - potential_from_heights([q1 - d, q2])) / (2 * d),
            (potential_from_heights([q1, q2 + d]) - potential_from_heights([q1, q2 - d])) / (2 * d)]
    np.testing.assert_allclose(arm.gravity(q, P), grad, atol=1e-7)


@settings(max_examples=200, deadline=None)
@given(q1=ANGLE, q2=ANGLE, dq1=SPEED, dq2=SPEED)
def test_coriolis_comes_from_the_christoffel_symbols_of_m(q1, q2, dq1, dq2):
    q, dq = [q1, q2], [dq1, dq2]
    np.testing.assert_allclose(arm.coriolis(q, dq, P), coriolis_from_christoffel(q, dq), atol=1e-7)
    # Property 2 of the paper in the form that matters for energy: dq^T (dM/dt - 2 C) dq = 0.
    v = np.array(dq)
    assert float(v @ np.array(arm.coriolis(q, dq, P))) == pytest.approx(0.5 * v @ m_dot(q, dq) @ v, abs=1e-9)


def test_printed_coriolis_injects_power():
    """With the printed vector dq.C - dq.Mdot.dq/2 = h (dq1 - dq2)(dq1 + dq2)^2, h = m2 l1 l2 sin q2, not 0."""
    q, dq = [0.3, 1.1], [1.5, -0.4]
    h = P["m2"] * P["l1"] * P["l2"] * math.sin(q[1])
    v = np.array(dq)
    residual = 0.5 * v @ m_dot(q, dq) @ v - v @ printed_coriolis(q, dq)
    assert residual == pytest.approx(h * (dq[0] - dq[1]) * (dq[0] + dq[1]) ** 2, rel=1e-12)
    assert abs(residual) > 1.0
    lagrange = 0.5 * v @ m_dot(q, dq) @ v - v @ np.array(arm.coriolis(q, dq, P))
    assert abs(lagrange) < 1e-12


# --- energy ------------------------------------------------------------------------------------
@pytest.mark.parametrize("q0, dq0", [([0.5, 0.5], [0.0, 0.0]), ([-1.0, 2.0], [1.5, -2.0]), ([2.5, -0.3], [-0.5, 3.0])])
def test_free_motion_without_friction_conserves_energy(q0, dq0):
    h, n = 1e-3, 3000
    qs, dqs, fs = simulate(q0, dq0, [0.0, 0.0], h, n)
    e0 = total_energy(q0, dq0)
    scale = abs(e0) + max(arm.kinetic_energy(q, v, P) for q, v in zip(qs, dqs))
    drift = max(abs(total_energy(q, v) - e0) for q, v in zip(qs, dqs))
    assert drift <= 1e-9 * scale
    assert max(abs(v) for dq in dqs for v in dq) > 1.0  # the arm really swings
    assert all(f == [0.0, 0.0] or max(map(abs, f)) < 1e-12 for f in fs[1:])  # no friction acted


def test_plant_step_matches_an_independent_rk4_of_the_lagrangian_model():
    h, n = 1e-3, 2000
    qs, dqs, _ = simulate([0.5, 0.5], [0.0, 1.0], [0.0, 0.0], h, n)
    ref = rk4_reference(coriolis_from_christoffel, [0.5, 0.5], [0.0, 1.0], h, n, gravity=gravity_from_potential)
    np.testing.assert_allclose(np.array(qs[-1] + dqs[-1]), ref[-1], atol=1e-6)


def test_printed_coriolis_does_not_conserve_energy():
    """The same independent RK4 conserves energy with the Lagrangian vector and loses it with the printed one;
    the printed drift does not shrink with the step, so it is the model, not the integrator.  Over 1.5 s: the
    drift of the printed vector is largest at t = 1.284 s, and a run of 3 s finds the same maxima."""
    def drift(coriolis, h):
        x = rk4_reference(coriolis, [0.5, 0.5], [0.0, 0.0], h, round(1.5 / h))
        e = [total_energy(list(s[:2]), list(s[2:])) for s in x]
        return max(abs(ei - e[0]) for ei in e)

    lagrange = drift(lambda q, v, p: np.array(arm.coriolis(list(q), list(v), p)), 1e-3)
    printed_coarse = drift(printed_coriolis, 1e-3)
    printed_fine = drift(printed_coriolis, 5e-4)
    e0 = abs(total_energy([0.5, 0.5], [0.0, 0.0]))
    assert lagrange < 1e-9 * e0
    assert printed_coarse > 0.05 * e0
    assert printed_fine == pytest.approx(printed_coarse, rel=1e-3)


def test_energy_balance_with_viscous_friction_matches_the_friction_power():
    """E(T) - E(0) = integral of tau_f . dq (the friction the plant reports is the friction that acted)."""
    h, n = 1e-3, 2000
    eta = [0.5, 2.0]
    qs, dqs, fs = simulate([0.5, 0.5], [1.0, -2.0], [0.0, 0.0], h, n, eta_v=eta, n_substeps=1)
    power = [-(eta[0] * v[0] ** 2 + eta[1] * v[1] ** 2) for v in dqs]
    for k in range(1, n + 1):  # reported friction is -eta dq at the end of each step
        np.testing.assert_allclose(fs[k], [-eta[0] * dqs[k][0], -eta[1] * dqs[k][1]], rtol=1e-12, atol=1e-12)
    work = h * (sum(power) - 0.5 * (power[0] + power[-1]))  # trapezoid, O(h^2)
    delta = total_energy(qs[-1], dqs[-1]) - total_energy(qs[0], dqs[0])
    assert work < -1.0
    assert delta == pytest.approx(work, rel=1e-5)


# --- friction ----------------------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(dq1=SPEED, dq2=SPEED, eta=st.floats(0.0, 10.0), mu=st.floats(0.0, 50.0))
def test_sliding_friction_is_31_with_the_sign_of_a_force_opposing_motion(dq1, dq2, eta, mu):
    dq = [dq1, dq2]
    sign = [(v > 0) - (v < 0) for v in dq]
    f = arm.sliding_friction(dq, sign, [eta, eta], [mu, mu])
    assert f == [-eta * v - mu * s for v, s in zip(dq, sign)]
    assert all(fi * v <= 0.0 for fi, v in zip(f, dq))


def test_paper_friction_values():
    f = arm.sliding_friction([2.0, -1.0], [1, -1], arm.FRICTION["eta_v"], arm.FRICTION["mu_c"])
    assert f == [-11.0, 10.5]


@pytest.mark.parametrize("mu", [[0.0, 0.0], [10.0, 10.0], [3.0, 0.5]])
def test_only_friction_acting_kinetic_energy_decreases_to_rest(mu):
    """g = 0, tau = 0: friction is the only external force; T decreases every step and never comes back."""
    p = dict(P, g=0.0)
    h, n = 1e-2, 800
    eta = [0.5, 0.5]
    qs, dqs, fs = simulate([0.5, 0.5], [2.0, -1.5], [0.0, 0.0], h, n, p=p, eta_v=eta, mu_c=mu)
    ke = [arm.kinetic_energy(q, v, p) for q, v in zip(qs, dqs)]
    for k in range(1, n + 1):
        assert sum(f * v for f, v in zip(fs[k], dqs[k])) <= 0.0
        if ke[k - 1] > 0.0:
            assert ke[k] < ke[k - 1]
        else:
            assert ke[k] == 0.0
    assert ke[-1] < 0.8 * ke[0]
    if mu[0] > 0.0:  # Coulomb friction brings the arm to a complete stop in finite time
        assert dqs[-1] == [0.0, 0.0]


# --- holding and stick-slip ----------------------------------------------------------------------
@pytest.mark.parametrize("friction", [NO_FRICTION, ([0.5, 0.5], [0.0, 0.0]), (arm.FRICTION["eta_v"], arm.FRICTION["mu_c"])])
@pytest.mark.parametrize("q", [[0.5, 0.5], [-1.2, 2.0], [math.pi / 2, 0.0]])
def test_holding_torque_g_keeps_the_arm_at_rest(q, friction):
    tau = arm.gravity(q, P)
    qs, dqs, fs = simulate(q, [0.0, 0.0], tau, 1e-3, 500, eta_v=friction[0], mu_c=friction[1])
    assert all(qk == q for qk in qs)
    assert all(v == [0.0, 0.0] for v in dqs)
    assert all(max(map(abs, f)) < 1e-12 for f in fs[1:])


def test_without_friction_a_small_torque_imbalance_moves_the_arm():
    q = [0.5, 0.5]
    tau = [g + 0.01 for g in arm.gravity(q, P)]
    qs, dqs, _ = simulate(q, [0.0, 0.0], tau, 1e-3, 100)
    assert qs[-1] != q and dqs[-1] != [0.0, 0.0]


@settings(max_examples=60, deadline=None)
@given(a=st.floats(-0.999, 0.999), b=st.floats(-0.999, 0.999), q1=ANGLE, q2=ANGLE)
def test_below_break_away_the_arm_sticks_exactly(a, b, q1, q2):
    q, mu = [q1, q2], arm.FRICTION["mu_c"]
    d = [a * mu[0], b * mu[1]]
    tau = [g + di for g, di in zip(arm.gravity(q, P), d)]
    qs, dqs, fs = simulate(q, [0.0, 0.0], tau, 1e-3, 50, eta_v=arm.FRICTION["eta_v"], mu_c=mu)
    assert qs[-1] == q and dqs[-1] == [0.0, 0.0]
    np.testing.assert_allclose(fs[-1], [-d[0], -d[1]], atol=1e-12)  # friction supplies the holding torque


@pytest.mark.parametrize("joint, direction", [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)])
def test_above_break_away_the_joint_slides_in_the_direction_of_the_net_torque(joint, direction):
    q, mu = [0.5, 0.5], arm.FRICTION["mu_c"]
    d = [0.0, 0.0]
    d[joint] = direction * 1.02 * mu[joint]
    tau = [g + di for g, di in zip(arm.gravity(q, P), d)]
    qs, dqs, fs = simulate(q, [0.0, 0.0], tau, 1e-3, 20, eta_v=arm.FRICTION["eta_v"], mu_c=mu)
    assert dqs[1][joint] * direction > 0.0  # breaks away in the first step
    assert (qs[-1][joint] - q[joint]) * direction > 0.0
    # the sliding joint feels -eta dq - mu sgn(dq)
    eta = arm.FRICTION["eta_v"][joint]
    assert fs[-1][joint] == pytest.approx(-eta * dqs[-1][joint] - mu[joint] * direction, rel=1e-12)


# --- a joint coasting against Coulomb friction: closed form ----------------------------------------
def coast(v0, d, mu1, h=1e-2, n=400, q=(0.2, 0.7)):
    """Joint 1 coasting from v0 under a constant torque d and Coulomb friction mu1; joint 2 locked by a huge
    break-away torque, g = 0 and no viscous friction: then C1 = 0 (dq2 = 0) and m11 ddq1 = d - mu1 sgn(dq1)."""
    p = dict(P, g=0.0)
    return simulate(list(q), [v0, 0.0], [d, 0.0], h, n, p=p, eta_v=[0.0, 0.0], mu_c=[mu1, 1e6]), p


@pytest.mark.parametrize("d_over_mu", [0.0, 0.4, -0.7])
def test_coasting_joint_stops_at_the_closed_form_time_and_stays_stopped(d_over_mu):
    v0, mu1, h = 2.0, 10.0, 1e-2
    d = d_over_mu * mu1
    (qs, dqs, fs), p = coast(v0, d, mu1, h)
    m11 = arm.inertia([0.2, 0.7], p)[0][0]
    decel = (mu1 - d) / m11
    t_stop = v0 / decel
    q_stop = 0.2 + 0.5 * v0 * v0 / decel
    k_stop = math.ceil(t_stop / h)  # the step in which the velocity reaches zero
    assert 0 < k_stop < len(qs) - 50
    for k in range(k_stop):  # sliding: v(t) = v0 - decel t, q(t) = q0 + v0 t - decel t^2 / 2 (RK4 exact)
        t = k * h
        assert dqs[k][0] == pytest.approx(v0 - decel * t, abs=1e-12)
        assert qs[k][0] == pytest.approx(0.2 + v0 * t - 0.5 * decel * t * t, abs=1e-12)
    for k in range(k_stop, len(qs)):  # stopped exactly, no chatter around zero
        assert dqs[k] == [0.0, 0.0]
        assert qs[k][0] == pytest.approx(q_stop, abs=1e-12)
        assert qs[k] == qs[k_stop]
        assert fs[k][0] == pytest.approx(-d, abs=1e-12)  # static friction balances the torque
    assert all(q[1] == 0.7 and v[1] == 0.0 for q, v in zip(qs, dqs))  # the locked joint never moved


def test_coasting_joint_reverses_when_the_torque_exceeds_break_away():
    """d = -1.5 mu: decelerates at 2.5 mu/m11, stops at t1 = v0 m11/(2.5 mu), then slides back at 0.5 mu/m11."""
    v0, mu1, h, n = 2.0, 10.0, 1e-2, 400
    (qs, dqs, _), p = coast(v0, -1.5 * mu1, mu1, h, n)
    m11 = arm.inertia([0.2, 0.7], p)[0][0]
    t1 = v0 * m11 / (2.5 * mu1)
    q1 = 0.2 + 0.5 * v0 * t1
    t = n * h
    assert t > t1
    a2 = 0.5 * mu1 / m11
    assert dqs[-1][0] == pytest.approx(-a2 * (t - t1), rel=1e-10)
    assert qs[-1][0] == pytest.approx(q1 - 0.5 * a2 * (t - t1) ** 2, rel=1e-10)
    signs = [(v[0] > 0) - (v[0] < 0) for v in dqs]
    changes = sum(1 for a, b in zip(signs, signs[1:]) if a != b)
    assert changes <= 2  # + -> (0 at most once) -> -, no chattering


def test_coasting_with_viscous_and_coulomb_friction_stops_at_the_closed_form_time():
    """m v' = -eta v - mu: v(t) = (v0 + mu/eta) exp(-eta t/m) - mu/eta, stops at t* = (m/eta) ln(1 + eta v0/mu)."""
    v0, mu1, eta1, h = 3.0, 4.0, 2.0, 1e-2
    p = dict(P, g=0.0)
    qs, dqs, _ = simulate([0.2, 0.7], [v0, 0.0], [0.0, 0.0], h, 600, p=p, eta_v=[eta1, 0.0], mu_c=[mu1, 1e6])
    m = arm.inertia([0.2, 0.7], p)[0][0]
    t_stop = m / eta1 * math.log(1.0 + eta1 * v0 / mu1)
    k_stop = math.ceil(t_stop / h)
    assert dqs[k_stop - 1][0] > 0.0 and dqs[k_stop] == [0.0, 0.0] and dqs[-1] == [0.0, 0.0]
    t = (k_stop - 1) * h
    assert dqs[k_stop - 1][0] == pytest.approx((v0 + mu1 / eta1) * math.exp(-eta1 * t / m) - mu1 / eta1, rel=1e-8)
    # position at rest: integral of v(t) up to t*
    q_stop = 0.2 + m / eta1 * (v0 + mu1 / eta1) * (1.0 - math.exp(-eta1 * t_stop / m)) - mu1 / eta1 * t_stop
    assert qs[-1][0] == pytest.approx(q_stop, abs=1e-9)
