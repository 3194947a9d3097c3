"""FMUs built for an arm (fmus/arm_build.py) and how a system description asks for them.

n-joint variables, true output dependencies and a clean ``fmpy validate``; the FMUs give the shared
code's numbers; the observer's error decays as the matrix exponential for n = 3 and 6; the paper's
arm through the n-joint code agrees with the closed-form FMUs (NDO-PD over 3 s); FMUs are cached
by the arm's content; a bad arm, an arm on a file or on the native plant are config errors, all at once.
The FMI 3.0 builds for an arm (NAME_fmi3, arrays of n): the FMI 2.0 builds' variables and dependencies, and
their studies' numbers (examples/planar3_fmi3.json byte for byte, the PUMA 560 over a short run).
"""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import Fmu
from errorfmus.cosimerr_harness import main
from fmpy import extract, read_model_description
from fmpy.validation import validate_fmu
from scipy.linalg import expm

from cosim.description import config
from cosim.errors import ConfigError
from cosim.fmi import loader
from cosim.results.recorder import MemoryRecorder
from cosim.run import execution
from fmus import arm_build, arms, build
from fmus.shared import chain, plant
from studies.arm_studies import paper_with_arm, with_fmi3_blocks

ROOT = Path(__file__).resolve().parent.parent
ARMS = ROOT / "examples" / "arms"
NAMES = tuple(build.PYTHON_FMUS)                 # the FMI 2.0 builds; NAME_fmi3 the FMI 3.0 ones


@pytest.fixture(scope="module")
def built():
    """{arm: {name: (path, model description)}} for planar3 and the PUMA 560, FMI 2.0 and 3.0."""
    found = {}
    for name in ("planar3", "puma560"):
        paths = arm_build.ensure_built(arm_build.ARM_FMUS, ARMS / f"{name}.json")
        found[name] = {k: (p, read_model_description(str(p))) for k, p in paths.items()}
    return found


@pytest.fixture(scope="module")
def instance(built, tmp_path_factory):
    """(arm, name) -> an Fmu of that build, its FMU extracted once under pytest's temporary folder (fmpy.extract's
    own temporary folders are never removed); only the FMUs that a test instantiates (3 of 16, 9 MB each)."""
    root, unzipped = tmp_path_factory.mktemp("arm_fmus"), {}

    def make(arm, name):
        path, md = built[arm][name]
        if (arm, name) not in unzipped:
            unzipped[arm, name] = extract(str(path), unzipdir=str(root / arm / name))
        return Fmu(path, unzipped[arm, name], md, f"{arm}_{name}")
    return make


@pytest.mark.parametrize("arm", ["planar3", "puma560"])
def test_fmpy_validate_and_n_joint_variables_with_true_dependencies(built, arm):
    n = {"planar3": 3, "puma560": 6}[arm]
    for name in NAMES:
        path, md = built[arm][name]
        assert validate_fmu(str(path)) == [], name
        names = [v.name for v in md.modelVariables]
        assert not {"m1", "l1", "J1", "g"} & set(names), name          # the model is the bundled arm
        deps = {o.variable.name: sorted(d.name for d in o.dependencies) for o in md.outputs}
        if name == "plant":
            assert sorted(deps) == sorted(f"{v}[{i}]" for v in ("q", "dq", "tau_f") for i in range(1, n + 1))
            assert all(d == [] for d in deps.values()) and f"tau[{n}]" in names and f"mu_c[{n}]" in names
        if name == "observer":
            assert deps == {f"f_hat[{i}]": [f"dq[{i2}]" for i2 in sorted(range(1, n + 1), key=str)]
                            for i in range(1, n + 1)}
        if name == "controller":
            assert len(deps) == n and all(len(d) == 6 * n for d in deps.values()) and f"Kff[{n},{n}]" in names
        if name == "trajectory":
            assert sorted(deps) == sorted(f"{v}[{i}]" for v in ("qd", "dqd", "ddqd") for i in range(1, n + 1))


def test_the_plant_fmu_runs_the_shared_code_to_the_bit(instance):
    model = chain.Chain(arms.load(ARMS / "puma560.json"))
    fmu = instance("puma560", "plant")
    q0, tau = [0.1 * i for i in range(6)], [3.0, -20.0, 5.0, 0.5, -0.3, 0.2]
    fmu.initialize({**{f"q0[{i + 1}]": v for i, v in enumerate(q0)}, **{f"tau[{i + 1}]": v for i, v in enumerate(tau)}})
    q, dq = list(q0), [0.0] * 6
    for _ in range(50):
        fmu.step(1e-3)
        q, dq, _ = plant.step(q, dq, tau, 1e-3, 1, model, model.viscous, model.coulomb)
    assert fmu.get_vector("q", 6) == q and fmu.get_vector("dq", 6) == dq
    fmu.close()


