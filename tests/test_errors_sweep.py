"""Sweeps a hostile user runs: FMUs that crash or hang in some runs, damaged results files, odd
sweep files, a silent scheduler, and studies far too large to hold in memory.  The study goes
on, every case is a row or one clear message with the documented exit code.
"""
import csv
import json
import socket
import threading
import tracemalloc
from pathlib import Path

import pytest

from cosim import sweep
from cosim.sweep import cli as sweep_cli
from cosim.sweep import executors as sweep_executors

from errorfmus import cosimerr_builder

ROOT = Path(__file__).resolve().parents[1]
CONFIG, OUTPUT, CLUSTER = 2, 5, 6


@pytest.fixture(scope="module")
def crash_study(tmp_path_factory):
    """A clock FMU that segfaults (mode 1) or sleeps (mode 5) at t = 0.05 s, and a sweep over its mode."""
    fmu = cosimerr_builder.crash_fmu()
    folder = tmp_path_factory.mktemp("crash_study")
    (folder / "system.json").write_text(json.dumps({
        "components": {"f": {"fmu": str(fmu), "parameters": {"at": 0.05}}},
        "experiment": {"start": 0.0, "stop": 0.1, "step": 0.01}, "outputs": {"variables": ["f.y"]}}))
    return folder


def write(folder, name="sweep.json", **spec):
    path = Path(folder) / name
    path.write_text(json.dumps({"system": "system.json", **spec}))
    return path


def results(path):
    with open(path, newline="") as fh:
        return {r["f.mode"]: r for r in csv.DictReader(fh)}


def test_serial_sweep_survives_runs_that_crash_or_hang(crash_study, tmp_path, capsys):
    """--serial runs the FMUs isolated: a segfault and a hang (step_timeout) fail their own runs only,
    and a resume does not die on them."""
    path = write(crash_study, parameters={"f.mode": {"grid": [0, 1, 5]}}, experiment={"step_timeout": 0.3})
    args = [str(path), "--serial", "-q", "--no-figures", "-o", str(tmp_path)]
    assert sweep_cli.main(args) == 0, capsys.readouterr().err
    rows = results(tmp_path / "runs.csv")
    assert rows["0"]["status"] == "ok" and rows["0"]["steps"] == "10"
    assert rows["1"]["error"].startswith("simulation error: component 'f': its process died of SIGSEGV "
                                         "(segmentation fault) in fmi2DoStep at t = 0.05 s")
    assert "fmi2DoStep did not return within 0.3 s (step_timeout) at t = 0.05 s" in rows["5"]["error"]
    assert sweep_cli.main(args + ["--retry-failed"]) == 0     # the resume runs them again, and survives
    assert results(tmp_path / "runs.csv") .keys() == rows.keys()


def test_serial_in_process_sweep_is_supervised(crash_study, tmp_path, capsys):
    """--serial --in-process runs the FMUs in the study's process: a segfault there ends the study (exit 4)
    with the run that crashed as a failed row after the rows before it; the same command goes on (in this
    process: the resume is about the results file, and the run left is one that does not crash).  A serial study
    never imports dask (its imports, -X importtime, of both processes of the supervisor)."""
    import subprocess
    import sys

    from errorfmus.cosimerr_harness import env

    path = write(crash_study, parameters={"f.mode": {"grid": [0, 1, 0.5]}})
    arguments = [str(path), "--serial", "--in-process", "-q", "--no-figures", "-o", str(tmp_path)]
    first = subprocess.run([sys.executable, "-X", "importtime", "-m", "cosim.sweep", *arguments], cwd=ROOT, env=env(),
                           capture_output=True, text=True, timeout=120)
    assert first.returncode == 4, first.stderr
    imported = {line.rsplit("|", 1)[1].strip() for line in first.stderr.splitlines() if line.startswith("import time:")}
    assert "cosim.sweep.executors" in imported and not {"dask", "distributed"} & imported
    assert ("simulation error: component 'f' ended the run's process: its process died of SIGSEGV (segmentation "
            "fault) in fmi2DoStep at t = 0.05 s; its row is written as failed (runs.csv), after the rows of the runs "
            "before it; run the same command again to go on") in first.stderr
    assert "its last log messages:\n  - [OK] cosimerr_crash: mode 1 at t = 0.05" in first.stderr
    rows = results(tmp_path / "runs.csv")
    assert list(rows) == ["0", "1"] and rows["0"]["status"] == "ok" and rows["1"]["status"] == "failed"
    assert rows["1"]["error"] == ("simulation error: component 'f' ended the run's process: its process died of "
                                  "SIGSEGV (segmentation fault) in fmi2DoStep at t = 0.05 s")
    assert sweep_cli.main(arguments) == 0, capsys.readouterr().err
    rows = results(tmp_path / "runs.csv")
    assert [rows[m]["status"] for m in ("0", "1", "0.5")] == ["ok", "failed", "ok"]


