"""The four FMUs through fmpy's FMU2Slave: same numbers as the shared code, valid model descriptions,
true ModelStructure, complete FMU state, parameter checks, isolation of the bundled model code."""
import importlib.util
import math
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmus.shared import arm, control, ndo, plant, trajectory

FMUS = ("plant", "observer", "controller", "trajectory")
H = 1e-3
P = dict(arm.TABLE1)


def vec(name, n=2):
    return [f"{name}[{i + 1}]" for i in range(n)]


def assign(name, values):
    return dict(zip(vec(name, len(values)), values))


# --- model descriptions -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", FMUS)
def test_every_python_file_comes_with_bytecode_checked_against_its_source(fmu_paths, name):
    """fmus.toolchain bundles checked-hash .pyc files (PEP 552) for this interpreter: each is the
    compilation of the source beside it (the hash of that source), so a host imports it only while
    the source is unchanged and need not compile the FMU's Python after every extraction."""
    with zipfile.ZipFile(fmu_paths[name]) as zf:
        files = set(zf.namelist())
        sources = [f for f in files if f.startswith("resources/") and f.endswith(".py")]
        assert sources
        for source in sources:
            pyc = cache_from_source(source)
            assert pyc in files, pyc
            data, text = zf.read(pyc), zf.read(source)
            assert data[:4] == importlib.util.MAGIC_NUMBER
            assert int.from_bytes(data[4:8], "little") == 0b11       # hash-based, checked
            assert data[8:16] == importlib.util.source_hash(text)


def test_the_fmus_pythonfmu_imports_its_builder_only_when_asked(fmu_paths, tmp_path):
    """The FMUs' copy of pythonfmu (fmus.lazy_builder) offers what the installed one does, and
    imports its builder (argparse, logging, xml.dom.minidom) on first use only; a pythonfmu whose
    ``__init__`` no longer has the line to make lazy fails the build (ValueError in its child)."""
    import subprocess

    from fmus import lazy_builder

    with zipfile.ZipFile(fmu_paths["controller"]) as zf:
        zf.extractall(tmp_path, [n for n in zf.namelist() if n.startswith("resources/pythonfmu/")])
    probe = ("import sys, pythonfmu; builder = 'pythonfmu.builder' in sys.modules; "
             "from pythonfmu import Fmi2Slave, Real, FmuBuilder; "
             "print(builder, FmuBuilder.__module__, pythonfmu.__file__.startswith(sys.argv[1]))")
    done = subprocess.run([sys.executable, "-c", probe, str(tmp_path)], cwd=tmp_path / "resources",
                          capture_output=True, text=True, env={"PYTHONPATH": str(tmp_path / "resources")})
    assert done.stdout.split() == ["False", "pythonfmu.builder", "True"], done.stderr
    assert lazy_builder.entry("resources/other/__init__.py", b"from .builder import FmuBuilder\n") == \
        b"from .builder import FmuBuilder\n"
    lazy = zipfile.ZipFile(fmu_paths["controller"]).read("resources/pythonfmu/__init__.py")
    assert lazy_builder.entry("resources/pythonfmu/__init__.py", lazy) == lazy      # once only
    with pytest.raises(ValueError, match="BUILDER_IMPORT"):
        lazy_builder.entry("resources/pythonfmu/__init__.py", b"from .fmi2slave import Fmi2Slave\n")


def cache_from_source(source):
    """Where import looks for the bytecode of ``source`` in an FMU's resources: the standard library's
    name without the PYTHONPYCACHEPREFIX (or -X pycache_prefix) of the process that runs the tests."""
    prefix, sys.pycache_prefix = sys.pycache_prefix, None
    try:
        return importlib.util.cache_from_source(source, optimization="")
    finally:
        sys.pycache_prefix = prefix


def test_bytecode_does_not_depend_on_the_builders_pycache_settings(fmu_paths, tmp_path, monkeypatch):
    """A builder with PYTHONPYCACHEPREFIX (sys.pycache_prefix) and PYTHONDONTWRITEBYTECODE set packs the
    same .pyc entries, under resources/.../__pycache__/, not under the prefix's absolute path (which
    cosim.fmi.loader refuses as an unsafe entry), each the same code as in the built FMU.  (Compiled in
    this process, marshal may write a string shared with a module loaded here by reference rather than
    inline: the bytes are compared by the slow end-to-end test below, which builds in a fresh process.)"""
    import marshal

    from fmus import toolchain

    built = fmu_paths["trajectory"]
    bare = tmp_path / "bare.fmu"
    with zipfile.ZipFile(built) as zin, zipfile.ZipFile(bare, "w") as zout:
        for entry in zin.infolist():
            if not entry.filename.endswith(".pyc"):
                zout.writestr(entry, zin.read(entry))
    monkeypatch.setattr(sys, "pycache_prefix", str(tmp_path / "pycache"))
    monkeypatch.setattr(sys, "dont_write_bytecode", True)
    toolchain.with_bytecode(bare, tmp_path / "again.fmu")
    with zipfile.ZipFile(built) as a, zipfile.ZipFile(tmp_path / "again.fmu") as b:
        assert b.namelist() == a.namelist()
        for name in a.namelist():
            new, old = b.read(name), a.read(name)
            if name.endswith(".pyc"):
                assert new[:16] == old[:16] and marshal.loads(new[16:]) == marshal.loads(old[16:]), name
            else:
                assert new == old, name
    assert not (tmp_path / "pycache").exists()


