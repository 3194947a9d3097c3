"""Dynamics of a serial chain of revolute joints, in plain Python (no numpy inside an FMU).

The chain is the normalized form that fmus/arms.py makes from an arm description (DH standard or
modified) or a URDF: joint i turns body i about its own z axis by q_i, relative to body i-1 (the
base for i = 1) through a fixed rotation E_i and offset p_i, so body i's orientation in its parent
is R_i = E_i Rz(q_i).  Each body has a mass m, a centre of mass c and an inertia tensor about c
(body coordinates); each joint a reflected motor inertia J_m (added to M's diagonal), viscous and
Coulomb friction.  docs/equations.md section 9 gives the equations:

  rnea     recursive Newton-Euler: tau = M ddq + C(q, dq) dq + G(q) (+ J_m ddq), any of the terms
  crba     composite-rigid-body algorithm: M(q)
  cholesky, cho_solve, cho_inverse   M = L L^T: forward dynamics and M^-1 without pivoting

M(q) and C(q, dq) dq + G(q), which the FMUs evaluate at every RK4 stage, run as straight-line code
that specialized.py traces from rnea and crba for the arm at hand (the same numbers, fewer operations).

``Chain`` offers the model interface of plant.py, ndo.py and control.py (inertia, bias, coriolis,
gravity, mass_and_rest, solve, inverse); arm.ClosedForm is the same interface for the 2-DOF arm.
"""
import json
import math
import os

from . import specialized

#: The file, in an FMU's resources folder, that holds the normalized arm of an arm build.
ARM_FILE = "arm.json"


