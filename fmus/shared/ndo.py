"""Nonlinear disturbance observer of Section 3.1, eqs. (5)-(10), with gamma~^-1 = I.

    p(dq) = r dq                      (9)   so that dp/dt = L M ddq, eq. (6)
    L(q)  = r M(q)^-1                 (10)
    dz/dt = L (C + G - tau - p) - L z (7), with the -L p term the printed (7) drops (R3)
    f_hat = z + p                     (7)

f_hat estimates f of eq. (2), the disturbance torque acting on the joints.  In continuous time
(4)-(7) give d f_hat/dt = L (f - f_hat).  Over one communication step the torque is held and
the momentum balance of (2) gives the mean disturbance over the step,
f_m = M (dq - dq_start)/h + C + G - tau; the step advances f_hat exactly as that filter would for
a constant f_m (by RK4 sub-steps), which leaves no bias of order r h ddq (docs/equations.md §3).
"""
from . import arm, linalg


def estimate(z, dq, r):
    """f_hat = z + p(dq): feeds through from the joint velocities."""
    return [zi + r * v for zi, v in zip(z, dq)]


def step(z, q, dq, dq_start, tau, h, n_substeps, p, r):
    """Advance the observer state z over one step: q, dq at its end, dq_start at its start, tau held
    (``p``: the model, or the Table 1 parameters of the closed form)."""
    n = len(z)
    model = arm.model(p)
    m = model.inertia(q)
    gain = [[r * x for x in row] for row in model.inverse(m)]
    bias = model.bias(q, dq)
    accel = linalg.matvec(m, [(dq[i] - dq_start[i]) / h for i in range(n)])
    mean = [accel[i] + bias[i] - tau[i] for i in range(n)]       # f_m, the mean disturbance over the step

    def f(y):
        return linalg.matvec(gain, [mean[i] - y[i] for i in range(n)])

    y = estimate(z, dq_start, r)                                  # f_hat at the start of the step
    hs = h / n_substeps
    for _ in range(n_substeps):
        k1 = f(y)
        k2 = f([y[i] + 0.5 * hs * k1[i] for i in range(n)])
        k3 = f([y[i] + 0.5 * hs * k2[i] for i in range(n)])
        k4 = f([y[i] + hs * k3[i] for i in range(n)])
        y = [y[i] + hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(n)]
    return [y[i] - r * dq[i] for i in range(n)]


def initial_state(dq, f_hat0, r):
    """z(0) such that the estimate starts at f_hat0."""
    return [f - r * v for f, v in zip(f_hat0, dq)]