@pytest.mark.slow
def test_build_under_pycache_environment_variables(fmu_paths, tmp_path):
    """The same, end to end: ``python -m fmus.build`` run with PYTHONPYCACHEPREFIX, PYTHONDONTWRITEBYTECODE
    and PYTHONOPTIMIZE set builds an FMU whose entries are those of the normal build, byte for byte
    (modelDescription.xml aside: pythonfmu writes a new guid and date into each build)."""
    import os
    import subprocess

    from fmus.build import ROOT

    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPYCACHEPREFIX", "PYTHONDONTWRITEBYTECODE",
                                                                 "PYTHONOPTIMIZE")}
    builds = {}
    for name, extra in (("normal", {}), ("odd", {"PYTHONPYCACHEPREFIX": str(tmp_path / "pycache"),
                                                 "PYTHONDONTWRITEBYTECODE": "1", "PYTHONOPTIMIZE": "1"})):
        # both build the trajectory alone: its runtime (resources/python) holds what that one FMU's code imports
        done = subprocess.run([sys.executable, "-m", "fmus.build", "trajectory", "--force", "--dest", str(tmp_path / name)],
                              env={**clean, "PYTHONPATH": str(ROOT), **extra}, cwd=ROOT, capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        builds[name] = tmp_path / name / "trajectory.fmu"
    with zipfile.ZipFile(builds["normal"]) as a, zipfile.ZipFile(builds["odd"]) as b:
        assert b.namelist() == a.namelist()
        assert [n for n in a.namelist() if a.read(n) != b.read(n)] == ["modelDescription.xml"]


@pytest.mark.parametrize("name", FMUS)
def test_fmpy_validation_passes(fmu_paths, name):
    assert validate_fmu(fmu_paths[name]) == []


@pytest.mark.parametrize("name", FMUS)
def test_default_experiment_and_capabilities(fmu_dirs, name):
    md = fmu_dirs[name][1]
    assert md.fmiVersion == "2.0"
    experiment = md.defaultExperiment
    assert experiment is not None
    assert float(experiment.startTime) == 0.0 and float(experiment.stopTime) == 10.0
    assert float(experiment.stepSize) == 1e-3
    cs = md.coSimulation
    assert cs is not None and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate


#: Real variables without a unit, on purpose: dimensionless (u2_eps, Kff), or a unit with the exponents
#: 1 - beta/alpha and beta/alpha (c1: s = e + C1 de^(beta/alpha)), which FMI's integer BaseUnit cannot express.
UNITLESS = {"controller": set(vec("c1")) | {"u2_eps"} | {f"Kff[{i},{j}]" for i in (1, 2) for j in (1, 2)}}


@pytest.mark.parametrize("name", FMUS)
def test_units_and_descriptions(fmu_dirs, name):
    md = fmu_dirs[name][1]
    defined = {u.name for u in md.unitDefinitions}
    unitless = {v.name for v in md.modelVariables if v.type == "Real" and not v.unit}
    assert unitless == UNITLESS.get(name, set())
    for v in md.modelVariables:
        assert v.description and v.description.strip(), v.name
        if v.unit:
            assert v.unit in defined, v.name
    for v in md.modelVariables:  # spot checks of the physics
        if v.name.startswith(("q[", "qd[", "q0[")):
            assert v.unit == "rad"
        if v.name.startswith(("tau[", "tau_f[", "f_hat[", "f_hat0[", "mu_c[")):
            assert v.unit == "N.m"


def _outputs(md):
    return {u.variable.name: u for u in md.outputs}


def test_model_structure_plant_outputs_depend_on_no_input(fmu_dirs):
    md = fmu_dirs["plant"][1]
    outputs = _outputs(md)
    assert set(outputs) == set(vec("q") + vec("dq") + vec("tau_f"))
    for u in outputs.values():
        assert u.dependencies == []  # present and empty, not absent (absent would mean "depends on everything")


def test_model_structure_observer_f_hat_depends_on_exactly_dq(fmu_dirs):
    outputs = _outputs(fmu_dirs["observer"][1])
    assert set(outputs) == set(vec("f_hat"))
    for u in outputs.values():
        assert sorted(v.name for v in u.dependencies) == vec("dq")


def test_model_structure_controller_tau_depends_on_every_input(fmu_dirs):
    md = fmu_dirs["controller"][1]
    inputs = sorted(v.name for v in md.modelVariables if v.causality == "input")
    assert inputs == sorted(vec("q") + vec("dq") + vec("qd") + vec("dqd") + vec("ddqd") + vec("f_hat"))
    outputs = _outputs(md)
    assert set(outputs) == set(vec("tau"))
    for u in outputs.values():
        assert sorted(v.name for v in u.dependencies) == inputs


def test_model_structure_trajectory_has_no_inputs(fmu_dirs):
    md = fmu_dirs["trajectory"][1]
    assert not [v for v in md.modelVariables if v.causality == "input"]
    for u in _outputs(md).values():
        assert u.dependencies == []


@pytest.mark.parametrize("name", FMUS)
def test_model_structure_lists_every_output_and_initial_unknowns(fmu_paths, fmu_dirs, name):
    md = fmu_dirs[name][1]
    declared = [v.name for v in md.modelVariables if v.causality == "output"]
    assert [u.variable.name for u in md.outputs] == declared
    assert [u.variable.name for u in md.initialUnknowns] == declared
    with zipfile.ZipFile(fmu_paths[name]) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
    for unknown in root.find("ModelStructure").find("Outputs"):
        assert "dependencies" in unknown.attrib


# --- behaviour matches the declared feedthrough ----------------------------------------------------------
def test_plant_inputs_do_not_feed_through(open_fmu):
    fmu = open_fmu("plant").initialize()
    names = vec("q") + vec("dq") + vec("tau_f")
    before = fmu.get(names)
    fmu.set_vector("tau", [80.0, -60.0])
    assert fmu.get(names) == before
    fmu.step(H)
    assert fmu.get(names) != before


def test_observer_f_hat_feeds_through_dq_only(open_fmu):
    fmu = open_fmu("observer").initialize({"r": 250.0})
    fmu.step(H)
    before = fmu.get_vector("f_hat")
    fmu.set({**assign("q", [1.0, -1.0]), **assign("tau", [50.0, 20.0])})
    assert fmu.get_vector("f_hat") == before
    fmu.set(assign("dq", [0.01, 0.0]))
    after = fmu.get_vector("f_hat")
    assert after[0] == pytest.approx(before[0] + 250.0 * 0.01, rel=1e-12) and after[1] == before[1]


def test_controller_tau_feeds_through_every_input(open_fmu):
    fmu = open_fmu("controller").initialize()
    base = {**assign("q", [0.3, -0.4]), **assign("dq", [1.1, -0.6]), **assign("qd", [0.5, 0.2]),
            **assign("dqd", [0.4, 0.3]), **assign("ddqd", [-0.2, 0.7]), **assign("f_hat", [1.0, -2.0])}
    fmu.set(base)
    tau0 = fmu.get_vector("tau")
    for name in base:
        fmu.set({name: base[name] + 0.1})
        assert fmu.get_vector("tau") != tau0, name  # read again without a step: recomputed
        fmu.set({name: base[name]})
        assert fmu.get_vector("tau") == tau0, name


# --- bit-identical to the shared code -------------------------------------------------------------------
PLANT_PARAMS = {"m2": 1.7, "l2": 0.75, "J1": 4.5, "eta_v[1]": 0.7, "mu_c[2]": 8.0, "q0[1]": 0.4, "dq0[2]": 0.3,
                "n_substeps": 2}


def test_plant_fmu_is_bit_identical_to_plant_step(open_fmu):
    fmu = open_fmu("plant").initialize(PLANT_PARAMS)
    p = dict(P, m2=1.7, l2=0.75, J1=4.5)
    eta, mu = [0.7, 0.5], [10.0, 8.0]
    q, dq = [0.4, 0.5], [0.0, 0.3]
    assert fmu.get_vector("q") == q and fmu.get_vector("dq") == dq
    assert fmu.get_vector("tau_f") == arm.sliding_friction(dq, [0, 1], eta, mu)
    rng = np.random.default_rng(7)
    stuck = sliding = 0
    for k in range(400):
        if k % 25 == 0:  # piecewise-constant torque around the holding torque: stick and slip both happen
            offset = rng.uniform(-25.0, 25.0, 2)
        tau = [float(g + o) for g, o in zip(arm.gravity(q, p), offset)]
        fmu.set_vector("tau", tau)
        fmu.step(H)
        q, dq, f = plant.step(q, dq, tau, H, 2, p, eta, mu)
        assert fmu.get_vector("q") == q
        assert fmu.get_vector("dq") == dq
        assert fmu.get_vector("tau_f") == f
        stuck += dq.count(0.0)
        sliding += 2 - dq.count(0.0)
    assert stuck > 20 and sliding > 20


def test_two_plant_instances_keep_separate_states(open_fmu):
    a = open_fmu("plant", "plant_a").initialize()
    b = open_fmu("plant", "plant_b").initialize({"q0[1]": -0.5, "m1": 2.0})
    qa, dqa, qb, dqb = [0.5, 0.5], [0.0, 0.0], [-0.5, 0.5], [0.0, 0.0]
    pb = dict(P, m1=2.0)
    for k in range(100):
        a.set_vector("tau", [0.0, 0.0])
        b.set_vector("tau", [5.0, 1.0])
        a.step(H)
        b.step(H)
        qa, dqa, _ = plant.step(qa, dqa, [0.0, 0.0], H, 1, P, arm.FRICTION["eta_v"], arm.FRICTION["mu_c"])
        qb, dqb, _ = plant.step(qb, dqb, [5.0, 1.0], H, 1, pb, arm.FRICTION["eta_v"], arm.FRICTION["mu_c"])
    assert a.get_vector("q") == qa and b.get_vector("q") == qb and qa != qb


def test_observer_fmu_is_bit_identical_to_ndo(open_fmu):
    r, n_sub = 120.0, 3
    p = dict(P, m2=1.6)
    dq_init = [0.2, -0.1]
    fmu = open_fmu("observer").initialize({"r": r, "n_substeps": n_sub, "m2": 1.6,
                                           **assign("f_hat0", [1.5, -2.5]), **assign("dq", dq_init)})
    assert fmu.get_vector("f_hat") == [1.5, -2.5]
    z = ndo.initial_state(dq_init, [1.5, -2.5], r)
    dq_start = dq_init                 # the velocity at the start of each step: the input of the step before
    rng = np.random.default_rng(11)
    for _ in range(300):
        q, dq, tau = rng.uniform(-2, 2, 2).tolist(), rng.uniform(-3, 3, 2).tolist(), rng.uniform(-40, 40, 2).tolist()
        fmu.set({**assign("q", q), **assign("dq", dq), **assign("tau", tau)})
        assert fmu.get_vector("f_hat") == ndo.estimate(z, dq, r)
        fmu.step(H)
        z, dq_start = ndo.step(z, q, dq, dq_start, tau, H, n_sub, p, r), dq
        assert fmu.get_vector("f_hat") == ndo.estimate(z, dq, r)


CONTROLLER_CASES = {
    "ntsmc paper": {},
    "ntsmc tuned": {"c1[1]": 0.7, "c1[2]": 1.3, "beta": 7, "alpha": 5, "chi0": 5.0, "chi1": 2.0, "chi2": 1.0,
                    "u2_eps": 0.05, "u2_phi": 0.2, "Kff[1,1]": 0.8, "Kff[1,2]": 0.1, "Kff[2,1]": -0.2,
                    "Kff[2,2]": 1.1, "m2": 1.4},
    "ntsmc spectral norm": {"u2_norm": 1, "u2_phi": 0.05},
    "pd": {"law": 1, "kp": 300.0, "kd": 50.0},
    "pd gravity": {"law": 1, "pd_compensation": 1},
    "pd full": {"law": 1, "pd_compensation": 2, "Kff[1,2]": 0.5},
}


@pytest.mark.parametrize("case", list(CONTROLLER_CASES))
def test_controller_fmu_is_bit_identical_to_control(open_fmu, case):
    params = CONTROLLER_CASES[case]
    fmu = open_fmu("controller").initialize(params)
    v = dict(law=0, c1=[0.9, 0.9], beta=5, alpha=3, chi0=10.0, chi1=20.0, chi2=30.0, u2_eps=1e-3, u2_phi=0.0,
             u2_norm=0, kp=400.0, kd=100.0, pd_compensation=0, Kff=[[1.0, 0.0], [0.0, 1.0]], m2=P["m2"])
    for key, value in params.items():
        if key.startswith("c1["):
            v["c1"][int(key[3]) - 1] = value
        elif key.startswith("Kff["):
            v["Kff"][int(key[4]) - 1][int(key[6]) - 1] = value
        else:
            v[key] = value
    p = dict(P, m2=v["m2"])
    rng = np.random.default_rng(5)
    inputs = {name: [0.0, 0.0] for name in ("q", "dq", "qd", "dqd", "ddqd", "f_hat")}
    for k in range(200):
        for name in inputs:  # change a random subset of the inputs each time
            if rng.random() < 0.6:
                inputs[name] = rng.uniform(-2, 2, 2).tolist()
        if k % 10 == 3:  # the regularized points: de = 0 on one or both joints
            inputs["dq"] = list(inputs["dqd"]) if k % 20 == 3 else [inputs["dqd"][0], inputs["dq"][1]]
        for name, values in inputs.items():
            fmu.set_vector(name, values)
        if v["law"] == control.PD:
            tau = control.pd(inputs["q"], inputs["dq"], inputs["qd"], inputs["dqd"], inputs["ddqd"], p,
                             v["kp"], v["kd"], v["pd_compensation"])
        else:
            tau = control.ntsmc(inputs["q"], inputs["dq"], inputs["qd"], inputs["dqd"], inputs["ddqd"], p, v["c1"],
                                v["beta"], v["alpha"], (v["chi0"], v["chi1"], v["chi2"]), v["u2_eps"], v["u2_phi"],
                                v["u2_norm"])
        tau = control.feedforward(tau, v["Kff"], inputs["f_hat"])
        assert fmu.get_vector("tau") == tau
        fmu.step(H)
        assert fmu.get_vector("tau") == tau


def test_trajectory_fmu_is_bit_identical_to_reference(open_fmu):
    amplitude, omega, phase, offset = [1.0, 0.5], [0.2 * math.pi, 1.5], [0.0, 0.3], [0.1, -0.2]
    fmu = open_fmu("trajectory").initialize({**assign("amplitude", amplitude), **assign("omega", omega),
                                            **assign("phase", phase), **assign("offset", offset)}, start_time=0.25)
    names = vec("qd") + vec("dqd") + vec("ddqd")

    def expected(t):
        qd, dqd, ddqd = trajectory.reference(t, amplitude, omega, phase, offset)
        return qd + dqd + ddqd

    assert fmu.get(names) == expected(0.25)
    for h in [1e-3] * 50 + [0.37, 1.0, 2.5e-4] * 5:
        fmu.step(h)
        assert fmu.get(names) == expected(fmu.time)


def test_trajectory_default_is_eq_32(open_fmu):
    fmu = open_fmu("trajectory").initialize()
    for _ in range(1250):
        fmu.step(H)
    t = fmu.time
    w = 0.2 * math.pi
    assert fmu.get_vector("qd") == pytest.approx([math.sin(w * t)] * 2, rel=1e-15)
    assert fmu.get_vector("dqd") == pytest.approx([w * math.cos(w * t)] * 2, abs=1e-15)


# --- FMU state ------------------------------------------------------------------------------------------
def _drive_plant(fmu, k):
    if k % 3:
        fmu.set_vector("tau", [25.0 + 12.0 * math.sin(0.05 * k), 4.0 * math.cos(0.11 * k)])


def _drive_observer(fmu, k):
    if k % 3:
        fmu.set({**assign("q", [0.5 + 0.01 * k, 0.3]), **assign("dq", [math.sin(0.1 * k), 0.2]),
                 **assign("tau", [20.0, 3.0 * math.cos(0.2 * k)])})


def _drive_controller(fmu, k):
    if k % 3:
        fmu.set({**assign("q", [0.5 + 0.01 * k, 0.3]), **assign("dq", [math.sin(0.1 * k), 0.2]),
                 **assign("qd", [math.sin(0.01 * k), 0.1]), **assign("f_hat", [1.0, -0.5 * k])})


def _drive_trajectory(fmu, k):
    pass


STATEFUL = {
    "plant": (_drive_plant, vec("q") + vec("dq") + vec("tau_f"), {"mu_c[1]": 3.0, "q0[2]": 0.1, "n_substeps": 2}),
    "observer": (_drive_observer, vec("f_hat"), {"r": 60.0, "f_hat0[2]": 4.0}),
    "controller": (_drive_controller, vec("tau"), {"u2_phi": 0.1, "Kff[2,1]": 0.3}),
    "trajectory": (_drive_trajectory, vec("qd") + vec("dqd") + vec("ddqd"), {"omega[1]": 2.0}),
}


def _run(fmu, drive, outputs, start, n):
    out = []
    for k in range(start, start + n):
        drive(fmu, k)
        fmu.step(H)
        out.append(fmu.get(outputs))
    return out


@pytest.mark.parametrize("name", list(STATEFUL))
def test_fmu_state_round_trips_bit_identically(open_fmu, name):
    drive, outputs, params = STATEFUL[name]
    fmu = open_fmu(name).initialize(params)
    _run(fmu, drive, outputs, 0, 30)
    saved_time, saved_outputs = fmu.time, fmu.get(outputs)
    state = fmu.call("getFMUstate")
    blob = fmu.call("serializeFMUstate", state)
    continuation = _run(fmu, drive, outputs, 30, 30)  # step 30 sets no input: the held inputs are state too

    def perturb(instance):
        for k in range(7):
            for n, v in instance.variables.items():
                if v.causality == "input":
                    instance.set({n: 123.0 + k})
            instance.step(0.01)

    perturb(fmu)
    fmu.call("setFMUstate", state)
    fmu.time = saved_time
    assert fmu.get(outputs) == saved_outputs
    assert _run(fmu, drive, outputs, 30, 30) == continuation

    perturb(fmu)
    restored = fmu.call("deSerializeFMUstate", bytes(blob))
    fmu.call("setFMUstate", restored)
    fmu.time = saved_time
    assert fmu.get(outputs) == saved_outputs
    assert _run(fmu, drive, outputs, 30, 30) == continuation
    fmu.call("freeFMUstate", restored)
    fmu.call("freeFMUstate", state)

    other = open_fmu(name, f"{name}_fresh").initialize()  # default parameters: they must come from the state
    other_state = other.call("deSerializeFMUstate", bytes(blob))
    other.call("setFMUstate", other_state)
    other.time = saved_time
    assert other.get(outputs) == saved_outputs
    assert _run(other, drive, outputs, 30, 30) == continuation
    other.call("freeFMUstate", other_state)


# --- invalid parameters -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name, params, message", [
    ("plant", {"m1": -1.0}, "parameter m1 = -1.0 must be > 0"),
    ("plant", {"mu_c[2]": -3.0}, "mu_c[2] = -3.0 must be >= 0"),
    ("plant", {"n_substeps": 0}, "n_substeps = 0 must be >= 1"),
    ("observer", {"r": 0.0}, "r = 0.0 must be > 0"),
    ("observer", {"l2": 0.0}, "parameter l2 = 0.0 must be > 0"),
    ("controller", {"beta": 4}, "beta = 4 and alpha = 3 must be positive odd integers"),
    ("controller", {"beta": 7}, "beta/alpha = 7/3 must lie in (1, 2)"),
    ("controller", {"law": 7}, "law = 7 is unknown"),
    ("controller", {"pd_compensation": 9}, "pd_compensation = 9 is unknown"),
    ("controller", {"m2": -1.5, "c1[1]": 0.0}, "parameter m2 = -1.5 must be > 0"),
    ("controller", {"m2": -1.5, "c1[1]": 0.0}, "c1 = [0.0, 0.9] must be > 0 on every joint"),
    ("controller", {"kp": -1.0}, "kp = -1.0 must be finite and >= 0"),
])
def test_invalid_parameters_fail_initialization_with_a_logged_message(open_fmu, name, params, message):
    fmu = open_fmu(name, "bad_instance", logging_on=True)
    with pytest.raises(FMICallException) as info:
        fmu.initialize(params)
    assert info.value.function == "fmi2ExitInitializationMode"
    # Observed with pythonfmu 0.7: the FMU logs its one message at fmi2Error (category logStatusError), then
    # pythonfmu reports the raised exception at fmi2Fatal, which is what the call returns.
    errors = [(category, m) for status, category, m in fmu.log if status == 3]
    assert len(errors) == 1, fmu.log
    category, text = errors[0]
    assert category == "logStatusError"
    assert text.startswith("bad_instance: ") and message in text
    assert fmu.log[-1][0] == 4 and "exitInitializationMode" in fmu.log[-1][2]


