"""FMI 3.0 FMUs in the master, with the C test FMU of tests/fmi3_fmus/ (co-simulation and model exchange):
arrays with a structural dimension, every value type, element connections, units, an algebraic loop
rolled back with FMI 3.0 FMU states, terminate requests, and a system mixing FMI 2.0 and 3.0 FMUs.
Single FMUs are compared with ``fmpy.simulate_fmu`` (run in a child process), the rest with closed forms."""
import csv
import math

import numpy as np
import pytest
from conformance.build import fmu as fmu2
from errorfmus import cosimerr_builder
from fmi3_fmus.build import fmu
from test_conformance import experiment, fmpy_simulate, prepare, run

from cosim.errors import ConfigError
from cosim.fmi.fmi3 import FMI3CoSimulation
from cosim.fmi.value_types import REAL
from cosim.results.recorder import CsvRecorder

#: The outputs of the test FMU that fmpy records (not String and Binary), as fmpy names them.
OUTPUTS = ["y", "M", "count", "positive", "f32_out"] + [f"out_{t}" for t in
                                                        ("Int8", "UInt8", "Int16", "UInt16", "UInt32", "Int64", "UInt64")]


@pytest.fixture(scope="module")
def types():
    return str(fmu())


def ours(memory, name, shape=()):
    """A recorded FMI 3.0 array as fmpy gives it: rows of its elements, in row-major order."""
    if not shape:
        return memory[name].tolist()
    columns = [c for c in memory.columns if c.startswith(name + "[")]
    assert len(columns) == math.prod(shape)
    return np.array([memory[c] for c in columns]).T.reshape(-1, *shape).tolist()


def x_exact(t, u, a=1.0):
    return u / a * (1.0 - math.exp(-a * t))


# --- single FMUs against fmpy ---------------------------------------------------------------------
def test_co_simulation_equals_fmpy_for_every_type(types, tmp_path):
    """Float64 arrays (1-D and 2-D), Int32, Boolean, Float32 and every integer type: equal to fmpy.simulate_fmu
    at every point; the integers exactly, the floats within 1e-15 (fmpy's steps are differences of its grid
    points, t_k+1 - t_k, which differ from h by an ulp, and the FMU integrates exp(-a h) over them)."""
    params = {"K": [[1.5, -2.0], [0.25, 8.0]], "d": 0.25}
    inputs = {"in_Int8": 126, "in_UInt8": 253, "in_Int16": -7, "in_UInt16": 65534, "in_UInt32": 4294967290,
              "in_Int64": -(2 ** 62), "in_UInt64": 2 ** 63, "f32_in": 0.1, "flag_in": True}
    result, memory = run(tmp_path, {"c": {"fmu": types, "parameters": {**params, **inputs}}}, exp=experiment(1.0, 0.1),
                         record=[f"c.{o}" for o in OUTPUTS])
    assert result.status == "ok", result.error and result.error.report()
    theirs = fmpy_simulate(types, stop_time=1.0, output_interval=0.1, output=OUTPUTS,
                           start_values={**params, **inputs, "K": [1.5, -2.0, 0.25, 8.0]})   # fmpy: flat, row-major
    assert memory["time"].tolist() == theirs["time"]
    worst = max(float(np.max(np.abs(np.array(ours(memory, "c.y", (3,))) - theirs["y"]))),
                float(np.max(np.abs(np.array(ours(memory, "c.M", (2, 2))) - theirs["M"]))),
                float(np.max(np.abs(memory["c.f32_out"] - theirs["f32_out"]))))
    print(f"FMI 3.0 CS against fmpy.simulate_fmu: max |difference| of the Float64/Float32 outputs {worst:.1e}")
    assert worst < 1e-15
    for name in OUTPUTS[2:-7]:
        assert [type(theirs[name][0])(v) for v in memory[f"c.{name}"]] == theirs[name], name
    for name in OUTPUTS[-7:]:
        assert memory[f"c.{name}"].tolist() == theirs[name], name
    assert memory["c.out_Int8"][-1] == 130 - 256 and memory["c.out_UInt8"][-1] == (253 + 4) % 256   # wrapped in C
    assert memory["c.out_UInt64"][-1] == 2 ** 63 + 4 and memory["c.out_Int64"][-1] == -(2 ** 62) + 4
    assert memory["c.f32_out"][-1] == float(np.float32(2) * np.float32(0.1) + np.float32(1.0))


