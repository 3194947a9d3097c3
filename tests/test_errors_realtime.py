"""Paced runs and the live scope under bad input: a machine that cannot keep up (a test FMU that
sleeps in fmi2DoStep), bad factors and lateness limits, unknown live signals, a taken port,
and SIGINT/SIGTERM during a paced run.  The catalogue is docs/errors.md."""
import csv
import signal
import socket
import subprocess
import time

import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import command, env, main, write_system

from cosim.run import step_loop

STEPS = {"start": 0.0, "stop": 0.3, "step": 0.01}


def sleeper(tmp_path, at, sleep, experiment=None, isolated=False):
    """A system of the sleeping clock FMU: its steps from t = at on take ``sleep`` seconds."""
    fmu = cosimerr_builder.build_c("cosimerr_sleep", "CosimErrSleep")
    if fmu is None:
        pytest.skip("no C compiler")
    spec = {"fmu": str(fmu), "parameters": {"at": at, "sleep": sleep}, **({"isolated": True} if isolated else {})}
    return write_system(tmp_path, {"f": spec}, experiment=experiment or STEPS, outputs={"variables": ["f.y"]})


def rows(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def written(path):
    """The whole lines in ``path`` so far (0 while it does not exist)."""
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


@pytest.fixture(params=["compiled loop", "python loop", "isolated"])
def loop(request, monkeypatch):
    if request.param == "python loop":
        monkeypatch.setenv("COSIM_STEP_LOOP", "python")
        monkeypatch.setattr(step_loop, "_LIBRARY", {})
    return request.param


def test_a_paced_run_that_falls_behind_fails_under_the_fail_policy(tmp_path, capsys, loop):
    """Steps from t = 0.1 s take 50 ms of a 10 ms step: t = 0.11 s is at least 40 ms late, more than the
    default limit of one step (10 ms): exit 4 there (or earlier, if load made an earlier point that late),
    the required and achieved factor named, the rows kept."""
    system = sleeper(tmp_path, 0.1, 0.05, isolated=loop == "isolated")
    code, out, err = main(capsys, system, "-q", "-o", tmp_path / "out", "--real-time", "--overrun", "fail",
                          "--lateness-column")
    assert code == 4, err
    # t = 0.11 s at the latest: a loaded machine may fall 10 ms behind before the slow steps start
    reached = float(err.split("real time: t = ")[1].split(" s was reached")[0])
    assert reached <= 0.11 and "more than max_lateness = 10 ms" in err, err
    assert "the machine cannot keep up; required factor 1, achieved" in err, err
    table = rows(tmp_path / "out" / "base.csv")
    assert table[0] == ["time", "f.y", "lateness"] and float(table[-1][0]) == reached   # the rows up to it kept
    assert float(table[-1][2]) > 0.01               # the point that failed was later than the limit
    if reached == 0.11:
        assert float(table[-1][2]) >= 0.04 - 1e-3   # the sleep alone makes it that late


def test_a_paced_run_that_falls_behind_catches_up_and_reports_its_overruns(tmp_path, capsys, loop):
    """The five steps from t = 0.25 s take 50 ms each: at least five points are late; under catch-up the
    run ends (exit 0, every row) and the summary counts them and says the machine could not keep up."""
    system = sleeper(tmp_path, 0.25, 0.05, isolated=loop == "isolated")
    code, out, err = main(capsys, system, "-q", "-o", tmp_path / "out", "--real-time")
    assert code == 0, err
    assert len(rows(tmp_path / "out" / "base.csv")) == 32
    overruns = int(out.split("overrun(s)")[0].rsplit(",", 1)[1])
    assert overruns >= 5, out
    assert f"the machine could not keep up at every step: {overruns} of 30 points were late (required factor 1" \
           in out, out


@pytest.mark.parametrize("args, phrase", [
    (["--real-time", "0"], "--real-time needs a number greater than 0"),
    (["--real-time", "-2"], "--real-time needs a number greater than 0"),
    (["--real-time", "inf"], "--real-time needs a number greater than 0"),
    (["--real-time", "nan"], "--real-time needs a number greater than 0"),
    (["--real-time", "--max-lateness", "0"], "--max-lateness needs a number greater than 0"),
])
def test_a_real_time_factor_or_lateness_that_is_not_positive_is_refused(tmp_path, capsys, args, phrase):
    system = sleeper(tmp_path, 0.0, 0.0)
    with pytest.raises(SystemExit) as exc:
        main(capsys, system, "-q", "-o", tmp_path / "out", *args)
    assert exc.value.code == 2
    assert phrase in capsys.readouterr().err


def test_a_real_time_factor_of_zero_in_the_description_is_a_config_error(tmp_path, capsys):
    system = sleeper(tmp_path, 0.0, 0.0, experiment={**STEPS, "real_time": 0, "overrun": "later"})
    code, _, err = main(capsys, system, "-q", "-o", tmp_path / "out")
    assert code == 2
    assert "$.experiment.real_time: 0 is less than or equal to the minimum of 0" in err, err
    assert "$.experiment.overrun: 'later' is not one of ['catch-up', 'fail']" in err, err


def test_an_unknown_live_signal_is_a_config_error_before_any_run(tmp_path, capsys):
    system = sleeper(tmp_path, 0.0, 0.0)
    code, _, err = main(capsys, system, "-q", "-o", tmp_path / "out", "--live", "--live-signals", "f.y,f.z")
    assert code == 2
    assert "--live-signals: 'f.z' is not a recorded signal (did you mean 'f.y'?); recorded signals are f.y" in err
    assert not (tmp_path / "out" / "base.csv").exists()


def test_a_live_port_in_use_is_a_config_error(tmp_path, capsys):
    system = sleeper(tmp_path, 0.0, 0.0)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code, _, err = main(capsys, system, "-q", "-o", tmp_path / "out", "--live", "--live-port", port)
    assert code == 2
    assert f"--live-port {port}: the live scope cannot listen on 127.0.0.1:{port}" in err, err


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_ends_a_paced_live_run_with_its_rows(tmp_path, signum, code):
    """A 30 s run paced at factor 1 with the live scope on, signalled once it has started: its exit code,
    and the rows so far written (the signal is seen within a step, not at the end of the run)."""
    system = sleeper(tmp_path, 0.0, 0.0, experiment={"start": 0.0, "stop": 30.0, "step": 0.01})
    out = tmp_path / "out"
    p = subprocess.Popen(command(system, "-o", out, "--real-time", "--live"), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env())
    try:
        deadline = time.monotonic() + 30
        while written(out / "base.csv.part") <= 11 and time.monotonic() < deadline:   # the header and 11 rows
            time.sleep(0.05)        # (the recorder flushes every 0.1 s of wall)
        p.send_signal(signum)
        stdout, stderr = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == code, stderr
    assert "Traceback" not in stderr
    table = rows(out / "base.csv")
    assert 10 < len(table) < 3000, len(table)
