"""Parameter sweeps (cosim.sweep): the study plan, the results file, resume, failures, and dask.

The references a sweep is checked against: closed forms for the grids and scale factors, the
master's own metrics for the same system set up through the system description, and the same
runs done serially in this process for the dask cluster (bit for bit).  Runs are 0.3 s of
simulated time; the dask tests share one LocalCluster of 2 single-threaded worker processes, the
executor's own (started once for the module).
"""
import csv
import io
import json
import math
import re
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from cosim import master, sweep
from cosim.errors import ConfigError, OutputError
from cosim.sweep import cli as sweep_cli
from cosim.sweep import executors as sweep_executors
from cosim.sweep import worker as sweep_worker

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "paper.json"
SHORT = {"stop": 0.3}
ANALYSIS = {"from_time": 0.1}


def write_sweep(folder, name="sweep", **spec):
    spec.setdefault("system", str(PAPER))
    spec.setdefault("experiment", SHORT)
    spec.setdefault("analysis", ANALYSIS)
    path = Path(folder) / f"{name}.json"
    path.write_text(json.dumps(spec))
    return path


def plan_of(folder, **spec):
    return sweep.make_plan(sweep.load(write_sweep(folder, **spec)))


def rows(path, drop=("wall_s",)):
    """runs.csv as a list of dicts of the exact text, without the columns that vary (wall time)."""
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(fh)]


def run_serial(plan, out):
    return sweep.run_plan(plan, out, sweep.SerialExecutor(plan), progress=False, log=lambda message: None)


@pytest.fixture(scope="module")
def own_cluster(tmp_path_factory):
    """The executor's own LocalCluster, started once for the module (as the issue asks for CI: 2 worker
    processes, one thread each), entered for a study of 2 runs: the tests that run on a scheduler use its
    address, test_own_local_cluster_runs_quiet_workers_with_the_serial_results the executor itself."""
    plan = plan_of(tmp_path_factory.mktemp("own_cluster"), variants=["NDO-NTSMC"],
                   parameters={"plant.mu_c": {"grid": [0, 20]}})
    with sweep.DaskExecutor(plan, workers=2) as executor:
        yield executor


@pytest.fixture(scope="module")
def scheduler(own_cluster):
    return own_cluster.cluster.scheduler_address


# --- the plan ----------------------------------------------------------------------------------
def test_grid_values_are_the_closed_forms(tmp_path):
    plan = plan_of(tmp_path, variants=["NDO-NTSMC"], parameters={
        "plant.mu_c": {"grid": {"linspace": [0, 20, 5]}},
        "observer.r": {"grid": {"logspace": [25, 1000, 3]}}})
    mu = sorted({r.point["plant.mu_c"] for r in plan.runs})
    r = sorted({r.point["observer.r"] for r in plan.runs})
    assert mu == [0.0, 5.0, 10.0, 15.0, 20.0]
    assert r == pytest.approx([25.0, math.sqrt(25.0 * 1000.0), 1000.0], rel=1e-14)
    assert len(plan.runs) == 15
    first = plan.system(plan.runs[0]).components
    assert first["plant"].parameters["mu_c[1]"] == first["plant"].parameters["mu_c[2]"] == 0.0  # a vector name sets every joint


def test_scale_multiplies_the_plant_value_and_keeps_the_controller_model(tmp_path):
    plan = plan_of(tmp_path, parameters={"mismatch": {"grid": [0.5, 1.5], "scale": ["plant.m2", "plant.J1"]}})
    assert len(plan.runs) == 2 * 3
    for run in plan.runs:
        f = run.point["mismatch"]
        comps = plan.system(run).components
        assert comps["plant"].parameters["m2"] == 1.5 * f       # paper.json: m2 = 1.5, J1 = 5
        assert comps["plant"].parameters["J1"] == 5.0 * f
        assert comps["controller"].parameters.get("m2", 1.5) == 1.5   # the nominal model is not touched
    assert plan.nominal["mismatch"] == 1.0


