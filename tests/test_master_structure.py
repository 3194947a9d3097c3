"""The master's system structure and time grid, with small test FMUs whose answers are exact.

Time grid, connection checks (one source per input, vectors, causality, units, unconnected
inputs) and the dependency order that makes Gauss-Seidel propagate a value through a chain of
direct-feedthrough FMUs within one step, where Jacobi delays it by one step per hop.
"""
import csv
import json

import numpy as np
import pytest
from support.harness import description, run, system

from cosim.description import config
from cosim.errors import ConfigError
from cosim.results.recorder import CsvRecorder
from cosim.run import execution


def config_error(tmp_path, data):
    """The report of the ConfigError that preparing a run of ``data`` raises."""
    with pytest.raises(ConfigError) as caught:
        execution.Run(system(tmp_path, data))
    return caught.value.report()


# --- the time grid ---------------------------------------------------------------------------
def test_time_grid_is_exact_in_the_csv_and_in_do_step(tmp_path):
    """t_k = t0 + k h, computed, never accumulated: bitwise, for h = 0.1 over 1000 steps from 0.3."""
    t0, h, n = 0.3, 0.1, 1000
    data = description({"clock": ("clock", {})}, [], {"start": t0, "stop": t0 + n * h, "step": h},
                       record=["clock.t_step", "clock.h_step", "clock.steps"])
    result, _, _ = run(tmp_path, data, observers=[CsvRecorder(tmp_path / "clock.csv")])
    assert result.status == "ok", result.error and result.error.report()
    with open(tmp_path / "clock.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time", "clock.t_step", "clock.h_step", "clock.steps"]
    values = [[float(x) for x in row] for row in rows[1:]]  # float() of repr is round-trip exact
    assert len(values) == n + 1
    for k, (t, t_step, h_step, steps) in enumerate(values):
        assert t == t0 + k * h, k
        if k:                                   # what the FMU got in the doStep that led to t_k
            assert t_step == t0 + (k - 1) * h, k
            assert h_step == h and steps == k, k
    # the check can tell: an accumulated time would differ somewhere on this grid
    accumulated, slipped = t0, 0
    for k in range(1, n + 1):
        accumulated += h
        slipped += accumulated != t0 + k * h
    assert slipped > 0


# --- one source per input --------------------------------------------------------------------
def test_two_sources_for_one_input_name_both_connections(tmp_path):
    data = description({"g1": ("gain", {}), "g2": ("gain", {}), "g3": ("gain", {})},
                       [{"from": "g1.y", "to": "g3.u"}, {"from": "g2.y", "to": "g3.u"}])
    report = config_error(tmp_path, data)
    assert "$.connections[1]: input g3.u already has a source (g1.y -> g3.u, $.connections[0])" in report
    assert "an input takes exactly one" in report


# --- vectors and units ---------------------------------------------------------------------------
def test_vector_shorthand_expands_elementwise_with_the_unit_factor(tmp_path):
    """vector.x [m] -> vector.u [mm] with factor 1000: three links, x[i] to u[i], values scaled."""
    p = [1.5, -2.25, 4.0]
    data = description({"a": ("vector", {"p": p}), "b": ("vector", {})},
                       [{"from": "a.x", "to": "b.u", "factor": 1000.0}],
                       {"start": 0.0, "stop": 0.2, "step": 0.1}, record=["b.y"])
    result, memory, prepared = run(tmp_path, data)
    assert result.status == "ok", result.error and result.error.report()
    assert [link.label for link in prepared.structure.links] == [f"a.x[{i}] -> b.u[{i}]" for i in (1, 2, 3)]
    for i in range(3):
        assert np.all(memory[f"b.y[{i + 1}]"] == 1000.0 * p[i])


def test_vector_element_connects_to_a_scalar_element(tmp_path):
    data = description({"a": ("vector", {"p": [1.0, 2.0, 3.0]}), "b": ("vector", {})},
                       [{"from": "a.x[3]", "to": "b.u[1]", "factor": 1000.0}], record=["b.y[1]"])
    result, memory, _ = run(tmp_path, data)
    assert result.status == "ok"
    assert np.all(memory["b.y[1]"] == 3000.0)


def test_vector_length_mismatch(tmp_path):
    data = description({"a": ("vector", {}), "b": ("vector", {})}, [{"from": "a.w", "to": "b.u"}])
    report = config_error(tmp_path, data)
    assert "$.connections[0]: 'a.w' has 2 element(s) but 'b.u' has 3" in report


def test_unit_mismatch_names_both_ends(tmp_path):
    data = description({"a": ("vector", {}), "b": ("vector", {})}, [{"from": "a.x[1]", "to": "b.u[2]"}])
    report = config_error(tmp_path, data)
    assert "$.connections[0] (a.x[1] -> b.u[2]): unit mismatch, 'm' -> 'mm'" in report
    assert '"factor"' in report


def test_same_units_need_no_factor(tmp_path):
    data = description({"a": ("vector", {"p": [7.0, 8.0, 9.0]}), "b": ("vector", {})},
                       [{"from": "a.w[2]", "to": "b.u[3]"}],
                       record=["b.y[3]"])
    result, memory, _ = run(tmp_path, data)
    assert result.status == "ok"
    assert np.all(memory["b.y[3]"] == 8.0)


