"""Every command ends within seconds of SIGINT or SIGTERM, with its documented code and the rows
done so far: at start-up, in the figures, in an ensemble of 10^9 runs, in a sweep of 10^5 points
on a LocalCluster whose run hangs; also when the command inherited SIGINT ignored (a shell's
background job), which it then takes all the same (the one rule, cosim.cli).  Each test polls for
the state it interrupts; none sleeps long."""
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import psutil
import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import ROOT, env, main

from cosim import cli
from cosim.errors import Interrupted

NAMES = {signal.SIGINT: "SIGINT (Ctrl-C)", signal.SIGTERM: "SIGTERM"}
IGNORED = {"terminal": signal.SIG_DFL, "background": signal.SIG_IGN}   # SIGINT as the command inherits it


def start(args, inherited="terminal", module="cosim.master"):
    """``python -m MODULE ARGS`` with SIGINT as a terminal or a shell's background job leaves it."""
    return subprocess.Popen([sys.executable, "-m", module, *map(str, args)], cwd=ROOT, env=env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, IGNORED[inherited]))


def wait_for(condition, proc, seconds=120):
    deadline = time.monotonic() + seconds
    while not condition():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the state to interrupt was never reached"
        time.sleep(0.01)


def rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def lines(path):
    return path.read_text().count("\n") if path.exists() else 0


def test_the_commands_are_the_projects_scripts():
    """cosim.cli.COMMANDS (the processes that take signals from their first import) names every
    console script of cosim in pyproject.toml and the python -m modules."""
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    ours = {name for name, target in scripts.items() if target.startswith("cosim.")}
    modules = {target.split(":")[0].removesuffix(".cli") for target in scripts.values() if target.startswith("cosim.")}
    assert cli.COMMANDS == ours | modules


@pytest.mark.parametrize("signum, inherited", [(signal.SIGINT, "background"), (signal.SIGTERM, "terminal")])
def test_a_signal_during_the_imports(tmp_path, signum, inherited):
    """The signal arrives while the command still imports its modules (numpy is mapped: cosim is
    being imported, in the supervisor's child; the signal goes to the command, its parent).  Was: a
    KeyboardInterrupt traceback (exit 1 or -2), SIGTERM's default death (-15), or, with SIGINT
    ignored, nothing: it was lost and a FIFO description then hung open()."""
    proc = start([ROOT / "paper.json", "--validate"], inherited)
    if not Path(f"/proc/{proc.pid}/maps").exists():
        proc.kill()
        pytest.skip("no /proc here")

    def numpy_mapped():
        try:
            pids = [proc.pid] + open(f"/proc/{proc.pid}/task/{proc.pid}/children").read().split()
            return any("_multiarray_umath" in Path(f"/proc/{pid}/maps").read_text() for pid in pids)
        except OSError:          # the child has just ended
            return False
    wait_for(numpy_mapped, proc)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == Interrupted.SIGNALS[signum][1], err
    assert err.endswith(f"interrupted: stopped by {NAMES[signum]} outside a run; finished runs are written\n"), err
    assert "Traceback" not in err and "valid" not in out


def test_a_fifo_description_that_nothing_writes_to(tmp_path):
    """Was: open() blocked for ever (and a lost SIGINT left nothing to end it)."""
    fifo = tmp_path / "system.json"
    os.mkfifo(fifo)
    proc = start([fifo, "-q"])
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err == (f"config error: {fifo}: a pipe (FIFO) that nothing writes to: not a system description; give "
                   f"the file itself, or start the writer first\n")


def test_a_signal_while_the_figures_are_written(tmp_path, capsys, monkeypatch):
    """With SIGINT ignored as inherited (was: exit 0, the signal swallowed outside the run), in this
    process: the signal is raised from inside the figures."""
    from paper_analysis import figures

    def drawing(runs, analysis, folder):
        signal.raise_signal(signal.SIGINT)
        for _ in range(500):     # the handler runs at the next check; 5 s at most
            time.sleep(0.01)
        raise AssertionError(f"the signal was swallowed; its handler is {signal.getsignal(signal.SIGINT)!r}")

    monkeypatch.setattr(figures, "all_figures", drawing)
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # restored by conftest's terminal_signals
    code, out, err = main(capsys, ROOT / "paper.json", "-v", "NDO-PD", "--stop", "0.05", "-q", "-o", tmp_path)
    assert code == 130, err
    assert err.endswith("interrupted: stopped by SIGINT (Ctrl-C) outside a run; finished runs are written\n")
    assert (tmp_path / "NDO-PD.csv").exists() and not list(tmp_path.glob("*.png*"))


