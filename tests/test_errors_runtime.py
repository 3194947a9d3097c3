"""Failures during a run: the run stops with one message naming the component, the variable and
the time, exits with the documented code, and every row computed before the failure is in a
complete CSV under its final name.

The failing FMUs are in tests/errorfmus/.  Runs that end an FMU with an error, and the
signal tests, go through the command line in a child process, as a user would run it.
"""
import csv
import math
import os
import shutil
import signal
import subprocess
import time

import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import ROOT, command, env, main, run_cli, write_system

from cosim.run import execution
from fmus import build

FMU, SIMULATION, OUTPUT = 3, 4, 5
CLOCK = {"start": 0.0, "stop": 1.0, "step": 0.1}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("errorfmus")
    for stem in ("cosimerr_failing_step", "cosimerr_nan_output", "cosimerr_gain"):
        shutil.copy(cosimerr_builder.build(stem), folder / f"{stem}.fmu")
    return folder


def read_csv(path):
    """Header and rows of a results file; every row must be complete and numeric."""
    text = path.read_text()
    assert text.endswith("\n"), "the last row is cut"
    header, *rows = list(csv.reader(text.splitlines()))
    assert all(len(r) == len(header) for r in rows), "a row has missing fields"
    return header, [[float(x) for x in r] for r in rows]


def assert_on_grid(rows, start, step):
    """Row k is at t_k = start + k step exactly (the master never accumulates time)."""
    assert [r[0] for r in rows] == [start + k * step for k in range(len(rows))]


def one_component(fmus, tmp_path, stem, parameters, variable="y", experiment=CLOCK):
    return write_system(tmp_path, {"f": {"fmu": str(fmus / f"{stem}.fmu"), "parameters": parameters}},
                        experiment=experiment, outputs={"variables": [f"f.{variable}"]})


# --- an FMU's step fails -----------------------------------------------------------------------
@pytest.mark.parametrize("mode, status, log, flags", [
    (0, "discard", ["  - [error] cosimerr: deliberate failure at t = 0.5"], ()),
    (1, "fatal", ["  - [error] cosimerr: deliberate failure at t = 0.5"], ()),
    (1, "fatal", ["  - [error] cosimerr: deliberate failure at t = 0.5",
                  "  - [fatal] Fatal py exception encountered: [doStep] PyObject_CallMethod"], ("--fmu-logging",)),
])
def test_failing_step_keeps_results_and_reports_the_fmu_log(fmus, tmp_path, mode, status, log, flags):
    """do_step returns False (pythonfmu: discard, and fmi2Terminated, but with an error logged: a failure)
    or raises (pythonfmu: fatal) at t = 0.5 s.  The model's error message is shown with logging off;
    pythonfmu's own line about the exception (category none) only with --fmu-logging."""
    path = one_component(fmus, tmp_path, "cosimerr_failing_step", {"mode": mode, "fail_time": 0.5})
    code, out, err = run_cli(path, "-q", "-o", tmp_path / "out", *flags)
    assert code == SIMULATION, err
    assert f"simulation error: component 'f': fmi2DoStep returned {status} at t = 0.5 s" in err
    lines = err.splitlines()
    for line in log:
        assert line in lines, err
    assert "base         failed       5 steps" in out
    header, rows = read_csv(tmp_path / "out" / "base.csv")
    assert header == ["time", "f.y"]
    assert_on_grid(rows, 0.0, 0.1)
    assert len(rows) == 6  # t = 0, 0.1, ..., 0.5: every communication point before the failed step
    assert [r[1] for r in rows] == [r[0] for r in rows]
    assert not (tmp_path / "out" / "base.csv.part").exists()


def test_failing_step_of_one_variant_keeps_the_others(fmus, tmp_path, capsys):
    """The failed variant's results are kept and the next variant still runs; the exit code is 4."""
    path = one_component(fmus, tmp_path, "cosimerr_failing_step", {"fail_time": 0.3})
    data = path.read_text().rstrip()[:-1] + ', "variants": {"early": {}, "never": {"parameters": ' \
                                            '{"f": {"fail_time": 5.0}}}}}'
    path.write_text(data)
    code, out, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == SIMULATION
    assert len(read_csv(tmp_path / "out" / "early.csv")[1]) == 4
    assert len(read_csv(tmp_path / "out" / "never.csv")[1]) == 11
    assert "early        failed       3 steps" in out and "never        ok           10 steps" in out


def test_fmu_refuses_its_parameters_at_initialization(tmp_path):
    """An FMU error outside the step loop (here: the plant refuses a negative mass) is exit code 3."""
    build.ensure_built(["plant"])
    path = write_system(tmp_path, {"plant": {"fmu": "builtin:plant", "parameters": {"m1": -1.0}}},
                        outputs={"variables": ["plant.q"]})
    code, out, err = run_cli(path, "-q", "-o", tmp_path / "out")
    assert code == FMU, err
    assert "FMU error: component 'plant': fmi2ExitInitializationMode returned" in err
    assert "plant: parameter m1 = -1.0 must be > 0" in err
    assert not (tmp_path / "out" / "base.csv").exists()  # nothing was computed


