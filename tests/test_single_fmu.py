"""One FMU on its own (python -m cosim.master model.fmu, cosim.simulate) against fmpy.simulate_fmu on the
same settings, with fmusim as a third opinion, and the API against the command line's CSV.

The FMUs: ours (the native plant, CS and ME; the trajectory), the C test FMUs of tests/conformance (a
DefaultExperiment; edits with StepSize 0 and with none) and tests/errorfmus, the FMI 3.0 one of
tests/fmi3_fmus.  fmpy steps by t_k+1 - t_k, a few ulps off h, where ours steps by h exactly (the
master's grid): the values agree to 1e-12 (most to the last bit), and a co-simulation FMU that
sub-steps by ceil(h / dt) may take one sub-step more in fmpy, hence a wider band there.  The runs compared
with fmpy are tests/support/single_fmu_cases.py's CASES, whose differences studies/single_fmu_check.py
measures for docs/interop.md (tests/test_single_fmu_study.py: every comparison here is a case).
"""
import csv
import shutil
import subprocess
import warnings
from pathlib import Path

import fmpy
import numpy as np
import pytest

import cosim
from cosim.description import single_fmu
from conformance.build import fmu as conformance_fmu
from errorfmus.cosimerr_harness import run_cli
from fmi3_fmus.build import fmu as fmi3_fmu
from fmus import build
from support import single_fmu_cases
from support.fmi_tools import FMUSIM
from support.single_fmu_cases import CASES, fmpy_column


def simulate(path, **settings):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return cosim.simulate(path, **settings)


def assert_same(ours, ref, every=1, rtol=1e-12, atol=1e-15):
    """Every column of ours equals fmpy's (an FMI 3.0 array column split into its elements) at ours's rows;
    ``every``: fmpy recorded every step, ours every ``every``-th."""
    ref = ref[::every]
    assert len(ours) == len(ref)
    np.testing.assert_array_equal(ours["time"], ref["time"])
    compared = 0
    for name in ours.dtype.names[1:]:
        theirs = fmpy_column(ref, name)
        if theirs is None:
            continue
        if ours[name].dtype == object:
            assert list(ours[name]) == [x.decode() if isinstance(x, bytes) else x for x in theirs], name
        else:
            np.testing.assert_allclose(ours[name].astype(float), np.asarray(theirs, float), rtol=rtol, atol=atol,
                                       err_msg=name)
        compared += 1
    assert compared >= 1


@pytest.fixture(scope="module")
def ours():
    return {name: str(p) for name, p in build.ensure_built(["native_plant", "trajectory"]).items()}


def case(name, folder):
    """CASES[name] (tests/support/single_fmu_cases.py, which studies/single_fmu_check.py measures) run by both,
    and the assertion of its bound: (ours, fmpy's, the FMU)."""
    mine, ref, path = single_fmu_cases.run(name, folder)
    c = CASES[name]
    assert_same(mine, ref, every=c.every, rtol=c.rtol, atol=c.atol)
    return mine, ref, path


def test_native_plant_cs_equals_fmpy_with_rows_every_output_interval(tmp_path):
    """Rows every 10 steps of 1 ms are fmpy's rows (stepped at 1 ms) taken every 10th, bit for bit."""
    mine, _, _ = case("native_plant_cs", tmp_path)
    assert CASES["native_plant_cs"].every == 10 and len(mine) == 21


def test_native_plant_me_equals_fmpy(tmp_path):
    mine, _, _ = case("native_plant_me", tmp_path)     # CVODE both, restarted where each master restarts it
    assert len(mine) == 51


def test_trajectory_pythonfmu_equals_fmpy(tmp_path):
    mine, _, _ = case("trajectory", tmp_path)
    assert len(mine) == 21


