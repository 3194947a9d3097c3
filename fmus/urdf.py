"""URDF import for serial chains of revolute joints, into the normalized chain of fmus/arms.py.

Read: every ``<joint>``'s ``<origin xyz rpy>``, ``<axis>``, ``<parent>``/``<child>`` and
``<dynamics damping friction>`` (viscous and Coulomb friction), every ``<link>``'s ``<inertial>``
(``<origin>``, ``<mass>``, ``<inertia>``).  ``revolute`` and ``continuous`` joints move; a ``fixed``
joint welds its child to its parent (masses and inertias are lumped).  Limits, visuals, collisions,
materials, transmissions and gazebo tags are ignored (the plant has no joint stops); the gravity is
-9.81 m/s2 along the root link's z axis and no joint has motor inertia (URDF has neither).
Anything else (prismatic, floating or planar joints, mimic joints, a link with two parents, a
branching tree, no moving joint) is a problem naming the element; every problem is reported.

The parser is the standard library's, hardened as for untrusted input: a document with a DOCTYPE
(a DTD, hence entity declarations, external or internal) is refused before anything is expanded.
"""
import math
from collections import Counter

import numpy as np

from cosim.description import bounded

from .frames import body, cos_sin, transform

GRAVITY = [0.0, 0.0, -9.81]
MOVING = ("revolute", "continuous")
MAX_BYTES = bounded.MAX_XML_BYTES


def parse(path):
    """The root element of a URDF file; ValueError for a file that is not regular or is over MAX_BYTES (both
    known before it is read), or XML that is malformed or declares a DTD (cosim.description.bounded)."""
    return bounded.parse_xml(bounded.read_bytes(path, MAX_BYTES))


def _vector(element, attribute, default, where, problems):
    text = element.get(attribute) if element is not None else None
    if text is None:
        return np.array(default, float)
    try:
        values = [float(x) for x in text.split()]
    except ValueError:
        values = []
    if len(values) != len(default) or not all(math.isfinite(v) for v in values):
        problems.append(f"{where}: {attribute}=\"{text}\" must be {len(default)} finite numbers")
        return np.array(default, float)
    return np.array(values)


def _origin(element, where, problems):
    """The 4x4 transform of an <origin xyz rpy> child (identity when absent); rpy is fixed-axis x, y, z."""
    origin = element.find("origin")
    xyz = _vector(origin, "xyz", (0.0, 0.0, 0.0), f"{where} <origin>", problems)
    r, p, y = _vector(origin, "rpy", (0.0, 0.0, 0.0), f"{where} <origin>", problems)
    (cr, sr), (cp, sp), (cy, sy) = cos_sin(r), cos_sin(p), cos_sin(y)
    rotation = np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                         [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                         [-sp, cp * sr, cp * cr]])
    return transform(rotation, xyz)


def _inertial(link, problems):
    """(mass, centre of mass, inertia about it) of a <link> in the link's frame."""
    where = f"<link name=\"{link.get('name')}\">"
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    frame = _origin(inertial, f"{where} <inertial>", problems)
    mass_el, inertia_el = inertial.find("mass"), inertial.find("inertia")
    mass = _vector(mass_el, "value", (0.0,), f"{where} <mass>", problems)[0]
    if mass < 0.0:
        problems.append(f"{where} <mass value=\"{mass}\">: a mass must be >= 0")
    values = {k: _vector(inertia_el, k, (0.0,), f"{where} <inertia>", problems)[0]
              for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
    local = np.array([[values["ixx"], values["ixy"], values["ixz"]], [values["ixy"], values["iyy"], values["iyz"]],
                      [values["ixz"], values["iyz"], values["izz"]]])
    rot = frame[:3, :3]
    return mass, frame[:3, 3], rot @ local @ rot.T


def _lump(a, b):
    """Two bodies (mass, com, inertia about the com), in one frame, as one."""
    (ma, ca, ia), (mb, cb, ib) = a, b
    m = ma + mb
    if m == 0.0:
        return 0.0, np.zeros(3), ia + ib
    c = (ma * ca + mb * cb) / m

    def shift(mass, com, inertia):
        d = com - c
        return inertia + mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))

    return m, c, shift(ma, ca, ia) + shift(mb, cb, ib)


def _moved(bodyvalues, t):
    """A body (mass, com, inertia) given in the frame that ``t`` places in the current one."""
    m, c, i = bodyvalues
    r = t[:3, :3]
    return m, r @ c + t[:3, 3], r @ i @ r.T