# --- a value becomes NaN or Inf ----------------------------------------------------------------
@pytest.mark.parametrize("kind, value", [(0, "nan"), (1, "inf"), (2, "-inf")])
def test_non_finite_value_stops_the_run(fmus, tmp_path, capsys, kind, value):
    path = one_component(fmus, tmp_path, "cosimerr_nan_output", {"kind": kind, "bad_time": 0.25})
    code, out, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == SIMULATION
    assert f"simulation error: f.y = {value} at t = 0.3 s: the run diverged or the FMU failed; try a smaller " \
           f"step or check the parameters" in err
    header, rows = read_csv(tmp_path / "out" / "base.csv")
    assert [r[0] for r in rows] == [0.0, 0.1, 0.2]
    assert all(math.isfinite(v) for r in rows for v in r)


def test_non_finite_value_of_a_connected_output(fmus, tmp_path, capsys):
    """The check is on every exchanged value, not only on recorded ones; here at the first step."""
    path = write_system(tmp_path, {"n": {"fmu": str(fmus / "cosimerr_nan_output.fmu"), "parameters": {"bad_time": 0.1}},
                                   "g": {"fmu": str(fmus / "cosimerr_gain.fmu")}},
                        [{"from": "n.y", "to": "g.u"}], experiment=CLOCK)
    code, out, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == SIMULATION
    assert "simulation error: n.y = nan at t = 0.1 s" in err


# --- an FMU asks to end the run ------------------------------------------------------------------
def test_terminate_request_ends_the_run_normally(tmp_path, capsys):
    """fmi2Discard with fmi2Terminated (the C test FMU at t_terminate): exit 0, every point before kept."""
    from conformance.build import fmu

    path = write_system(tmp_path, {"c": {"fmu": str(fmu("cs")), "parameters": {"t_terminate": 0.5}}},
                        experiment=CLOCK, outputs={"variables": ["c.x"]})
    code, out, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == 0, err
    assert ("terminated: component 'c' asked to end the simulation at t = 0.5 s (fmi2DoStep: discard, "
            "fmi2Terminated); the run ends at t = 0.5 s, every communication point before is recorded") in err
    assert "base         terminated   5 steps" in out
    header, rows = read_csv(tmp_path / "out" / "base.csv")
    assert_on_grid(rows, 0.0, 0.1) and len(rows) == 6


# --- an algebraic loop does not converge -------------------------------------------------------
def loop(fmus, tmp_path, k):
    """a.y = k b.y + 1, b.y = k a.y: the fixed point a.y = 1 / (1 - k^2) exists for |k| != 1 (plain
    fixed-point iteration reaches it only for |k| < 1, the accelerated passes for any such k); for
    k = 1 there is none."""
    gain = str(fmus / "cosimerr_gain.fmu")
    return write_system(tmp_path, {"a": {"fmu": gain, "parameters": {"k": k, "c": 1.0}},
                                   "b": {"fmu": gain, "parameters": {"k": k}}},
                        [{"from": "a.y", "to": "b.u"}, {"from": "b.y", "to": "a.u"}], experiment=CLOCK)


def test_loop_that_does_not_converge(fmus, tmp_path, capsys):
    code, out, err = main(capsys, loop(fmus, tmp_path, 1.0), "-q", "-o", tmp_path / "out")
    assert code == SIMULATION
    assert "simulation error: algebraic loop did not converge at t = 0 s after 50 iterations (relative change " in err
    assert "raise loop_max_iterations or loop_tolerance, or break the loop\n  - a.y -> b.u\n  - b.y -> a.u\n" in err


def test_loop_that_converges(fmus, tmp_path, capsys):
    """The same loop with |k| != 1 runs, also for k = 2 where plain iteration diverges: the failure
    above is the missing fixed point, not the set-up."""
    for k in (0.5, 2.0):
        code, out, err = main(capsys, loop(fmus, tmp_path, k), "-q", "-o", tmp_path / "out")
        assert code == 0, err
        header, rows = read_csv(tmp_path / "out" / "base.csv")
        assert header == ["time", "a.y", "b.y"]
        fixed = 1 / (1 - k * k)
        assert rows[-1][1] == pytest.approx(fixed, rel=1e-9) and rows[-1][2] == pytest.approx(k * fixed, rel=1e-9)