def test_per_run_timeout(crash_study, tmp_path, capsys):
    """The run_timeout counts from the run's start, the start-up of its isolated FMU's process included (0.5 s
    failed under load, 2 s at load 9): 3 s."""
    path = write(crash_study, parameters={"f.mode": {"grid": [5]}}, experiment={"run_timeout": 3.0})
    assert sweep_cli.main([str(path), "--serial", "-q", "--no-figures", "-o", str(tmp_path)]) == 0
    row = results(tmp_path / "runs.csv")["5"]
    assert row["status"] == "failed"
    assert "fmi2DoStep was still running when the run reached its run_timeout at t = 0.05 s" in row["error"]


def test_lost_worker_is_reported_as_crashed(crash_study, tmp_path):
    """On dask, an FMU that kills its worker: the run is "crashed", the others complete."""
    plan = sweep.make_plan(sweep.load(write(crash_study, parameters={"f.mode": {"grid": [0, 1, 0.5]}})))
    outcome = sweep.run_plan(plan, tmp_path, sweep.DaskExecutor(plan, workers=2), progress=False,
                             log=lambda message: None)
    assert outcome.complete
    rows = results(tmp_path / "runs.csv")
    assert rows["0"]["status"] == rows["0.5"]["status"] == "ok"
    assert rows["1"]["error"].startswith("the worker running this run crashed (KilledWorker)")


def test_damaged_rows_of_runs_csv_are_run_again(crash_study, tmp_path, capsys):
    path = write(crash_study, parameters={"f.mode": {"grid": [0, 0.5]}})
    args = [str(path), "--serial", "--in-process", "-q", "--no-figures", "-o", str(tmp_path)]
    assert sweep_cli.main(args) == 0
    lines = (tmp_path / "runs.csv").read_text().splitlines(keepends=True)
    (tmp_path / "runs.csv").write_text(lines[0] + lines[1].replace(",ok,", ",o\0k,") + lines[2])
    assert sweep_cli.main(args) == 0
    out = capsys.readouterr().out
    assert "1 run(s) in" in out and "1 finished earlier" in out


@pytest.mark.parametrize("damage, phrase", [("latin-1", "is not UTF-8 text"), ("directory", "is a directory")])
def test_runs_csv_that_is_not_a_results_file(crash_study, tmp_path, capsys, damage, phrase):
    path = write(crash_study, parameters={"f.mode": {"grid": [0]}})
    if damage == "directory":
        (tmp_path / "runs.csv").mkdir()
    else:
        (tmp_path / "runs.csv").write_bytes("run_id,Müller\n".encode("latin-1"))
    assert sweep_cli.main([str(path), "--serial", "-q", "-o", str(tmp_path)]) == OUTPUT
    err = capsys.readouterr().err
    assert err.startswith("output error: ") and phrase in err


@pytest.mark.parametrize("text, phrase", [
    ("[" * 100_000 + "]" * 100_000, "nested too deeply to be a sweep file"),
    ('{"name": "M\xfcller"}', "not UTF-8 text"),
    ('{"system": "system.json", "parameters": {"f.at": {"grid": [1]}, "f.at": {"grid": [2]}}}',
     "$.parameters: key 'f.at' is given twice"),
    ('{"system": "system.json", "parameters": {"f.at": {"grid": [NaN, 1]}}}',
     "$.parameters.f.at.grid[0]: nan is not a finite number"),
])
def test_odd_sweep_files(crash_study, tmp_path, capsys, text, phrase):
    path = crash_study / "odd.json"
    path.write_bytes(text.encode("latin-1"))
    assert sweep_cli.main([str(path), "--validate"]) == CONFIG
    err = capsys.readouterr().err
    assert err.startswith("config error: ") and phrase in err


