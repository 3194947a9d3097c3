"""An independent in-process reference of the paper's closed loop: numpy, no FMI, no shared code.

Everything is written again from docs/equations.md, not imported from fmus/shared: the inertia
matrix, the Coriolis vector from the Christoffel symbols of M(q), G(q) from the potential energy,
the NDO (the estimate advanced exactly with a matrix exponential towards the mean disturbance
that the momentum balance gives over each step), NTSMC and PD.  The plant is
integrated event-driven by scipy's DOP853 at tight tolerances: a velocity reaching zero and a
stuck joint breaking away are located as events, instead of the FMU's fixed-step RK4.  The arm's
values (Table 1 and the friction of Section 5) are read from paper.json, the study's statement of them.

The exchange is the master's Gauss-Seidel order (trajectory, plant, observer, controller): over
[t_k, t_k+1] the plant sees tau_k; the observer sees q, dq at t_k+1 and tau_k; tau_k+1 is computed
from the values at t_k+1.
"""
import json
import math
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

_PLANT = json.loads((Path(__file__).resolve().parent.parent / "paper.json").read_text(encoding="utf-8"))[
    "components"]["plant"]["parameters"]
#: Table 1 of the paper and the friction (31) of Section 5, as paper.json gives them
PARAMS = {name: _PLANT[name] for name in ("m1", "m2", "l1", "l2", "J1", "J2", "g")}
FRICTION = {name: tuple(_PLANT[name]) for name in ("eta_v", "mu_c")}


class Arm:
    """The arm; ``coriolis='printed'`` uses the misprinted vector of Section 5 (R6) instead of Christoffel's."""

    def __init__(self, m1, m2, l1, l2, J1, J2, g, coriolis="lagrange"):
        self.coriolis = coriolis
        self.a = (m1 + m2) * l1 ** 2 + m2 * l2 ** 2 + J1
        self.b = m2 * l1 * l2
        self.d = m2 * l2 ** 2
        self.e = m2 * l2 ** 2 + J2
        self.g1 = (m1 + m2) * g * l1
        self.g2 = m2 * g * l2

    def M(self, q):
        c = math.cos(q[1])
        return np.array([[self.a + 2 * self.b * c, self.d + self.b * c], [self.d + self.b * c, self.e]])

    def dM(self, q):
        """dM/dq_k, k = 1, 2 (M depends on q2 only)."""
        s = math.sin(q[1])
        return [np.zeros((2, 2)), np.array([[-2 * self.b * s, -self.b * s], [-self.b * s, 0.0]])]

    def C(self, q, dq):
        """Coriolis/centrifugal vector sum_jk Gamma_ijk dq_j dq_k (Christoffel symbols of the first kind)."""
        if self.coriolis == "printed":
            h = self.b * math.sin(q[1])
            return np.array([-h * dq[0] ** 2 - 2 * h * dq[0] * dq[1], h * dq[1] ** 2])
        d = self.dM(q)
        out = np.zeros(2)
        for i in range(2):
            for j in range(2):
                for k in range(2):
                    out[i] += 0.5 * (d[k][i, j] + d[j][i, k] - d[i][j, k]) * dq[j] * dq[k]
        return out

    def G(self, q):
        """Gradient of V = g1 sin q1 + g2 sin(q1 + q2)."""
        c12 = math.cos(q[0] + q[1])
        return np.array([self.g1 * math.cos(q[0]) + self.g2 * c12, self.g2 * c12])


