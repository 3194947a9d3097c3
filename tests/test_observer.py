"""The nonlinear disturbance observer (fmus/shared/ndo.py), Section 3.1.

With the exact model, p = r dq and L = r M^-1, the observer error zeta = f - f_hat of a constant
disturbance obeys  zeta' = -r M(q)^-1 zeta  (eq. 8 with L of eq. 10).  At rest q is constant, so
zeta(t) = expm(-r M^-1 t) zeta(0) exactly; on a moving arm the Lyapunov function of (14) bounds it.
The references below are computed independently with numpy (eigen-decomposition, RK4).
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.shared import arm, ndo

P = dict(arm.TABLE1)
R = 250.0  # Section 5


def expm_minus_r_minv(q, r, t, p=P):
    """expm(-r M(q)^-1 t) from the eigen-decomposition of the symmetric M = V diag(lam) V^T (M^-1 = V diag(1/lam) V^T)."""
    lam, vec = np.linalg.eigh(np.array(arm.inertia(q, p)))
    return vec @ np.diag(np.exp(-r * t / lam)) @ vec.T


def estimate_error(z, dq, f_true, r):
    return np.array(f_true) - np.array(ndo.estimate(z, dq, r))


def test_expm_reference_is_right():
    """Sanity of the reference itself: d/dt expm(-A t) = -A expm(-A t), expm(0) = I."""
    q, r, t, d = [0.3, -0.7], R, 0.013, 1e-7
    a = r * np.linalg.inv(np.array(arm.inertia(q, P)))
    np.testing.assert_allclose(expm_minus_r_minv(q, r, 0.0), np.eye(2), atol=1e-15)
    deriv = (expm_minus_r_minv(q, r, t + d) - expm_minus_r_minv(q, r, t - d)) / (2 * d)
    np.testing.assert_allclose(deriv, -a @ expm_minus_r_minv(q, r, t), rtol=1e-6, atol=1e-6)


def test_initial_state_gives_the_requested_estimate_and_f_hat_feeds_through_dq():
    dq, f0, r = [0.7, -1.3], [2.0, -5.0], R
    z = ndo.initial_state(dq, f0, r)
    assert ndo.estimate(z, dq, r) == pytest.approx(f0, abs=1e-12)
    # f_hat = z + r dq: a change of dq at fixed z shows up at once, scaled by r
    dq2 = [dq[0] + 0.01, dq[1]]
    assert np.subtract(ndo.estimate(z, dq2, r), ndo.estimate(z, dq, r)) == pytest.approx([r * 0.01, 0.0], rel=1e-9)


@pytest.mark.parametrize("n_substeps, atol", [(1, 1e-6), (4, 1e-9)])
@pytest.mark.parametrize("q", [[0.3, -0.7], [1.2, 2.5], [0.0, 0.0]])
def test_at_rest_the_error_follows_the_matrix_exponential(q, n_substeps, atol):
    """dq = 0, tau = G(q) - f: the arm is held at rest while f acts; zeta(t) = expm(-r M^-1 t) zeta0."""
    f_true, f_hat0, h = np.array([4.0, -3.0]), [0.5, 1.0], 1e-3
    tau = list(np.array(arm.gravity(q, P)) - f_true)
    z = ndo.initial_state([0.0, 0.0], f_hat0, R)
    zeta0 = f_true - np.array(f_hat0)
    for k in range(1, 301):
        z = ndo.step(z, q, [0.0, 0.0], [0.0, 0.0], tau, h, n_substeps, P, R)
        np.testing.assert_allclose(estimate_error(z, [0.0, 0.0], f_true, R),
                                   expm_minus_r_minv(q, R, k * h) @ zeta0, rtol=0, atol=atol)
    assert np.linalg.norm(estimate_error(z, [0.0, 0.0], f_true, R)) < 1e-2 * np.linalg.norm(zeta0)


def test_at_rest_a_step_disturbance_restarts_the_exponential():
    """f jumps from f1 to f2 at t1 (the paper's friction 'step'): zeta(t) = E(t - t1) (zeta(t1) + f2 - f1)."""
    q, h, k1, n = [0.5, 0.5], 1e-3, 120, 400
    f1, f2 = np.array([0.0, 0.0]), np.array([-10.0, 10.0])
    g = np.array(arm.gravity(q, P))
    z = ndo.initial_state([0.0, 0.0], [0.0, 0.0], R)
    zeta_t1 = None
    for k in range(1, n + 1):
        f = f1 if k <= k1 else f2
        z = ndo.step(z, q, [0.0, 0.0], [0.0, 0.0], list(g - f), h, 1, P, R)
        if k == k1:
            zeta_t1 = estimate_error(z, [0.0, 0.0], f1, R)
            np.testing.assert_allclose(zeta_t1, 0.0, atol=1e-15)  # no disturbance yet: nothing to estimate
        if k > k1:
            expected = expm_minus_r_minv(q, R, (k - k1) * h) @ (zeta_t1 + f2 - f1)
            np.testing.assert_allclose(estimate_error(z, [0.0, 0.0], f2, R), expected, atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(q1=st.floats(-3.0, 3.0), q2=st.floats(-3.0, 3.0), r=st.floats(1.0, 500.0))
def test_at_rest_the_decay_rate_of_v_lies_between_twice_the_eigenvalues_of_r_minv(q1, q2, r):
    """V = zeta^T M zeta at rest: dV/dt = -2 r |zeta|^2, so -dlnV/dt lies in [2 min eig(r M^-1), 2 max eig(r M^-1)]."""
    q, f_true = [q1, q2], np.array([3.0, -7.0])
    m = np.array(arm.inertia(q, P))
    eig = np.sort(np.linalg.eigvals(r * np.linalg.inv(m)).real)
    h = 0.05 / eig[-1]  # h lambda_max = 0.05: RK4 error ~1e-8 per step
    tau = list(np.array(arm.gravity(q, P)) - f_true)
    z = ndo.initial_state([0.0, 0.0], [0.0, 0.0], r)
    v_prev = f_true @ m @ f_true
    for _ in range(60):
        z = ndo.step(z, q, [0.0, 0.0], [0.0, 0.0], tau, h, 1, P, r)
        zeta = estimate_error(z, [0.0, 0.0], f_true, r)
        v = zeta @ m @ zeta
        rate = -math.log(v / v_prev) / h
        assert 2 * eig[0] * (1 - 1e-5) <= rate <= 2 * eig[1] * (1 + 1e-5)
        v_prev = v


# --- moving arm ---------------------------------------------------------------------------------
AMPLITUDE, OMEGA, CENTRE = np.array([0.8, 1.2]), np.array([2.0, 2.5]), np.array([0.3, 0.4])
F_MOVING = np.array([10.0, -8.0])


def prescribed(t):
    """q(t) = centre + A sin(w t) and its derivatives."""
    return (CENTRE + AMPLITUDE * np.sin(OMEGA * t), AMPLITUDE * OMEGA * np.cos(OMEGA * t),
            -AMPLITUDE * OMEGA ** 2 * np.sin(OMEGA * t))


def inverse_dynamics_torque(q, dq, ddq, f):
    """The torque that makes the arm follow (q, dq, ddq) while the disturbance f acts: eq. (2) solved for tau."""
    m = np.array(arm.inertia(list(q), P))
    return m @ ddq + np.array(arm.coriolis(list(q), list(dq), P)) + np.array(arm.gravity(list(q), P)) - f


def m_dot_norm(q, dq):
    """||dM/dt||_2 = m2 l1 l2 |sin q2 dq2| ||[[2, 1], [1, 0]]||_2 = m2 l1 l2 |sin q2 dq2| (1 + sqrt 2)."""
    return P["m2"] * P["l1"] * P["l2"] * abs(math.sin(q[1]) * dq[1]) * (1.0 + math.sqrt(2.0))


def mean_torque(t, h):
    """The mean over [t, t + h] of the torque that makes the arm follow the prescribed motion (Simpson's rule)."""
    taus = [inverse_dynamics_torque(*prescribed(t + a * h), F_MOVING) for a in (0.0, 0.5, 1.0)]
    return (taus[0] + 4.0 * taus[1] + taus[2]) / 6.0


def observe_moving_arm(r, h, horizon):
    """Observer fed by the sampled prescribed motion as the co-simulation feeds it (Gauss-Seidel): each step gets
    the state at its end, the velocity at its start, and the (mean) torque applied during it."""
    n = round(horizon / h)
    z = ndo.initial_state(list(prescribed(0.0)[1]), [0.0, 0.0], r)
    ts, zetas, ms, mdots = [], [], [], []
    for k in range(n + 1):
        t = k * h
        q, dq, ddq = prescribed(t)
        ts.append(t)
        zetas.append(estimate_error(z, list(dq), F_MOVING, r))
        ms.append(np.array(arm.inertia(list(q), P)))
        mdots.append(m_dot_norm(q, dq))
        q1, dq1, _ = prescribed(t + h)
        z = ndo.step(z, list(q1), list(dq1), list(dq), list(mean_torque(t, h)), h, 1, P, r)
    return np.array(ts), np.array(zetas), ms, np.array(mdots)


def test_moving_arm_lyapunov_bound_19():
    """V = zeta^T M zeta, zeta' = -r M^-1 zeta (constant f):

        dV/dt = 2 zeta^T M zeta' + zeta^T Mdot zeta = -2 r |zeta|^2 + zeta^T Mdot zeta.

    With |zeta^T Mdot zeta| <= ||Mdot||_2 |zeta|^2 and lambda_min(M) |zeta|^2 <= V <= lambda_max(M) |zeta|^2:

        -(2r + max||Mdot||)/min lambda_min(M) V  <=  dV/dt  <=  -(2r - max||Mdot||)/max lambda_max(M) V,

    so V(0) exp(-k_hi t) <= V(t) <= V(0) exp(-k_lo t), k_lo = (2r - max||Mdot||)/max lambda_max: this is (19) with
    k1 = 2r - max||Mdot|| (the smallest eigenvalue of r gamma^T + r gamma - Mdot for gamma = I) and k2 = lambda_max.
    In terms of the eigenvalues of r M^-1 (r/lambda_i(M)): the rate of V lies between 2 min eig(r M^-1) and
    2 max eig(r M^-1), widened by ||Mdot||/lambda_max and ||Mdot||/lambda_min.  r = 10 makes Mdot matter.
    """
    r, h = 10.0, 1e-3
    ts, zetas, ms, mdots = observe_moving_arm(r, h, 2.0)
    v = np.array([zt @ m @ zt for zt, m in zip(zetas, ms)])
    lam = np.array([np.linalg.eigvalsh(m) for m in ms])
    mdot_max, lam_max, lam_min = mdots.max(), lam[:, 1].max(), lam[:, 0].min()
    assert 2 * r > mdot_max > 0.2 * 2 * r  # the motion is fast enough for dM/dt to count
    k_lo, k_hi = (2 * r - mdot_max) / lam_max, (2 * r + mdot_max) / lam_min
    margin = 1e-9  # the sampled (zero-order hold) inputs perturb V by O(h); see the convergence test below
    assert np.all(v <= v[0] * np.exp(-k_lo * ts) * (1 + margin))
    assert np.all(v >= v[0] * np.exp(-k_hi * ts) * (1 - margin))
    rate = -math.log(v[-1] / v[0]) / ts[-1]
    eig_r_minv = r / lam  # eigenvalues of r M^-1 along the motion
    assert 2 * eig_r_minv.min() - mdot_max / lam_max < rate < 2 * eig_r_minv.max() + mdot_max / lam_min
    # pointwise: the local decay rate lies within the local bounds at every instant
    local = -np.diff(np.log(v)) / h
    mid_lo = (2 * r - np.maximum(mdots[:-1], mdots[1:])) / np.maximum(lam[:-1, 1], lam[1:, 1])
    mid_hi = (2 * r + np.maximum(mdots[:-1], mdots[1:])) / np.minimum(lam[:-1, 0], lam[1:, 0])
    assert np.all(local >= mid_lo * 0.98) and np.all(local <= mid_hi * 1.02)


def test_moving_arm_error_converges_to_the_continuous_error_dynamics():
    """The sampled observer tracks zeta' = -r M(q(t))^-1 zeta (integrated here independently) with a first-order
    (zero-order-hold) error: halving h halves the deviation."""
    r = 10.0

    def deviation(h):
        ts, zetas, _, _ = observe_moving_arm(r, h, 1.0)
        zeta = F_MOVING.copy()  # f_hat0 = 0
        worst = 0.0
        for k in range(1, len(ts)):
            t = ts[k - 1]

            def rhs(tt, x):
                return -r * np.linalg.solve(np.array(arm.inertia(list(prescribed(tt)[0]), P)), x)

            k1 = rhs(t, zeta)
            k2 = rhs(t + h / 2, zeta + h / 2 * k1)
            k3 = rhs(t + h / 2, zeta + h / 2 * k2)
            k4 = rhs(t + h, zeta + h * k3)
            zeta = zeta + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            worst = max(worst, np.abs(zetas[k] - zeta).max())
        return worst

    coarse, fine = deviation(2e-3), deviation(1e-3)
    assert fine < 5e-3 * np.linalg.norm(F_MOVING)
    assert 1.8 < coarse / fine < 2.2


def frozen_end_of_step(z, q, dq, dq_start, tau, h, n_substeps, p, r):
    """The integration the observer used before: z' = L (C + G - tau - r dq - z) with every input frozen at the end
    of the step, integrated exactly.  It applies the decay over the step to the momentum change r (dq - dq_start),
    which leaves a bias of about -(h/2) r ddq in the estimate (docs/equations.md §3)."""
    m = np.array(arm.inertia(q, p))
    lam, vec = np.linalg.eigh(m)
    decay = vec @ np.diag(np.exp(-r * h / lam)) @ vec.T
    b = np.array(arm.coriolis(q, dq, p)) + np.array(arm.gravity(q, p)) - np.array(tau) - r * np.array(dq)
    return list(b + decay @ (np.array(z) - b))


def test_an_accelerating_arm_leaves_no_bias_of_order_r_h_ddq(monkeypatch):
    """Constant f on the moving arm at the paper's r = 250: the continuous observer converges to f exactly, so what
    is left after the transient is integration error.  The old frozen-input step leaves about (h/2) r |ddq|; the
    observer that runs leaves less than a tenth of that (the first-order rest is C, G and M taken at the step's end)."""
    r, h = 250.0, 1e-3
    ts, zetas, _, _ = observe_moving_arm(r, h, 1.5)
    scale = h / 2 * r * np.abs([prescribed(t)[2] for t in ts]).max()
    settled = ts > 0.5
    assert np.abs(zetas[settled]).max() < 0.1 * scale
    monkeypatch.setattr(ndo, "step", frozen_end_of_step)
    _, old, _, _ = observe_moving_arm(r, h, 1.5)
    assert np.abs(old[settled]).max() > 0.5 * scale