def test_random_draws_are_reproducible_bounded_and_shared_by_the_variants(tmp_path):
    spec = {"samples": 6, "seed": 11, "parameters": {"plant.mu_c": {"random": {"uniform": [0, 20]}},
                                                    "observer.r": {"random": {"log_uniform": [25, 1000]}}},
            "variants": ["NDO-NTSMC", "NDO-PD"]}
    a, b = plan_of(tmp_path, **spec), plan_of(tmp_path, **spec)
    other = plan_of(tmp_path, **{**spec, "seed": 12})
    values = [(r.point["plant.mu_c"], r.point["observer.r"]) for r in a.runs]
    assert values == [(r.point["plant.mu_c"], r.point["observer.r"]) for r in b.runs]
    assert values != [(r.point["plant.mu_c"], r.point["observer.r"]) for r in other.runs]
    assert all(0 <= mu <= 20 and 25 <= r <= 1000 for mu, r in values)
    assert len(set(values)) == 6                          # 6 draws, each shared by both variants
    assert [r.sample for r in a.runs] == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5]


def test_run_ids_are_deterministic_and_follow_the_definition(tmp_path):
    spec = {"parameters": {"plant.mu_c": {"grid": [0, 10]}}}
    ids = [r.run_id for r in plan_of(tmp_path, **spec).runs]
    assert ids == [r.run_id for r in plan_of(tmp_path, **spec).runs]
    assert len(set(ids)) == len(ids) == 6
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    (moved / "paper.json").write_text(PAPER.read_text())
    assert [r.run_id for r in plan_of(tmp_path, system=str(moved / "paper.json"), **spec).runs] == ids
    changed = json.loads(PAPER.read_text())
    changed["components"]["controller"]["parameters"]["chi0"] = 11.0
    (moved / "paper.json").write_text(json.dumps(changed))
    assert not set(r.run_id for r in plan_of(tmp_path, system=str(moved / "paper.json"), **spec).runs) & set(ids)
    longer = [r.run_id for r in plan_of(tmp_path, experiment={"stop": 0.4}, **spec).runs]
    assert not set(longer) & set(ids)


def test_repeated_values_give_one_run(tmp_path):
    plan = plan_of(tmp_path, variants=["NTSMC"], parameters={"plant.mu_c": {"grid": [1, 1, 2]}})
    assert [r.point["plant.mu_c"] for r in plan.runs] == [1, 2] and [r.index for r in plan.runs] == [0, 1]
    assert "1 run(s) repeat an identical run" in plan.warnings[-1]


@pytest.mark.parametrize("spec, expected", [
    ({"parameters": {"plant.mu_c": {"gird": [1]}}}, "unknown key 'gird' (did you mean 'grid'?)"),
    ({"parameters": {"observer.r": {"grid": [25]}}}, "variant 'NTSMC' has no component 'observer'"),
    ({"parameters": {"plant.mu": {"grid": [1]}}}, "has no variable 'mu' (did you mean 'mu_c'?)"),
    ({"parameters": {"plant.n_substeps": {"grid": [1.5]}}}, "plant.n_substeps is an Integer"),
    ({"parameters": {"observer.r": {"grid": {"logspace": [0, 10, 3]}}}}, "first and last must be > 0"),
    ({"parameters": {"plant.mu_c": {"random": {"uniform": [0, 1]}}}}, "need \"samples\""),
    ({"parameters": {"m": {"grid": [1]}}}, "is not 'component.variable'"),
    ({"variants": ["NDO-NTSM"], "parameters": {"plant.mu_c": {"grid": [1]}}}, "did you mean 'NDO-NTSMC'?"),
    ({"parameters": {"plant.mu_c": {"grid": [1]}, "x": {"grid": [2], "set": ["plant.mu_c[1]"]}}},
     "both set plant.mu_c[1]"),
])
def test_bad_sweep_files_are_reported_with_their_place(tmp_path, spec, expected):
    with pytest.raises(ConfigError) as info:
        sweep.make_plan(sweep.load(write_sweep(tmp_path, **spec)))
    assert expected in info.value.report()


def test_command_line_config_error_exits_2_without_traceback(tmp_path, capsys):
    path = write_sweep(tmp_path, parameters={"plant.mu_c": {"grid": "zero"}})
    assert sweep_cli.main([str(path), "--serial"]) == 2
    err = capsys.readouterr().err
    assert "$.parameters.plant.mu_c.grid" in err and "Traceback" not in err