class StickSlipPlant:
    """Event-driven integration of M q'' + C + G = tau + f, with Coulomb stick-slip friction."""

    def __init__(self, arm, eta_v, mu_c, rtol=1e-12, atol=1e-13, friction_sign=-1):
        """``friction_sign=+1`` is eq. (1) as printed (rho added to tau: friction pushes along the motion, no
        sticking, R9); -1 is what runs."""
        self.arm, self.eta, self.mu = arm, np.asarray(eta_v, float), np.asarray(mu_c, float)
        self.sign = friction_sign
        self.rtol, self.atol = rtol, atol

    def _solve(self, q, dq, tau, mode):
        """Accelerations and friction for the modes (0 = stuck)."""
        M = self.arm.M(q)
        rest = tau - self.arm.C(q, dq) - self.arm.G(q)
        f = self.sign * (self.eta * dq + self.mu * mode)
        if self.sign > 0:
            return np.linalg.solve(M, rest + f), f
        free = mode != 0
        ddq = np.zeros(2)
        if free.any():
            ddq[free] = np.linalg.solve(M[np.ix_(free, free)], (rest + f)[free])
        f[~free] = (M @ ddq - rest)[~free]
        return ddq, f

    def modes(self, q, dq, tau):
        mode = np.sign(dq)
        if self.sign > 0:  # no sticking: a joint at rest starts in the direction it accelerates
            a0 = self._solve(q, dq, tau, mode)[0]
            return np.where(mode == 0, np.sign(a0), mode)
        while True:
            _, f = self._solve(q, dq, tau, mode)
            excess = np.where(mode == 0, np.abs(f) - self.mu, -np.inf)
            i = int(np.argmax(excess))
            if excess[i] <= 0:
                return mode
            mode[i] = -np.sign(f[i])

    def step(self, q, dq, tau, h):
        y, t = np.concatenate([q, dq]), 0.0
        while True:
            mode = self.modes(y[:2], y[2:], tau)
            rhs = lambda _t, x: np.concatenate([x[2:], self._solve(x[:2], x[2:], tau, mode)[0]])  # noqa: E731
            events = []
            for i in range(2):
                if mode[i] != 0:
                    ev = (lambda _t, x, i=i, s=mode[i]: s * x[2 + i])
                else:
                    ev = (lambda _t, x, i=i: self.mu[i] - abs(self._solve(x[:2], x[2:], tau, mode)[1][i]))
                ev.terminal, ev.direction = True, -1
                events.append(ev)
            sol = solve_ivp(rhs, (t, h), y, method="DOP853", rtol=self.rtol, atol=self.atol, events=events)
            y = sol.y[:, -1].copy()
            if sol.status != 1:
                return y[:2], y[2:], self._solve(y[:2], y[2:], tau, self.modes(y[:2], y[2:], tau))[1]
            t = sol.t[-1]
            for i, te in enumerate(sol.t_events):
                if te.size and mode[i] != 0:
                    y[2 + i] = 0.0
            if h - t <= 1e-15:
                return y[:2], y[2:], self._solve(y[:2], y[2:], tau, self.modes(y[:2], y[2:], tau))[1]


def signed_power(x, a):
    return np.sign(x) * np.abs(x) ** a


def ntsmc(arm, q, dq, qd, dqd, ddqd, c1, beta, alpha, chi, u2_eps, u2_phi, surface="velocity", gamma_form="squared",
          u2_norm=0):
    """Eqs. (22)-(26) as resolved; ``surface='printed'`` uses e where R1 puts de, ``gamma_form='norm'``
    uses chi2 |dq| as in (30) instead of chi2 |dq|^2 (R11); ``u2_norm`` 0/1: ||A|| Frobenius/spectral (R4)."""
    ratio = beta / alpha
    e, de = q - qd, dq - dqd
    if surface == "printed":
        de = e
    s = e + c1 * signed_power(de, ratio)
    M = arm.M(q)
    tau0 = arm.C(q, dq) + arm.G(q) + M @ ddqd
    u1 = -(alpha / beta) * M @ (signed_power(de, 2 - ratio) / c1)
    A = np.diag(c1 * np.abs(de) ** (ratio - 1)) @ np.linalg.inv(M)
    w = s @ A
    gamma = chi[0] + chi[1] * np.linalg.norm(q) + chi[2] * (np.linalg.norm(dq) if gamma_form == "norm" else dq @ dq)
    scale = np.linalg.norm(A, "fro" if u2_norm == 0 else 2) * np.linalg.norm(s)
    u2 = np.zeros(2)
    if scale > 0:
        w_hat = w / scale
        layer = min(1.0, np.linalg.norm(s) / u2_phi) if u2_phi > 0 else 1.0
        u2 = -gamma * layer * w_hat / (w_hat @ w_hat + u2_eps ** 2)
    return tau0 + u1 + u2


