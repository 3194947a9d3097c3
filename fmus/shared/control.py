"""Control laws: NTSMC of Section 3.2, eqs. (22)-(26), and the PD law (33).

Resolutions of the printed equations (docs/equations.md): the sliding surface and u1, u2 use
the velocity error de (R1); powers of signed quantities are real odd roots (R2); the PD law
has negative feedback (R5).  ``torque`` subtracts the observer feed-forward Kff f_hat (Fig. 1).
"""
import math

from . import arm, linalg

NTSMC, PD = 0, 1
PD_COMPENSATION = ("none", "gravity", "full")
#: the matrix norm ||A|| of (26), which the paper does not name (R4): u2_norm = 0 or 1
U2_NORMS = ("Frobenius", "spectral")
MATRIX_NORMS = (linalg.frobenius, linalg.spectral)


def signed_power(x, a):
    """x^a as a real odd root: sign(x) |x|^a (for beta, alpha odd and an odd numerator)."""
    return math.copysign(abs(x) ** a, x) if x != 0.0 else 0.0


def check_gains(law, beta, alpha, c1, pd_compensation, u2_eps, u2_phi, kp=0.0, kd=0.0, chi=(0.0, 0.0, 0.0),
                kff=(), u2_norm=0):
    """Problems with the controller's parameters (empty when usable)."""
    problems = [f"{name} = {value} must be finite and >= 0" for name, value in
                (("kp", kp), ("kd", kd), ("chi0", chi[0]), ("chi1", chi[1]), ("chi2", chi[2]))
                if not 0.0 <= value < math.inf]
    problems += [f"Kff[{i + 1},{j + 1}] = {x} must be finite" for i, row in enumerate(kff)
                 for j, x in enumerate(row) if not math.isfinite(x)]
    if law not in (NTSMC, PD):
        problems.append(f"law = {law} is unknown: use 0 (NTSMC, eqs. 22-26) or 1 (PD, eq. 33)")
    if law == NTSMC:
        if beta <= 0 or alpha <= 0 or beta % 2 == 0 or alpha % 2 == 0:
            problems.append(f"beta = {beta} and alpha = {alpha} must be positive odd integers")
        elif not 1.0 < beta / alpha < 2.0:
            problems.append(f"beta/alpha = {beta}/{alpha} must lie in (1, 2)")
        if any(not c > 0.0 for c in c1):
            problems.append(f"c1 = {c1} must be > 0 on every joint")
        if not u2_eps >= 0.0:
            problems.append(f"u2_eps = {u2_eps} must be >= 0")
        if not u2_phi >= 0.0:
            problems.append(f"u2_phi = {u2_phi} must be >= 0")
        if u2_norm not in range(len(U2_NORMS)):
            problems.append(f"u2_norm = {u2_norm} is unknown: use 0 (Frobenius) or 1 (spectral)")
    if pd_compensation not in range(len(PD_COMPENSATION)):
        problems.append(f"pd_compensation = {pd_compensation} is unknown: use 0 (none), 1 (gravity) or 2 (full)")
    return problems


def sliding_surface(e, de, c1, ratio):
    """s = e + C1 de^(beta/alpha), eq. (22) with the velocity error (R1)."""
    return [ei + ci * signed_power(dei, ratio) for ei, dei, ci in zip(e, de, c1)]


def ntsmc(q, dq, qd, dqd, ddqd, p, c1, beta, alpha, chi, u2_eps, u2_phi, u2_norm=0):
    """tau = tau0 + u1 + u2, eqs. (23)-(26), with u2 regularized by u2_eps and u2_phi and ||A|| the
    Frobenius (u2_norm = 0) or spectral (1) norm (R4).

    ``p``: the model (arm.ClosedForm, chain.Chain) or the Table 1 parameters of the closed form."""
    n = len(q)
    ratio = beta / alpha
    e = [q[i] - qd[i] for i in range(n)]
    de = [dq[i] - dqd[i] for i in range(n)]
    s = sliding_surface(e, de, c1, ratio)
    model = arm.model(p)
    m = model.inertia(q)
    bias = model.bias(q, dq)
    m_ddqd = linalg.matvec(m, ddqd)
    tau0 = [bias[i] + m_ddqd[i] for i in range(n)]
    u1 = linalg.matvec(m, [-(alpha / beta) / c1[i] * signed_power(de[i], 2.0 - ratio) for i in range(n)])
    # A = C1 diag(|de|^(beta/alpha - 1)) M^-1 and w = (s^T A)^T, eq. (26)
    m_inv = model.inverse(m)
    d = [c1[i] * abs(de[i]) ** (ratio - 1.0) for i in range(n)]
    a = [[d[i] * m_inv[i][j] for j in range(n)] for i in range(n)]
    w = linalg.vecmat(s, a)
    gamma = chi[0] + chi[1] * linalg.norm(q) + chi[2] * linalg.dot(dq, dq)
    scale = MATRIX_NORMS[u2_norm](a) * linalg.norm(s)
    if scale == 0.0:
        u2 = [0.0] * n
    else:
        w_hat = [wi / scale for wi in w]  # |w_hat| <= 1: alignment of s with A
        layer = min(1.0, linalg.norm(s) / u2_phi) if u2_phi > 0.0 else 1.0
        den = linalg.dot(w_hat, w_hat) + u2_eps * u2_eps
        u2 = [-gamma * layer / den * wi for wi in w_hat] if den > 0.0 else [0.0] * n
    return [tau0[i] + u1[i] + u2[i] for i in range(n)]


def pd(q, dq, qd, dqd, ddqd, p, kp, kd, compensation):
    """tau = -kP e - kD de (eq. 33 with negative feedback, R5) plus optional model compensation (R8)."""
    n = len(q)
    tau = [-kp * (q[i] - qd[i]) - kd * (dq[i] - dqd[i]) for i in range(n)]
    model = arm.model(p)
    if compensation >= 1:
        g = model.gravity(q)
        tau = [tau[i] + g[i] for i in range(n)]
    if compensation == 2:
        c = model.coriolis(q, dq)
        m_ddqd = linalg.matvec(model.inertia(q), ddqd)
        tau = [tau[i] + c[i] + m_ddqd[i] for i in range(n)]
    return tau


def feedforward(tau, kff, f_hat):
    """tau - Kff f_hat: the observer compensation of Fig. 1 (Kff = I in the paper, 0 for NTSMC)."""
    comp = linalg.matvec(kff, f_hat)
    return [t - c for t, c in zip(tau, comp)]