def _axis_frame(axis):
    """A rotation Q with Q z = axis (unit): the body frame turns about its own z."""
    z = axis / np.max(np.abs(axis))       # scaled first: the norm of (1e200, 0, 0) overflows, of 1e-200 underflows
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def read(path, too_many=lambda n: []):
    """(normalized chain or None, problems) of a URDF file; ``too_many(n)``: the problems of n moving joints,
    asked before the chain is built (fmus.arms.MAX_JOINTS)."""
    try:
        root = parse(path)
    except (OSError, ValueError) as exc:
        return None, [str(getattr(exc, "strerror", None) or exc)]
    problems = []
    if root.tag != "robot":
        return None, [f"the root element is <{root.tag}>, not <robot>"]
    links = {l.get("name"): l for l in root.findall("link")}
    problems += too_many(sum(j.get("type") in MOVING for j in root.findall("joint")))
    for tag in ("link", "joint"):
        counts = Counter(e.get("name") for e in root.findall(tag))
        problems += [f"<{tag} name=\"{n}\">: {k} {tag}s have this name; names must be unique"
                     for n, k in counts.items() if k > 1]
    if problems:
        return None, problems
    children, parent_of = {}, {}
    for joint in root.findall("joint"):
        where = f"<joint name=\"{joint.get('name')}\" type=\"{joint.get('type')}\">"
        kind = joint.get("type")
        if kind not in MOVING + ("fixed",):
            problems.append(f"{where}: only revolute, continuous and fixed joints are supported (a serial chain of "
                            f"revolute joints on a fixed base); a {kind} joint is not")
        if joint.find("mimic") is not None:
            problems.append(f"{where}: <mimic> joints are not supported: every joint is driven by its own torque")
        parent, child = (joint.find(tag).get("link") if joint.find(tag) is not None else None
                         for tag in ("parent", "child"))
        for end, name in (("parent", parent), ("child", child)):
            if name not in links:
                problems.append(f"{where}: <{end} link=\"{name}\"> names no <link>")
        if child in parent_of:
            problems.append(f"{where}: link \"{child}\" already has the parent joint \"{parent_of[child].get('name')}\" "
                            f"(a closed chain); a serial chain gives each link one parent")
        parent_of[child] = joint
        children.setdefault(parent, []).append(joint)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        problems.append(f"<robot name=\"{root.get('name')}\">: {len(roots)} root links ({', '.join(roots) or 'none'}); "
                        f"a serial chain has one (the fixed base)")
    if problems:
        return None, problems
    joints, link, frame, lumped, axis_q = [], roots[0], np.eye(4), None, np.eye(3)
    while children.get(link):
        if len(children[link]) > 1:
            names = ", ".join(j.get("name") for j in children[link])
            return None, [f"<link name=\"{link}\">: carries {len(children[link])} joints ({names}); only serial "
                          f"chains are supported, not trees"]
        joint = children[link][0]
        where = f"<joint name=\"{joint.get('name')}\" type=\"{joint.get('type')}\">"
        child = joint.find("child").get("link")
        origin = frame @ _origin(joint, where, problems)   # the child frame in the current body
        inertial = _inertial(links[child], problems)
        if joint.get("type") == "fixed":
            if lumped is not None:
                lumped = _lump(lumped, _moved(inertial, origin))
            frame, link = origin, child
            continue
        axis = _vector(joint.find("axis"), "xyz", (1.0, 0.0, 0.0), f"{where} <axis>", problems)
        if not np.any(axis != 0.0):
            problems.append(f"{where} <axis xyz=\"0 0 0\">: the axis must not be zero")
            axis = np.array([0.0, 0.0, 1.0])
        dynamics = joint.find("dynamics")
        damping = _vector(dynamics, "damping", (0.0,), f"{where} <dynamics>", problems)[0]
        friction = _vector(dynamics, "friction", (0.0,), f"{where} <dynamics>", problems)[0]
        if lumped is not None:
            joints[-1].update(_body_values(lumped, axis_q))
        q = _axis_frame(axis)
        fixed = transform(axis_q.T) @ origin @ transform(q)
        joints.append(body(joint.get("name"), fixed, 0.0, np.zeros(3), np.zeros((3, 3)),
                           viscous=damping, coulomb=friction))
        lumped, frame, axis_q, link = inertial, np.eye(4), q, child
    if lumped is not None:
        joints[-1].update(_body_values(lumped, axis_q))
    if not joints:
        problems.append(f"<robot name=\"{root.get('name')}\">: no revolute or continuous joint from the root link "
                        f"\"{roots[0]}\"")
    for j in joints:
        if j["viscous"] < 0.0 or j["coulomb"] < 0.0:
            problems.append(f"<joint name=\"{j['name']}\"> <dynamics>: damping and friction must be >= 0")
    if problems:
        return None, problems
    return {"name": root.get("name") or path.stem, "source": f"URDF {path.name}", "gravity": list(GRAVITY),
            "joints": joints}, []


def _body_values(lumped, q):
    """The lumped body of a link (in the link's frame) in its body frame, whose z is the joint axis."""
    m, c, i = lumped
    return {"mass": float(m), "com": (q.T @ c).tolist(), "inertia": (q.T @ i @ q).tolist()}