def pd(arm, q, dq, qd, dqd, ddqd, kp, kd, compensation):
    tau = -kp * (q - qd) - kd * (dq - dqd)
    if compensation >= 1:
        tau = tau + arm.G(q)
    if compensation == 2:
        tau = tau + arm.C(q, dq) + arm.M(q) @ ddqd
    return tau


def simulate(variant="NDO-NTSMC", stop=10.0, h=1e-3, controller=None, plant=None, observer=None,
             r=250.0, q0=(0.5, 0.5), amplitude=1.0, omega=0.2 * math.pi, coriolis="lagrange", friction_sign=-1,
             surface="velocity", gamma_form="squared"):
    """Run one variant of the closed loop (NDO-NTSMC, NTSMC or NDO-PD, as in paper.json); the keywords after
    omega switch one resolution of docs/equations.md back to the printed form.  Returns arrays on t_k = k h."""
    if observer is None:
        observer = variant != "NTSMC"
    controller = {"law": 1 if variant == "NDO-PD" else 0, **(controller or {})}
    c = dict(law=0, c1=0.9, beta=5, alpha=3, chi=(10.0, 20.0, 30.0), u2_eps=1e-3, u2_phi=0.0, u2_norm=0, kp=400.0,
             kd=100.0, pd_compensation=0)
    c.update(controller or {})
    pp = dict(PARAMS, **FRICTION)
    pp.update(plant or {})
    arm_true = Arm(**{k: pp[k] for k in PARAMS}, coriolis=coriolis)
    arm_nominal = Arm(**PARAMS, coriolis=coriolis)
    body = StickSlipPlant(arm_true, pp["eta_v"], pp["mu_c"], friction_sign=friction_sign)
    n = int(round(stop / h))
    q, dq, z = np.array(q0, float), np.zeros(2), np.zeros(2)
    tau_f = np.zeros(2)
    out = {k: np.zeros((n + 1, 2)) for k in ("q", "dq", "qd", "tau", "f_hat", "tau_f")}
    out["time"] = np.array([k * h for k in range(n + 1)])

    def reference(t):
        return (np.full(2, amplitude * math.sin(omega * t)), np.full(2, amplitude * omega * math.cos(omega * t)),
                np.full(2, -amplitude * omega ** 2 * math.sin(omega * t)))

    def torque(q, dq, t, f_hat):
        qd, dqd, ddqd = reference(t)
        if c["law"] == 1:
            law = pd(arm_nominal, q, dq, qd, dqd, ddqd, c["kp"], c["kd"], c["pd_compensation"])
        else:
            law = ntsmc(arm_nominal, q, dq, qd, dqd, ddqd, np.full(2, c["c1"]), c["beta"], c["alpha"], c["chi"],
                        c["u2_eps"], c["u2_phi"], surface, gamma_form, c["u2_norm"])
        return law - (f_hat if observer else 0.0), qd

    for k in range(n + 1):
        t = k * h
        f_hat = z + r * dq
        tau, qd = torque(q, dq, t, f_hat)
        for key, val in (("q", q), ("dq", dq), ("qd", qd), ("tau", tau), ("f_hat", f_hat), ("tau_f", tau_f)):
            out[key][k] = val
        if k == n:
            break
        if not (np.all(np.isfinite(tau)) and np.max(np.abs(q)) < 1e3 and np.max(np.abs(tau)) < 1e6):
            raise FloatingPointError(f"the loop diverges at t = {t:.3f} s (|tau| = {np.max(np.abs(tau)):.3g} N.m)")
        f_hat, dq_start = z + r * dq, dq
        q, dq, tau_f = body.step(q, dq, tau, h)
        if observer:  # f_hat' = L (f_m - f_hat), L = r M^-1, f_m the mean f of the momentum balance: exact
            M = arm_nominal.M(q)
            f_m = M @ (dq - dq_start) / h + arm_nominal.C(q, dq) + arm_nominal.G(q) - tau
            z = f_m + expm(-r * np.linalg.inv(M) * h) @ (f_hat - f_m) - r * dq
    return out