class Chain:
    """A serial revolute chain from its normalized description (a dict, see fmus/arms.py)."""

    #: plant.py locates velocity reversals on the RK4 step's continuous extension (docs/equations.md 2).
    dense_crossings = True

    def __init__(self, description):
        joints = description["joints"]
        self.n = len(joints)
        self.name = description.get("name", "arm")
        self.joint_names = [j["name"] for j in joints]
        self.gravity_vector = tuple(float(x) for x in description["gravity"])
        self.motor = [float(j["motor_inertia"]) for j in joints]
        self.viscous = [float(j["viscous"]) for j in joints]
        self.coulomb = [float(j["coulomb"]) for j in joints]
        self._fixed, self._body = [], []
        for j in joints:
            e = [float(x) for row in j["rotation"] for x in row]
            self._fixed.append((e, tuple(float(x) for x in j["translation"])))
            m, c, ic = float(j["mass"]), [float(x) for x in j["com"]], j["inertia"]
            cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
            io = [[float(ic[a][b]) + m * ((cc if a == b else 0.0) - c[a] * c[b]) for b in range(3)] for a in range(3)]
            # mass, first moment h = m c, inertia about the body origin (xx, yy, zz, xy, xz, yz)
            self._body.append((m, m * c[0], m * c[1], m * c[2],
                               io[0][0], io[1][1], io[2][2], io[0][1], io[0][2], io[1][2]))
        self._cache = (None, None)
        self._state = [None, None, None, None]
        self._inertia, self._bias, self._mass_and_bias = self._specialized()

    def _specialized(self):
        """inertia(q), bias(q, dq) and mass_and_bias(q, dq): crba and rnea traced for this arm (specialized.py)."""
        n = self.n

        def inertia(q, cos, sin):
            return self.crba(q, self._turned([(cos(x), sin(x)) for x in q]))

        def bias(q, dq, cos, sin):
            return self.rnea(q, dq, None, rot=self._turned([(cos(x), sin(x)) for x in q]))

        def both(q, dq, cos, sin):
            rot = self._turned([(cos(x), sin(x)) for x in q])
            return self.crba(q, rot), self.rnea(q, dq, None, rot=rot)

        return (specialized.compile_function("inertia", {"q": n}, inertia),
                specialized.compile_function("bias", {"q": n, "dq": n}, bias),
                specialized.compile_function("mass_and_bias", {"q": n, "dq": n}, both))

    # --- kinematics --------------------------------------------------------------------------
    def rotations(self, q):
        """R_i = E_i Rz(q_i) as 9 floats, row by row (the last q's are kept: one evaluation per state)."""
        key = tuple(q)
        if self._cache[0] == key:
            return self._cache[1]
        rot = self._turned([(math.cos(qi), math.sin(qi)) for qi in key])
        self._cache = (key, rot)
        return rot

    def _turned(self, trig):
        """E_i Rz(q_i) from (cos q_i, sin q_i)."""
        rot = []
        for (e, _), (c, s) in zip(self._fixed, trig):
            e00, e01, e02, e10, e11, e12, e20, e21, e22 = e
            rot.append((c * e00 + s * e01, c * e01 - s * e00, e02,
                        c * e10 + s * e11, c * e11 - s * e10, e12,
                        c * e20 + s * e21, c * e21 - s * e20, e22))
        return rot

    # --- recursive Newton-Euler ----------------------------------------------------------------
    def rnea(self, q, dq, ddq, gravity=True, rot=None):
        """Joint torques M(q) ddq + C(q, dq) dq + [G(q)] + J_m ddq (dq or ddq None: zero; ``rot``: the
        rotations of q, when known)."""
        n = self.n
        rot = rot or self.rotations(q)
        zero = [0.0] * n
        dq, ddq = dq or zero, ddq or zero
        gx, gy, gz = self.gravity_vector if gravity else (0.0, 0.0, 0.0)
        w0 = w1 = w2 = v0 = v1 = v2 = 0.0          # angular velocity and acceleration of the parent
        a0, a1, a2 = -gx, -gy, -gz                  # acceleration of the parent's origin (gravity as a lift)
        forces = []
        for i in range(n):
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot[i]
            px, py, pz = self._fixed[i][1]
            t0, t1, t2 = w1 * pz - w2 * py, w2 * px - w0 * pz, w0 * py - w1 * px
            b0 = a0 + v1 * pz - v2 * py + w1 * t2 - w2 * t1
            b1 = a1 + v2 * px - v0 * pz + w2 * t0 - w0 * t2
            b2 = a2 + v0 * py - v1 * px + w0 * t1 - w1 * t0
            a0, a1, a2 = (r00 * b0 + r10 * b1 + r20 * b2, r01 * b0 + r11 * b1 + r21 * b2,
                          r02 * b0 + r12 * b1 + r22 * b2)
            u0, u1, u2 = (r00 * w0 + r10 * w1 + r20 * w2, r01 * w0 + r11 * w1 + r21 * w2,
                          r02 * w0 + r12 * w1 + r22 * w2)
            x0, x1, x2 = (r00 * v0 + r10 * v1 + r20 * v2, r01 * v0 + r11 * v1 + r21 * v2,
                          r02 * v0 + r12 * v1 + r22 * v2)
            qd = dq[i]
            w0, w1, w2 = u0, u1, u2 + qd
            v0, v1, v2 = x0 + u1 * qd, x1 - u0 * qd, x2 + ddq[i]
            m, hx, hy, hz, ixx, iyy, izz, ixy, ixz, iyz = self._body[i]
            s0, s1, s2 = w1 * hz - w2 * hy, w2 * hx - w0 * hz, w0 * hy - w1 * hx
            l0, l1, l2 = ixx * w0 + ixy * w1 + ixz * w2, ixy * w0 + iyy * w1 + iyz * w2, ixz * w0 + iyz * w1 + izz * w2
            forces.append((m * a0 + v1 * hz - v2 * hy + w1 * s2 - w2 * s1,
                           m * a1 + v2 * hx - v0 * hz + w2 * s0 - w0 * s2,
                           m * a2 + v0 * hy - v1 * hx + w0 * s1 - w1 * s0,
                           ixx * v0 + ixy * v1 + ixz * v2 + w1 * l2 - w2 * l1 + hy * a2 - hz * a1,
                           ixy * v0 + iyy * v1 + iyz * v2 + w2 * l0 - w0 * l2 + hz * a0 - hx * a2,
                           ixz * v0 + iyz * v1 + izz * v2 + w0 * l1 - w1 * l0 + hx * a1 - hy * a0))
        tau = [0.0] * n
        f0, f1, f2, n0, n1, n2 = forces[n - 1]
        tau[n - 1] = n2 + self.motor[n - 1] * ddq[n - 1]
        for i in range(n - 2, -1, -1):
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot[i + 1]
            px, py, pz = self._fixed[i + 1][1]
            g0, g1, g2 = r00 * f0 + r01 * f1 + r02 * f2, r10 * f0 + r11 * f1 + r12 * f2, r20 * f0 + r21 * f1 + r22 * f2
            F0, F1, F2, N0, N1, N2 = forces[i]
            n0, n1, n2 = (N0 + r00 * n0 + r01 * n1 + r02 * n2 + py * g2 - pz * g1,
                          N1 + r10 * n0 + r11 * n1 + r12 * n2 + pz * g0 - px * g2,
                          N2 + r20 * n0 + r21 * n1 + r22 * n2 + px * g1 - py * g0)
            f0, f1, f2 = F0 + g0, F1 + g1, F2 + g2
            tau[i] = n2 + self.motor[i] * ddq[i]
        return tau

    # --- composite rigid body --------------------------------------------------------------------
    def crba(self, q, rot=None):
        """M(q) by the composite-rigid-body algorithm, reflected motor inertias on the diagonal."""
        n = self.n
        rot = rot or self.rotations(q)
        m, hx, hy, hz, ixx, iyy, izz, ixy, ixz, iyz = self._body[n - 1]
        columns = [None] * n                        # per composite: what its column of M needs
        columns[n - 1] = (hx, hy, izz, ixz, iyz)
        for i in range(n - 1, 0, -1):               # composite i (locals) into body i-1, plus body i-1
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot[i]
            px, py, pz = self._fixed[i][1]
            y0, y1, y2 = r00 * hx + r01 * hy + r02 * hz, r10 * hx + r11 * hy + r12 * hz, r20 * hx + r21 * hy + r22 * hz
            t00, t01, t02 = r00 * ixx + r01 * ixy + r02 * ixz, r00 * ixy + r01 * iyy + r02 * iyz, r00 * ixz + r01 * iyz + r02 * izz
            t10, t11, t12 = r10 * ixx + r11 * ixy + r12 * ixz, r10 * ixy + r11 * iyy + r12 * iyz, r10 * ixz + r11 * iyz + r12 * izz
            t20, t21, t22 = r20 * ixx + r21 * ixy + r22 * ixz, r20 * ixy + r21 * iyy + r22 * iyz, r20 * ixz + r21 * iyz + r22 * izz
            diag = m * (px * px + py * py + pz * pz) + 2.0 * (px * y0 + py * y1 + pz * y2)
            bm, bhx, bhy, bhz, bxx, byy, bzz, bxy, bxz, byz = self._body[i - 1]
            # R I R^T + m (|p|^2 1 - p p^T) + 2 (p.y) 1 - y p^T - p y^T, with y = R h (docs/equations.md 9)
            ixx = bxx + (t00 * r00 + t01 * r01 + t02 * r02 + diag - m * px * px - 2.0 * px * y0)
            iyy = byy + (t10 * r10 + t11 * r11 + t12 * r12 + diag - m * py * py - 2.0 * py * y1)
            izz = bzz + (t20 * r20 + t21 * r21 + t22 * r22 + diag - m * pz * pz - 2.0 * pz * y2)
            ixy = bxy + (t00 * r10 + t01 * r11 + t02 * r12 - m * px * py - px * y1 - py * y0)
            ixz = bxz + (t00 * r20 + t01 * r21 + t02 * r22 - m * px * pz - px * y2 - pz * y0)
            iyz = byz + (t10 * r20 + t11 * r21 + t12 * r22 - m * py * pz - py * y2 - pz * y1)
            hx, hy, hz = bhx + (y0 + m * px), bhy + (y1 + m * py), bhz + (y2 + m * pz)
            m = bm + m
            columns[i - 1] = (hx, hy, izz, ixz, iyz)
        mm = [[0.0] * n for _ in range(n)]
        for j in range(n):
            hx, hy, izz, ixz, iyz = columns[j]
            f0, f1, f2, n0, n1, n2 = -hy, hx, 0.0, ixz, iyz, izz   # z x h and I z: unit acceleration of joint j
            mm[j][j] = n2 + self.motor[j]
            for i in range(j - 1, -1, -1):
                r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot[i + 1]
                px, py, pz = self._fixed[i + 1][1]
                g0, g1, g2 = r00 * f0 + r01 * f1 + r02 * f2, r10 * f0 + r11 * f1 + r12 * f2, r20 * f0 + r21 * f1 + r22 * f2
                n0, n1, n2 = (r00 * n0 + r01 * n1 + r02 * n2 + py * g2 - pz * g1,
                              r10 * n0 + r11 * n1 + r12 * n2 + pz * g0 - px * g2,
                              r20 * n0 + r21 * n1 + r22 * n2 + px * g1 - py * g0)
                f0, f1, f2 = g0, g1, g2
                mm[i][j] = mm[j][i] = n2
        return mm

    # --- the model interface of plant, ndo and control -------------------------------------------
    def inertia(self, q):
        """M(q) (crba, specialized)."""
        return self._inertia(q)

    def bias(self, q, dq):
        """C(q, dq) dq + G(q) (rnea, specialized)."""
        return self._bias(q, dq)

    def coriolis(self, q, dq):
        return self.rnea(q, dq, None, gravity=False)

    def gravity(self, q):
        return self.rnea(q, None, None)

    def inverse_dynamics(self, q, dq, ddq):
        return self.rnea(q, dq, ddq)

    def mass_and_rest(self, q, dq, tau):
        """M(q) and tau - C(q, dq) dq - G(q): what forward dynamics solves M ddq = rest + f with.

        M and C dq + G of the last state are kept (with M's Cholesky factor, once ``solve`` made it):
        the plant asks for one state several times (mode selection, the first RK4 stage, the end of a
        step and the start of the next), with different torques."""
        key = (tuple(q), tuple(dq))
        if self._state[0] != key:
            self._state = [key, *self._mass_and_bias(q, dq), None]
        m, h = self._state[1], self._state[2]
        return m, [t - x for t, x in zip(tau, h)]

    def solve(self, a, b):
        """x with a x = b (a symmetric positive definite); M of the last state reuses its factor."""
        if a is self._state[1]:
            if self._state[3] is None:
                self._state[3] = cholesky(a)
            return cho_solve(self._state[3], b)
        return cho_solve(cholesky(a), b)

    @staticmethod
    def inverse(a):
        return cho_inverse(cholesky(a))

    def kinetic_energy(self, q, dq):
        m = self.inertia(q)
        return 0.5 * sum(dq[i] * m[i][j] * dq[j] for i in range(self.n) for j in range(self.n))