def test_validate_counts_the_runs(tmp_path, capsys):
    path = write_sweep(tmp_path, samples=4, parameters={"plant.mu_c": {"grid": [0, 10]},
                                                        "observer.r": {"random": {"normal": [250, 10]}}},
                       variants=["NDO-NTSMC", "NDO-PD"])
    assert sweep_cli.main([str(path), "--validate"]) == 0
    assert "16 runs (2 plant.mu_c x 4 samples x 2 variant(s)), 300 steps each" in capsys.readouterr().out


@pytest.mark.parametrize("path", sorted((ROOT / "sweeps").glob("*.json")), ids=lambda p: p.name)
def test_shipped_studies_are_valid(path):
    plan = sweep.make_plan(sweep.load(path))
    assert len(plan.runs) >= 10 and plan.metric_columns


# --- runs --------------------------------------------------------------------------------------
def test_metrics_equal_the_masters_for_the_same_system(tmp_path, capsys):
    """Friction set by the sweep in memory == friction written in the system description and run by
    the master, whose metrics come from its CSV files."""
    system = json.loads(PAPER.read_text())
    system["components"]["plant"]["parameters"]["mu_c"] = [4.0, 4.0]
    system["experiment"]["stop"] = 0.3
    system["analysis"]["from_time"] = 0.1
    system["analysis"]["observer_window"] = 0.2      # the start-up step's response fits into the 0.3 s run
    (tmp_path / "sys.json").write_text(json.dumps(system))
    assert master.main([str(tmp_path / "sys.json"), "-o", str(tmp_path / "master"), "-q", "--no-figures"]) == 0
    with open(tmp_path / "master" / "metrics.csv", newline="") as fh:
        expected = {(r["variant"], r["joint"]): r for r in csv.DictReader(fh)}

    plan = plan_of(tmp_path, parameters={"plant.mu_c": {"grid": [4.0]}}, analysis={**ANALYSIS, "observer_window": 0.2})
    run_serial(plan, tmp_path / "sweep")
    got = rows(tmp_path / "sweep" / "runs.csv")
    assert len(got) == 3 and all(r["status"] == "ok" for r in got)
    per_run = set(next(iter(expected.values()))) - {"variant", "joint", "paper_rms", "rms_relative_difference"}
    assert {"rms", "torque_tv", "observer_settling_time", "observer_overshoot_percent"} <= per_run
    for r in got:
        for j in ("1", "2"):
            ref = expected[r["variant"], j]
            for key in per_run:   # every metric of the master's table, in runs.csv as the same text
                assert r[f"{key}[{j}]"] == ref[key], (r["variant"], key)
        if r["variant"] == "NDO-PD":
            assert float(r["observer_settled[1]"]) >= 1 and float(r["observer_settling_time[1]"]) > 0


def divergent_study(tmp_path):
    """8 runs; r = 1e5 makes the observer's explicit integration diverge: a failed run without an FMU error."""
    return plan_of(tmp_path, variants=["NDO-NTSMC", "NDO-PD"], parameters={
        "plant.mu_c": {"grid": [0, 20]}, "observer.r": {"grid": [250, 1e5]}})


def test_cluster_results_equal_serial_bit_for_bit(tmp_path, scheduler):
    plan = divergent_study(tmp_path)
    run_serial(plan, tmp_path / "serial")
    outcome = sweep.run_plan(plan, tmp_path / "dask", sweep.DaskExecutor(plan, scheduler), progress=False)
    assert outcome.complete and outcome.ran == 8
    serial, cluster = rows(tmp_path / "serial" / "runs.csv"), rows(tmp_path / "dask" / "runs.csv")
    assert cluster == serial                     # the same text: every float, every error message
    assert [r["run_id"] for r in serial] == [r.run_id for r in plan.runs]    # study order once complete
    failed = [r for r in serial if r["status"] != "ok"]
    assert {r["observer.r"] for r in failed} == {"100000.0"} and len(failed) == 4
    assert all(re.search(r"simulation error: plant\.d?q\[\d\] = (nan|-?inf) at t = ", r["error"]) and r["rms[1]"] == ""
               for r in failed)
    assert all(float(r["rms[1]"]) > 0 for r in serial if r["status"] == "ok")