def test_conformance_cs_defaults_from_its_default_experiment(tmp_path):
    """No option: 0 to 1 s in steps of 0.1 s (its DefaultExperiment), as fmpy does without options."""
    assert CASES["conformance_cs"].ours == {} == CASES["conformance_cs"].fmpy
    mine, _, _ = case("conformance_cs", tmp_path)      # atol 2e-7: its RK4 sub-steps, ceil(h / dt) on t_k+1 - t_k
    assert list(mine["time"]) == pytest.approx([k / 10 for k in range(11)], abs=1e-15)


def test_conformance_me_with_its_default_experiment_equals_fmpy(tmp_path):
    mine, _, _ = case("conformance_me", tmp_path)
    assert len(mine) == 1001            # 0 to 10 s every 0.01 s


def test_step_size_zero_takes_fmpys_auto_interval(tmp_path):
    """A StepSize 0 (fmpy divides by it: ZeroDivisionError) counts as missing: auto_interval(1 s) = 2 ms."""
    mine, _, path = case("step_size_zero", tmp_path)
    assert fmpy.read_model_description(str(path)).defaultExperiment.stepSize == "0"
    with pytest.raises(ZeroDivisionError):
        fmpy.simulate_fmu(str(path))
    assert len(mine) == 501 and mine["time"][1] == 0.002


def test_no_default_experiment_runs_one_second(tmp_path):
    mine, _, _ = case("no_default_experiment", tmp_path)
    assert mine["time"][-1] == 1.0 and len(mine) == 501


@pytest.mark.parametrize("name", ["cosimerr_warning", "cosimerr_guid_check"])
def test_error_test_fmus_equal_fmpy(name, tmp_path):
    mine, _, _ = case(name, tmp_path)
    assert len(mine) == 11


def test_fmi3_arrays_and_types_equal_fmpy(tmp_path):
    mine, _, _ = case("fmi3_types", tmp_path)
    assert "y[3]" in mine.dtype.names and "M[2,1]" in mine.dtype.names


def test_record_lenient_leaves_out_what_the_fmu_lacks(ours):
    with pytest.warns(UserWarning, match=r"--record: trajectory.fmu has no variable der_h; left out"):
        mine = cosim.simulate(ours["trajectory"], stop=0.01, record=["time", "qd", "der_h"], record_lenient=True)
    assert mine.dtype.names == ("time", "qd[1]", "qd[2]")


def test_api_equals_the_command_lines_csv_bit_for_bit(ours, tmp_path):
    args = ["--stop", "0.3", "--output-interval", "0.01", "--set", "tau[1]=1.25"]
    code, _, err = run_cli(ours["native_plant"], "-q", "-o", tmp_path, *args)
    assert code == 0, err
    with open(tmp_path / "base.csv", newline="") as f:
        rows = list(csv.reader(f))
    mine = simulate(ours["native_plant"], stop=0.3, output_interval=0.01, parameters={"tau[1]": "1.25"})
    assert [c.split(".", 1)[-1] for c in rows[0]] == list(mine.dtype.names)
    assert [[float(x) for x in r] for r in rows[1:]] == [list(r) for r in mine.tolist()]
    also = simulate(ours["native_plant"], stop=0.3, output_interval=0.01, parameters={"tau[1]": 1.25},
                    output_dir=tmp_path / "api")
    assert (tmp_path / "api" / "base.csv").read_bytes() == (tmp_path / "base.csv").read_bytes()
    assert also.tolist() == mine.tolist()


def test_frame_and_run_description():
    pd = pytest.importorskip("pandas")
    df = simulate(conformance_fmu("cs"), record=["y", "s"], frame=True)
    assert isinstance(df, pd.DataFrame) and list(df.columns) == ["time", "y", "s"]
    runs = cosim.run_description(Path(__file__).resolve().parents[1] / "examples" / "native_plant.json",
                                 variants=["NDO-PD"], stop=0.01)
    assert list(runs) == ["NDO-PD"] and runs["NDO-PD"]["time"][-1] == 0.01


