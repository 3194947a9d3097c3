"""One communication step of the arm: fixed-step RK4 with stick-slip Coulomb friction.

Scheme (docs/equations.md, R9): each step is cut into ``n_substeps`` RK4 sub-steps.  Within a
sub-step every joint is in one friction mode, held fixed, so the vector field is smooth:
sliding (+1/-1: friction -eta_v*dq - mu_c*direction) or stuck (0: dq = 0, ddq = 0, the friction
supplies whatever torque holds the joint, as long as it is within mu_c).  A sliding joint whose
velocity changes sign inside a sub-step is stopped exactly at the zero crossing, located by
regula falsi on the RK4 solution (the closed form) or on the step's continuous extension, then
one RK4 step and a Taylor step onto the zero (the n-joint path: models with ``dense_crossings``);
its mode is then decided again (stick, or slide the other way).
Break-away of a stuck joint is decided at sub-step boundaries.  This avoids both the chattering
of a fixed step through sgn(dq) and the stalling of adaptive solvers at the velocity reversals.
"""
from . import arm

MAX_EVENTS_PER_SUBSTEP = 8
CROSSING_ITERATIONS = 30
#: The dense crossing search takes its Taylor step once |dq_i| <= TAYLOR_RESIDUAL |dq_i(0)| at its RK4 trial.
TAYLOR_RESIDUAL = 1e-7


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
    """One RK4 step of length h: the new (q, dq) and the four stage accelerations (the step's
    continuous extension, ``_dense_crossing``).  ``k1v``: the accelerations at (q, dq), when already
    known (the crossing searches repeat steps from one start)."""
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
    return q1, v1, (k1v, k2v, k3v, k4v)


def _reversed(dq0, dq1, mode):
    """Joints that slid in ``mode`` direction at the start and move backwards at the end."""
    return [i for i in range(len(dq0)) if mode[i] != 0 and dq0[i] * mode[i] > 0.0 and dq1[i] * mode[i] < 0.0]


def _illinois(f, a, fa, b, fb, tol):
    """Root of f between a and b (fa, fb of opposite signs) by Illinois regula falsi: (t, what f(t)
    returned); f returns (value, payload) and the iteration stops at |value| <= tol."""
    for _ in range(CROSSING_ITERATIONS):
        t = (a * fb - b * fa) / (fb - fa)
        ft, payload = f(t)
        if abs(ft) <= tol:
            break
        if ft * fb < 0.0:
            a, fa = b, fb
        else:
            fa *= 0.5
        b, fb = t, ft
    return t, payload


def _bracketed_crossing(q, dq, mode, tau, h, v1, crossing, p, eta_v, mu_c):
    """The closed form's search: the joint whose crossing comes first by linear interpolation, its
    zero found by regula falsi on the step length, one RK4 step per trial.  (t, q, dq, joint)"""
    i = min(crossing, key=lambda j: dq[j] / (dq[j] - v1[j]))
    k1v = accelerations(q, dq, mode, tau, p, eta_v, mu_c)[0]

    def trial(t):
        qc, vc, _ = _rk4(q, dq, mode, tau, t, p, eta_v, mu_c, k1v)
        return vc[i], (qc, vc)

    t, (qc, vc) = _illinois(trial, 0.0, dq[i], h, v1[i], 1e-13 * abs(dq[i]))
    return t, qc, vc, i


def _dense_crossing(q, dq, mode, tau, h, k, crossing, p, eta_v, mu_c):
    """The n-joint path's search (docs/equations.md 2): the earliest root of the reversing velocities
    on the step's continuous extension (no dynamics), one RK4 step to it, and a Taylor step of length
    -dq_i / ddq_i onto the zero.  The Taylor step is taken once the residual is below
    TAYLOR_RESIDUAL |dq_i(0)| (its error is then of second order in the residual) or the step is
    negligible; until then Newton steps on the step length, bisected where they leave the bracket.
    (t, q, dq, joint)"""
    n = len(q)
    # RK4's continuous extension of order 3 (Hairer, Norsett, Wanner, Solving ODEs I, II.6), as a cubic:
    # dq(theta h) = dq + theta h (c1 + theta (c2 + theta c3)), which is the RK4 step at theta = 1
    k23 = [k[1][j] + k[2][j] for j in range(n)]
    c1 = k[0]
    c2 = [-1.5 * k[0][j] + k23[j] - 0.5 * k[3][j] for j in range(n)]
    c3 = [(2.0 / 3.0) * (k[0][j] - k23[j] + k[3][j]) for j in range(n)]

    def root(j):
        def cubic(theta):
            return dq[j] + theta * h * (c1[j] + theta * (c2[j] + theta * c3[j])), None
        end = cubic(1.0)[0]
        return 1.0 if end * dq[j] >= 0.0 else _illinois(cubic, 0.0, dq[j], 1.0, end, 1e-15 * abs(dq[j]))[0]

    roots = {j: root(j) for j in crossing}
    i = min(crossing, key=roots.get)
    lo, hi, t = 0.0, h, roots[i] * h
    for _ in range(CROSSING_ITERATIONS):
        qc, vc, _ = _rk4(q, dq, mode, tau, t, p, eta_v, mu_c, c1)
        theta = t / h
        acc = [c1[j] + theta * (2.0 * c2[j] + 3.0 * theta * c3[j]) for j in range(n)]
        r = vc[i]
        d = -r / acc[i] if acc[i] * dq[i] < 0.0 else None      # Newton's step, where the joint decelerates
        if (d is not None and (abs(r) <= TAYLOR_RESIDUAL * abs(dq[i]) or abs(d) <= 1e-15 * h)) or hi - lo <= 1e-15 * h:
            d = min(max(d or 0.0, -t), h - t)
            qc = [qc[j] + d * (vc[j] + 0.5 * d * acc[j]) for j in range(n)]
            vc = [vc[j] + d * acc[j] for j in range(n)]
            return t + d, qc, vc, i
        if r * dq[i] > 0.0:
            lo = t
        else:
            hi = t
        t = t + d if d is not None and lo < t + d < hi else 0.5 * (lo + hi)
    return t, qc, vc, i


def _substep(q, dq, tau, h, p, eta_v, mu_c):
    dense = getattr(p, "dense_crossings", False)
    remaining = h
    for _ in range(MAX_EVENTS_PER_SUBSTEP):
        mode = settle_modes(q, dq, tau, p, eta_v, mu_c)
        q1, v1, k = _rk4(q, dq, mode, tau, remaining, p, eta_v, mu_c)
        crossing = _reversed(dq, v1, mode)
        if not crossing:
            return q1, v1
        if dense:
            t, qc, vc, i = _dense_crossing(q, dq, mode, tau, remaining, k, crossing, p, eta_v, mu_c)
        else:
            t, qc, vc, i = _bracketed_crossing(q, dq, mode, tau, remaining, v1, crossing, p, eta_v, mu_c)
        vc = list(vc)
        vc[i] = 0.0
        q, dq, remaining = qc, vc, remaining - t
        if remaining <= 0.0:
            return q, dq
    return _rk4(q, dq, settle_modes(q, dq, tau, p, eta_v, mu_c), tau, remaining, p, eta_v, mu_c)[:2]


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