def test_own_local_cluster_runs_quiet_workers_with_the_serial_results(tmp_path, own_cluster):
    """The executor's LocalCluster: its workers run without dask's profiler and monitors (QUIET_WORKERS,
    issue 26), and their rows are still the serial ones bit for bit."""
    import dask

    executor, plan = own_cluster, own_cluster.plan
    run_serial(plan, tmp_path / "serial")
    seen = executor.client.run(lambda: {k: dask.config.get(k) for k in sweep_executors.QUIET_WORKERS})
    results = sweep.ResultsFile(tmp_path / "dask.csv", plan.columns)
    for spec, row in executor.results(plan.runs):
        results.append({"run_id": spec.run_id, "variant": spec.variant, **spec.point, **row})
    results.close()
    assert list(seen.values()) == [sweep_executors.QUIET_WORKERS] * 2
    assert sweep_executors.QUIET_WORKERS["distributed.worker.profile.enabled"] is False
    assert sorted(rows(tmp_path / "dask.csv"), key=str) == sorted(rows(tmp_path / "serial" / "runs.csv"), key=str)
    assert len(rows(tmp_path / "dask.csv")) == 2


def test_an_fmu_raising_for_a_parameter_value_is_recorded_and_the_others_complete(tmp_path, scheduler):
    plan = plan_of(tmp_path, variants=["NTSMC"], parameters={"plant.m2": {"grid": [1.5, -1.0, 1.0]}})
    outcome = sweep.run_plan(plan, tmp_path, sweep.DaskExecutor(plan, scheduler), progress=False)
    assert outcome.complete and outcome.failed == 1
    got = {r["plant.m2"]: r for r in rows(tmp_path / "runs.csv")}
    assert got["-1.0"]["status"] == "failed"
    assert "FMU error: component 'plant': fmi2ExitInitializationMode" in got["-1.0"]["error"]
    assert "\n" not in got["-1.0"]["error"]
    assert got["1.5"]["status"] == got["1.0"]["status"] == "ok"


def test_two_instances_of_one_fmu_in_a_worker_keep_their_own_state(tmp_path, scheduler):
    """A second plant instance with other friction, driven by the same torque, must not change the first."""
    system = json.loads(PAPER.read_text())
    system["components"]["twin"] = {"fmu": "builtin:plant", "parameters": {"mu_c": [0.0, 0.0], "m2": 3.0}}
    system["connections"].append({"from": "controller.tau", "to": "twin.tau"})
    system["outputs"]["variables"].append("twin.q")
    (tmp_path / "twins.json").write_text(json.dumps(system))
    spec = {"variants": ["NDO-NTSMC"], "parameters": {"plant.mu_c": {"grid": [0, 10]}}}
    alone = plan_of(tmp_path, **spec)
    twins = plan_of(tmp_path, name="twins_sweep", system=str(tmp_path / "twins.json"), **spec)
    run_serial(alone, tmp_path / "alone")
    sweep.run_plan(twins, tmp_path / "twins", sweep.DaskExecutor(twins, scheduler), progress=False)
    drop = ("wall_s", "run_id")
    assert rows(tmp_path / "twins" / "runs.csv", drop) == rows(tmp_path / "alone" / "runs.csv", drop)


def test_workers_use_the_bytes_they_receive_not_the_clients_paths(tmp_path):
    plan = plan_of(tmp_path, variants=["NTSMC"], parameters={"plant.mu_c": {"grid": [3.0]}})
    system = plan.system(plan.runs[0])
    expected = sweep.execute(system, plan.files["NTSMC"], plan.sweep.analysis)
    fmus, keys = sweep.bundle(plan)
    for comp in system.components.values():
        comp.fmu = str(tmp_path / "not-here" / "missing.fmu")
    sweep_worker._WORKER_FILES.clear()
    got = sweep.run_on_worker(system, keys["NTSMC"], fmus, plan.sweep.analysis)
    assert {k: v for k, v in got.items() if k != "wall_s"} == {k: v for k, v in expected.items() if k != "wall_s"}
    client_paths = {f.path for f in plan.files["NTSMC"].values()}
    assert not {f.path for f in sweep_worker._WORKER_FILES.values()} & client_paths