@pytest.mark.skipif(not FMUSIM.exists() or shutil.which("ldd") is None, reason="no fmusim")
@pytest.mark.parametrize("which", ["native_plant", "conformance"])
def test_fmusim_third_opinion(ours, which, tmp_path):
    """fmusim (the Modelica Association's importer) on the same settings, at its %.16g precision."""
    path = ours["native_plant"] if which == "native_plant" else str(conformance_fmu("cs"))
    out = tmp_path / "fmusim.csv"
    r = subprocess.run([str(FMUSIM), "--interface-type", "cs", "--stop-time", "0.5", "--output-interval", "0.01",
                        "--output-file", str(out), path], capture_output=True, text=True, timeout=60)
    if r.returncode != 0 and "error while loading shared libraries" in r.stderr:
        pytest.skip(f"fmusim lacks its runtime packages: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    ref = np.genfromtxt(out, delimiter=",", names=True, deletechars="", dtype=None, encoding="utf-8")
    mine = simulate(path, stop=0.5, step=0.01)
    assert len(ref) == len(mine)
    for name in (n for n in mine.dtype.names if n in ref.dtype.names and mine[n].dtype != object):
        np.testing.assert_allclose(mine[name].astype(float), ref[name].astype(float), rtol=1e-15, atol=2e-7,
                                   err_msg=name)


def test_input_table_drives_the_inputs(tmp_path):
    mine, ref, _ = case("input_ramp", tmp_path)
    assert (tmp_path / "input_ramp_in.csv").read_text(encoding="utf-8") == "time,u\n0.0,0.0\n1.0,1.0\n"
    # y = u, set at t_k before the step from t_k (as fmpy does): the row of t_k+1 holds u(t_k) = t_k
    np.testing.assert_allclose(mine["y"][1:], mine["time"][:-1], rtol=1e-15, atol=0)
    assert_same(mine, ref)


def test_inputs_no_table_feeds_are_one_warning_that_says_why(ours, tmp_path):
    """fmpy runs them at their start values without a word; we say so once, naming them and why, and the
    run's own check ("input ... is not connected", one per input) stays silent."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        alone = cosim.simulate(ours["native_plant"], stop=0.002, step=0.001)
    said = [str(w.message) for w in caught]
    assert said == ["native_plant.fmu: inputs tau[1], tau[2] keep their start values: no --input table is given"]
    table = tmp_path / "in.csv"
    table.write_text("time,tau[1]\n0,1\n1,2\n", encoding="utf-8")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mine = cosim.simulate(ours["native_plant"], stop=0.002, step=0.001, inputs=table)
    said = [str(w.message) for w in caught]
    assert said == ["native_plant.fmu: input tau[2] keeps its start value: no column of --input in.csv names it"]
    assert mine["q[1]"][-1] != alone["q[1]"][-1]     # the table's tau[1] reached the plant


def test_auto_interval_is_fmpys():
    from fmpy.util import auto_interval

    for t in (1e-3, 0.7, 1.0, 2.5, 3.0, 10.0, 45.0, 1e4):
        assert single_fmu.auto_interval(t) == pytest.approx(auto_interval(t), rel=1e-15)


def test_the_descriptions_it_makes_pass_the_system_schema(tmp_path):
    """The one-FMU description is made by code and not checked against the JSON Schema at run time (its import
    costs start-up): every kind it makes is checked here instead."""
    from cosim.description import config

    table = tmp_path / "in.csv"
    table.write_text("time,u\n0,0\n1,1\n", encoding="utf-8")
    cases = [(conformance_fmu("cs"), {}), (conformance_fmu("cs"), {"inputs": table, "tolerance": 1e-6}),
             (conformance_fmu("me"), {"interface": "model-exchange", "output_interval": 0.1}),
             (fmi3_fmu(), {"stop": 0.5, "record": ["y"]})]
    for fmu, options in cases:
        study = single_fmu.load(fmu, **options)
        assert config.schema_problems(study.data, config.system_schema()) == [], (fmu, options)
