"""Exported FMUs as the FMI standard allows them to behave, with the C test FMUs of tests/conformance/:
typed signals, the exact stop time, terminate requests, the tolerance, logging, the unconnected-input
warning, and model exchange (a time event on a grid point, a discrete input, accuracy against a tight
scipy solution and against fmpy's own model-exchange master).  Single FMUs are compared with
``fmpy.simulate_fmu`` (its co-simulation step is ``output_interval``), run in a child process."""
import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from conformance.build import fmu
from support.harness import Memory

from cosim.description import config
from cosim.results.recorder import CsvRecorder
from cosim.run import execution
from studies.stop_grid import STEPS, STOPS, pairs_past


def experiment(stop, step, **more):
    return {"start": 0.0, "stop": stop, "step": step, **more}


def prepare(tmp_path, components, connections=(), exp=None, record=(), name="system"):
    data = {"components": components, "connections": list(connections), "experiment": exp or experiment(1.0, 0.1),
            "outputs": {"variables": list(record)}}
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return execution.Run(config.load(path).system())


def run(tmp_path, components, connections=(), exp=None, record=(), observers=()):
    prepared = prepare(tmp_path, components, connections, exp, record)
    memory = Memory()
    result = prepared.execute([memory, *observers])
    return result, memory


def fmpy_simulate(path, **options):
    """fmpy.simulate_fmu in a child process -> {column: list}."""
    code = ("import fmpy, json, sys; r = fmpy.simulate_fmu(sys.argv[1], **json.loads(sys.argv[2])); "
            "value = lambda v: v.decode() if isinstance(v, bytes) else v.tolist() if hasattr(v, 'tolist') else v; "
            "print(json.dumps({n: [value(v) for v in r[n]] for n in r.dtype.names}))")
    done = subprocess.run([sys.executable, "-c", code, str(path), json.dumps(options)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.splitlines()[-1])


@pytest.fixture(scope="module")
def cs():
    return str(fmu("cs"))


@pytest.fixture(scope="module")
def me():
    return str(fmu("me"))


# --- typed signals -------------------------------------------------------------------------------
def test_integer_boolean_string_outputs_are_recorded_like_fmpy(cs, tmp_path):
    """A counter and a state machine: Integer, Boolean and String outputs and parameters, in the CSV
    (Boolean as 0/1, String as text) and equal to fmpy.simulate_fmu at every point."""
    params = {"count_step": 3, "enabled": True, "label": "run, fast"}
    result, memory = run(tmp_path, {"c": {"fmu": cs, "parameters": params, "tolerance": 1e-6}},
                         record=["c.n", "c.b", "c.s", "c.x"],
                         observers=[CsvRecorder(tmp_path / "typed.csv")])
    assert result.status == "ok", result.error and result.error.report()
    with open(tmp_path / "typed.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time", "c.n", "c.b", "c.s", "c.x"]
    assert rows[2][:4] == ["0.1", "3", "1", "run, fast:on"] and rows[3][:4] == ["0.2", "6", "0", "run, fast:off"]
    theirs = fmpy_simulate(cs, stop_time=1.0, output_interval=0.1, start_values=params, output=["n", "b", "x"],
                           relative_tolerance=1e-6)     # fmpy records no String: those are checked above
    assert [int(v) for v in theirs["n"]] == list(memory["c.n"])
    assert [int(v) for v in theirs["b"]] == list(memory["c.b"])
    assert [row[3] for row in rows[1:]] == ["run, fast:" + ("on" if b else "off") for b in theirs["b"]]
    assert max(abs(a - b) for a, b in zip(theirs["x"], memory["c.x"])) < 1e-15


def test_typed_connections_and_widening_into_real(cs, tmp_path):
    """Integer, Boolean and String signals connect to their own types; an Integer and a Boolean widen
    exactly into a Real input, with factor and offset (here the counter in metres per count)."""
    components = {"a": {"fmu": cs, "parameters": {"count_step": 2, "label": "A"}},
                  "b": {"fmu": cs, "parameters": {"gain": 0.5, "bias": 1.0}}}
    connections = [{"from": "a.n", "to": "b.ui"}, {"from": "a.b", "to": "b.ub"}, {"from": "a.s", "to": "b.us"},
                   {"from": "a.n", "to": "b.u", "factor": 2.0, "offset": 0.25}]
    result, memory = run(tmp_path, components, connections, record=["b.ni", "b.nb", "b.ns", "b.y"])
    assert result.status == "ok", result.error and result.error.report()
    assert list(memory["b.ni"]) == list(memory["a.n"])
    assert list(memory["b.nb"]) == list(memory["a.b"])
    assert [str(s) for s in memory["b.ns"]] == [str(s) for s in memory["a.s"]]
    assert np.all(memory["b.y"] == 0.5 * (2.0 * memory["a.n"] + 0.25) + 1.0)


# --- the stop time --------------------------------------------------------------------------------
def test_last_step_lands_exactly_on_the_stop_time():
    """t_n-1 + h rounds past stop for 28 of these 117 pairs; the last step is then shortened by an
    ulp, so that it lands on stop exactly, and is left as h everywhere else (bit-identical runs)."""
    past = 0
    for stop in STOPS:
        for step in STEPS:
            exp = config.Experiment(stop=float(stop), step=step)
            t = exp.time(exp.n_steps - 1)
            past += t + step > stop
            assert t + exp.last_step == stop and exp.time(exp.n_steps) == stop
            assert exp.last_step == step or t + step != stop
    assert past == len(pairs_past()) == 28       # (docs/interop.md's count, written from pairs_past)


def test_strict_fmu_runs_to_a_stop_time_the_grid_rounds_past(cs, tmp_path):
    """The test FMU rejects any t + h past the stop time of fmi2SetupExperiment (as OpenModelica's
    CS FMUs do); stop 10 with step 0.005 is one of the pairs whose last t_n-1 + h rounds past 10."""
    result, memory = run(tmp_path, {"c": {"fmu": cs}}, exp=experiment(10.0, 0.005), record=["c.time"])
    assert result.status == "ok", result.error and result.error.report()
    assert memory["time"][-1] == 10.0 and memory["c.time"][-1] == 10.0


# --- terminate requests ---------------------------------------------------------------------------
def test_terminate_request_of_a_co_simulation_fmu_ends_the_run_like_fmpy(cs, tmp_path):
    result, memory = run(tmp_path, {"c": {"fmu": cs, "parameters": {"t_terminate": 0.5}, "tolerance": 1e-6}},
                         record=["c.x"])
    assert result.status == "terminated" and result.error.exit_code == 0
    assert "component 'c' asked to end the simulation at t = 0.5 s" in str(result.error)
    assert result.steps == 5 and list(memory["time"]) == [0.1 * k for k in range(6)]
    theirs = fmpy_simulate(cs, stop_time=1.0, output_interval=0.1, start_values={"t_terminate": 0.5}, output=["x"],
                           relative_tolerance=1e-6)
    assert theirs["time"][-1] == pytest.approx(0.5)       # fmpy ends there too (it repeats the last row)
    assert max(abs(a - b) for a, b in zip(theirs["x"], memory["c.x"])) < 1e-15


def test_terminate_request_of_a_model_exchange_fmu(me, tmp_path):
    result, memory = run(tmp_path, {"m": {"fmu": me, "parameters": {"t_terminate": 0.5}}}, record=["m.y"])
    assert result.status == "terminated" and result.error.exit_code == 0
    assert "asked to end the simulation at t = 0.5 s (fmi2NewDiscreteStates: terminateSimulation)" in str(result.error)
    assert memory["time"][-1] == 0.5


# --- tolerance, logging, warnings -------------------------------------------------------------
def test_tolerance_reaches_a_co_simulation_fmu(cs, tmp_path):
    """x' = -x with RK4 sub-steps dt = tol^(1/4): the error at t = 1 falls with the tolerance given."""
    errors = {}
    for tolerance in (None, 1e-6, 1e-9):
        spec = {"fmu": cs, **({"tolerance": tolerance} if tolerance else {})}
        result, memory = run(tmp_path, {"c": spec}, record=["c.x"])
        assert result.status == "ok"
        errors[tolerance] = abs(memory["c.x"][-1] - math.exp(-1.0))
    print("CS FMU error at t = 1 by tolerance: " + ", ".join(f"{k}: {v:.2g}" for k, v in errors.items()))
    assert errors[None] > 30 * errors[1e-6] > 30 * 30 * errors[1e-9] > 0


def test_fmu_logging_is_off_by_default_and_on_per_component(cs, tmp_path):
    logged = {}
    for logging in (None, True):
        spec = {"fmu": cs, **({"logging": logging} if logging else {})}
        prepared = prepare(tmp_path, {"c": spec}, record=["c.x"])
        from cosim.fmi import fmi2_cs as component_module
        seen = []
        original = component_module.FMI2CoSimulation._log
        component_module.FMI2CoSimulation._log = lambda self, *a: (seen.append(a[-1]), original(self, *a))
        try:
            assert prepared.execute().status == "ok"
        finally:
            component_module.FMI2CoSimulation._log = original
        logged[logging] = len(seen)
    assert logged[None] == 0 and logged[True] > 20


def test_fmu_logging_flag_turns_on_every_component(cs, tmp_path, capsys, monkeypatch):
    from errorfmus.cosimerr_harness import main

    from cosim.fmi import fmi2_cs as component_module

    asked = []
    instantiate = component_module.FMI2CoSimulation.instantiate
    monkeypatch.setattr(component_module.FMI2CoSimulation, "instantiate",
                        lambda self, *a, **kw: (asked.append(kw["logging"]), instantiate(self, *a, **kw))[1])
    path = tmp_path / "two.json"
    path.write_text(json.dumps({"components": {"a": {"fmu": cs}, "b": {"fmu": cs, "logging": False}},
                                "experiment": experiment(0.2, 0.1)}))
    for flag, expected in (((), [False, False]), (("--fmu-logging",), [True, True])):
        asked.clear()
        code, _, err = main(capsys, path, "-q", "-o", tmp_path / "out", *flag)
        assert code == 0, err
        assert asked == expected


def test_error_messages_are_shown_with_logging_off(cs, tmp_path, monkeypatch):
    """The failing call's own message comes through although routine logging is off."""
    from cosim.fmi.fmi2_cs import FMI2CoSimulation

    instantiate = FMI2CoSimulation.instantiate       # the FMU is told an earlier stop: it fails the last step
    monkeypatch.setattr(FMI2CoSimulation, "instantiate", lambda self, start, stop, **kw: instantiate(self, start, 0.95, **kw))
    result = prepare(tmp_path, {"c": {"fmu": cs}}, exp=experiment(1.0, 0.1), record=["c.x"]).execute()
    assert result.status == "failed"
    assert result.error.problems == ["[error] fmi2DoStep: t + h = 1 is past the stop time 0.94999999999999996 "
                                     "given to fmi2SetupExperiment"]


def test_unconnected_input_warning_shows_the_value_the_run_uses(cs, tmp_path):
    result, memory = run(tmp_path, {"c": {"fmu": cs, "parameters": {"u": 1.5, "gain": 2.0}}}, record=["c.y"])
    assert "base: input c.u is not connected: it keeps its start value 1.5" in result.warnings
    assert memory["c.y"][-1] == 3.0


# --- algebraic loops -------------------------------------------------------------------------------
def loop_system(cs, gain, algorithm, **experiment_settings):
    """A.y = gain_A A.u + 1 + 0.7 t, B.y = B.u + 0.3 (C FMUs with FMU state): A.u = B.y, B.u = A.y."""
    components = {"A": {"fmu": cs, "parameters": {"gain": gain, "bias": 1.0, "slope": 0.7}},
                  "B": {"fmu": cs, "parameters": {"gain": 1.0, "bias": 0.3}}}
    return components, [{"from": "A.y", "to": "B.u"}, {"from": "B.y", "to": "A.u"}], \
        experiment(1.0, 0.1, algorithm=algorithm, **experiment_settings)


@pytest.mark.parametrize("gain", [0.5, 0.9])
def test_loop_converges_with_the_default_settings_to_its_fixed_point(cs, tmp_path, gain):
    """Loop gain 0.5 and 0.9: before, plain fixed-point iteration of all members at once needed 38 and 200
    passes at t0 (default limit 50); Gauss-Seidel passes with Aitken relaxation need a handful."""
    for algorithm in ("gauss-seidel", "jacobi"):           # Jacobi solves the loop at t0 only
        prepared = prepare(tmp_path, *loop_system(cs, gain, algorithm), record=["A.y", "B.y"])
        from support.harness import Memory
        memory = Memory()
        result = prepared.execute([memory])
        assert result.status == "ok", result.error and result.error.report()
        y_a = (gain * 0.3 + 1.0 + 0.7 * memory["time"]) / (1.0 - gain)
        solved = slice(None) if algorithm == "gauss-seidel" else slice(0, 1)
        assert np.all(np.abs(memory["A.y"][solved] - y_a[solved]) <= 1e-10 * (1 + np.abs(y_a[solved])))


def test_loop_passes_per_solve(cs, tmp_path, monkeypatch):
    """The passes each solve takes (the closing note's figures): at most 4 for these linear loops."""
    from cosim.run import loops

    solves = []
    solve = loops.Loop.solve

    def counted(self, t, h):
        before = self.passes
        solve(self, t, h)
        solves.append(self.passes - before)
    monkeypatch.setattr(loops.Loop, "solve", counted)
    for gain in (0.5, 0.9, 0.99):
        solves.clear()
        assert prepare(tmp_path, *loop_system(cs, gain, "gauss-seidel")).execute().status == "ok"
        print(f"loop gain {gain}: passes per solve {solves}")
        assert max(solves) <= 4
