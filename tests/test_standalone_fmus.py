"""Each of our FMUs on its own, outside our master: fmpy.simulate_fmu with the FMU's default
experiment (a host written in C, with no Python of its own: tests/test_c_host.py), and the FMUs built
for an arm, FMI 2.0 and 3.0, over a short run.

simulate_fmu runs in a child process, one for all the FMUs of a fixture: it unloads each FMU's library when
done, which a pythonfmu binary does not survive inside a process that goes on using Python (see
cosim/fmi/fmi2_cs.py), so the child keeps every library loaded (each FMU runs under module names of its
own: fmus/build.py) and leaves without finalizing the interpreter.
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description

from fmus import arm_build, build_native, toolchain
from fmus.build import FMI3, FMUS, ensure_built

SIMULATE = """
import json, os, sys, fmpy, fmpy.fmi1
fmpy.fmi1._FMU.freeLibrary = lambda self: None     # the instance is freed, its library stays loaded
results = []
for path, fmi_type, options in json.loads(sys.argv[1]):
    result = fmpy.simulate_fmu(path, fmi_type=fmi_type, **options)
    results.append({"rows": len(result), "time": result["time"].tolist(),
                    **{n: result[n].tolist() for n in result.dtype.names if n != "time"}})
sys.stdout.write(json.dumps(results))
sys.stdout.flush()
os._exit(0)
"""
PYTHON_FMUS = [n for n in FMUS if n not in build_native.NATIVE]
ARMS = Path(__file__).resolve().parent.parent / "examples" / "arms"


def simulate(*jobs):
    """fmpy.simulate_fmu(path, fmi_type, **options) of each (path, fmi_type, options), in one child process
    -> [{"rows": n, "time": [...], variable: [...], ...} of each job]."""
    done = subprocess.run([sys.executable, "-c", SIMULATE, json.dumps([(str(p), t, o) for p, t, o in jobs])],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def results():
    names = PYTHON_FMUS + ([] if toolchain.compiler() is None else list(build_native.NATIVE))
    paths = ensure_built(names)
    return dict(zip(names, simulate(*[(paths[name], "CoSimulation", {}) for name in names])))


@pytest.mark.parametrize("name", list(FMUS))
def test_default_experiment_runs(results, name):
    if name not in results:
        pytest.skip("no C compiler: the native FMUs cannot be built")
    r = results[name]
    md = read_model_description(str(ensure_built([name])[name]))
    exp = md.defaultExperiment
    assert r["time"][0] == float(exp.startTime) and abs(r["time"][-1] - float(exp.stopTime)) < 1e-9
    assert r["rows"] > 500     # fmpy picks its output interval (and CS step) from the default experiment
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outputs and all(math.isfinite(x) for n in outputs for x in _flat(r[n]))


def _flat(values):
    """A recorded column: scalars, or (FMI 3.0 arrays) one list of elements per row."""
    return [x for v in values for x in (v if isinstance(v, list) else [v])]


def assert_same_numbers(fmi3, fmi2):
    """fmpy's results of an FMI 3.0 build (one list per row for an array) equal those of the FMI 2.0 build
    (name[1], name[2], ...), bit for bit."""
    assert fmi3["time"] == fmi2["time"]
    for column, values in fmi3.items():
        if column not in ("rows", "time"):
            assert [list(row) for row in values] == [list(row) for row in zip(
                *[fmi2[f"{column}[{i + 1}]"] for i in range(len(values[0]))])], column


@pytest.mark.parametrize("name", [n for n in FMUS if n.endswith(FMI3)])
def test_fmi3_builds_run_standalone_as_the_fmi2_builds(results, name):
    """The FMI 3.0 build (array ports) of a block gives fmpy the numbers of its FMI 2.0 build, bit for bit."""
    assert_same_numbers(results[name], results[name[:-len(FMI3)]])


@pytest.fixture(scope="module")
def arm_results():
    """Each block built for the 3-link planar arm, FMI 2.0 and 3.0, in fmpy for 0.2 s (200 steps)."""
    paths = arm_build.ensure_built(arm_build.ARM_FMUS, ARMS / "planar3.json")
    return dict(zip(paths, simulate(*[(path, "CoSimulation", {"stop_time": 0.2}) for path in paths.values()])))


@pytest.mark.parametrize("name", [n for n in arm_build.ARM_FMUS if n.endswith(FMI3)])
def test_fmi3_arm_builds_run_standalone_as_the_fmi2_arm_builds(arm_results, name):
    """Built for an arm, the FMI 3.0 build (arrays of 3) gives fmpy the numbers of the FMI 2.0 build, bit for bit;
    the falling plant, the observer's estimate and the controller's gravity torque are not zero."""
    fmi3, fmi2 = arm_results[name], arm_results[name[:-len(FMI3)]]
    assert fmi3["rows"] == 201 and len(fmi3[next(c for c in fmi3 if c not in ("rows", "time"))][0]) == 3
    assert_same_numbers(fmi3, fmi2)
    assert any(x != 0.0 for column, values in fmi2.items() if column not in ("rows", "time") for x in values)


def test_trajectory_is_the_sine_of_its_parameters(results):
    r = results["trajectory"]
    md = read_model_description(str(ensure_built(["trajectory"])["trajectory"]))
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    worst = max(abs(q - (start["amplitude[1]"] * math.sin(start["omega[1]"] * t + start["phase[1]"])
                         + start["offset[1]"])) for t, q in zip(r["time"], r["qd[1]"]))
    assert worst < 1e-12


def test_plants_agree_standalone(results):
    """With no torque the arm falls, slides and sticks: the Python and native plants agree to the bit,
    the plant in degrees to the rounding of the deg -> rad round trip."""
    if "native_plant" not in results:
        pytest.skip("no C compiler: the native FMUs cannot be built")
    py, native, deg = results["plant"], results["native_plant"], results["native_plant_deg"]
    for i in (1, 2):
        assert py[f"q[{i}]"] == native[f"q[{i}]"]      # bit for bit (tests/test_native_plant.py)
        assert max(abs(a - b * math.pi / 180.0) for a, b in zip(py[f"q[{i}]"], deg[f"phi[{i}]"])) <= 1e-9
    assert py["q[1]"][-1] < 0.0      # it fell from 0.5 rad


def test_native_plant_in_fmpys_own_model_exchange_master():
    """fmpy's own ME simulation (CVode, its event handling) finds our state events: the arm
    falling under gravity with no torque, against our CS interface on a 1 ms grid."""
    if toolchain.compiler() is None:
        pytest.skip("no C compiler: the native FMUs cannot be built")
    path = ensure_built(["native_plant"])["native_plant"]
    me, cs = simulate((path, "ModelExchange", {"relative_tolerance": 1e-10, "output_interval": 1e-3,
                                               "record_events": False}),
                      (path, "CoSimulation", {"output_interval": 1e-3}))
    assert me["time"] == pytest.approx(cs["time"], abs=1e-12)
    worst = max(abs(a - b) for i in (1, 2) for a, b in zip(me[f"q[{i}]"], cs[f"q[{i}]"]))
    print(f"fmpy ME (CVode rtol 1e-10) vs CS (RK4, 1 ms), 10 s falling arm: max |q diff| = {worst:.2e} rad")
    assert worst < 1e-6