def bundled(resources):
    """The Chain of an FMU built for an arm (its resources hold ARM_FILE), or None (the paper's arm)."""
    path = os.path.join(resources or "", ARM_FILE)
    if not resources or not os.path.exists(path):
        return None
    with open(path, encoding="utf-8") as fh:
        return Chain(json.load(fh))


# --- Cholesky ---------------------------------------------------------------------------------------
def cholesky(a):
    """Lower-triangular L with L L^T = a, for a symmetric positive definite a (ZeroDivisionError if not)."""
    n = len(a)
    low = [[0.0] * n for _ in range(n)]
    for j in range(n):
        lj = low[j]
        s = a[j][j]
        for k in range(j):
            s -= lj[k] * lj[k]
        if not s > 0.0:
            raise ZeroDivisionError("matrix not positive definite")
        d = math.sqrt(s)
        lj[j] = d
        for i in range(j + 1, n):
            li = low[i]
            s = a[i][j]
            for k in range(j):
                s -= li[k] * lj[k]
            li[j] = s / d
    return low


def cho_solve(low, b):
    """x with L L^T x = b."""
    n = len(b)
    y = list(b)
    for i in range(n):
        li = low[i]
        s = y[i]
        for k in range(i):
            s -= li[k] * y[k]
        y[i] = s / li[i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= low[k][i] * y[k]
        y[i] = s / low[i][i]
    return y


def cho_inverse(low):
    """(L L^T)^-1 = W^T W with W = L^-1 (lower triangular): a third of the products of n solves."""
    n = len(low)
    w = [[0.0] * n for _ in range(n)]
    for j in range(n):
        w[j][j] = 1.0 / low[j][j]
        for i in range(j + 1, n):
            li = low[i]
            s = 0.0
            for k in range(j, i):
                s -= li[k] * w[k][j]
            w[i][j] = s / li[i]
    inv = [[0.0] * n for _ in range(n)]
    for i in range(n):
        below = w[i:]
        for j in range(i + 1):
            s = 0.0
            for row in below:
                s += row[i] * row[j]
            inv[i][j] = inv[j][i] = s
    return inv