@pytest.mark.parametrize("arm", ["planar3", "puma560"])
def test_observer_error_decays_as_the_matrix_exponential(instance, arm):
    """At rest (dq = 0) with a constant tau the disturbance is f = G - tau; zeta(t) = expm(-r M^-1 t) zeta(0)
    (40 RK4 sub-steps per step: r / lambda_min(M) is up to 2000 1/s here, and RK4 is then exact to 1e-9)."""
    model = chain.Chain(arms.load(ARMS / f"{arm}.json"))
    n, r, h = model.n, 250.0, 1e-3
    q = [0.4 - 0.15 * i for i in range(n)]
    f = np.array([2.0 * (-1) ** i for i in range(n)])
    tau = np.array(model.gravity(q)) - f
    fmu = instance(arm, "observer")
    fmu.initialize({"r": r, "n_substeps": 40, **{f"q[{i + 1}]": v for i, v in enumerate(q)},
                    **{f"tau[{i + 1}]": v for i, v in enumerate(tau)}})
    lam = expm(-r * np.linalg.inv(np.array(model.inertia(q))) * h)
    zeta = f.copy()                                   # f_hat(0) = 0
    for _ in range(200):
        fmu.step(h)
        zeta = lam @ zeta
        np.testing.assert_allclose(f - np.array(fmu.get_vector("f_hat", n)), zeta, atol=1e-6 * np.max(np.abs(f)))
    assert np.max(np.abs(zeta)) < 1e-3 * np.max(np.abs(f))   # it did decay over the 0.2 s
    fmu.close()


def joint_angles(path, variant, stop):
    """plant.q of every communication point of one run, (steps + 1) x 2."""
    rec = MemoryRecorder()
    result = execution.Run(config.load(path).system(variant, {"stop": stop})).execute([rec])
    assert result.status == "ok"
    return rec.frame()[["plant.q[1]", "plant.q[2]"]].to_numpy()


def test_the_paper_arm_through_the_n_joint_code_agrees_with_the_closed_form_fmus(tmp_path):
    """NDO-PD over 3 s (the 10 s run takes 3 times as long for the same code paths): the break-away from rest
    and the reversal of both joints at the trajectory's peak (t = 2.5 s)."""
    closed = joint_angles(ROOT / "paper.json", "NDO-PD", 3.0)
    general = joint_angles(paper_with_arm(tmp_path), "NDO-PD", 3.0)
    assert closed.shape == (3001, 2) and np.max(np.abs(closed - general)) < 1e-12
    assert all(2000 < k < 3000 for k in np.argmax(closed, axis=0))         # both joints turned back


def test_fmus_are_cached_by_the_arms_content(tmp_path):
    copy = tmp_path / "copy.json"
    shutil.copy(ARMS / "planar3.json", copy)
    first = arm_build.ensure_built(["trajectory"], ARMS / "planar3.json")["trajectory"]
    assert arm_build.ensure_built(["trajectory"], copy)["trajectory"] == first
    data = json.loads(copy.read_text())
    data["joints"][0]["mass"] = 4.5
    copy.write_text(json.dumps(data))
    assert arm_build.ensure_built(["trajectory"], copy)["trajectory"].parent != first.parent


def test_arm_problems_are_config_errors_reported_together(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"name": "x", "dh": "craig", "gravity": [0, 0], "joints": []}))
    system = {"components": {"plant": {"fmu": "builtin:plant", "build": {"arm": "bad.json"}},
                             "plant3": {"fmu": "builtin:plant_fmi3", "build": {"arm": "bad.json"}},
                             "native": {"fmu": "builtin:native_plant", "build": {"arm": str(ARMS / "planar3.json")}},
                             "missing": {"fmu": "builtin:observer", "build": {"arm": "nowhere.json"}}},
              "experiment": {"stop": 1.0, "step": 0.001}}
    path = tmp_path / "system.json"
    path.write_text(json.dumps(system))
    with pytest.raises(ConfigError) as info:
        loader.load_fmus(config.load(path).system())
    text = info.value.report()
    assert "4 of the system's FMUs cannot be used" in text
    assert "$.components.plant: builtin:plant cannot be provided" in text and "$.dh: 'craig' is not one of" in text
    assert "$.components.plant3: builtin:plant_fmi3 cannot be provided" in text
    assert "builtin:native_plant takes no 'arm' build option" in text
    assert "$.components.missing: builtin:observer cannot be provided: cannot read the arm description" in text