def test_a_worker_refuses_a_second_build_of_a_loaded_fmu(tmp_path):
    plan = plan_of(tmp_path, variants=["NTSMC"], parameters={"plant.mu_c": {"grid": [3.0]}})
    fmus, keys = sweep.bundle(plan)
    sweep_worker._WORKER_FILES.clear()
    sweep_worker._WORKER_MODELS.clear()
    sweep.worker_files(keys["NTSMC"], fmus)
    plant = keys["NTSMC"]["plant"]
    rebuilt = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(fmus.blobs[plant])) as old, zipfile.ZipFile(rebuilt, "w") as new:
        for item in old.infolist():
            new.writestr(item, old.read(item) + (b" " if item.filename == "modelDescription.xml" else b""))
    fmus.blobs["rebuilt"], fmus.names["rebuilt"] = rebuilt.getvalue(), "plant.fmu"
    row = sweep.run_on_worker(plan.system(plan.runs[0]), {**keys["NTSMC"], "plant": "rebuilt"}, fmus,
                              plan.sweep.analysis)
    assert row["status"] == "failed" and "already ran another build of plant.fmu" in row["error"]


# --- the results file: resume and interruption ----------------------------------------------------
class CountingSerial(sweep.SerialExecutor):
    def __init__(self, plan):
        super().__init__(plan)
        self.ran = []

    def results(self, runs):
        for spec, row in super().results(runs):
            self.ran.append(spec.run_id)
            yield spec, row


def test_resume_runs_only_what_is_missing_and_drops_a_cut_row(tmp_path):
    plan = plan_of(tmp_path, variants=["NTSMC"], parameters={"plant.mu_c": {"grid": [0, 5, 10, 15]}})
    run_serial(plan, tmp_path)
    full = rows(tmp_path / "runs.csv")
    lines = (tmp_path / "runs.csv").read_text().splitlines(keepends=True)
    (tmp_path / "runs.csv").write_text("".join(lines[:3]) + lines[3][:25])   # 2 rows and a row cut mid-write
    again = CountingSerial(plan)
    outcome = sweep.run_plan(plan, tmp_path, again, progress=False, log=lambda message: None)
    assert "1 row(s) of" in outcome.warnings[0]
    assert again.ran == [r.run_id for r in plan.runs[2:]]
    assert (outcome.skipped, outcome.ran, outcome.complete) == (2, 2, True)
    assert rows(tmp_path / "runs.csv") == full
    third = CountingSerial(plan)
    assert sweep.run_plan(plan, tmp_path, third, progress=False).ran == 0 and third.ran == []


def test_resume_with_changed_fmus_warns(tmp_path):
    plan = plan_of(tmp_path, variants=["NTSMC"], parameters={"plant.mu_c": {"grid": [1]}})
    assert run_serial(plan, tmp_path).warnings == []
    digests = json.loads((tmp_path / "fmus.json").read_text())
    assert set(digests) == {"trajectory.fmu", "plant.fmu", "controller.fmu"}
    assert run_serial(plan, tmp_path).warnings == []
    digests["plant.fmu"] = "0" * 64
    (tmp_path / "fmus.json").write_text(json.dumps(digests))
    warnings = run_serial(plan, tmp_path).warnings
    assert len(warnings) == 1 and warnings[0].startswith("plant.fmu changed since the runs in")


def test_retry_failed_runs_only_the_failed_runs(tmp_path):
    plan = plan_of(tmp_path, variants=["NDO-NTSMC"], parameters={"observer.r": {"grid": [250, 1e5]}})
    run_serial(plan, tmp_path)
    again = CountingSerial(plan)
    sweep.run_plan(plan, tmp_path, again, retry_failed=True, progress=False)
    assert again.ran == [plan.runs[1].run_id]
    assert [r["status"] for r in rows(tmp_path / "runs.csv")] == ["ok", "failed"]