def test_invalid_parameters_fail_initialization_without_debug_logging_too(open_fmu):
    """With loggingOn = false the call fails all the same (pythonfmu 0.7 then passes no message at all,
    so a master must instantiate with loggingOn = true to show the reason)."""
    fmu = open_fmu("plant", "quiet", logging_on=False)
    with pytest.raises(FMICallException):
        fmu.initialize({"m1": -1.0})


@pytest.mark.parametrize("name", FMUS)
def test_valid_parameters_log_no_error(open_fmu, name):
    fmu = open_fmu(name, logging_on=True).initialize()
    fmu.step(H)
    assert not [entry for entry in fmu.log if entry[0] >= 2], fmu.log


# --- the bundled model code ----------------------------------------------------------------------------------
def test_different_fmus_do_not_share_modules(open_fmu):
    plant_fmu = open_fmu("plant").initialize()
    observer_fmu = open_fmu("observer").initialize()
    plant_fmu.step(H)
    observer_fmu.step(H)
    source_tree = Path(arm.__file__).resolve().parent
    for lib in ("manipulator_plant_lib", "disturbance_observer_lib"):
        assert lib in sys.modules
        for sub in ("arm", "linalg"):
            # loaded from the resources/ of an extracted FMU, not from the source tree.  (Not necessarily from
            # this test's extraction: the interpreter caches modules by name, so whichever copy of the same FMU
            # a process loaded first serves every later instance of it.)
            path = Path(sys.modules[f"{lib}.{sub}"].__file__).resolve()
            assert path.parent.name == lib and path.parent.parent.name == "resources"
            assert not path.is_relative_to(source_tree)
    assert sys.modules["manipulator_plant_lib.arm"] is not sys.modules["disturbance_observer_lib.arm"]
    assert sys.modules["manipulator_plant_lib"].__file__ != sys.modules["disturbance_observer_lib"].__file__
    assert sys.modules["manipulator_plant_lib.arm"] is not arm
    assert sys.modules["disturbance_observer_lib.arm"] is not arm