def test_an_arm_on_an_fmu_file_is_a_config_error(tmp_path):
    path = tmp_path / "system.json"
    path.write_text(json.dumps({"components": {"p": {"fmu": "plant.fmu", "build": {"arm": "a.json"}}},
                                "experiment": {"stop": 1.0, "step": 0.001}}))
    with pytest.raises(ConfigError) as info:
        config.load(path)
    assert info.value.problems == ["$.components.p.build: only a builtin FMU takes build options; 'plant.fmu' is a file"]


# --- FMI 3.0 builds for an arm -------------------------------------------------------------------
@pytest.mark.parametrize("arm", ["planar3", "puma560"])
def test_fmi3_builds_have_arrays_of_n_and_the_fmi2_builds_variables_and_dependencies(built, arm):
    n = {"planar3": 3, "puma560": 6}[arm]
    for name in NAMES:
        path, md = built[arm][name + build.FMI3]
        assert validate_fmu(str(path)) == [], name
        assert md.fmiVersion == "3.0" and path.name == f"{name}_fmi3.fmu" and path.parent == built[arm][name][0].parent
        fmi2 = built[arm][name][1]
        assert set(loader.FmuFile(path).variables) - {"time"} == {v.name for v in fmi2.modelVariables}, name
        shapes = {v.name: [int(d.start) for d in v.dimensions] for v in md.modelVariables if v.dimensions}
        assert set(map(tuple, shapes.values())) <= {(n,), (n, n)} and len(shapes) >= 3, name
        assert shapes.get("Kff", [n, n]) == [n, n] and ("Kff" in shapes) == (name == "controller")
        deps = {o.variable.name: sorted(d.name for d in o.dependencies) for o in md.outputs}
        assert deps == {o.variable.name.split("[")[0]: sorted({d.name.split("[")[0] for d in o.dependencies})
                        for o in fmi2.outputs}, name


def study_csvs(capsys, path, folder, stop):
    """{file name: bytes} of the CSV files that the command line (in this process) writes for the study ``path``."""
    code, _, err = main(capsys, path, "-o", folder, "-q", "--no-figures", "--stop", stop)
    assert code == 0, err
    return {p.name: p.read_bytes() for p in sorted(Path(folder).glob("*.csv"))}


def test_planar3_fmi3_is_planar3_with_fmi3_blocks_and_writes_its_csv_files_byte_for_byte(capsys, tmp_path):
    fmi2, fmi3 = (json.loads((ROOT / "examples" / f).read_text()) for f in ("planar3.json", "planar3_fmi3.json"))
    assert {k: v for k, v in fmi3.items() if k not in ("name", "description")} == \
        {k: v for k, v in with_fmi3_blocks(fmi2).items() if k not in ("name", "description")}
    first, second = (study_csvs(capsys, ROOT / "examples" / f, tmp_path / f, 0.3)
                     for f in ("planar3.json", "planar3_fmi3.json"))
    assert {"NDO-NTSMC.csv", "NTSMC.csv", "NDO-PD.csv", "metrics.csv"} <= set(first) and first == second


def test_puma560_with_fmi3_blocks_gives_the_fmi2_numbers(tmp_path):
    """Every variant of the 6-DOF study over 0.05 s (50 steps): the same recorded values, bit for bit."""
    path = tmp_path / "puma560_fmi3.json"
    path.write_text(json.dumps(with_fmi3_blocks(json.loads((ROOT / "examples" / "puma560.json").read_text()),
                                                ROOT / "examples")))
    study = config.load(ROOT / "examples" / "puma560.json")
    for variant in study.variant_names:
        frames = []
        for source in (ROOT / "examples" / "puma560.json", path):
            rec = MemoryRecorder()
            assert execution.Run(config.load(source).system(variant, {"stop": 0.05})).execute([rec]).status == "ok"
            frames.append(rec.frame())
        assert list(frames[0].columns) == list(frames[1].columns) and "plant.q[6]" in frames[0].columns
        assert len(frames[0]) == 51 and np.array_equal(frames[0].to_numpy(), frames[1].to_numpy()), variant
        assert frames[0]["plant.q[6]"].iloc[-1] != frames[0]["plant.q[6]"].iloc[0]
