"""The 2-DOF manipulator of Section 5: M(q), Coriolis vector, G(q) and joint friction (31).

Every formula here is documented, with the paper's number and the resolution of its misprints,
in docs/equations.md.  Sign convention of eq. (2):  M(q) q'' + C(q, q') + G(q) = tau + f,
where f is the disturbance torque that acts on the joints (here: friction, f = -rho(q')).
``ClosedForm`` binds these formulas to one set of parameters as the model interface that plant.py,
ndo.py and control.py call; chain.Chain is the same interface for any serial revolute chain.
"""
import math

from . import linalg, plant_interface

N_JOINTS = plant_interface.N_JOINTS

#: Table 1 of the paper (SI units).  ``g`` is the gravitational acceleration.  These and the
#: friction coefficients are rows of plant_interface, the one table of the plant's variables.
TABLE1 = {v.name: v.start for v in plant_interface.TABLE1}
PARAMETER_UNITS = {v.name: v.unit for v in plant_interface.TABLE1}
PARAMETER_DESCRIPTIONS = {v.name: v.description for v in plant_interface.TABLE1}

#: Friction coefficients of Section 5 (viscous eta_v in N.m.s/rad, Coulomb mu_c in N.m).
FRICTION = {v.name: list(v.start) for v in plant_interface.FRICTION}


def check_parameters(p):
    """Return a list of problems with the physical parameters (empty when they are usable)."""
    return plant_interface.problems(p, plant_interface.TABLE1)


def inertia(q, p):
    """M(q), Section 5 (symmetric positive definite)."""
    c2 = math.cos(q[1])
    m2, l1, l2 = p["m2"], p["l1"], p["l2"]
    m12 = m2 * l2 * l2 + m2 * l1 * l2 * c2
    m11 = (p["m1"] + m2) * l1 * l1 + m2 * l2 * l2 + 2.0 * m2 * l1 * l2 * c2 + p["J1"]
    m22 = m2 * l2 * l2 + p["J2"]
    return [[m11, m12], [m12, m22]]


def coriolis(q, dq, p):
    """Centrifugal/Coriolis vector derived from M(q) by the Lagrange equations.

    The printed vector of Section 5 swaps dq1^2 and dq2^2; it violates energy conservation
    (docs/equations.md, R6).
    """
    h = p["m2"] * p["l1"] * p["l2"] * math.sin(q[1])
    return [-h * (2.0 * dq[0] * dq[1] + dq[1] * dq[1]), h * dq[0] * dq[0]]


def gravity(q, p):
    """G(q) for point masses m1, m2 at the link tips, angles from the horizontal (not printed, R7)."""
    g2 = p["m2"] * p["g"] * p["l2"] * math.cos(q[0] + q[1])
    return [(p["m1"] + p["m2"]) * p["g"] * p["l1"] * math.cos(q[0]) + g2, g2]


def potential_energy(q, p):
    """Potential energy whose gradient is G(q)."""
    return ((p["m1"] + p["m2"]) * p["g"] * p["l1"] * math.sin(q[0])
            + p["m2"] * p["g"] * p["l2"] * math.sin(q[0] + q[1]))


def kinetic_energy(q, dq, p):
    m = inertia(q, p)
    return 0.5 * sum(dq[i] * m[i][j] * dq[j] for i in range(2) for j in range(2))


def sliding_friction(dq, direction, eta_v, mu_c):
    """Friction torque acting on the joints, -rho of eq. (31), for the given sliding directions (+1/-1).

    The direction is the sign of the velocity, held by the plant's stick-slip logic so that the
    Coulomb term does not chatter at velocity reversals (docs/equations.md, R9).
    """
    return [-e * v - m * s for v, s, e, m in zip(dq, direction, eta_v, mu_c)]


class ClosedForm:
    """The model interface (as chain.Chain) over the closed-form formulas and Table 1 parameters ``p``.

    Each method performs the operations the formulas did before the interface existed, in the same
    order, so that the 2-DOF FMUs keep their results to the bit (tests/test_bit_identical.py).
    """

    #: plant.py keeps the regula falsi crossing search the golden results were computed with.
    dense_crossings = False

    def __init__(self, p):
        self.p = p

    def inertia(self, q):
        return inertia(q, self.p)

    def coriolis(self, q, dq):
        return coriolis(q, dq, self.p)

    def gravity(self, q):
        return gravity(q, self.p)

    def bias(self, q, dq):
        """C + G."""
        c, g = coriolis(q, dq, self.p), gravity(q, self.p)
        return [c[i] + g[i] for i in range(len(c))]

    def mass_and_rest(self, q, dq, tau):
        """M and tau - C - G."""
        m, c, g = inertia(q, self.p), coriolis(q, dq, self.p), gravity(q, self.p)
        return m, [tau[i] - c[i] - g[i] for i in range(len(q))]

    solve = staticmethod(linalg.solve)
    inverse = staticmethod(linalg.inverse)


def model(p):
    """The dynamics to use: ``p`` itself when it is a model (chain.Chain, ClosedForm), else the closed
    form with the Table 1 parameters ``p``."""
    return ClosedForm(p) if isinstance(p, dict) else p


def bind(chain, slave):
    """The model an FMU steps with: its bundled ``chain`` (chain.Chain), or else the closed form with
    the Table 1 parameters that are attributes of ``slave``."""
    return chain or ClosedForm({name: getattr(slave, name) for name in TABLE1})
