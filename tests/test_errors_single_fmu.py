"""One FMU on the command line (python -m cosim.master model.fmu) given what it cannot run: one clear
message naming the option and the fix, the documented exit code, no traceback.  The FMU is the C
conformance FMU (DefaultExperiment 0 to 1 s, step 0.1 s)."""
import pytest

from conformance.build import fmu
from errorfmus.cosimerr_harness import main, write_system

CONFIG, FMU = 2, 3


@pytest.fixture(scope="module")
def cs():
    return fmu("cs")


def run(capsys, tmp_path, *args):
    return main(capsys, *args, "-q", "-o", tmp_path / "out")


def refused(capsys, tmp_path, *args):
    """The one-FMU command with ``args``, which must be a config error (exit 2): its stderr."""
    code, _, err = run(capsys, tmp_path, *args)
    assert code == CONFIG, err
    return err


def test_set_unknown_variable_lists_the_names(capsys, tmp_path, cs):
    err = refused(capsys, tmp_path, cs, "--set", "gian=2")
    assert ("config error: --set gian: conf_cs.fmu has no variable 'gian' (did you mean 'gain'?); its variables "
            "are gain, bias, t_terminate, u, y, x, time,") in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("setting, message", [
    ("count_step=1.5", "config error: --set count_step=1.5: 'count_step' is Integer; '1.5' is not a value of it "
                       "(e.g. 3)"),
    ("enabled=maybe", "config error: --set enabled=maybe: 'enabled' is Boolean; 'maybe' is not a value of it "
                      "(e.g. true or false)"),
    ("gain=fast", "config error: --set gain=fast: 'gain' is Real; 'fast' is not a value of it (e.g. 1.5)"),
    ("gain", "config error: --set gain: expected NAME=VALUE, e.g. --set k=2.5")])
def test_set_wrong_type(capsys, tmp_path, cs, setting, message):
    code, _, err = run(capsys, tmp_path, cs, "--set", setting)
    assert code == CONFIG and message in err, err


def test_set_values_are_typed_by_the_variable(capsys, tmp_path, cs):
    code, _, err = run(capsys, tmp_path, cs, "--set", "count_step=2", "--set", "enabled=false", "--set", "label=go",
                       "--set", "gain=2", "--record", "n", "--record", "b")
    assert code == 0, err
    rows = (tmp_path / "out" / "base.csv").read_text().splitlines()
    assert rows[0] == "time,conf_cs.n,conf_cs.b" and len(rows) == 12


@pytest.mark.parametrize("args, message", [
    (["--output-interval", "-0.1"],
     "config error: --output-interval -0.1: the interval between rows must be a positive number of seconds"),
    (["--output-interval", "0.3"],
     "config error: --output-interval 0.3: does not divide the run from 0 s to 1 s (10 steps of 0.1 s into "
     "rows every 3 steps); use e.g. --output-interval 0.2 or another --stop"),
    (["--step", "0.1", "--output-interval", "0.15"],
     "config error: --output-interval 0.15: not a whole multiple of the step 0.1 s (--step); use e.g. "
     "--output-interval 0.1 or a --step that divides it"),
    (["--step", "0.3"],
     "config error: the experiment: start from the FMU's DefaultExperiment, stop from the FMU's "
     "DefaultExperiment, step from --step: step = 0.3 does not divide stop - start = 1.0"),
    (["--start", "1", "--stop", "0.5"],
     "config error: the experiment: start from --start, stop from --stop, step from the FMU's "
     "DefaultExperiment: stop = 0.5 must be greater than start = 1.0"),
], ids=["output interval negative", "output interval not dividing the run",
        "output interval not a multiple of the step", "step not dividing the run", "stop before start"])
def test_experiment_options_that_cannot_run(capsys, tmp_path, cs, args, message):
    """Times the single-FMU run cannot keep: one message naming the option, where each time came from,
    and a fix."""
    assert message in refused(capsys, tmp_path, cs, *args)


def test_fmu_step_shortened_to_divide_the_output_interval(capsys, tmp_path, cs):
    code, _, err = run(capsys, tmp_path, cs, "--output-interval", "0.25", "--record", "y")
    assert code == 0, err
    assert ("warning: the step 0.1 s (the FMU's DefaultExperiment) does not divide --output-interval = 0.25 s; the "
            "run steps at 0.0833333333333 s (3 per interval); give --step to choose another") in err
    assert [r.split(",")[0] for r in (tmp_path / "out" / "base.csv").read_text().splitlines()[1:]] == [
        "0.0", "0.25", "0.5", "0.75", "1.0"]


def test_directory_as_the_fmu(capsys, tmp_path):
    (tmp_path / "dir.fmu").mkdir()
    err = refused(capsys, tmp_path, tmp_path / "dir.fmu")
    assert f"config error: {tmp_path}/dir.fmu: is a directory, not an FMU file (an .fmu is a zip archive)" in err


def test_not_a_zip_as_the_fmu(capsys, tmp_path):
    (tmp_path / "text.fmu").write_text("hello")
    code, _, err = run(capsys, tmp_path, tmp_path / "text.fmu")
    assert code == FMU
    assert f"FMU error: {tmp_path}/text.fmu: not an FMU (not a zip archive)" in err


def test_missing_fmu_file(capsys, tmp_path):
    err = refused(capsys, tmp_path, tmp_path / "nothere.fmu")
    assert f"config error: {tmp_path}/nothere.fmu: FMU file not found" in err


def test_record_name_the_fmu_lacks_lists_the_names(capsys, tmp_path, cs):
    err = refused(capsys, tmp_path, cs, "--record", "y", "--record", "z")
    assert "config error: --record: conf_cs.fmu has no variable 'z'; its variables are gain, bias," in err
    code, _, err = run(capsys, tmp_path, cs, "--record", "y", "--record", "z", "--record-lenient")
    assert code == 0 and "warning: --record: conf_cs.fmu has no variable z; left out (--record-lenient)" in err


def test_one_fmu_options_with_a_description(capsys, tmp_path, cs):
    path = write_system(tmp_path, {"c": {"fmu": str(cs)}})
    err = refused(capsys, tmp_path, path, "--set", "gain=2", "--record", "y")
    assert (f"config error: {path}: --set, --record apply to one FMU (python -m cosim.master model.fmu) only; in a "
            f"system description set these in the description") in err
