"""The compiled step loop (cosim.run.step_loop) against the Python step loop: the same numbers, bit for bit.

Every run here is made twice, once with the compiled loop and once with the Python loop (which
the compiled one replaces), and everything a user sees is compared: the CSV bytes, the final
value of every exchanged output (for runs without any observer), the status, the steps and the
error message.  The systems cover what the kernel does itself (pythonfmu and C FMUs, factors and
offsets, decimation, both algorithms) and what it hands back to Python per component (model
exchange, FMI 3.0, an algebraic loop, typed signals) or per run (typed signals recorded), and failures
(a failed step, a NaN output, a terminate request).  Without a C compiler the Python loop runs
and the study's CSVs are the same bytes.
"""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conformance.build import fmu as conformance_fmu
from errorfmus import cosimerr_builder
from support import build_test_fmus

from cosim.description import config
from cosim.results.recorder import CsvRecorder
from cosim.run import algorithms, compiler, execution, step_loop

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.skipif(step_loop.library() is None, reason=f"no compiled step loop: {step_loop.why()}")


def run_both(monkeypatch, tmp_path, path, variant=None, overrides=None, record=True, expect_kernel=True):
    """Run one system with each loop -> ((CSV bytes or None, final outputs, status, steps, message), ...)."""
    outcomes = []
    for loop in ("compiled", "python"):
        made, exchanges = [], []
        original_make, original_exchange = step_loop.CompiledLoop.make.__func__, algorithms.Exchange

        def make(cls, *args):
            made.append(None if loop == "python" else original_make(cls, *args))
            return made[-1]

        def exchange(*args):
            exchanges.append(original_exchange(*args))
            return exchanges[-1]

        with monkeypatch.context() as m:
            m.setattr(step_loop.CompiledLoop, "make", classmethod(make))
            m.setattr(execution.algorithms, "Exchange", exchange)
            system = config.load(path).system(variant, overrides or {})
            csv = tmp_path / f"{loop}.csv"
            result = execution.Run(system).execute([CsvRecorder(csv)] if record else [])
        if loop == "compiled":
            assert (bool(made) and made[-1] is not None) == expect_kernel, "the compiled loop was (not) used"
        message = result.error.report() if result.error is not None else None
        final = repr(exchanges[-1].row(0.0)) if exchanges else None   # repr: a NaN equals itself
        outcomes.append((csv.read_bytes() if record and csv.exists() else None, final, result.status, result.steps,
                         message))
    assert outcomes[0] == outcomes[1]
    return outcomes[0]