def test_results_of_another_study_are_not_mixed_in(tmp_path):
    run_serial(plan_of(tmp_path, variants=["NTSMC"], parameters={"plant.mu_c": {"grid": [1]}}), tmp_path)
    other = plan_of(tmp_path, variants=["NTSMC"], parameters={"plant.m2": {"grid": [1]}})
    with pytest.raises(OutputError, match="holds the results of another study"):
        run_serial(other, tmp_path)


def test_ctrl_c_leaves_a_valid_file_and_the_study_resumes(tmp_path, capsys):
    """6 runs of 1 s (0.2 s each), Ctrl-C once two are recorded (polled every 0.1 s), to the command in a process
    of its own; then the same command again resumes the study (in this process: the resume is about the results
    file).  The runs are --in-process: the signal lands as the third run starts, and isolated FMUs take their
    processes' start-up to get there (seconds on a loaded machine, past the watchdog's patience: that
    emergency exit does not name the resume)."""
    path = write_sweep(tmp_path, variants=["NTSMC"], experiment={"stop": 1.0},
                       parameters={"plant.mu_c": {"grid": {"linspace": [0, 20, 6]}}})
    out = tmp_path / "out"
    arguments = [str(path), "-o", str(out), "--serial", "--in-process", "-q", "--no-figures"]
    command = [sys.executable, "-m", "cosim.sweep", *arguments]
    proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    results = out / "runs.csv"
    for _ in range(600):                     # until two runs are recorded (at most 60 s)
        if results.exists() and results.read_text().count("\n") >= 3:
            break
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "run the same command again to resume" in err and "Traceback" not in err
    done = rows(results)
    assert 2 <= len(done) < 6 and all(r["status"] == "ok" for r in done)
    capsys.readouterr()
    code = sweep_cli.main(arguments)
    again = capsys.readouterr()
    assert code == 0, again.err
    assert f"{6 - len(done)} run(s) in" in again.out and f"{len(done)} finished earlier" in again.out
    final = rows(results)
    assert len(final) == 6 and len({r["run_id"] for r in final}) == 6
    assert [r for r in final if r["run_id"] in {d["run_id"] for d in done}] == done


def test_unreachable_scheduler_exits_6_with_a_hint(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sweep_executors, "CONNECT_TIMEOUT", "0.1s")
    path = write_sweep(tmp_path, variants=["NTSMC"], parameters={"plant.mu_c": {"grid": [1]}})
    assert sweep_cli.main([str(path), "-o", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9"]) == 6
    err = capsys.readouterr().err
    assert "cannot reach the dask scheduler at tcp://127.0.0.1:9" in err and "Traceback" not in err


# --- figures -------------------------------------------------------------------------------------
def synthetic_results(plan, fail_every=5):
    """Results rows with made-up metrics (no simulation), some failed."""
    import pandas as pd

    table = []
    for i, run in enumerate(plan.runs):
        row = {"run_id": run.run_id, "variant": run.variant, **run.point, "sample": run.sample,
               "status": "failed" if i % fail_every == 3 else "ok", "error": ""}
        if row["status"] == "ok":
            row.update({c: 1e-3 * (1 + i % 7) for c in plan.metric_columns})
        table.append(row)
    return pd.DataFrame(table)


@pytest.mark.parametrize("spec, names", [
    ({"parameters": {"plant.mu_c": {"grid": [0, 10, 20]}}}, ["plant.mu_c.png"]),
    ({"parameters": {"plant.mu_c": {"grid": [0, 20]}, "m2": {"grid": [0.5, 1.5], "scale": ["plant.m2"]}}},
     ["plant.mu_c.png", "m2.png", "map.png"]),
    ({"samples": 8, "parameters": {"observer.r": {"random": {"log_uniform": [25, 1000]}}},
      "variants": ["NDO-NTSMC", "NDO-PD"]}, ["observer.r.png", "distribution.png"]),
])
def test_figures_are_png_files_per_axis(tmp_path, spec, names):
    plan = plan_of(tmp_path, **spec)
    analysis = plan.sweep.analysis                  # what python -m cosim.sweep calls after the runs
    made = analysis.plugin.sweep_figures(analysis.settings, plan, synthetic_results(plan), tmp_path)
    assert [p.name for p in made] == names
    for p in made:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
