"""One communication step of the arm: fixed-step RK4 with stick-slip Coulomb friction.

Scheme (docs/equations.md, R9): each step is cut into ``n_substeps`` RK4 sub-steps.  Within a
sub-step every joint is in one friction mode, held fixed, so the vector field is smooth:
sliding (+1/-1: friction -eta_v*dq - mu_c*direction) or stuck (0: dq = 0, ddq = 0, the friction
supplies whatever torque holds the joint, as long as it is within mu_c).  A sliding joint whose
velocity changes sign inside a sub-step is stopped exactly at the zero crossing, located by
regula falsi on the RK4 solution; its mode is then decided again (stick, or slide the other way).
Break-away of a stuck joint is decided at sub-step boundaries.  This avoids both the chattering
of a fixed step through sgn(dq) and the stalling of adaptive solvers at the velocity reversals.
"""
from . import arm

MAX_EVENTS_PER_SUBSTEP = 8
CROSSING_ITERATIONS = 30


def _sign(x):
    return (x > 0.0) - (x < 0.0)


def accelerations(q, dq, mode, tau, p, eta_v, mu_c):
    """Joint accelerations and the friction torque acting, for fixed friction modes.

    ``p``: the model (arm.ClosedForm, chain.Chain) or the Table 1 parameters of the closed form."""
    model = arm.model(p)
    m, rest = model.mass_and_rest(q, dq, tau)
    n = len(q)
    friction = arm.sliding_friction(dq, mode, eta_v, mu_c)
    free = [i for i in range(n) if mode[i] != 0]
    ddq = [0.0] * n
    if free:
        a_ff = m if len(free) == n else [[m[i][j] for j in free] for i in free]
        sol = model.solve(a_ff, [rest[i] + friction[i] for i in free])
        for k, i in enumerate(free):
            ddq[i] = sol[k]
    for i in range(n):
        if mode[i] == 0:
            friction[i] = sum(m[i][j] * ddq[j] for j in free) - rest[i]
    return ddq, friction


def settle_modes(q, dq, tau, p, eta_v, mu_c):
    """Friction modes consistent with the state: joints at rest stick unless holding needs more than mu_c."""
    mode = [_sign(v) for v in dq]
    while 0 in mode:                        # all joints sliding: nothing to decide
        _, friction = accelerations(q, dq, mode, tau, p, eta_v, mu_c)
        excess, worst = 0.0, -1
        for i, v in enumerate(dq):
            if mode[i] == 0 and abs(friction[i]) - mu_c[i] > excess:
                excess, worst = abs(friction[i]) - mu_c[i], i
        if worst < 0:
            return mode
        mode[worst] = -_sign(friction[worst])
    return mode


def _rk4(q, dq, mode, tau, h, p, eta_v, mu_c, k1v=None):
    """One RK4 step of length h; ``k1v``: the accelerations at (q, dq), when already known (the
    crossing search repeats steps from one start)."""
    def f(qq, vv):
        return vv, accelerations(qq, vv, mode, tau, p, eta_v, mu_c)[0]

    n = len(q)
    k1q, k1v = (dq, k1v) if k1v is not None else f(q, dq)
    k2q, k2v = f([q[i] + 0.5 * h * k1q[i] for i in range(n)], [dq[i] + 0.5 * h * k1v[i] for i in range(n)])
    k3q, k3v = f([q[i] + 0.5 * h * k2q[i] for i in range(n)], [dq[i] + 0.5 * h * k2v[i] for i in range(n)])
    k4q, k4v = f([q[i] + h * k3q[i] for i in range(n)], [dq[i] + h * k3v[i] for i in range(n)])
    h6 = h / 6.0
    q1 = [q[i] + h6 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]) for i in range(n)]
    v1 = [dq[i] + h6 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]) for i in range(n)]
    return q1, v1


def _reversed(dq0, dq1, mode):
    """Joints that slid in ``mode`` direction at the start and move backwards at the end."""
    return [i for i in range(len(dq0)) if mode[i] != 0 and dq0[i] * mode[i] > 0.0 and dq1[i] * mode[i] < 0.0]


def _substep(q, dq, tau, h, p, eta_v, mu_c):
    remaining = h
    for _ in range(MAX_EVENTS_PER_SUBSTEP):
        mode = settle_modes(q, dq, tau, p, eta_v, mu_c)
        q1, v1 = _rk4(q, dq, mode, tau, remaining, p, eta_v, mu_c)
        crossing = _reversed(dq, v1, mode)
        if not crossing:
            return q1, v1
        # Earliest zero crossing of a sliding velocity: regula falsi (Illinois) on the step length.
        i = min(crossing, key=lambda j: dq[j] / (dq[j] - v1[j]))
        a, fa, b, fb = 0.0, dq[i], remaining, v1[i]
        k1v = accelerations(q, dq, mode, tau, p, eta_v, mu_c)[0]
        for _ in range(CROSSING_ITERATIONS):
            t = (a * fb - b * fa) / (fb - fa)
            qc, vc = _rk4(q, dq, mode, tau, t, p, eta_v, mu_c, k1v)
            ft = vc[i]
            if abs(ft) <= 1e-13 * abs(dq[i]):
                break
            if ft * fb < 0.0:
                a, fa = b, fb
            else:
                fa *= 0.5
            b, fb = t, ft
        vc = list(vc)
        vc[i] = 0.0
        q, dq, remaining = qc, vc, remaining - t
        if remaining <= 0.0:
            return q, dq
    return _rk4(q, dq, settle_modes(q, dq, tau, p, eta_v, mu_c), tau, remaining, p, eta_v, mu_c)


def step(q, dq, tau, h, n_substeps, p, eta_v, mu_c):
    """Advance (q, dq) over one communication step with the torque ``tau`` held constant.

    Returns the new (q, dq) and the friction torque acting at the end of the step.  ``p``: the
    model or the Table 1 parameters, as for ``accelerations``.
    """
    p = arm.model(p)
    hs = h / n_substeps
    for _ in range(n_substeps):
        q, dq = _substep(q, dq, tau, hs, p, eta_v, mu_c)
    mode = settle_modes(q, dq, tau, p, eta_v, mu_c)
    if 0 not in mode:                       # every joint slides: the friction needs no dynamics
        return q, dq, arm.sliding_friction(dq, mode, eta_v, mu_c)
    return q, dq, accelerations(q, dq, mode, tau, p, eta_v, mu_c)[1]
