"""Each of our FMUs on its own, outside our master: fmpy.simulate_fmu with the FMU's default
experiment, and a host written in C (tests/fmu_host.c) with no Python of its own.

simulate_fmu runs in a child process: it unloads the FMU's library when done, which a pythonfmu
binary does not survive inside a process that goes on using Python (see cosim/component.py).
"""
import json
import math
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from fmpy import extract, read_model_description

from fmus import build_native, toolchain
from fmus.build import FMUS, ensure_built

HERE = Path(__file__).resolve().parent
SIMULATE = """
import json, sys, fmpy
result = fmpy.simulate_fmu(sys.argv[1], fmi_type=sys.argv[2], **json.loads(sys.argv[3]))
names = result.dtype.names
print(json.dumps({"rows": len(result), "time": result["time"].tolist(),
                  **{n: result[n].tolist() for n in names if n != "time"}}))
"""
PYTHON_FMUS = [n for n in FMUS if n not in build_native.NATIVE]


def simulate(path, fmi_type="CoSimulation", **options):
    done = subprocess.run([sys.executable, "-c", SIMULATE, str(path), fmi_type, json.dumps(options)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def results():
    names = PYTHON_FMUS + ([] if toolchain.compiler() is None else list(build_native.NATIVE))
    paths = ensure_built(names)
    return {name: simulate(paths[name]) for name in names}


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
    assert outputs and all(math.isfinite(x) for n in outputs for x in r[n])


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
    me = simulate(path, "ModelExchange", relative_tolerance=1e-10, output_interval=1e-3, record_events=False)
    cs = simulate(path, "CoSimulation", output_interval=1e-3)
    assert me["time"] == pytest.approx(cs["time"], abs=1e-12)
    worst = max(abs(a - b) for i in (1, 2) for a, b in zip(me[f"q[{i}]"], cs[f"q[{i}]"]))
    print(f"fmpy ME (CVode rtol 1e-10) vs CS (RK4, 1 ms), 10 s falling arm: max |q diff| = {worst:.2e} rad")
    assert worst < 1e-6


# --- a host that is not Python -------------------------------------------------------------------
def libpython():
    path = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("LDLIBRARY") or "")
    return path if path.suffix == ".so" or ".so." in path.name else None


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    if toolchain.compiler() is None:
        pytest.skip("no C compiler: the C host cannot be built")
    exe = tmp_path_factory.mktemp("host") / "fmu_host"
    subprocess.run([toolchain.compiler(), "-std=c99", "-O1", "-I", str(toolchain.fmi_headers()),
                    str(HERE / "fmu_host.c"), "-o", str(exe), "-ldl"], check=True)
    return exe


def run_host(host, name, env=None):
    path = ensure_built([name])[name]
    md = read_model_description(str(path))
    unzip = extract(str(path))
    try:
        args = [str(host), unzip, md.coSimulation.modelIdentifier, md.guid, "500", "0.001", "0", "60",
                "2", "3", "4", "5", "6", "7"]
        return subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)
    finally:
        shutil.rmtree(unzip, ignore_errors=True)


def test_c_host_runs_the_native_plant_without_python(host):
    done = run_host(host, "native_plant", env={"PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    values = [float(x) for x in done.stdout.split()]
    assert values[0] == 0.5 and all(math.isfinite(v) for v in values)


def test_c_host_needs_libpython_for_a_pythonfmu_fmu(host):
    """The pythonfmu binary leaves the Python C API undefined (no DT_NEEDED on libpython):
    the host must load libpython globally first, and Python must find its standard library."""
    bare = run_host(host, "plant", env={"PATH": "/usr/bin:/bin"})
    assert bare.returncode == 2 and "undefined symbol" in bare.stderr and "Py" in bare.stderr
    lib = libpython()
    if lib is None or not lib.exists():
        pytest.skip("this Python has no shared libpython to preload")
    with_python = run_host(host, "plant", env={"PATH": "/usr/bin:/bin", "LD_PRELOAD": str(lib),
                                               "PYTHONHOME": sys.base_prefix})
    assert with_python.returncode == 0, with_python.stderr
    native = run_host(host, "native_plant", env={"PATH": "/usr/bin:/bin"})
    assert with_python.stdout == native.stdout      # the same 17 digits from both plants