# --- signals -----------------------------------------------------------------------------------
def start_long_run(out, **environment):
    """The paper study far beyond its end, in a child process; returns once rows are being written."""
    proc = subprocess.Popen(command("paper.json", "--stop", "1000", "-v", "NDO-NTSMC", "-q", "--no-figures",
                                    "-o", out), cwd=ROOT, env={**env(), **environment}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    part = out / "NDO-NTSMC.csv.part"
    deadline = time.monotonic() + 120
    while not (part.exists() and part.stat().st_size > 200_000):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no rows were written"
        time.sleep(0.05)
    return proc


@pytest.mark.parametrize("signum, code, name", [(signal.SIGINT, 130, "SIGINT (Ctrl-C)"), (signal.SIGTERM, 143, "SIGTERM")])
def test_signal_flushes_and_closes_results(tmp_path, signum, code, name):
    out = tmp_path / "out"
    proc = start_long_run(out)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr
    assert f"interrupted: stopped by {name}; results computed so far are written" in stderr
    assert not (out / "NDO-NTSMC.csv.part").exists()
    header, rows = read_csv(out / "NDO-NTSMC.csv")
    assert header[0] == "time" and "plant.q[1]" in header
    assert len(rows) > 100
    assert_on_grid(rows, 0.0, 0.001)
    assert f"NDO-NTSMC    interrupted  {len(rows) - 1} steps" in stdout  # every step done is recorded


@pytest.mark.parametrize("signum, code, name", [(signal.SIGINT, 130, "SIGINT (Ctrl-C)"), (signal.SIGTERM, 143, "SIGTERM")])
def test_signal_outside_a_run(tmp_path, capsys, monkeypatch, signum, code, name):
    """A signal while the FMUs load (here: sent to this process from there) still gives the documented
    exit code and one line."""
    def loading(run, system, files=None):
        # Directed at this (the main) thread: a process-directed os.kill may reach any thread
        # (libcosim and dask leave threads in this process), and the suite saw it go unhandled.
        signal.raise_signal(signum)
        for _ in range(500):    # Python raises at its next check; short sleeps, 5 s in all
            time.sleep(0.01)
        raise AssertionError(f"the signal was not handled; its handler is {signal.getsignal(signum)!r}")

    monkeypatch.setattr(execution.Run, "__init__", loading)
    code_, out, err = main(capsys, ROOT / "paper.json", "-o", tmp_path / "out")
    assert code_ == code
    assert err.endswith(f"interrupted: stopped by {name} outside a run; finished runs are written\n")


def test_crash_never_leaves_a_truncated_csv_under_the_final_name(tmp_path):
    """SIGKILL of the process doing the run (here without the supervisor, which would complete the
    file: tests/test_errors_crash.py) cannot be handled: the partial rows stay in the .part file, the
    final name is absent."""
    out = tmp_path / "out"
    proc = start_long_run(out, COSIM_SUPERVISOR="off")
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert (out / "NDO-NTSMC.csv.part").exists()
    assert not (out / "NDO-NTSMC.csv").exists()


# --- the output folder -------------------------------------------------------------------------
def test_output_folder_not_writable_is_refused_before_the_run(fmus, tmp_path, capsys):
    """The command line in this process: nothing runs, so no FMU fails (exit codes through a process: above)."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    path = one_component(fmus, tmp_path, "cosimerr_failing_step", {"fail_time": 0.5})
    code, out, err = main(capsys, path, "-o", blocker / "results")
    assert code == OUTPUT, err
    assert f"output error: cannot write results to {blocker / 'results'}: Not a directory; choose another folder " \
           f"with -o" in err
    assert "run(s)" not in out and "simulation error" not in err  # nothing was run


# --- determinism -------------------------------------------------------------------------------
def test_same_input_gives_byte_identical_csv(tmp_path, capsys):
    """The paper study, 0.5 s (its chattering laws turn any difference of one ulp into others within
    milliseconds): two child processes at once and twice in this process, same bytes."""
    args = ["paper.json", "--stop", "0.5", "-q", "--no-figures"]
    procs = [subprocess.Popen(command(*args, "-o", tmp_path / f"p{i}"), cwd=ROOT, env=env(),
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for i in (1, 2)]
    for i in (1, 2):
        code, _, err = main(capsys, ROOT / "paper.json", *args[1:], "-o", tmp_path / f"r{i}")
        assert code == 0, err
    for proc in procs:
        assert proc.wait(timeout=120) == 0, proc.stderr.read()
        proc.stderr.close()
    names = sorted(p.name for p in (tmp_path / "p1").glob("*.csv"))
    assert names == ["NDO-NTSMC.csv", "NDO-PD.csv", "NTSMC.csv", "metrics.csv", "observer_steps.csv"]
    reference = {n: (tmp_path / "p1" / n).read_bytes() for n in names}
    assert len(reference["NDO-NTSMC.csv"].splitlines()) == 502
    for run in ("p2", "r1", "r2"):
        assert sorted(p.name for p in (tmp_path / run).glob("*.csv")) == names
        for n in names:
            assert (tmp_path / run / n).read_bytes() == reference[n], f"{run}/{n} differs"