def test_values_set_together_or_one_by_one_give_the_same_outputs(open_fmu):
    """ArmSlave's set_real takes several values per call and recomputes once: the same numbers as one
    value per call, in initialization mode (plant start values) and in step mode (controller inputs)."""
    values = {"q0[1]": 0.3, "q0[2]": -0.2, "dq0[2]": 0.5, "mu_c[1]": 2.0}
    together, apart = open_fmu("plant"), open_fmu("plant")
    together.call("setupExperiment", None, 0.0)
    apart.call("setupExperiment", None, 0.0)
    together.call("enterInitializationMode")
    apart.call("enterInitializationMode")
    together.set(values)
    for name, value in values.items():
        apart.set({name: value})
    outputs = ["q[1]", "q[2]", "dq[1]", "dq[2]", "tau_f[1]", "tau_f[2]"]
    assert together.get(outputs) == apart.get(outputs)
    inputs = {f"{v}[{i}]": 0.1 * k for k, (v, i) in enumerate((v, i) for v in ("q", "dq", "qd", "dqd", "ddqd", "f_hat")
                                                               for i in (1, 2))}
    c1, c2 = open_fmu("controller").initialize(), open_fmu("controller").initialize()
    c1.set(inputs)
    for name, value in inputs.items():
        c2.set({name: value})
    assert c1.get(["tau[1]", "tau[2]"]) == c2.get(["tau[1]", "tau[2]"])


