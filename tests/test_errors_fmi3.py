"""FMI 3.0 FMUs the master cannot run, or a description that does not fit them: one clear message, the
documented exit code, no traceback.  The FMUs are the C test FMU of tests/fmi3_fmus/ and edits of it."""
import re

import pytest

from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import main, write_system
from fmi3_fmus.build import fmu

CONFIG, FMU = 2, 3


@pytest.fixture(scope="module")
def types():
    return fmu()


def run(capsys, tmp_path, components, connections=(), *args):
    path = write_system(tmp_path, components, connections, outputs={"variables": ["c.y"]} if "c" in components else None)
    return main(capsys, path, "-q", "--no-figures", "-o", tmp_path / "out", *args)


def test_clock_is_refused_naming_the_variable(capsys, tmp_path):
    clock = fmu("clock")
    code, _, err = run(capsys, tmp_path, {"c": {"fmu": str(clock)}}, (), "--validate")
    assert code == FMU, err
    assert (f"FMU error: component 'c': {clock}: variable 'tick' is an output Clock: FMI 3.0 clocks and scheduled "
            f"execution are not supported (this master runs co-simulation without event mode, and model exchange); "
            f"export the model without clocks, e.g. with its sampling as a fixed step") in err


def test_scheduled_execution_only_is_refused(capsys, tmp_path, types):
    def only_scheduled(xml):
        xml = re.sub(r"<ModelExchange [^>]*/>\s*", "", xml)
        return re.sub(r"<CoSimulation [^>]*/>", '<ScheduledExecution modelIdentifier="Cosim3Types"/>', xml)

    se = cosimerr_builder.rewrite(types, tmp_path / "se.fmu", xml=only_scheduled)
    code, _, err = run(capsys, tmp_path, {"c": {"fmu": str(se)}}, (), "--validate")
    assert code == FMU, err
    assert (f"{se}: the FMU has only a ScheduledExecution interface, which is not supported; export it for "
            f"co-simulation or model exchange") in err


def test_wrong_instantiation_token_is_reported(capsys, tmp_path, types):
    """The C FMU checks its instantiation token (as exported C FMUs do)."""
    bad = cosimerr_builder.rewrite(types, tmp_path / "bad.fmu", xml=lambda x: re.sub(
        r'instantiationToken="[^"]*"', 'instantiationToken="{00000000-0000-0000-0000-000000000000}"', x))
    code, _, err = run(capsys, tmp_path, {"c": {"fmu": str(bad)}})
    assert code == FMU, err
    assert (f"FMU error: component 'c': fmi3InstantiateCoSimulation failed for {bad} (wrong instantiation token, "
            f"missing resources or a library the binary needs)\n  - [error] wrong instantiation token "
            f"{{00000000-0000-0000-0000-000000000000}}: this binary is {{c0517e44-0000-4000-8000-c05e44000301}}") in err


def test_structural_parameter_of_the_wrong_type(capsys, tmp_path, types):
    code, _, err = run(capsys, tmp_path, {"c": {"fmu": str(types), "parameters": {"n": -1}}}, (), "--validate")
    assert code == CONFIG, err
    assert "$.components.c.parameters.n: 'n' is UInt64; got -1" in err


def test_structural_parameter_beyond_the_element_limit(capsys, tmp_path, types):
    code, _, err = run(capsys, tmp_path, {"c": {"fmu": str(types), "parameters": {"n": 2_000_000}}}, (), "--validate")
    assert code == CONFIG, err
    assert ("config error: $.components.c: variable 'u' would have 2000000 elements (dimensions [2000000]), over "
            "the limit of 1000000; check its structural parameters") in err


def test_narrowing_connections_are_refused(capsys, tmp_path, types):
    """Float64 into Float32 would round, Int64 into Float64 too (beyond 2^53), UInt32 into Int32 would wrap."""
    components = {"a": {"fmu": str(types)}, "b": {"fmu": str(types)}}
    connections = [{"from": "a.y[1]", "to": "b.f32_in"}, {"from": "a.out_Int64", "to": "b.u[1]"},
                   {"from": "a.out_UInt16", "to": "b.in_Int16"}]
    code, _, err = run(capsys, tmp_path, components, connections, "--validate")
    assert code == CONFIG, err
    assert "(a.y[1] -> b.f32_in): type mismatch, Float64 -> Float32; a Float64 output feeds Real, Float64 inputs" in err
    assert "(a.out_Int64 -> b.u[1]): type mismatch, Int64 -> Float64; a Int64 output feeds Int64 inputs" in err
    assert ("(a.out_UInt16 -> b.in_Int16): type mismatch, UInt16 -> Int16; a UInt16 output feeds Real, Float64, "
            "Float32, Integer, Int32, Int64, UInt16, UInt32, UInt64, Enumeration inputs") in err


@pytest.mark.parametrize("flags", [[], ["--isolate"]], ids=["in-process", "isolated"])
def test_fmi3_terminate_request_ends_the_run_normally(capsys, tmp_path, types, flags):
    """fmi3DoStep's terminateSimulation after a completed step: exit 0, that step recorded (isolated: the
    step made by the kernel of the FMU's process, the request decided by cosim.fmi.fmi3 there)."""
    code, out, err = run(capsys, tmp_path, {"c": {"fmu": str(types), "parameters": {"t_stop": 0.5}}}, (), *flags)
    assert code == 0, err
    assert ("terminated: component 'c' asked to end the simulation at t = 0.5 s (fmi3DoStep: terminateSimulation); "
            "the run ends at t = 0.5 s, every communication point before is recorded") in err
    assert "base         terminated   5 steps" in out
