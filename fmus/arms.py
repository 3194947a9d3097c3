"""Arm descriptions: a JSON file (Denavit-Hartenberg, schema fmus/schema/arm.schema.json) or a URDF
(fmus/urdf.py), made into the normalized chain that the FMUs bundle and chain.Chain runs.

Normalized form (docs/equations.md section 9): joint i turns body i about the body's z axis;
``rotation`` E_i and ``translation`` p_i place the unturned body i in body i-1 (the base for the
first joint); ``mass``, ``com`` and ``inertia`` (about the centre of mass) are in body i's frame.
``load`` reports every problem of a file at once (ConfigError, exit code 2), each with its JSON
path; ``digest`` is the content hash that the arm's FMUs are cached by.
"""
import hashlib
import json
import math
from pathlib import Path

import numpy as np

from cosim.description import bounded
from cosim.description.config import read_json, schema_problems
from cosim.description.jsonfile import MAX_FILE_BYTES
from cosim.errors import ConfigError

from .frames import body, rot_x, rot_z, transform

SCHEMA_PATH = Path(__file__).resolve().parent / "schema" / "arm.schema.json"
#: Joint angles at which M(q) must be positive definite (besides q = 0): a fixed, reproducible sample.
_SAMPLES = 16
#: Most moving joints of an arm: chain.Chain's generated code, and the time and memory of --validate, grow as n^2
#: and faster (an arm of 10^4 joints ran --validate past 180 s and 9 GB).
MAX_JOINTS = 100


def _too_many(n):
    return [f"$.joints: {n} moving joints, more than the {MAX_JOINTS} an arm may have (the dynamics' code, memory "
            f"and time grow as n^2 and faster)"] if n > MAX_JOINTS else []


def load(path):
    """The normalized chain of an arm description (.json) or a URDF (.urdf); ConfigError with every problem."""
    path = Path(path)
    if path.suffix.lower() == ".urdf":
        from . import urdf

        normalized, problems = urdf.read(path, _too_many)
    else:
        try:
            bounded.check_file(path, MAX_FILE_BYTES)     # a FIFO would block read_json's open
        except ValueError as exc:
            raise ConfigError(f"{path}: 1 problem(s) in the arm description", [str(exc)]) from None
        except OSError:
            pass                                         # read_json says why it cannot be read
        data, problems = read_json(path, "arm description")
        joints = data.get("joints") if isinstance(data, dict) else None
        too_many = _too_many(len(joints)) if isinstance(joints, list) else []
        problems += too_many or schema_problems(data, json.loads(SCHEMA_PATH.read_text(encoding="utf-8")))
        normalized = None if problems else from_dh(data)
    if normalized is not None:
        problems += physical_problems(normalized)
    if problems:
        raise ConfigError(f"{path}: {len(problems)} problem(s) in the arm description", problems)
    return normalized


def digest(normalized):
    """Content hash of a normalized chain (its canonical JSON)."""
    return hashlib.sha256(json.dumps(normalized, sort_keys=True).encode()).hexdigest()


def inertia_matrix(values):
    """The symmetric tensor of {"xx", "yy", "zz", "xy", "xz", "yz"} (products default 0)."""
    g = {k: float(values.get(k, 0.0)) for k in ("xx", "yy", "zz", "xy", "xz", "yz")}
    return np.array([[g["xx"], g["xy"], g["xz"]], [g["xy"], g["yy"], g["yz"]], [g["xz"], g["yz"], g["zz"]]])