def test_values_read_in_any_order_or_subset_are_the_single_reads(open_fmu):
    """ArmSlave reads each vector once per getReal: any order, subset or repetition of the variables
    gives the values that one variable per call gives (the controller's tau is computed on read)."""
    c = open_fmu("controller").initialize()
    c.set({f"{v}[{i}]": 0.1 * k + 0.05 * i for k, v in enumerate(("q", "dq", "qd", "dqd", "ddqd", "f_hat"))
           for i in (1, 2)})
    p = open_fmu("plant").initialize()
    p.set({"tau[1]": 3.0, "tau[2]": -1.0})
    p.step(H)
    for fmu, names in ((c, ["tau[2]", "tau[1]", "tau[2]", "c1[2]", "chi1", "Kff[2,1]", "kp"]),
                       (p, ["tau_f[2]", "q[1]", "q[2]", "dq[2]", "m2", "eta_v[1]", "dq[1]", "q[1]"])):
        single = [fmu.get([name])[0] for name in names]
        assert fmu.get(names) == single
        assert fmu.get(names[1:4]) == single[1:4]


def test_vector_elements_set_in_any_order_land_where_they_are_named(open_fmu):
    """A run of consecutive elements is set as one slice; reversed, partial and scattered sets are not."""
    c = open_fmu("controller").initialize()
    c.set({"q[2]": 0.7, "q[1]": -0.3, "dq[2]": 0.2, "qd[1]": 0.1})
    assert c.get(["q[1]", "q[2]", "dq[1]", "dq[2]", "qd[1]", "qd[2]"]) == [-0.3, 0.7, 0.0, 0.2, 0.1, 0.0]