def test_a_signal_in_an_ensemble_of_a_billion_runs(tmp_path):
    """``--ensemble 1000000000 --serial``: was 0 rows after 25 s (every run counted before the first
    started), then deaf to SIGINT with it ignored as inherited."""
    out = tmp_path / "out"
    proc = start([ROOT / "paper.json", "-v", "NDO-PD", "--stop", "0.02", "--ensemble", 1_000_000_000, "--serial", "-q",
                  "--no-figures", "-o", out], "background")
    runs = out / "ensemble" / "runs.csv"
    wait_for(lambda: lines(runs) >= 3, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert (f"interrupted: stopped by SIGINT (Ctrl-C) during the ensemble; the finished ensemble runs are in "
            f"{out / 'ensemble'}; the same command resumes") in err
    done = rows(runs)
    assert len(done) >= 2 and all(r["status"] == "ok" for r in done)


@pytest.fixture(scope="module")
def hanging(tmp_path_factory):
    """A clock FMU that sleeps for ever in fmi2DoStep at t = 0.05 s (mode 5), and a system of it."""
    fmu = cosimerr_builder.crash_fmu()
    folder = tmp_path_factory.mktemp("hanging")
    shutil.copy(fmu, folder / "f.fmu")
    (folder / "system.json").write_text(json.dumps({
        "components": {"f": {"fmu": "f.fmu", "parameters": {"at": 0.05}}},
        "experiment": {"start": 0.0, "stop": 0.1, "step": 0.01}, "outputs": {"variables": ["f.y"]}}))
    return folder


def sweep_file(folder, name, parameters):
    path = folder / name
    path.write_text(json.dumps({"system": "system.json", "parameters": parameters}))
    return path


def test_a_signal_on_a_local_cluster_whose_run_hangs(hanging, tmp_path):
    """A sweep of 10^5 grid points on a LocalCluster, SIGINT ignored as inherited, its second run
    hanging in its FMU (no step_timeout): the signal ends the command (was: deaf to SIGINT), the
    finished row is kept, no worker is left."""
    path = sweep_file(hanging, "hang.json", {"f.at": {"grid": {"linspace": [0.02, 0.08, 50_000]}},
                                             "f.mode": {"grid": [0, 5]}})
    proc = start([path, "--workers", 1, "-q", "--no-figures", "-o", tmp_path], "background", "cosim.sweep")
    wait_for(lambda: lines(tmp_path / "runs.csv") >= 2, proc)
    workers = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted: 99999 of 100000 runs not done" in err and "Traceback" not in err
    assert [r["f.mode"] for r in rows(tmp_path / "runs.csv")] == ["0"]
    gone, alive = psutil.wait_procs(workers, timeout=30)
    assert not alive


def test_one_signal_ends_a_run_that_hangs(hanging, tmp_path):
    """One SIGINT while a step hangs in its FMU (was: the run waited for ever for the step to end;
    only a second signal ended it): after watchdog.PATIENCE the run ends, 130, with every row.  The
    watchdog does the same for an isolated component (the proxy's wait for the reply)."""
    path = tmp_path / "system.json"
    path.write_text(json.dumps({
        "components": {"f": {"fmu": str(hanging / "f.fmu"), "parameters": {"at": 0.05, "mode": 5}}},
        "experiment": {"start": 0.0, "stop": 0.1, "step": 0.01}, "outputs": {"variables": ["f.y"]}}))
    proc = start([path, "-q", "-o", tmp_path / "out"])
    part = tmp_path / "out" / "base.csv.part"
    wait_for(lambda: part.exists() and lines(part) >= 6, proc)     # the rows up to t = 0.04 s are flushed
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted: stopped by SIGINT (Ctrl-C); results computed so far are written" in err
    assert "Traceback" not in err
    times = [float(r["time"]) for r in rows(tmp_path / "out" / "base.csv")]
    assert times == pytest.approx([0.01 * k for k in range(6)])     # every step before the hang at t = 0.05 s


def test_a_resume_of_a_billion_runs_starts_at_once(hanging, tmp_path):
    """A study of 10^9 random draws resumed after 3 runs: the runs go on at once (was: every run of
    the plan made and looked up first: hours), and an interruption is the outcome's code."""
    from cosim import sweep

    path = hanging / "billion.json"
    path.write_text(json.dumps({"system": "system.json", "samples": 1_000_000_000,
                                "parameters": {"f.at": {"random": {"uniform": [0.2, 0.3]}}}}))
    plan = sweep.make_plan(sweep.load(path))

    class Stopping:
        """Runs the first ``n`` runs it is given (a made-up row), then is interrupted."""

        def __init__(self, n):
            self.n, self.given = n, []

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def results(self, runs):
            for spec in runs:
                if len(self.given) == self.n:
                    raise Interrupted(signal.SIGINT)
                self.given.append(spec.index)
                yield spec, {"status": "ok", "error": "", "steps": 10, "wall_s": 0.0}

    first = sweep.run_plan(plan, tmp_path, Stopping(3), progress=False, log=lambda message: None)
    again = Stopping(2)
    second = sweep.run_plan(plan, tmp_path, again, progress=False, log=lambda message: None)
    assert (first.ran, first.complete, first.exit_code) == (3, False, 130)
    assert (second.skipped, second.ran, second.exit_code) == (3, 2, 130)
    assert again.given == [3, 4]                      # the resume goes on where the study stopped
    assert len(rows(tmp_path / "runs.csv")) == 5