def from_dh(data):
    """Normalize a checked DH description.

    Standard: body i is frame i-1 turned by theta_i; frame i = body i . Tz(d) Tx(a) Rx(alpha), so the
    link's parameters (given in frame i) move into body i through that transform, and the next
    joint's fixed transform starts with it.  Modified: body i is frame i itself, reached from frame
    i-1 by Rx(alpha) Tx(a) Tz(d) Rz(offset) before the joint turns it.
    """
    joints, out = data["joints"], []
    distal = np.eye(4)                      # standard DH: frame i-1 in body i-1 (identity for the base)
    for i, j in enumerate(joints):
        offset = transform(rot_z(j.get("offset", 0.0)))
        ic = inertia_matrix(j.get("inertia", {}))
        com = np.array(j.get("com", [0.0, 0.0, 0.0]), float)
        if data["dh"] == "standard":
            fixed = distal @ offset
            distal = transform(None, (0.0, 0.0, j["d"])) @ transform(None, (j["a"], 0.0, 0.0)) @ transform(
                rot_x(j["alpha"]))
            rd = distal[:3, :3]
            com, ic = rd @ com + distal[:3, 3], rd @ ic @ rd.T
        else:
            fixed = (transform(rot_x(j["alpha"])) @ transform(None, (j["a"], 0.0, 0.0))
                     @ transform(None, (0.0, 0.0, j["d"])) @ offset)
        out.append(body(j.get("name", f"joint{i + 1}"), fixed, j["mass"], com, ic, j.get("motor_inertia", 0.0),
                        j.get("viscous", 0.0), j.get("coulomb", 0.0)))
    return {"name": data["name"], "source": data.get("source", ""), "gravity": [float(g) for g in data["gravity"]],
            "joints": out}


# --- physical checks -------------------------------------------------------------------------
#: Largest magnitude of an arm's numbers (SI units): beyond it the dynamics overflow (1e200 m: inf, then NaN).
MAX_MAGNITUDE = 1e9


def magnitude_problems(normalized):
    """Numbers of the normalized chain (lengths, masses, inertias, friction) that are not finite or beyond
    +-MAX_MAGNITUDE; the rotations are unit by construction."""
    problems = []
    for i, j in enumerate(normalized["joints"]):
        for key in ("translation", "mass", "com", "inertia", "motor_inertia", "viscous", "coulomb"):
            values = np.ravel(np.asarray(j[key], float))
            if not np.all(np.abs(values) <= MAX_MAGNITUDE):       # NaN fails too
                problems.append(f"joint {i + 1} ({j['name']}): its {key.replace('_', ' ')} {values.tolist()} is "
                                f"beyond +-{MAX_MAGNITUDE:g} (SI units: m, kg, kg.m2, N.m.s, N.m); check the units")
    return problems


def physical_problems(normalized):
    """Inertia tensors with a negative principal moment, and an M(q) that is not positive definite (a
    joint that moves no inertia).  The triangle inequality of the moments is not required: published
    sets such as the PUMA 560's give only the moments that enter the dynamics."""
    from .shared import chain

    problems = magnitude_problems(normalized)
    if problems:
        return problems
    for i, j in enumerate(normalized["joints"]):
        moments = np.linalg.eigvalsh(np.array(j["inertia"]))
        scale = max(1e-12, float(np.max(np.abs(moments))))
        if moments[0] < -1e-9 * scale:
            problems.append(f"joint {i + 1} ({j['name']}): the inertia tensor's principal moments "
                            f"{', '.join(f'{m:.6g}' for m in moments)} kg.m2 must be >= 0")
    if problems:
        return problems
    arm = chain.Chain(normalized)
    rng = np.random.default_rng(0)
    for q in [np.zeros(arm.n)] + [rng.uniform(-math.pi, math.pi, arm.n) for _ in range(_SAMPLES)]:
        m = np.array(arm.inertia(list(q)))
        if np.min(np.linalg.eigvalsh(m)) <= 1e-12 * max(1.0, float(np.max(np.abs(m)))):
            stuck = [k + 1 for k in range(arm.n) if m[k, k] <= 1e-12 * max(1.0, float(np.max(np.abs(m))))]
            problems.append(f"M(q) is not positive definite at q = {np.round(q, 3).tolist()}"
                            + (f": joint(s) {stuck} move no inertia; give a later link a mass or inertia, or the "
                               f"joint a motor_inertia" if stuck else
                               ": the joint axes are dependent there; check the DH parameters"))
            break
    return problems