def test_scheduler_that_accepts_and_stays_silent(crash_study, tmp_path, capsys, monkeypatch):
    """Given up on after CONNECT_TIMEOUT and CONNECT_GRACE (shortened here: a silent peer never answers)."""
    monkeypatch.setattr(sweep_executors, "CONNECT_TIMEOUT", "0.1s")
    monkeypatch.setattr(sweep_executors, "CONNECT_GRACE", 0.2)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    accepted = []
    threading.Thread(target=lambda: accepted.append(server.accept()), daemon=True).start()
    path = write(crash_study, parameters={"f.mode": {"grid": [0]}})
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    assert sweep_cli.main([str(path), "-q", "-o", str(tmp_path), "--scheduler", address]) == CLUSTER
    err = capsys.readouterr().err
    assert f"cannot reach the dask scheduler at {address}" in err and "Traceback" not in err
    server.close()


def test_a_million_run_plan_is_made_on_demand(crash_study):
    """10^6 runs: counted without being made, each made when it is reached (the figure for the driver's
    memory, planning and resuming, is benchmarks/sweep_memory.py's)."""
    path = write(crash_study, name="million.json", parameters={
        "f.at": {"grid": {"linspace": [0.01, 0.09, 1000]}}, "f.mode": {"grid": {"linspace": [0, 0.999, 1000]}}})
    tracemalloc.start()
    plan = sweep.make_plan(sweep.load(path))
    assert len(plan.runs) == 10 ** 6
    first = [r.run_id for r, _ in zip(plan.runs, range(20_000))]
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert len(set(first)) == 20_000 and plan.runs[1].run_id == first[1]
    assert peak < 20 * 2 ** 20, f"{peak / 2 ** 20:.1f} MiB to plan 10^6 runs and make 20 000 of them"


def test_killed_driver_leaves_no_worker_behind(crash_study, tmp_path):
    """SIGKILL of the sweep's driver: its LocalCluster's worker processes end too (within seconds)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    path = write(crash_study, name="slow.json", parameters={"f.mode": {"grid": [5]}})   # a run that sleeps
    proc = subprocess.Popen([sys.executable, "-m", "cosim.sweep", str(path), "--workers", "1", "-q", "-o",
                             str(tmp_path)], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def children(pid):
        found = []
        for task in Path(f"/proc/{pid}/task").glob("*"):
            found += [int(c) for c in (task / "children").read_text().split()]
        return found

    try:
        deadline = time.monotonic() + 60
        while not (workers := [c for c in children(proc.pid) if b"distributed" in Path(f"/proc/{c}/cmdline")
                               .read_bytes() or b"spawn" in Path(f"/proc/{c}/cmdline").read_bytes()]):
            assert time.monotonic() < deadline and proc.poll() is None, "no worker started"
            time.sleep(0.2)
        time.sleep(1.0)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 15
    while any(Path(f"/proc/{w}").exists() and b"Z" not in Path(f"/proc/{w}/stat").read_bytes().split()[2:3]
              for w in workers):
        assert time.monotonic() < deadline, f"worker(s) {workers} still alive after the driver was killed"
        time.sleep(0.2)


def test_ctrl_c_on_a_run_stuck_in_its_fmu_still_says_how_to_resume(crash_study, tmp_path):
    """--serial --in-process, the second run sleeps in fmi2DoStep: the first SIGINT is not answered (the
    call cannot be left), so the watchdog ends the process after its patience; its report ends with the
    sweep's resume line, and the first run's row is in runs.csv."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from cosim.run import watchdog

    path = write(crash_study, name="stuck.json", parameters={"f.mode": {"grid": [0, 5]}})
    proc = subprocess.Popen([sys.executable, "-m", "cosim.sweep", str(path), "--serial", "--in-process", "-q",
                             "--no-figures", "-o", str(tmp_path)], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not ((tmp_path / "runs.csv").exists() and "ok" in (tmp_path / "runs.csv").read_text()):
            assert time.monotonic() < deadline and proc.poll() is None, "the first run never finished"
            time.sleep(0.05)
        time.sleep(0.3)                                   # the second run is in its endless step
        proc.send_signal(signal.SIGINT)
        err = proc.communicate(timeout=watchdog.PATIENCE + 30)[1]
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted: stopped by SIGINT (Ctrl-C)" in err and "Traceback" not in err, err
    assert err.rstrip().endswith(f"interrupted: every finished run is in {tmp_path / 'runs.csv'}; run the same "
                                 "command again to resume"), err
    assert results(tmp_path / "runs.csv")["0"]["status"] == "ok"