@pytest.mark.parametrize("name", ["controller", "observer", "plant"])
def test_a_parameter_set_after_the_model_was_built_is_used(open_fmu, name):
    """The model is built from the parameters once and kept: setting a parameter later (in
    initialization mode, after an output was read) builds it again, as a fresh instance would."""
    outputs = {"controller": ["tau[1]", "tau[2]"], "observer": ["f_hat[1]", "f_hat[2]"],
               "plant": ["q[1]", "q[2]", "dq[1]", "dq[2]"]}[name]
    inputs = {"controller": {"q[1]": 0.2, "dq[2]": 0.4, "qd[1]": 0.5}, "observer": {"dq[1]": 0.3, "tau[2]": 2.0},
              "plant": {"tau[1]": 5.0, "tau[2]": -3.0}}[name]
    late, fresh = open_fmu(name), open_fmu(name)
    for fmu in (late, fresh):
        fmu.call("setupExperiment", None, 0.0)
        fmu.call("enterInitializationMode")
    late.get(outputs)              # the controller builds its model here
    for fmu in (late, fresh):
        fmu.set({"m2": 3.5, "l1": 1.25})
        fmu.set(inputs)
        fmu.call("exitInitializationMode")
        fmu.time = 0.0
        fmu.step(H)
    assert late.get(outputs) == fresh.get(outputs)
    default = open_fmu(name).initialize()
    default.set(inputs)
    default.step(H)
    assert default.get(outputs) != late.get(outputs)


