"""Rigid transforms for the arm importers (host side, numpy): 4x4 homogeneous matrices, and one
joint with its body in the normalized form of fmus/arms.py."""
import math

import numpy as np


def cos_sin(angle):
    """cos and sin of an angle, with an exact 0 at quarter turns: cos(pi/2) is 6e-17 in floating point
    (pi/2 is not exactly representable), while a DH alpha of 90 degrees means the zero that the arm's
    specialized code (fmus/shared/specialized.py) then drops."""
    c, s = math.cos(angle), math.sin(angle)
    return (0.0 if abs(c) < QUARTER_TURN_ZERO else c), (0.0 if abs(s) < QUARTER_TURN_ZERO else s)


#: |cos| or |sin| below this is a quarter turn's rounding error (cos(pi/2) = 6.1e-17, sin(pi) = 1.2e-16).
QUARTER_TURN_ZERO = 1e-15


def rot_x(angle):
    c, s = cos_sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle):
    c, s = cos_sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transform(rotation=None, translation=(0.0, 0.0, 0.0)):
    t = np.eye(4)
    if rotation is not None:
        t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def body(name, fixed, mass, com, inertia, motor=0.0, viscous=0.0, coulomb=0.0):
    """One joint and its body in the normalized form (``fixed``: 4x4 from the parent body)."""
    return {"name": name, "rotation": fixed[:3, :3].tolist(), "translation": fixed[:3, 3].tolist(),
            "mass": float(mass), "com": [float(x) for x in com], "inertia": np.asarray(inertia, float).tolist(),
            "motor_inertia": float(motor), "viscous": float(viscous), "coulomb": float(coulomb)}
