"""Nonlinear disturbance observer of Section 3.1, eqs. (5)-(10), with gamma~^-1 = I.

    p(dq) = r dq                      (9)   so that dp/dt = L M ddq, eq. (6)
    L(q)  = r M(q)^-1                 (10)
    dz/dt = L (C + G - tau - p) - L z (7), with the -L p term the printed (7) drops (R3)
    f_hat = z + p                     (7)

f_hat estimates f of eq. (2), the disturbance torque acting on the joints.  With the
inputs held over a communication step, dz/dt = L (b - z) is linear with constant L and b;
it is integrated by RK4 sub-steps.
"""
from . import arm, linalg


def estimate(z, dq, r):
    """f_hat = z + p(dq): feeds through from the joint velocities."""
    return [zi + r * v for zi, v in zip(z, dq)]


def step(z, q, dq, tau, h, n_substeps, p, r):
    """Advance the observer state z over one step with q, dq and tau held (``p``: the model, or
    the Table 1 parameters of the closed form)."""
    n = len(z)
    model = arm.model(p)
    gain = [[r * x for x in row] for row in model.inverse(model.inertia(q))]
    bias = model.bias(q, dq)
    b = [bias[i] - tau[i] - r * dq[i] for i in range(n)]

    def f(zz):
        return linalg.matvec(gain, [b[i] - zz[i] for i in range(n)])

    hs = h / n_substeps
    for _ in range(n_substeps):
        k1 = f(z)
        k2 = f([z[i] + 0.5 * hs * k1[i] for i in range(n)])
        k3 = f([z[i] + 0.5 * hs * k2[i] for i in range(n)])
        k4 = f([z[i] + hs * k3[i] for i in range(n)])
        z = [z[i] + hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(n)]
    return z


def initial_state(dq, f_hat0, r):
    """z(0) such that the estimate starts at f_hat0."""
    return [f - r * v for f, v in zip(f_hat0, dq)]
