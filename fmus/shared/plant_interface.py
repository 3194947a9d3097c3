"""The plant's variables, in one table: names, value references, units, defaults, descriptions, checks.

The Python plant FMU (fmus/plant) registers its variables from this table, and fmus/build_native.py
writes the native plant's modelDescription variables and generates its C header (value
references, defaults, parameter checks) from it, so the two plants cannot drift apart.
Value references are positions in the table, vector elements one after another: pythonfmu numbers
variables in the order they are registered.  Table 1 of the paper and the friction of Section 5
are rows here (arm.TABLE1 and arm.FRICTION read them).  No imports from this package: the build
reads this module without pythonfmu.
"""
import math
from collections import namedtuple

N_JOINTS = 2

#: One variable.  ``joints``: one element per joint (name[1], name[2]), else a scalar; ``start``: the
#: start value (for a vector a tuple, one per joint; None for outputs); ``check``: a key of CHECKS, or None.
Variable = namedtuple("Variable", "name causality type joints unit start check description")

#: How a parameter must be: the words of the message -> (the Python test, the same test in C of ``{x}``).
CHECKS = {
    "> 0": (lambda x: x > 0.0, "{x} > 0.0"),
    ">= 0": (lambda x: x >= 0.0, "{x} >= 0.0"),
    ">= 1": (lambda x: x >= 1, "{x} >= 1"),
    "finite": (math.isfinite, "isfinite({x})"),
}

SIGNALS = (
    Variable("tau", "input", "Real", True, "N.m", (0.0, 0.0), None, "applied joint torque"),
    Variable("q", "output", "Real", True, "rad", None, None, "joint angle"),
    Variable("dq", "output", "Real", True, "rad/s", None, None, "joint angular velocity"),
    Variable("tau_f", "output", "Real", True, "N.m", None, None,
             "friction torque acting on the joint at the end of the last step (f of eq. 2; -rho of eq. 31)"),
)

#: Table 1 of the paper (SI units); the observer and the controller use it as their nominal model.
TABLE1 = (
    Variable("m1", "parameter", "Real", False, "kg", 0.5, "> 0", "mass of link 1"),
    Variable("m2", "parameter", "Real", False, "kg", 1.5, "> 0", "mass of link 2"),
    Variable("l1", "parameter", "Real", False, "m", 1.0, "> 0", "length of link 1"),
    Variable("l2", "parameter", "Real", False, "m", 0.8, "> 0", "length of link 2"),
    Variable("J1", "parameter", "Real", False, "kg.m2", 5.0, ">= 0", "moment of inertia of link 1"),
    Variable("J2", "parameter", "Real", False, "kg.m2", 5.0, ">= 0", "moment of inertia of link 2"),
    Variable("g", "parameter", "Real", False, "m/s2", 9.81, ">= 0", "acceleration due to gravity"),
)

#: The joint friction of Section 5, eq. (31).
FRICTION = (
    Variable("eta_v", "parameter", "Real", True, "N.m.s/rad", (0.5, 0.5), ">= 0", "viscous friction coefficient (31)"),
    Variable("mu_c", "parameter", "Real", True, "N.m", (10.0, 10.0), ">= 0",
             "Coulomb friction torque (31), also the break-away torque"),
)

INITIAL_STATE_AND_SOLVER = (
    Variable("q0", "parameter", "Real", True, "rad", (0.5, 0.5), "finite", "initial joint angle"),
    Variable("dq0", "parameter", "Real", True, "rad/s", (0.0, 0.0), "finite", "initial joint angular velocity"),
    Variable("n_substeps", "parameter", "Integer", False, None, 1, ">= 1", "RK4 sub-steps per communication step"),
)

#: Every variable of the plant, in value-reference order.
VARIABLES = SIGNALS + TABLE1 + FRICTION + INITIAL_STATE_AND_SOLVER
PARAMETERS = TABLE1 + FRICTION + INITIAL_STATE_AND_SOLVER
#: The plant of an arm description (fmus/arms.py): its model is the bundled arm, so no Table 1.
CHAIN_VARIABLES = SIGNALS + FRICTION + INITIAL_STATE_AND_SOLVER
CHAIN_PARAMETERS = FRICTION + INITIAL_STATE_AND_SOLVER

#: One scalar FMI variable: an element of ``variable`` (``index`` None for a scalar), with its value
#: reference, its own description and start value, and its name in messages.
Scalar = namedtuple("Scalar", "name vr index variable description start label")


def scalars(table=VARIABLES, joints=N_JOINTS):
    """The scalar variables of ``table`` for ``joints`` joints, numbered in order: their value references.

    A vector's elements are name[1], name[2], ..., described "<description>, joint i".  Table 1
    parameters are called "parameter m1" in messages, as the observer and the controller call them.
    """
    vr = 0
    for v in table:
        for index in range(joints) if v.joints else [None]:
            if index is None:
                yield Scalar(v.name, vr, None, v, v.description, v.start,
                             f"parameter {v.name}" if v in TABLE1 else v.name)
            else:
                name = f"{v.name}[{index + 1}]"
                yield Scalar(name, vr, index, v, f"{v.description}, joint {index + 1}",
                             None if v.start is None or index >= len(v.start) else v.start[index], name)
            vr += 1


def problems(values, variables=PARAMETERS, joints=N_JOINTS):
    """What is wrong with the parameter values {name: value, or a list per joint} of ``variables``:
    one message per bad element, in table order (empty when they are usable)."""
    found = []
    for s in scalars(joints=joints):
        if s.variable in variables and s.variable.check:
            value = values[s.variable.name] if s.index is None else values[s.variable.name][s.index]
            if not CHECKS[s.variable.check][0](value):
                found.append(f"{s.label} = {value!r} must be {s.variable.check}")
    return found