def test_setting_an_output_or_reading_an_integer_as_real_is_an_error(open_fmu):
    c = open_fmu("controller").initialize()
    with pytest.raises(FMICallException):
        c.call("setReal", [c.vr["q[1]"], c.vr["tau[1]"]], [0.0, 0.0])
    c = open_fmu("controller").initialize()
    with pytest.raises(FMICallException):
        c.call("getReal", [c.vr["q[1]"], c.vr["law"]])


# --- fmus/pyloader's fast path of getReal and setReal (fastcalls.c) --------------------------------------------
def _slave(fmu):
    """The Python slave (ArmSlave) behind ``fmu`` (an instance name of its own: an abandoned instance keeps its
    slave), whose get_real and set_real are made to count their calls."""
    return _slaves([fmu])[0]


def _slaves(fmus):
    """``_slave`` of each of ``fmus``, in their order, from one collection and one scan of the heap for all."""
    import gc
    gc.collect()                           # a slave that pythonfmu's reset replaced
    names = [fmu.fmu.instanceName for fmu in fmus]
    found, slave_types = {name: [] for name in names}, {}
    for o in gc.get_objects():
        kind = type(o)
        if kind not in slave_types:        # the question asked once per type, not once per object
            slave_types[kind] = any(c.__name__ == "ArmSlave" for c in kind.__mro__)
        if slave_types[kind] and o.instance_name in found:
            found[o.instance_name].append(o)
    slaves = []
    for name in names:
        slave, = found[name]
        slave.calls = []
        for method in ("get_real", "set_real"):
            def counted(*args, method=method, python=getattr(slave, method), slave=slave):
                slave.calls.append(method)
                return python(*args)
            setattr(slave, method, counted)    # what pythonfmu's binary calls by name
        slaves.append(slave)
    return slaves


