"""Rigid transforms for the arm importers (host side, numpy): 4x4 homogeneous matrices, and one
joint with its body in the normalized form of fmus/arms.py."""
import math

import numpy as np


def rot_x(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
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