def test_model_exchange_against_fmpy_and_the_closed_form(types, tmp_path):
    """FMI 3.0 model exchange, integrated by the master (CVODE, time events at the multiples of 0.25 s):
    x = u (1 - exp(-t)) within 5e-9 at rtol 1e-10, and fmpy's own model exchange agrees as closely."""
    result, memory = run(tmp_path, {"c": {"fmu": types, "interface": "model-exchange", "tolerance": 1e-10}},
                         exp=experiment(1.0, 0.1), record=["c.y", "c.count"])
    assert result.status == "ok", result.error and result.error.report()
    y = np.array(ours(memory, "c.y", (3,)))
    exact = np.array([[x_exact(t, u) + 0.5 * u for u in (1.0, 2.0, 3.0)] for t in memory["time"]])
    theirs = fmpy_simulate(types, fmi_type="ModelExchange", stop_time=1.0, output_interval=0.1,
                           relative_tolerance=1e-10, output=["y", "count"], record_events=False)
    against_fmpy = float(np.max(np.abs(y - np.array(theirs["y"]))))
    print(f"FMI 3.0 ME, rtol 1e-10: |y - exact| = {np.max(np.abs(y - exact)):.1e}, |y - fmpy ME| = {against_fmpy:.1e}")
    assert np.max(np.abs(y - exact)) < 5e-9 and against_fmpy < 5e-9
    assert memory["c.count"].tolist() == [int(t / 0.25 + 1e-9) for t in memory["time"]] == theirs["count"]