def test_the_steps_real_values_bypass_pythonfmus_path_with_the_same_numbers(open_fmu):
    """getReal and setReal of our FMUs call the slave's plan without pythonfmu's get_real/set_real; the
    values are those of its Python path (which reads each variable alone, here), also after reset (a
    new slave); a list the plan declines (an Integer) goes pythonfmu's way, with its error."""
    c = open_fmu("controller", "fast_controller").initialize()
    slave = _slave(c)
    inputs = {f"{v}[{i}]": 0.1 * k - 0.03 * i for k, v in enumerate(("q", "dq", "qd", "dqd", "ddqd", "f_hat"))
              for i in (1, 2)}
    for _ in range(2):
        c.set(inputs)
        got = c.get(["tau[2]", "q[1]", "tau[1]", "Kff[2,1]"])
        assert slave.calls == []
        assert got == [type(slave).get_real(slave, [c.vr[n]])[0] for n in ["tau[2]", "q[1]", "tau[1]", "Kff[2,1]"]]
        inputs = {name: -value for name, value in inputs.items()}
    with pytest.raises(FMICallException):
        c.call("getReal", [c.vr["q[1]"], c.vr["law"]])
    assert slave.calls[0] == "get_real"
    p = open_fmu("plant", "fast_plant").initialize({"q0[1]": 0.25})
    p.call("reset")
    fresh = open_fmu("plant").initialize()
    p.initialize()
    for fmu in (p, fresh):
        fmu.set({"tau[1]": 4.0, "tau[2]": -2.0})
        fmu.step(H)
    slave = _slave(p)
    assert p.get(vec("q") + vec("dq")) == fresh.get(vec("q") + vec("dq"))
    assert slave.calls == []


def test_an_error_in_a_fast_read_is_reported_once_as_pythonfmu_reports_it(open_fmu):
    """The controller refuses bad gains when its torque is read in initialization mode: the fast attempt's
    message is taken back and pythonfmu's path makes the call again, so the host sees one message and
    the status pythonfmu gives a raised exception (fmi2Fatal), as with its path alone."""
    c = open_fmu("controller", "bad_gain", logging_on=True)
    c.call("setupExperiment", None, 0.0)
    c.call("enterInitializationMode")
    c.set({"beta": 4})
    with pytest.raises(FMICallException) as info:
        c.call("getReal", [c.vr["tau[1]"], c.vr["tau[2]"]])
    assert info.value.status == 4      # pythonfmu reports a raised exception at fmi2Fatal
    errors = [m for status, _, m in c.log if status == 3 and "beta = 4" in m]
    assert len(errors) == 1, c.log


@pytest.mark.parametrize("outcome", ["raises", "false", "logs"])
def test_a_step_that_does_not_simply_succeed_is_reported_as_pythonfmu_reports_it(open_fmu, outcome):
    """The fast path makes the step itself; one that raises, returns false or logs is handed to pythonfmu's
    binary, which reports it as its own: the exception's text at fmi2Fatal, fmi2Discard, or the message
    and fmi2OK; the step is made once (the plant's time advances by one call)."""
    fmu = open_fmu("plant", f"step_{outcome}", logging_on=True).initialize()
    slave = _slave(fmu)
    cls, steps = type(slave), []
    original = cls.do_step

    def do_step(self, current_time, step_size):
        steps.append(current_time)
        if outcome == "raises":
            raise ArithmeticError("plant diverged at %s" % current_time)
        if outcome == "logs":
            self.log("a note from the step")
        return outcome != "false"
    cls.do_step = do_step
    try:
        status = fmu.call("fmi2DoStep", fmu.fmu.component, 0.0, H, 1)
    except FMICallException as failed:   # the instance is abandoned: pythonfmu drops a slave that raised
        status = failed.status
    finally:
        cls.do_step = original
    assert steps == [0.0]
    assert status == {"raises": 4, "false": 2, "logs": 0}[outcome]
    if outcome == "raises":
        assert any(s == 4 and "ArithmeticError('plant diverged at 0.0')" in m for s, _, m in fmu.log), fmu.log
    if outcome == "logs":
        assert [m for _, _, m in fmu.log if "a note" in m] == ["a note from the step"]
    assert "do_step" not in vars(slave)


def test_instances_made_at_once_on_several_threads_each_serve_their_own_slave(open_fmu):
    """Each FMU binary registers the slave pythonfmu makes under the instantiating thread (fastcalls.c):
    plants and controllers instantiated at the same time on two threads each read their own slave."""
    import threading
    made, start = {}, threading.Barrier(2)

    def instantiate(name):
        start.wait()
        for k in range(4):
            made[f"{name}_t{k}"] = open_fmu(name, f"{name}_t{k}")
    threads = [threading.Thread(target=instantiate, args=(name,)) for name in ("plant", "controller")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    instances = sorted(made.items())
    for k, (instance, fmu) in enumerate(instances):
        fmu.initialize({"q0[1]": 0.1 * k} if instance.startswith("plant") else {"kp": 100.0 + k})
    for (instance, fmu), slave in zip(instances, _slaves([fmu for _, fmu in instances])):
        names = vec("q") + vec("dq") if instance.startswith("plant") else vec("tau") + ["kp"]
        assert fmu.get(names) == type(slave).get_real(slave, [fmu.vr[n] for n in names])
        assert slave.calls == []       # served by the fast path, from this instance's own slave
