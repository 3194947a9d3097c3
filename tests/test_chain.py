"""n-joint dynamics (fmus/shared/chain.py) against independent references, and the arm descriptions.

Oracle: roboticstoolbox-python (a test extra), with its links built here from the arm files (its
bundled planar models have no masses): M, the Coriolis/centripetal vector, G and inverse dynamics
on random states, 1e-12 relative, for the 2-, 3- and 6-joint arms and random DH arms (standard and
modified).  Physics: energy conservation of free motion through plant.step, and skew symmetry of
dM/dt - 2 C_m with C_m from the Christoffel symbols of M (finite differences of CRBA), whose product
with dq must be RNEA's vector.  Arm files: every problem at once; the URDF of planar3 is the same arm.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import ConfigError
from fmus import arms, frames, urdf
from fmus.shared import arm, chain, plant

ARMS = Path(__file__).resolve().parent.parent / "examples" / "arms"
FILES = {"paper2": 2, "planar3": 3, "puma560": 6}


def oracle(rtb, data):
    """A roboticstoolbox DHRobot of an arm description: its own links, gear ratio 1, no friction."""
    kind = rtb.RevoluteDH if data["dh"] == "standard" else rtb.RevoluteMDH
    links = []
    for j in data["joints"]:
        i = {"xy": 0.0, "xz": 0.0, "yz": 0.0, **j.get("inertia", {"xx": 0.0, "yy": 0.0, "zz": 0.0})}
        links.append(kind(a=j["a"], alpha=j["alpha"], d=j["d"], offset=j.get("offset", 0.0), m=j["mass"],
                          r=j.get("com", [0.0, 0.0, 0.0]), I=[i["xx"], i["yy"], i["zz"], i["xy"], i["yz"], i["xz"]],
                          Jm=j.get("motor_inertia", 0.0), G=1.0, B=0.0, Tc=[0.0, 0.0]))
    return rtb.DHRobot(links, gravity=data["gravity"])


def random_arm(rng, n, convention):
    """A random DH arm with physical bodies (inertia from random principal moments and axes)."""
    joints = []
    for i in range(n):
        moments = rng.uniform(0.01, 0.2, 3)
        moments[2] = min(moments[2], moments[0] + moments[1])
        axes = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        t = axes @ np.diag(moments) @ axes.T
        joints.append({"a": rng.uniform(-0.5, 0.5), "alpha": rng.uniform(-math.pi, math.pi), "d": rng.uniform(-0.3, 0.3),
                       "offset": rng.uniform(-1, 1), "mass": rng.uniform(0.5, 5.0), "com": list(rng.uniform(-0.2, 0.2, 3)),
                       "inertia": {"xx": t[0, 0], "yy": t[1, 1], "zz": t[2, 2], "xy": t[0, 1], "xz": t[0, 2],
                                   "yz": t[1, 2]}, "motor_inertia": rng.uniform(0.0, 0.3)})
    return {"name": f"random {convention} {n}", "dh": convention, "gravity": list(rng.uniform(-10, 10, 3)), "joints": joints}


def relative(ours, ref):
    ref = np.asarray(ref, float)
    return float(np.max(np.abs(np.asarray(ours) - ref)) / max(float(np.max(np.abs(ref))), 1e-300))


def cases():
    rng = np.random.default_rng(14)
    found = [(name, json.loads((ARMS / f"{name}.json").read_text())) for name in FILES]
    found += [(f"random-{c}-{n}", random_arm(rng, n, c)) for c in ("standard", "modified") for n in (2, 3, 6)]
    return found


@pytest.fixture(scope="module")
def errors():
    """{case: [worst relative error of M, C dq, G, inverse dynamics]} over 20 random states each (roboticstoolbox
    is imported here, by the tests that use it: its import costs 2 s, in every xdist worker at collection)."""
    rtb = pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python (the test extra) is the oracle")
    rng = np.random.default_rng(1)
    found = {}
    for name, data in cases():
        robot, model = oracle(rtb, data), chain.Chain(arms.from_dh(data))
        worst = [0.0] * 4
        for _ in range(20):
            q, dq, ddq = (rng.uniform(-math.pi, math.pi, model.n), rng.uniform(-3, 3, model.n),
                          rng.uniform(-10, 10, model.n))
            ql, dql, ddql = list(q), list(dq), list(ddq)
            pairs = ((model.inertia(ql), robot.inertia(q)), (model.coriolis(ql, dql), robot.coriolis(q, dq) @ dq),
                     (model.gravity(ql), robot.gravload(q)), (model.inverse_dynamics(ql, dql, ddql), robot.rne(q, dq, ddq)))
            worst = [max(w, relative(a, b)) for w, (a, b) in zip(worst, pairs)]
        found[name] = worst
    return found


@pytest.mark.parametrize("name", [name for name, _ in cases()])
def test_m_coriolis_gravity_and_inverse_dynamics_match_roboticstoolbox(errors, name):
    assert max(errors[name]) < 1e-12, dict(zip(("M", "C dq", "G", "ID"), errors[name]))


@pytest.mark.parametrize("name", [name for name, _ in cases()])
def test_the_specialized_code_gives_the_generic_algorithms_numbers(name):
    """M and C dq + G run as straight-line code traced from crba and rnea (fmus/shared/specialized.py), less the
    operations with an exact 0 or 1: the same floats (== also holds where a zero's sign differs)."""
    data = dict(cases())[name]
    model, rng = chain.Chain(arms.from_dh(data)), np.random.default_rng(5)
    for _ in range(30):
        q, dq = list(rng.uniform(-math.pi, math.pi, model.n)), list(rng.uniform(-3, 3, model.n))
        generic_m, generic_b = model.crba(q), model.rnea(q, dq, None)
        assert model.inertia(q) == generic_m and model.bias(q, dq) == generic_b
        assert model.mass_and_rest(q, dq, [0.0] * model.n) == (generic_m, [-x for x in generic_b])


def test_dh_quarter_turns_are_exact():
    """cos(pi/2) is 6e-17 in floating point; the PUMA's alphas of +-90 degrees give rotations of exact 0 and +-1."""
    puma = arms.load(ARMS / "puma560.json")
    assert all(x in (0.0, 1.0, -1.0) for j in puma["joints"] for row in j["rotation"] for x in row)
    assert frames.cos_sin(math.pi / 2) == (0.0, 1.0) and frames.cos_sin(-math.pi) == (-1.0, 0.0)
    assert frames.cos_sin(1e-9) == (1.0, 1e-9)


def test_the_paper_arm_file_is_the_closed_form_of_section_5():
    model, rng = chain.Chain(arms.load(ARMS / "paper2.json")), np.random.default_rng(2)
    closed = arm.ClosedForm(dict(arm.TABLE1))
    for _ in range(50):
        q, dq = list(rng.uniform(-3, 3, 2)), list(rng.uniform(-3, 3, 2))
        np.testing.assert_allclose(model.inertia(q), closed.inertia(q), rtol=1e-14, atol=1e-13)
        np.testing.assert_allclose(model.bias(q, dq), closed.bias(q, dq), rtol=1e-13, atol=1e-13)
    assert model.viscous == [0.5, 0.5] and model.coulomb == [10.0, 10.0]


# --- physics ----------------------------------------------------------------------------------------
def positions(normalized, q):
    """World positions of the centres of mass (forward kinematics written here, with numpy)."""
    t, found = np.eye(4), []
    for j, qi in zip(normalized["joints"], q):
        step = np.eye(4)
        step[:3, :3] = np.array(j["rotation"]) @ frames.rot_z(qi)
        step[:3, 3] = j["translation"]
        t = t @ step
        found.append(t[:3, :3] @ np.array(j["com"]) + t[:3, 3])
    return found


@pytest.mark.parametrize("name", ["planar3", "puma560"])
def test_free_motion_conserves_energy(name):
    normalized = arms.load(ARMS / f"{name}.json")
    model = chain.Chain(normalized)
    g = np.array(normalized["gravity"])

    def energy(q, dq):
        potential = -sum(j["mass"] * g @ c for j, c in zip(normalized["joints"], positions(normalized, q)))
        return model.kinetic_energy(q, dq) + potential

    q, dq = [0.3 * (i + 1) for i in range(model.n)], [1.0 - 0.4 * i for i in range(model.n)]
    e0, zero = energy(q, dq), [0.0] * model.n
    for _ in range(500):
        q, dq, _ = plant.step(q, dq, zero, 1e-3, 1, model, zero, zero)
    assert abs(energy(q, dq) - e0) < 1e-9 * max(1.0, abs(e0))


@pytest.mark.parametrize("name", ["planar3", "puma560"])
def test_christoffel_matrix_gives_rnea_coriolis_and_mdot_minus_2c_is_skew(name):
    model, rng, d = chain.Chain(arms.load(ARMS / f"{name}.json")), np.random.default_rng(3), 1e-6
    n = model.n
    for _ in range(5):
        q, dq = rng.uniform(-3, 3, n), rng.uniform(-2, 2, n)
        dm = []
        for k in range(n):
            e = np.zeros(n)
            e[k] = d
            dm.append((np.array(model.inertia(list(q + e))) - np.array(model.inertia(list(q - e)))) / (2 * d))
        cm = np.array([[sum(0.5 * (dm[k][i, j] + dm[j][i, k] - dm[i][j, k]) * dq[k] for k in range(n))
                        for j in range(n)] for i in range(n)])
        mdot = sum(dm[k] * dq[k] for k in range(n))
        np.testing.assert_allclose(cm @ dq, model.coriolis(list(q), list(dq)), rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(mdot - 2 * cm, -(mdot - 2 * cm).T, atol=1e-7)


# --- arm files ----------------------------------------------------------------------------------------
def test_the_urdf_of_planar3_is_the_same_arm_without_motor_inertias():
    dh, imported = chain.Chain(arms.load(ARMS / "planar3.json")), chain.Chain(arms.load(ARMS / "planar3.urdf"))
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, dq = list(rng.uniform(-3, 3, 3)), list(rng.uniform(-2, 2, 3))
        np.testing.assert_allclose(np.array(dh.inertia(q)) - np.diag(dh.motor), imported.inertia(q), atol=1e-14)
        np.testing.assert_allclose(dh.bias(q, dq), imported.bias(q, dq), atol=1e-12)
    assert (imported.viscous, imported.coulomb, imported.joint_names) == ([0.5] * 3, [5.0, 3.0, 1.0],
                                                                          ["shoulder", "elbow", "wrist"])


def problems_of(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        arms.load(path)
    return info.value.problems


def test_an_arm_description_reports_every_problem_at_once(tmp_path):
    data = json.loads((ARMS / "planar3.json").read_text())
    data["dh"] = "craig"
    data["joints"][0]["mass"] = -1.0
    data["joints"][1]["inertai"] = {}
    del data["joints"][2]["alpha"]
    found = problems_of(tmp_path, "bad.json", json.dumps(data))
    assert any(p.startswith("$.dh: 'craig' is not one of") for p in found)
    assert any(p.startswith("$.joints[0].mass: -1.0 is less than the minimum of 0") for p in found)
    assert any("$.joints[1]: unknown key 'inertai' (did you mean 'inertia'?)" in p for p in found)
    assert any(p.startswith("$.joints[2]: 'alpha' is a required property") for p in found)


def test_an_arm_that_moves_no_inertia_or_has_an_impossible_body_is_refused(tmp_path):
    data = json.loads((ARMS / "planar3.json").read_text())
    data["joints"][0]["inertia"] = {"xx": -1.0, "yy": 0.1, "zz": 0.1}
    assert "joint 1 (shoulder): the inertia tensor's principal moments" in problems_of(tmp_path, "a.json", json.dumps(data))[0]
    data = {"name": "massless", "dh": "standard", "gravity": [0, 0, -9.81], "joints": [{"a": 1, "alpha": 0, "d": 0, "mass": 0}]}
    assert "joint(s) [1] move no inertia" in problems_of(tmp_path, "b.json", json.dumps(data))[0]


URDF_HEAD = '<?xml version="1.0"?>\n'


@pytest.mark.parametrize("body, message", [
    ('<robot name="r"><link name="a"/><link name="b"/><joint name="s" type="prismatic"><parent link="a"/>'
     '<child link="b"/></joint></robot>', '<joint name="s" type="prismatic">: only revolute, continuous and fixed'),
    ('<robot name="r"><link name="a"/><joint name="f" type="floating"><parent link="a"/><child link="b"/></joint>'
     '</robot>', '<joint name="f" type="floating">: only revolute'),
    ('<robot name="r"><link name="a"/><link name="b"/><link name="c"/><joint name="j1" type="revolute">'
     '<parent link="a"/><child link="b"/></joint><joint name="j2" type="revolute"><parent link="a"/>'
     '<child link="c"/></joint></robot>', '<link name="a">: carries 2 joints (j1, j2)'),
    ('<robot name="r"><link name="a"/><link name="b"/><joint name="j1" type="revolute"><parent link="a"/>'
     '<child link="b"/></joint><joint name="j2" type="revolute"><parent link="b"/><child link="a"/></joint>'
     '</robot>', '0 root links'),
    ('<robot name="r"><link name="a"/><link name="b"/><link name="c"/><joint name="j1" type="revolute">'
     '<parent link="a"/><child link="c"/></joint><joint name="j2" type="revolute"><parent link="b"/>'
     '<child link="c"/></joint></robot>', 'link "c" already has the parent joint "j1" (a closed chain)'),
    ('<robot name="r"><link name="a"/><link name="b"/><joint name="m" type="revolute"><parent link="a"/>'
     '<child link="b"/><mimic joint="x"/></joint></robot>', '<joint name="m" type="revolute">: <mimic> joints'),
    ('<!DOCTYPE robot [<!ENTITY boom "boom">]><robot name="r"/>', 'declares a DTD'),
    ('<!DOCTYPE robot SYSTEM "http://example.invalid/robot.dtd"><robot name="r"/>', 'declares a DTD'),
    ('<robot name="r"><link name="a"', 'not well-formed XML'),
])
def test_a_urdf_that_is_not_a_serial_revolute_chain_is_one_clear_error(tmp_path, body, message):
    assert any(message in p for p in problems_of(tmp_path, "r.urdf", URDF_HEAD + body)), message


def test_the_urdf_parser_never_expands_entities(tmp_path):
    path = tmp_path / "laughs.urdf"
    path.write_text('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;">]>'
                    '<robot name="&b;"/>')
    with pytest.raises(ValueError, match="DTD"):
        urdf.parse(path)