# --- causality -----------------------------------------------------------------------------------
def test_input_to_input_is_refused(tmp_path):
    data = description({"g1": ("gain", {}), "g2": ("gain", {})}, [{"from": "g1.u", "to": "g2.u"}])
    report = config_error(tmp_path, data)
    assert "(g1.u -> g2.u): the source is an input, not an output or parameter" in report


def test_output_to_output_is_refused(tmp_path):
    data = description({"g1": ("gain", {}), "g2": ("gain", {})}, [{"from": "g1.y", "to": "g2.y"}])
    report = config_error(tmp_path, data)
    assert "(g1.y -> g2.y): the target is an output, not an input" in report


def test_all_connection_problems_are_reported_at_once(tmp_path):
    data = description({"g1": ("gain", {}), "g2": ("gain", {})},
                       [{"from": "g1.u", "to": "g2.u"}, {"from": "g1.y", "to": "g2.y"}])
    report = config_error(tmp_path, data)
    assert "2 problem(s)" in report
    assert "$.connections[0]" in report and "$.connections[1]" in report


# --- unconnected inputs ----------------------------------------------------------------------
def test_an_input_the_variant_leaves_open_on_purpose_is_no_warning(tmp_path):
    """NTSMC's case: a variant that removes an input's source (or disconnects it) means it; an input
    left open by no one's intent is still a warning, naming the variant it is in."""
    data = description({"g1": ("gain", {}), "g2": ("gain", {}), "g3": ("gain", {})}, [{"from": "g1.y", "to": "g2.u"}])
    data["variants"] = {"full": {}, "cut": {"remove": ["g1"]}, "off": {"disconnect": ["g2.u"]}}
    path = tmp_path / "variants.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    study = config.load(path)
    warnings = {v: execution.Run(study.system(v)).structure.warnings for v in study.variant_names}
    g1 = "input g1.u is not connected: it keeps its start value 0"
    g3 = "input g3.u is not connected: it keeps its start value 0"
    assert warnings == {"full": [f"full: {g1}", f"full: {g3}"], "cut": [f"cut: {g3}"],
                        "off": [f"off: {g1}", f"off: {g3}"]}
    assert execution.Run(study.system("cut")).structure.left_open == {("g2", "u"): "its source component 'g1' is removed"}


def test_unconnected_input_is_a_warning_and_keeps_its_start_value(tmp_path):
    data = description({"g": ("gain", {"offset": 2.5})}, [], record=["g.y"])
    result, memory, prepared = run(tmp_path, data)
    assert result.status == "ok"
    expected = "base: input g.u is not connected: it keeps its start value 0"   # the variant it is in
    assert prepared.structure.warnings == [expected]
    assert result.warnings == [expected]
    assert np.all(memory["g.y"] == 2.5)


# --- dependency order -------------------------------------------------------------------------
OFFSETS = {"A": 1.0, "B": 10.0, "C": 100.0}


def chain(algorithm):
    """clock -> A -> B -> C, each of A, B, C adding its offset; declared in reverse order."""
    components = {name: ("gain", {"offset": OFFSETS[name]}) for name in ("C", "B", "A")}
    components["clock"] = ("clock", {})
    return description(components,
                       [{"from": "B.y", "to": "C.u"}, {"from": "A.y", "to": "B.u"},
                        {"from": "clock.steps", "to": "A.u"}],
                       {"start": 0.0, "stop": 1.0, "step": 0.1, "algorithm": algorithm}, record=["C.y"])


def test_chain_order_follows_the_dependencies_not_the_declaration(tmp_path):
    result, memory, prepared = run(tmp_path, chain("gauss-seidel"))
    assert prepared.structure.order == ["clock", "A", "B", "C"]
    assert prepared.structure.loops == []


def test_gauss_seidel_propagates_through_the_chain_in_one_step(tmp_path):
    result, memory, _ = run(tmp_path, chain("gauss-seidel"))
    assert result.status == "ok", result.error and result.error.report()
    k = memory["clock.steps"]
    assert list(k) == list(range(11))
    assert np.all(memory["A.y"] == k + 1.0)
    assert np.all(memory["B.y"] == k + 1.0 + 10.0)
    assert np.all(memory["C.y"] == k + 1.0 + 10.0 + 100.0)


def test_jacobi_delays_the_chain_by_one_step_per_hop(tmp_path):
    """A.y[k] = steps[k-1] + 1, B.y[k] = steps[k-2] + 11, C.y[k] = steps[k-3] + 111, the
    delayed index held at 0 before the start (outputs are made consistent at t0)."""
    result, memory, _ = run(tmp_path, chain("jacobi"))
    assert result.status == "ok", result.error and result.error.report()
    k = np.arange(11)
    assert np.all(memory["clock.steps"] == k)
    for hops, name in enumerate(("A", "B", "C"), start=1):
        total = sum(OFFSETS[n] for n in ("A", "B", "C")[:hops])
        assert np.all(memory[f"{name}.y"] == np.maximum(k - hops, 0) + total), name
