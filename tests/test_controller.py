"""Control laws (fmus/shared/control.py): NTSMC (22)-(26) with the resolutions R1, R2, R4, PD (33), feed-forward.

The references are written out here with numpy from the formulas (not by calling the model code):

    e = q - qd, de = dq - dqd, sig(x)^a = sign(x)|x|^a, ratio = beta/alpha
    s = e + C1 sig(de)^ratio                                        (22, R1)
    tau0 = C + G + M ddqd                                           (24)
    u1 = -(alpha/beta) M C1^-1 sig(de)^(2 - ratio)                  (25)
    A = C1 diag(|de|^(ratio-1)) M^-1,  w = A^T s                    (26)
    Gamma = chi0 + chi1 |q| + chi2 |dq|^2
    u2 = 0 if |A| |s| = 0, else with w_hat = w/(|A| |s|), layer = min(1, |s|/phi) (1 if phi = 0):
    u2 = -Gamma layer w_hat/(|w_hat|^2 + eps^2)                     (R4; eps = phi = 0 gives (26) as printed)
    |A| is the Frobenius norm (u2_norm = 0) or the spectral norm (u2_norm = 1, numpy's 2-norm of a matrix).
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.shared import arm, control, linalg

P = dict(arm.TABLE1)
C1 = [0.9, 0.9]
BETA, ALPHA = 5, 3
CHI = (10.0, 20.0, 30.0)


# --- reference model, written out independently ------------------------------------------------------
def model(q, dq, p=P):
    m2, l1, l2 = p["m2"], p["l1"], p["l2"]
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    m = np.array([[(p["m1"] + m2) * l1 ** 2 + m2 * l2 ** 2 + 2 * m2 * l1 * l2 * c2 + p["J1"], m2 * l2 ** 2 + m2 * l1 * l2 * c2],
                  [m2 * l2 ** 2 + m2 * l1 * l2 * c2, m2 * l2 ** 2 + p["J2"]]])
    h = m2 * l1 * l2 * s2
    c = np.array([-2 * h * dq[0] * dq[1] - h * dq[1] ** 2, h * dq[0] ** 2])
    g = np.array([(p["m1"] + m2) * p["g"] * l1 * math.cos(q[0]) + m2 * p["g"] * l2 * math.cos(q[0] + q[1]),
                  m2 * p["g"] * l2 * math.cos(q[0] + q[1])])
    return m, c, g


def sig(x, a):
    return np.sign(x) * np.abs(x) ** a


NORMS = {0: "fro", 1: 2}


def reference_parts(q, dq, qd, dqd, ddqd, c1=C1, beta=BETA, alpha=ALPHA, chi=CHI, eps=1e-3, phi=0.0, norm=0):
    q, dq, qd, dqd, ddqd, c1 = map(np.asarray, (q, dq, qd, dqd, ddqd, c1))
    ratio = beta / alpha
    e, de = q - qd, dq - dqd
    s = e + c1 * sig(de, ratio)
    m, c, g = model(q, dq)
    tau0 = c + g + m @ ddqd
    u1 = -(alpha / beta) * m @ (sig(de, 2 - ratio) / c1)
    a = np.diag(c1 * np.abs(de) ** (ratio - 1)) @ np.linalg.inv(m)
    w = a.T @ s
    gamma = chi[0] + chi[1] * np.linalg.norm(q) + chi[2] * dq @ dq
    scale = np.linalg.norm(a, NORMS[norm]) * np.linalg.norm(s)
    if scale == 0.0:
        u2 = np.zeros(2)
    else:
        w_hat = w / scale
        layer = min(1.0, np.linalg.norm(s) / phi) if phi > 0 else 1.0
        den = w_hat @ w_hat + eps ** 2
        u2 = -gamma * layer * w_hat / den if den > 0 else np.zeros(2)  # w = 0, eps = 0: no direction, no u2
    return dict(e=e, de=de, s=s, m=m, tau0=tau0, u1=u1, a=a, w=w, gamma=gamma, u2=u2)


def reference_ntsmc(*args, **kwargs):
    parts = reference_parts(*args, **kwargs)
    return parts["tau0"] + parts["u1"] + parts["u2"]


def printed_u2(q, dq, qd, dqd, norm=0):
    """(26) as printed (with de for e): -Gamma (s^T A)^T |s| |A| / |s^T A|^2."""
    parts = reference_parts(q, dq, qd, dqd, [0.0, 0.0])
    w, s, a = parts["w"], parts["s"], parts["a"]
    return -parts["gamma"] * w * np.linalg.norm(s) * np.linalg.norm(a, NORMS[norm]) / (w @ w)


def ntsmc(q, dq, qd, dqd, ddqd, c1=C1, beta=BETA, alpha=ALPHA, chi=CHI, eps=1e-3, phi=0.0, norm=0):
    return control.ntsmc(q, dq, qd, dqd, ddqd, P, list(c1), beta, alpha, chi, eps, phi, norm)


# --- hand-picked states, including the regularized singular points -----------------------------------
STATES = {
    "generic": ([0.3, -0.4], [1.1, -0.6], [0.5, 0.2], [0.4, 0.3], [-0.2, 0.7]),
    "paper start": ([0.5, 0.5], [0.0, 0.0], [0.0, 0.0], [0.2 * math.pi, 0.2 * math.pi], [0.0, 0.0]),
    "de = 0 on joint 1": ([0.3, -0.4], [0.4, -0.6], [0.5, 0.2], [0.4, 0.3], [-0.2, 0.7]),
    "de = 0 on joint 2": ([0.3, -0.4], [1.1, 0.3], [0.5, 0.2], [0.4, 0.3], [-0.2, 0.7]),
    "de = 0 on both joints": ([0.3, -0.4], [0.4, 0.3], [0.5, 0.2], [0.4, 0.3], [-0.2, 0.7]),
    "on target": ([0.5, 0.2], [0.4, 0.3], [0.5, 0.2], [0.4, 0.3], [-0.2, 0.7]),
    # e = -C1 sig(de)^(5/3) with de = +-1: s = 0 exactly while de != 0
    "s = 0": ([0.0, 1.0], [1.0, -1.0], [0.9, 0.1], [0.0, 0.0], [0.3, 0.0]),
    "s = 0 on joint 1 only": ([0.0, 0.2], [1.0, 0.5], [0.9, 0.0], [0.0, 0.0], [0.0, 0.0]),
    "large errors": ([-2.0, 2.5], [-3.0, 4.0], [1.0, -1.0], [0.6, -0.6], [0.4, -0.4]),
    # de1 = 0 and s2 = 0: A != 0 and s != 0, yet w = A^T s = 0
    "w = 0, s != 0": ([0.5, 0.0], [0.0, 1.0], [0.2, 0.9], [0.0, 0.0], [0.1, 0.2]),
}


@pytest.mark.parametrize("norm", [0, 1])
@pytest.mark.parametrize("phi", [0.0, 0.05, 2.0])
@pytest.mark.parametrize("state", list(STATES), ids=list(STATES))
def test_ntsmc_equals_the_formulas_at_hand_picked_states(state, phi, norm):
    args = STATES[state]
    tau = ntsmc(*args, phi=phi, norm=norm)
    assert all(math.isfinite(t) for t in tau)
    np.testing.assert_allclose(tau, reference_ntsmc(*args, phi=phi, norm=norm), rtol=1e-12, atol=1e-12)


def test_singular_points_take_the_regularized_values():
    parts = reference_parts(*STATES["s = 0"])
    assert np.all(parts["s"] == 0.0) and np.all(parts["de"] != 0.0)
    # s = 0: no u2, tau = tau0 + u1
    np.testing.assert_allclose(ntsmc(*STATES["s = 0"]), parts["tau0"] + parts["u1"], rtol=1e-13)
    # de = 0 on both joints: A = 0, u1 = 0, u2 = 0, tau = tau0 (model-based feed-forward only)
    parts = reference_parts(*STATES["de = 0 on both joints"])
    assert np.all(parts["a"] == 0.0) and np.all(parts["u1"] == 0.0)
    np.testing.assert_allclose(ntsmc(*STATES["de = 0 on both joints"]), parts["tau0"], rtol=1e-13)
    # de = 0 on joint 1: the first row of A vanishes, u2 is finite and acts through the second row only
    parts = reference_parts(*STATES["de = 0 on joint 1"])
    assert np.all(parts["a"][0] == 0.0) and np.any(parts["a"][1] != 0.0)
    assert np.linalg.norm(parts["u2"]) > 0.0
    tau = ntsmc(*STATES["de = 0 on joint 1"])
    np.testing.assert_allclose(tau, parts["tau0"] + parts["u1"] + parts["u2"], rtol=1e-12)
    # w = 0 with s != 0 and A != 0: u2 = 0 for every eps, including the printed eps = 0 (no 0/0)
    parts = reference_parts(*STATES["w = 0, s != 0"])
    assert np.all(parts["w"] == 0.0) and np.any(parts["s"] != 0.0) and np.any(parts["a"] != 0.0)
    for eps in (0.0, 1e-3):
        np.testing.assert_allclose(ntsmc(*STATES["w = 0, s != 0"], eps=eps), parts["tau0"] + parts["u1"], rtol=1e-13)


def test_hand_computed_value_on_target():
    """q = qd, dq = dqd: e = de = 0, so s = 0, u1 = u2 = 0 and tau = C(q, dq) + G(q) + M(q) ddqd."""
    q, dq, ddqd = [0.5, 0.2], [0.4, 0.3], [-0.2, 0.7]
    h = P["m2"] * P["l1"] * P["l2"] * math.sin(0.2)
    m11 = 2.0 * 1.0 + 1.5 * 0.64 + 2 * 1.2 * math.cos(0.2) + 5.0
    m12 = 1.5 * 0.64 + 1.2 * math.cos(0.2)
    m22 = 1.5 * 0.64 + 5.0
    g2 = 1.5 * 9.81 * 0.8 * math.cos(0.7)
    g1 = 2.0 * 9.81 * math.cos(0.5) + g2
    expected = [-h * (2 * 0.4 * 0.3 + 0.09) + g1 + m11 * -0.2 + m12 * 0.7, h * 0.16 + g2 + m12 * -0.2 + m22 * 0.7]
    assert ntsmc(q, dq, q, dq, ddqd) == pytest.approx(expected, rel=1e-13)


def test_boundary_layer_scales_u2_linearly_inside_and_leaves_it_outside():
    args = STATES["generic"]
    parts = reference_parts(*args)
    s_norm = np.linalg.norm(parts["s"])
    base = parts["tau0"] + parts["u1"]
    u2_off = np.array(ntsmc(*args, phi=0.0)) - base
    u2_in = np.array(ntsmc(*args, phi=4.0 * s_norm)) - base
    u2_out = np.array(ntsmc(*args, phi=0.5 * s_norm)) - base
    np.testing.assert_allclose(u2_in, 0.25 * u2_off, rtol=1e-9)
    np.testing.assert_allclose(u2_out, u2_off, rtol=1e-12)


@pytest.mark.parametrize("norm", [0, 1])
def test_u2_eps_zero_is_the_printed_26(norm):
    for name in ("generic", "large errors", "paper start"):
        q, dq, qd, dqd, ddqd = STATES[name]
        parts = reference_parts(q, dq, qd, dqd, ddqd)
        u2 = np.array(ntsmc(q, dq, qd, dqd, ddqd, eps=0.0, norm=norm)) - parts["tau0"] - parts["u1"]
        np.testing.assert_allclose(u2, printed_u2(q, dq, qd, dqd, norm), rtol=1e-10)


def test_the_spectral_norm_never_exceeds_the_frobenius_norm_and_both_bound_u2_from_below():
    """|A|_2 <= |A|_F, so the printed |u2| = Gamma |A| |s| / |w| is smaller with the spectral norm, and still
    >= Gamma: |w| = |A^T s| <= |A|_2 |s| (the bound (30) needs)."""
    for name in ("generic", "large errors", "de = 0 on joint 1"):
        q, dq, qd, dqd, ddqd = STATES[name]
        parts = reference_parts(q, dq, qd, dqd, ddqd)
        frob, spec = (np.linalg.norm(printed_u2(q, dq, qd, dqd, norm)) for norm in (0, 1))
        assert parts["gamma"] * (1 - 1e-12) <= spec <= frob


@settings(max_examples=300, deadline=None)
@given(st.lists(st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=2), min_size=2, max_size=2))
def test_spectral_norm_is_the_largest_singular_value(a):
    assert linalg.spectral(a) == pytest.approx(np.linalg.norm(np.array(a), 2), rel=1e-12, abs=1e-300)


@pytest.mark.parametrize("n", [3, 4])
def test_spectral_norm_of_larger_matrices_by_jacobi_rotations(n):
    rng = np.random.default_rng(n)
    for scale in (1e-3, 1.0, 1e3):
        for _ in range(20):
            b = rng.normal(size=(n, n)) * scale
            assert linalg.spectral(b.tolist()) == pytest.approx(np.linalg.norm(b, 2), rel=1e-12)


VALUE = st.floats(-3.0, 3.0, allow_nan=False)
VEC = st.lists(VALUE, min_size=2, max_size=2)


@settings(max_examples=200, deadline=None)
@given(q=VEC, dq=VEC, qd=VEC, dqd=VEC, ddqd=VEC, eps=st.sampled_from([1e-3, 0.1, 1.0]),
       phi=st.sampled_from([0.0, 0.01, 1.0]), norm=st.sampled_from([0, 1]))
def test_ntsmc_equals_the_formulas_at_random_states(q, dq, qd, dqd, ddqd, eps, phi, norm):
    tau = ntsmc(q, dq, qd, dqd, ddqd, eps=eps, phi=phi, norm=norm)
    ref = reference_ntsmc(q, dq, qd, dqd, ddqd, eps=eps, phi=phi, norm=norm)
    scale = np.abs(ref).max() + 1.0
    np.testing.assert_allclose(tau, ref, rtol=1e-9, atol=1e-9 * scale)


@settings(max_examples=200, deadline=None)
@given(q=VEC, dq=VEC, qd=VEC, dqd=VEC, eps=st.sampled_from([1e-3, 0.1]), phi=st.sampled_from([0.0, 0.5]),
       norm=st.sampled_from([0, 1]))
def test_u2_is_bounded_by_gamma_over_2_eps_and_never_feeds_s(q, dq, qd, dqd, eps, phi, norm):
    """|u2| <= Gamma/(2 eps) (max of x/(x^2 + eps^2)); and s^T A u2 <= 0, the sign that makes (30) negative."""
    parts = reference_parts(q, dq, qd, dqd, [0.0, 0.0], eps=eps, phi=phi, norm=norm)
    u2 = np.array(ntsmc(q, dq, qd, dqd, [0.0, 0.0], eps=eps, phi=phi, norm=norm)) - parts["tau0"] - parts["u1"]
    assert np.linalg.norm(u2) <= parts["gamma"] / (2 * eps) * (1 + 1e-9) + 1e-9
    assert parts["s"] @ parts["a"] @ u2 <= 1e-9 * (1 + np.abs(u2).max())


@settings(max_examples=200, deadline=None)
@given(q=VEC, dq=VEC, qd=VEC, dqd=VEC)
def test_u1_cancels_de_in_the_sliding_dynamics_29(q, dq, qd, dqd):
    """(29): de + (beta/alpha) C1 diag(|de|^(beta/alpha-1)) M^-1 u1 = 0 (here for de = dq - dqd, R1)."""
    parts = reference_parts(q, dq, qd, dqd, [0.0, 0.0], chi=(0.0, 0.0, 0.0))
    u1 = np.array(ntsmc(q, dq, qd, dqd, [0.0, 0.0], chi=(0.0, 0.0, 0.0))) - parts["tau0"]
    residual = parts["de"] + BETA / ALPHA * parts["a"] @ u1
    np.testing.assert_allclose(residual, 0.0, atol=1e-9 * (1 + np.abs(parts["de"]).max()))


def test_signed_power_is_the_real_odd_root():
    assert control.signed_power(-8.0, 1.0 / 3.0) == pytest.approx(-2.0, rel=1e-15)
    assert control.signed_power(8.0, 1.0 / 3.0) == pytest.approx(2.0, rel=1e-15)
    assert control.signed_power(-2.0, 5.0 / 3.0) == pytest.approx(-(2.0 ** (5.0 / 3.0)), rel=1e-15)
    assert control.signed_power(0.0, 1.0 / 3.0) == 0.0
    assert control.signed_power(-0.0, 5.0 / 3.0) == 0.0


def test_sliding_surface():
    assert control.sliding_surface([0.1, -0.2], [-8.0, 1.0], [0.5, 2.0], 1.0 / 3.0) == pytest.approx(
        [0.1 - 0.5 * 2.0, -0.2 + 2.0], rel=1e-14)


# --- PD and feed-forward ---------------------------------------------------------------------------
def test_pd_is_negative_feedback():
    q, dq, qd, dqd = [0.6, -0.1], [0.3, -0.5], [0.5, 0.1], [0.0, 0.0]
    tau = control.pd(q, dq, qd, dqd, [0.0, 0.0], P, 400.0, 100.0, 0)
    assert tau == pytest.approx([-400.0 * 0.1 - 100.0 * 0.3, -400.0 * -0.2 - 100.0 * -0.5], rel=1e-13)
    # a positive error gives a restoring (negative) torque, a negative error a positive one
    assert control.pd([0.1, -0.1], [0, 0], [0, 0], [0, 0], [0, 0], P, 400.0, 100.0, 0) == pytest.approx([-40.0, 40.0])


@pytest.mark.parametrize("compensation", [0, 1, 2])
def test_pd_model_compensation(compensation):
    q, dq, qd, dqd, ddqd = STATES["generic"]
    m, c, g = model(q, dq)
    tau = -400.0 * (np.array(q) - qd) - 100.0 * (np.array(dq) - dqd)
    if compensation >= 1:
        tau = tau + g
    if compensation == 2:
        tau = tau + c + m @ ddqd
    np.testing.assert_allclose(control.pd(q, dq, qd, dqd, ddqd, P, 400.0, 100.0, compensation), tau, rtol=1e-13)


def test_feedforward_subtracts_kff_f_hat():
    assert control.feedforward([10.0, -4.0], [[1.0, 0.0], [0.0, 1.0]], [2.5, -1.5]) == [7.5, -2.5]
    assert control.feedforward([10.0, -4.0], [[0.5, 2.0], [-1.0, 0.0]], [2.0, 3.0]) == [10.0 - 7.0, -4.0 + 2.0]
    assert control.feedforward([10.0, -4.0], [[0.0, 0.0], [0.0, 0.0]], [2.0, 3.0]) == [10.0, -4.0]


# --- parameter validation ----------------------------------------------------------------------------
def gains(**overrides):
    values = dict(law=control.NTSMC, beta=5, alpha=3, c1=[0.9, 0.9], pd_compensation=0, u2_eps=1e-3, u2_phi=0.0,
                  kp=400.0, kd=100.0, chi=(10.0, 20.0, 30.0), kff=[[1.0, 0.0], [0.0, 1.0]], u2_norm=0)
    values.update(overrides)
    return control.check_gains(values["law"], values["beta"], values["alpha"], values["c1"],
                               values["pd_compensation"], values["u2_eps"], values["u2_phi"], values["kp"],
                               values["kd"], values["chi"], values["kff"], values["u2_norm"])


def test_paper_gains_are_valid():
    assert gains() == []
    assert gains(law=control.PD) == []
    assert gains(beta=7, alpha=5, u2_phi=0.1, pd_compensation=2, u2_norm=1) == []


@pytest.mark.parametrize("overrides, words", [
    (dict(beta=4), ["beta = 4", "odd"]),
    (dict(alpha=2, beta=3), ["alpha = 2", "odd"]),
    (dict(beta=-5), ["positive odd"]),
    (dict(alpha=0), ["positive odd"]),
    (dict(beta=7, alpha=3), ["7/3", "(1, 2)"]),
    (dict(beta=3, alpha=5), ["3/5", "(1, 2)"]),
    (dict(beta=3, alpha=3), ["(1, 2)"]),
    (dict(law=7), ["law = 7", "unknown"]),
    (dict(law=-1), ["law = -1"]),
    (dict(c1=[0.9, 0.0]), ["c1"]),
    (dict(c1=[-1.0, 0.9]), ["c1"]),
    (dict(u2_eps=-1e-3), ["u2_eps"]),
    (dict(u2_phi=-0.1), ["u2_phi"]),
    (dict(u2_eps=float("nan")), ["u2_eps"]),
    (dict(u2_norm=2), ["u2_norm = 2", "Frobenius", "spectral"]),
    (dict(pd_compensation=3), ["pd_compensation = 3"]),
    (dict(kp=-400.0), ["kp = -400.0"]),
    (dict(kd=float("inf")), ["kd = inf"]),
    (dict(chi=(10.0, -1.0, 30.0)), ["chi1 = -1.0"]),
    (dict(kff=[[1.0, float("nan")], [0.0, 1.0]]), ["Kff[1,2] = nan"]),
])
def test_bad_gains_are_reported(overrides, words):
    problems = gains(**overrides)
    assert len(problems) == 1, problems
    for word in words:
        assert word in problems[0]


def test_ntsmc_only_gains_are_not_checked_for_pd():
    assert gains(law=control.PD, beta=4, c1=[0.0, 0.0]) == []
    assert gains(law=control.PD, pd_compensation=5) != []