def write(tmp_path, data, name="system.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


@pytest.mark.parametrize("algo", list(algorithms.ALGORITHMS))
@pytest.mark.parametrize("record", [True, False], ids=["recorded", "unrecorded"])
def test_the_paper_study_is_bit_identical(monkeypatch, tmp_path, algo, record):
    for variant in config.load(ROOT / "paper.json").variant_names:
        csv, _, status, steps, _ = run_both(monkeypatch, tmp_path, ROOT / "paper.json", variant,
                                            {"stop": 0.3, "algorithm": algo}, record)
        assert status == "ok" and steps == 300 and (csv is not None) == record


def test_decimation_factors_offsets_and_an_inexact_last_step(monkeypatch, tmp_path):
    """A C plant in the kernel, a converted connection, every 7th step recorded, stop 0.35 at h = 0.005
    (the last step is shortened to land on the stop time)."""
    data = config.load(ROOT / "examples" / "native_plant.json").data   # paper.json with the C plant, merged
    data["outputs"] = {"decimation": 7}
    data["connections"] = [dict(c, factor=1.25, offset=-0.5) if c["to"] == "controller.q" else c
                           for c in data["connections"]]
    data["experiment"].update(stop=0.35, step=0.005)
    for algo in algorithms.ALGORITHMS:
        csv, *_ = run_both(monkeypatch, tmp_path, write(tmp_path, data), overrides={"algorithm": algo})
        assert csv.count(b"\n") == 1 + 1 + 70 // 7


@pytest.mark.parametrize("algo", list(algorithms.ALGORITHMS))
def test_a_model_exchange_component_is_stepped_by_python_beside_the_kernel(monkeypatch, tmp_path, algo):
    data = config.load(ROOT / "examples" / "native_plant.json").data   # paper.json with the C plant, merged
    data["components"]["plant"]["interface"] = "model-exchange"
    data["experiment"].update(stop=0.1)
    run_both(monkeypatch, tmp_path, write(tmp_path, data), overrides={"algorithm": algo})


@pytest.mark.parametrize("algo", list(algorithms.ALGORITHMS))
def test_fmi3_components_are_stepped_by_python_beside_the_kernel(monkeypatch, tmp_path, algo):
    run_both(monkeypatch, tmp_path, ROOT / "examples" / "mixed_fmi2_fmi3.json", overrides={"stop": 0.1, "algorithm": algo})


def test_an_algebraic_loop_is_solved_by_python_between_compiled_components(monkeypatch, tmp_path):
    a, b = str(build_test_fmus.fmu("affine")), str(build_test_fmus.fmu("gain"))
    data = {"components": {"a": {"fmu": a, "parameters": {"gain": 0.5, "bias": 1.0, "slope": 0.3}},
                           "b": {"fmu": a, "parameters": {"gain": -0.4, "bias": 0.2}},
                           "g": {"fmu": b, "parameters": {"gain": 3.0}}},
            "connections": [{"from": "a.y", "to": "b.u"}, {"from": "b.y", "to": "a.u"}, {"from": "b.y", "to": "g.u"}],
            "experiment": {"start": 0.0, "stop": 0.5, "step": 0.05}}
    run_both(monkeypatch, tmp_path, write(tmp_path, data))


def test_typed_signals(monkeypatch, tmp_path):
    """Typed inputs: that port is stepped by Python; typed outputs recorded: the whole run is Python's."""
    cs = str(conformance_fmu("cs"))
    data = {"components": {"a": {"fmu": cs, "parameters": {"slope": 1.0}}, "b": {"fmu": cs}, "c": {"fmu": cs}},
            "connections": [{"from": "a.n", "to": "b.ui"}, {"from": "a.b", "to": "b.ub"}, {"from": "a.x", "to": "b.u"},
                            {"from": "b.y", "to": "c.u", "factor": 0.001}],
            "experiment": {"start": 0.0, "stop": 1.0, "step": 0.1}}
    path = write(tmp_path, data)
    for algo in algorithms.ALGORITHMS:
        run_both(monkeypatch, tmp_path, path, overrides={"algorithm": algo}, record=False)
        run_both(monkeypatch, tmp_path, path, overrides={"algorithm": algo}, expect_kernel=False)


def test_a_run_with_a_timeout_takes_the_python_loop(monkeypatch, tmp_path):
    """cosim.run.watchdog times each step and finds a stuck call by its Python frame."""
    for overrides in ({"step_timeout": 60.0}, {"run_timeout": 600.0}):
        run_both(monkeypatch, tmp_path, ROOT / "paper.json", "NDO-PD", {"stop": 0.05, **overrides}, expect_kernel=False)


def one(fmu, parameters, stop=1.0, step=0.01):
    return {"components": {"c": {"fmu": str(fmu), "parameters": parameters}},
            "experiment": {"start": 0.0, "stop": stop, "step": step}, "outputs": {"variables": []}}


@pytest.mark.parametrize("algo", list(algorithms.ALGORITHMS))
def test_failures_and_terminate_requests_end_the_run_as_in_python(monkeypatch, tmp_path, algo):
    cases = [(cosimerr_builder.build("cosimerr_failing_step"), {"fail_time": 0.5}, "failed"),
             (cosimerr_builder.build("cosimerr_failing_step"), {"fail_time": 0.5, "mode": 1}, "failed"),
             (cosimerr_builder.build("cosimerr_nan_output"), {"bad_time": 0.25}, "failed"),
             (conformance_fmu("cs"), {"t_terminate": 0.5}, "terminated")]
    for fmu, parameters, expected in cases:
        data = one(fmu, parameters)
        data["components"]["other"] = {"fmu": str(build_test_fmus.fmu("gain"))}
        data["connections"] = [{"from": "c.y", "to": "other.u"}]
        _, _, status, steps, message = run_both(monkeypatch, tmp_path, write(tmp_path, data),
                                                overrides={"algorithm": algo})
        assert status == expected and 0 < steps < 100 and message


def test_without_a_compiler_the_python_loop_runs(monkeypatch, tmp_path):
    monkeypatch.setattr(compiler, "compiler", lambda: None)
    with pytest.raises(compiler.CompileError, match="no C compiler"):
        step_loop.build(tmp_path / "cache")
    assert not (tmp_path / "cache").exists()


def test_the_study_without_a_compiler_writes_the_same_csv_bytes(tmp_path, monkeypatch):
    """The README's command on a machine without a C compiler (no $CC, no cc on the PATH, an empty cache: a
    process of its own), against the same command with the compiled loop (in this process).  The process
    runs the study with the paper's FMUs named by their files (a description that extends paper.json): asked
    for as builtin:NAME without a compiler, they would be rebuilt without their Python runtime into the
    build folder that every test shares, and rebuilt again by the next run that has a compiler."""
    from cosim import master
    from fmus import build

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "python").symlink_to(sys.executable)
    components = config.load(ROOT / "paper.json").data["components"]
    builtin = {n: c["fmu"].removeprefix("builtin:") for n, c in components.items()}
    paths = build.ensure_built(sorted(set(builtin.values())))
    stamps = {p: p.stat().st_mtime_ns for p in paths.values()}
    study = write(tmp_path, {"extends": str(ROOT / "paper.json"),
                             "components": {n: {"fmu": str(paths[name])} for n, name in builtin.items()}})
    env = {"PATH": str(bin_dir), "CC": "", "COSIM_CACHE": str(tmp_path / "empty")}
    done = subprocess.run([sys.executable, "-c", PROBE, str(study), str(tmp_path / "none")], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT), **env})
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split()[0] == "python" and step_loop.library() is not None
    assert not list((tmp_path / "empty").glob("cosim_kernel_*"))    # the cache keeps no kernel (other things: FMUs)
    assert build.ensure_built(sorted(set(builtin.values()))) == paths and all(
        p.stat().st_mtime_ns == built for p, built in stamps.items())     # the shared FMUs were left as they were
    monkeypatch.chdir(ROOT)
    assert master.main(["paper.json"] + PROBE_OPTIONS + [str(tmp_path / "compiled")]) == 0
    for variant in config.load(ROOT / "paper.json").variant_names:
        assert (tmp_path / "none" / f"{variant}.csv").read_bytes() == \
            (tmp_path / "compiled" / f"{variant}.csv").read_bytes()
    shutil.rmtree(tmp_path / "none")


PROBE_OPTIONS = ["--stop", "0.1", "-q", "--no-figures", "-o"]
PROBE = """
import sys
from cosim import master
from cosim.cli import leave_process
from cosim.run import step_loop
print("compiled" if step_loop.library() is not None else "python", flush=True)
leave_process(master.main([sys.argv[1]] + %r + [sys.argv[2]]))
""" % PROBE_OPTIONS