# --- arrays and structural parameters --------------------------------------------------------------
def test_structural_parameter_sizes_the_arrays_and_columns_follow_fmi2_naming(types, tmp_path):
    """n = 5 set by the description (in Configuration Mode) gives u[1..5] and y[1..5]; a matrix output
    is recorded as M[i,j], row-major; a list sets a whole array, and values match the closed form."""
    components = {"c": {"fmu": types, "parameters": {"n": 5, "u": [1, 2, 3, 4, 5], "a": 2.0, "d": 0.0}}}
    result, memory = run(tmp_path, components, exp=experiment(1.0, 0.5), record=["c.y", "c.M"],
                         observers=[CsvRecorder(tmp_path / "n5.csv")])
    assert result.status == "ok", result.error and result.error.report()
    with open(tmp_path / "n5.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert header == ["time"] + [f"c.y[{i}]" for i in range(1, 6)] + ["c.M[1,1]", "c.M[1,2]", "c.M[2,1]", "c.M[2,2]"]
    for i in range(1, 6):
        assert memory[f"c.y[{i}]"][-1] == pytest.approx(x_exact(1.0, i, 2.0), rel=1e-14)
    assert memory["c.M[1,2]"][-1] == 2.0 and memory["c.M[2,1]"][-1] == 3.0


def test_element_connections_into_an_array(types, tmp_path):
    """``u[2]`` alone is connected: u[1] and u[3] keep the description's values, set with it in one call."""
    components = {"src": {"fmu": types, "parameters": {"u": [4.0, 0.0, 0.0], "d": 1.0}},
                  "dst": {"fmu": types, "parameters": {"u": [10.0, 0.0, 30.0], "d": 1.0}}}
    connections = [{"from": "src.y[1]", "to": "dst.u[2]"}, {"from": "src.count", "to": "dst.in_Int64"}]
    result, memory = run(tmp_path, components, connections, exp=experiment(1.0, 0.25),
                         record=["dst.y", "dst.out_Int64"])
    assert result.status == "ok", result.error and result.error.report()
    assert memory["dst.y[1]"][-1] == pytest.approx(x_exact(1.0, 10.0) + 10.0)
    assert memory["dst.y[3]"][-1] == pytest.approx(x_exact(1.0, 30.0) + 30.0)
    assert memory["dst.y[2]"][0] == memory["src.y[1]"][0] == 4.0          # feedthrough: consistent at t0
    assert memory["dst.out_Int64"].tolist() == [2 * c for c in memory["src.count"]]


def test_string_and_binary_signals(types, tmp_path):
    """A String parameter and output, a Binary input fed by a Binary output, recorded as hexadecimal digits."""
    components = {"a": {"fmu": types, "parameters": {"label": "a, b", "blob_in": "c0ffee"}}, "b": {"fmu": types}}
    result, memory = run(tmp_path, components, [{"from": "a.blob_out", "to": "b.blob_in"}], exp=experiment(0.5, 0.25),
                         record=["a.text", "b.blob_out"])
    assert result.status == "ok", result.error and result.error.report()
    assert [str(s) for s in memory["a.text"]] == ["a, b:0", "a, b:1", "a, b:2"]
    assert [str(s) for s in memory["b.blob_out"]] == ["0000c0ffee", "0101c0ffee", "0202c0ffee"]


def test_units_and_display_units(types, tmp_path):
    """y has unit m and display unit mm: the master exchanges and records it in m (the display unit is for
    showing values), and checks units between FMI 2.0 and 3.0 variables alike: an FMI 2.0 output in m into
    an FMI 3.0 input in mm needs the factor the unit definitions give."""
    prepared = prepare(tmp_path, {"c": {"fmu": types}}, record=["c.y"])
    y = prepared.structure.files["c"].variables["y[2]"]
    assert (y.unit, y.displayUnit, y.type) == ("m", "mm", "Float64")
    memory = run(tmp_path, {"c": {"fmu": types}}, record=["c.y"])[1]
    assert memory["c.y[2]"][0] == 1.0          # x(0) + d u = 0 + 0.5 * 2 m, not 1000 mm
    in_mm = cosimerr_builder.rewrite(types, tmp_path / "mm.fmu", xml=lambda x: x.replace(
        '<Unit name="1/s">', '<Unit name="mm"><BaseUnit m="1" factor="0.001"/></Unit><Unit name="1/s">').replace(
        'name="u" valueReference="2" causality="input" unit="m"', 'name="u" valueReference="2" causality="input" unit="mm"'))
    components = {"f2": {"fmu": str(fmu2("cs"))}, "f3": {"fmu": str(in_mm)}}
    with pytest.raises(ConfigError) as error:
        prepare(tmp_path, components, [{"from": "f2.y", "to": "f3.u[1]"}])
    assert ("(f2.y -> f3.u[1]): unit mismatch, 'm' -> 'mm'; declare the conversion with \"factor\" (and \"offset\") "
            "on the connection (from the FMUs' unit definitions: \"factor\": 1000.0)") in "\n".join(error.value.problems)
    converted = run(tmp_path, components, [{"from": "f2.y", "to": "f3.u[1]", "factor": 1000.0}], record=["f3.y"])
    assert converted[0].status == "ok"


# --- loops, state, terminate requests ---------------------------------------------------------------
def test_algebraic_loop_through_fmi2_and_fmi3_fmus_with_state_rollback(types, tmp_path):
    """y1 = x1 + d u1 (FMI 3.0) and u1 = gain y1 + bias (FMI 2.0): the loop is iterated with both FMUs'
    states rolled back; at each point y1 = (x1 + d bias) / (1 - d gain)."""
    components = {"f3": {"fmu": types, "parameters": {"d": 0.5}},
                  "f2": {"fmu": str(fmu2("cs")), "parameters": {"gain": 0.8, "bias": 1.0}}}
    connections = [{"from": "f3.y[1]", "to": "f2.u"}, {"from": "f2.y", "to": "f3.u[1]"}]
    result, memory = run(tmp_path, components, connections, exp=experiment(1.0, 0.1), record=["f3.y"])
    assert result.status == "ok", result.error and result.error.report()
    y1, u1 = memory["f3.y[1]"], memory["f2.y"]
    assert np.max(np.abs(u1 - (0.8 * y1 + 1.0))) < 1e-9
    x1 = y1 - 0.5 * u1
    assert np.max(np.abs(y1 - (x1 + 0.5) / 0.6)) < 1e-9 and y1[-1] > y1[0]


def test_fmu_state_get_set_and_serialize(types, tmp_path):
    """getFMUState / setFMUState and serialize / deserialize: repeating steps from a restored state gives
    the same outputs, bit for bit."""
    component = FMI3CoSimulation("c", prepare(tmp_path, {"c": {"fmu": types}}).structure.files["c"])
    component.instantiate(0.0, 1.0)
    component.enter_initialization()
    component.exit_initialization(0.0)
    access, values, n = component.buffer(REAL, ["y[1]", "y[3]"])

    def steps(t):
        out = []
        for k in range(3):
            component.do_step(t + 0.1 * k, 0.1)
            component.get_real(access, values, n)
            out.append(values[:])
        return out

    state = component.save_state()
    blob = component.serialize_state(state)
    first = steps(0.0)
    component.restore_state(state)
    assert steps(0.0) == first
    restored = component.deserialize_state(blob)
    component.restore_state(restored)
    assert steps(0.0) == first and len(blob) > 0
    component.free_state(state)
    component.free_state(restored)
    component.close()


@pytest.mark.parametrize("interface", ["co-simulation", "model-exchange"])
def test_terminate_requests_in_co_simulation_and_model_exchange(types, tmp_path, interface):
    """CS: fmi3DoStep's terminateSimulation after the step to 0.6 keeps that step, as fmpy does; ME: a time event at
    0.55 inside the step to 0.6 ends the run at 0.5."""
    result, memory = run(tmp_path, {"c": {"fmu": types, "interface": interface, "parameters": {"t_stop": 0.55}}},
                         exp=experiment(1.0, 0.1), record=["c.y"])
    assert result.status == "terminated", result.error and result.error.report()
    last = 0.6 if interface == "co-simulation" else 0.5
    assert memory["time"][-1] == pytest.approx(last) and f"at t = {0.6 if last == 0.6 else 0.55:g} s" in str(result.error)
    if interface == "co-simulation":
        theirs = fmpy_simulate(types, stop_time=1.0, output_interval=0.1, start_values={"t_stop": 0.55}, output=["y"])
        assert theirs["time"] == memory["time"].tolist()
        assert np.max(np.abs(np.array(ours(memory, "c.y", (3,))) - theirs["y"])) < 1e-15
