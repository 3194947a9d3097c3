"""Bad system descriptions: one clear message naming the place, exit code 2, no traceback.

Each test writes a small description, runs the command line (in this process, or in a child
process where the exit code of the real program matters) and checks the exit code and the key
phrase of the message.  A valid description is checked first, so that each failure is caused
by the one thing the test changed.  The catalogue is docs/errors.md.
"""
import copy
import json
import shutil

import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import ROOT, main, run_cli, write_system

from cosim.description import config
from cosim.errors import ConfigError
from fmus import build

CONFIG = 2

#: A small valid system of three builtin FMUs: trajectory -> controller <-> plant.
BASE = {
    "components": {
        "trajectory": {"fmu": "builtin:trajectory"},
        "controller": {"fmu": "builtin:controller", "parameters": {"law": 1}},
        "plant": {"fmu": "builtin:plant", "parameters": {"m1": 0.5, "q0": [0.5, 0.5]}},
    },
    "connections": [
        {"from": "trajectory.qd", "to": "controller.qd"},
        {"from": "trajectory.dqd", "to": "controller.dqd"},
        {"from": "trajectory.ddqd", "to": "controller.ddqd"},
        {"from": "plant.q", "to": "controller.q"},
        {"from": "plant.dq", "to": "controller.dq"},
        {"from": "controller.tau", "to": "plant.tau"},
    ],
    "experiment": {"start": 0.0, "stop": 0.01, "step": 0.001},
}


@pytest.fixture(scope="module", autouse=True)
def builtin_fmus():
    build.ensure_built(["trajectory", "controller", "plant"])


def write(tmp_path, data, name="system.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data, indent=2) if not isinstance(data, str) else data, encoding="utf-8")
    return path


def base():
    return copy.deepcopy(BASE)


def check(capsys, tmp_path, data, *phrases, args=("--validate",)):
    """Run the description; expect exit 2 and every phrase in stderr; return stderr."""
    code, _, err = main(capsys, write(tmp_path, data), *args)
    assert code == CONFIG, err
    assert err.startswith("config error: "), err
    for phrase in phrases:
        assert phrase in err, err
    return err


def test_base_system_is_valid(capsys, tmp_path):
    code, out, err = main(capsys, write(tmp_path, base()), "--validate")
    assert code == 0, err
    assert "system.json: valid" in out


# --- the file itself -------------------------------------------------------------------------
def test_missing_config_file(capsys, tmp_path):
    code, _, err = main(capsys, tmp_path / "nowhere.json")
    assert code == CONFIG
    assert "cannot read the system description" in err and "No such file or directory" in err


def test_not_json_names_line_and_column(capsys, tmp_path):
    text = '{\n  "components": {},\n  "experiment": {"stop": 1.0, "step": 0.1,}\n}\n'
    err = check(capsys, tmp_path, text, "not valid JSON at line 3, column 43")
    assert err.count("\n") == 1  # one line, nothing else


def test_not_utf8(capsys, tmp_path):
    path = tmp_path / "latin1.json"
    path.write_bytes('{"name": "Müller"}'.encode("latin-1"))
    code, _, err = main(capsys, path)
    assert code == CONFIG
    assert "not UTF-8 text" in err and "save the file as UTF-8" in err


def test_nested_too_deeply(capsys, tmp_path):
    check(capsys, tmp_path, "[" * 100_000 + "]" * 100_000, "nested too deeply")


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_non_finite_number(capsys, tmp_path, literal):
    text = json.dumps(base()).replace('"stop": 0.01', f'"stop": {literal}')
    check(capsys, tmp_path, text, "$.experiment.stop: ", "is not a finite number")


# --- the JSON Schema: types, keys, required fields --------------------------------------------
def test_wrong_types(capsys, tmp_path):
    data = base()
    data["experiment"]["step"] = "0.001"
    data["connections"][0]["factor"] = [2]
    data["components"]["plant"]["parameters"]["m1"] = {"value": 1}
    check(capsys, tmp_path, data, "3 problem(s)",
          "$.experiment.step: '0.001' is not of type 'number'",
          "$.connections[0].factor: [2] is not of type 'number'",
          "$.components.plant.parameters.m1: a value must be a number, boolean, string, list or list of lists")


def test_unknown_keys_did_you_mean(capsys, tmp_path):
    data = base()
    data["conections"] = data.pop("connections")
    data["experiment"]["stepsize"] = 0.1
    data["components"]["plant"]["parameter"] = data["components"]["plant"].pop("parameters")
    check(capsys, tmp_path, data,
          "$: unknown key 'conections' (did you mean 'connections'?)",
          "$.experiment: unknown key 'stepsize' (did you mean 'step'?)",
          "$.components.plant: unknown key 'parameter' (did you mean 'parameters'?)")


def test_missing_fields(capsys, tmp_path):
    data = base()
    del data["experiment"]["step"]
    del data["components"]["plant"]["fmu"]
    del data["connections"][0]["to"]
    check(capsys, tmp_path, data,
          "$.experiment: 'step' is a required property",
          "$.components.plant: 'fmu' is a required property",
          "$.connections[0]: 'to' is a required property")


def test_duplicate_component_names(capsys, tmp_path):
    text = json.dumps(base(), indent=1).replace('"plant": {', '"plant": {"fmu": "builtin:plant"},\n "plant": {', 1)
    check(capsys, tmp_path, text, "$.components: key 'plant' is given twice; names must be unique")


# --- the experiment ----------------------------------------------------------------------------
@pytest.mark.parametrize("stop", [0.0, -1.0])
def test_stop_not_after_start(capsys, tmp_path, stop):
    data = base()
    data["experiment"]["stop"] = stop
    check(capsys, tmp_path, data, f"$.experiment: stop = {stop} must be greater than start = 0.0")


@pytest.mark.parametrize("step", [0, -0.1])
def test_step_not_positive(capsys, tmp_path, step):
    data = base()
    data["experiment"]["step"] = step
    check(capsys, tmp_path, data, f"$.experiment.step: {step} is less than or equal to the minimum of 0")


@pytest.mark.parametrize("step", ["0", "-0.001"])
def test_step_override_not_positive(capsys, tmp_path, step):
    """--step is checked like the file's step (it used to divide by zero)."""
    check(capsys, tmp_path, base(), "must be greater than 0", args=("--validate", "--step", step))


def test_step_not_dividing_the_interval_is_refused(capsys, tmp_path):
    """The master never shortens or stretches the last step: it refuses and proposes steps that fit."""
    data = base()
    data["experiment"].update(stop=1.0, step=0.3)
    check(capsys, tmp_path, data, "$.experiment: step = 0.3 does not divide stop - start = 1.0 into whole steps",
          "never shortens the last step", "use e.g. step = 0.333333333333 (3 steps) or 0.25 (4 steps)")


def test_step_override_not_dividing(capsys, tmp_path):
    check(capsys, tmp_path, base(), "experiment (with command-line overrides): step = 0.003 does not divide",
          args=("--validate", "--step", "0.003"))


def test_decimation_not_dividing_the_steps_is_refused(capsys, tmp_path):
    """Every run records its last communication point: a decimation that would skip it is refused."""
    data = base()
    data["outputs"] = {"decimation": 3}
    check(capsys, tmp_path, data, "$.outputs.decimation: 3 does not divide the 10 steps", "use e.g. 2",
          args=("--validate", "--stop", "0.01"))


# --- components, connections, parameters (checked against the FMUs) ---------------------------
def test_unknown_component_in_connection(capsys, tmp_path):
    data = base()
    data["connections"][3]["from"] = "plnt.q"
    check(capsys, tmp_path, data, "$.connections[3].from: no component 'plnt' (did you mean 'plant'?) in 'plnt.q'")


def test_unknown_variable_in_connection(capsys, tmp_path):
    data = base()
    data["connections"][3]["from"] = "plant.qq"
    check(capsys, tmp_path, data, "$.connections[3].from: component 'plant' has no variable 'qq' (did you mean 'q'?)")


def test_unknown_variant(capsys, tmp_path):
    data = base()
    data["variants"] = {"NDO-PD": {}, "NTSMC": {"remove": ["plant"]}}
    check(capsys, tmp_path, data, "no variant 'NDO_PD' (did you mean 'NDO-PD'?)", args=("-v", "NDO_PD"))


def test_unknown_builtin_fmu(capsys, tmp_path):
    data = base()
    data["components"]["plant"]["fmu"] = "builtin:plnt"
    check(capsys, tmp_path, data, "$.components.plant.fmu: no builtin FMU 'plnt' (did you mean 'plant'?)")


def test_input_to_input(capsys, tmp_path):
    data = base()
    data["connections"].append({"from": "controller.f_hat", "to": "plant.tau"})
    data["connections"].remove({"from": "controller.tau", "to": "plant.tau"})
    check(capsys, tmp_path, data, "(controller.f_hat[1] -> plant.tau[1]): the source is an input, not an output "
                                  "or parameter; swap 'from' and 'to'")


def test_output_to_output(capsys, tmp_path):
    data = base()
    data["connections"].append({"from": "plant.tau_f", "to": "controller.tau"})
    check(capsys, tmp_path, data, "(plant.tau_f[1] -> controller.tau[1]): the target is an output, not an input")


def test_input_with_two_sources(capsys, tmp_path):
    data = base()
    data["connections"].append({"from": "trajectory.qd[2]", "to": "controller.q[2]"})
    check(capsys, tmp_path, data, "$.connections[6]: input controller.q[2] already has a source "
                                  "(plant.q[2] -> controller.q[2], $.connections[3]); an input takes exactly one")


def test_type_mismatch(capsys, tmp_path):
    """A Real never feeds an Integer input (no silent rounding), a String only a String; an Integer
    widening into a Real input is fine (tests/test_typed_signals.py)."""
    from conformance.build import fmu

    cs = str(fmu("cs"))
    data = {"components": {"a": {"fmu": cs}, "b": {"fmu": cs}}, "experiment": BASE["experiment"],
            "connections": [{"from": "a.y", "to": "b.ui"}, {"from": "a.s", "to": "b.ub"},
                            {"from": "a.n", "to": "b.u", "factor": 0.5}]}
    err = check(capsys, tmp_path, data, "2 problem(s)",
                "$.connections[0] (a.y -> b.ui): type mismatch, Real -> Integer; a Real output feeds Real, Float64 inputs",
                "$.connections[1] (a.s -> b.ub): type mismatch, String -> Boolean; a String output feeds String inputs")
    assert "connections[2]" not in err


def test_vector_length_mismatch(capsys, tmp_path):
    data = base()
    data["connections"][3]["to"] = "controller.q[1]"
    check(capsys, tmp_path, data, "'plant.q' has 2 element(s) but 'controller.q[1]' has 1")


def test_unit_mismatch(capsys, tmp_path):
    data = base()
    data["connections"][4] = {"from": "plant.q", "to": "controller.dq"}
    data["connections"][3] = {"from": "plant.dq", "to": "controller.q"}
    check(capsys, tmp_path, data, "(plant.q[1] -> controller.dq[1]): unit mismatch, 'rad' -> 'rad/s'; declare the "
                                  "conversion with \"factor\"")


def test_unit_mismatch_with_declared_conversion_is_accepted(capsys, tmp_path):
    data = base()
    data["connections"][4] = {"from": "plant.q", "to": "controller.dq", "factor": 10.0}
    data["connections"][3] = {"from": "plant.dq", "to": "controller.q", "factor": 0.1}
    code, _, err = main(capsys, write(tmp_path, data), "--validate")
    assert code == 0, err


def test_unknown_parameter(capsys, tmp_path):
    data = base()
    data["components"]["plant"]["parameters"]["m_1"] = 1.0
    check(capsys, tmp_path, data, "$.components.plant.parameters.m_1: component 'plant' has no variable 'm_1' "
                                  "(did you mean 'm1'?)")


def test_parameter_not_settable(capsys, tmp_path):
    data = base()
    data["components"]["plant"]["parameters"]["tau_f"] = [1.0, 1.0]
    check(capsys, tmp_path, data, "$.components.plant.parameters.tau_f[1]: 'tau_f[1]' is a continuous output and "
                                  "cannot be set")


def test_parameter_of_wrong_type(capsys, tmp_path):
    data = base()
    data["components"]["plant"]["parameters"]["n_substeps"] = 1.5
    check(capsys, tmp_path, data, "$.components.plant.parameters.n_substeps: 'n_substeps' is Integer; got 1.5")


def test_unknown_recorded_variable(capsys, tmp_path):
    data = base()
    data["outputs"] = {"variables": ["plant.tau_fric"]}
    check(capsys, tmp_path, data, "$.outputs.variables[0]: component 'plant' has no variable 'tau_fric' "
                                  "(did you mean 'tau_f'?)")


def test_variant_parameters_of_a_removed_component(capsys, tmp_path):
    """This used to end in a KeyError in Study.system."""
    data = base()
    data["variants"] = {"bare": {"remove": ["trajectory"], "parameters": {"trajectory": {"omega": [1.0, 1.0]}}}}
    check(capsys, tmp_path, data, "$.variants.bare.parameters.trajectory: component 'trajectory' is removed by "
                                  "this variant")


def test_loop_through_an_fmu_that_cannot_save_its_state(capsys, tmp_path):
    """Gauss-Seidel iterates an algebraic loop with state rollback: refused before the run."""
    gain = cosimerr_builder.build("cosimerr_gain")
    cosimerr_builder.rewrite(gain, tmp_path / "stateless_gain.fmu",
                             xml=lambda x: x.replace('canGetAndSetFMUstate="true"', 'canGetAndSetFMUstate="false"'))
    data = {"components": {"a": {"fmu": "stateless_gain.fmu", "parameters": {"k": 0.5}},
                           "b": {"fmu": "stateless_gain.fmu", "parameters": {"k": 0.5}}},
            "connections": [{"from": "a.y", "to": "b.u"}, {"from": "b.y", "to": "a.u"}],
            "experiment": {"stop": 1.0, "step": 0.1}}
    check(capsys, tmp_path, data, "algebraic loop through a, b (a.y -> b.u; b.y -> a.u): a, b cannot save and "
                                  "restore its state", "use \"algorithm\": \"jacobi\"")
    data["experiment"]["algorithm"] = "jacobi"
    code, _, err = main(capsys, write(tmp_path, data), "--validate")
    assert code == 0, err


# --- FMU paths -----------------------------------------------------------------------------------
def test_fmu_path_relative_to_the_json_file(tmp_path):
    """Run from another folder: the FMU is found next to the description, not in the working folder."""
    folder = tmp_path / "study"
    (folder / "fmus").mkdir(parents=True)
    shutil.copy(build.fmu_path("trajectory"), folder / "fmus" / "ref.fmu")
    path = write_system(folder, {"ref": {"fmu": "fmus/ref.fmu"}}, experiment={"stop": 0.1, "step": 0.01})
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code, out, err = run_cli("study/system.json", "--validate", cwd=tmp_path)
    assert code == 0, err
    code, out, err = run_cli(path, "-q", "--no-figures", cwd=elsewhere)
    assert code == 0, err
    assert (folder / "results" / "system" / "base.csv").exists()


def test_missing_fmu_file(tmp_path):
    path = write_system(tmp_path, {"ref": {"fmu": "fmus/ref.fmu"}})
    code, _, err = run_cli(path, cwd=ROOT / "fmus")
    assert code == CONFIG, err
    assert f"$.components.ref.fmu: FMU file not found: {tmp_path / 'fmus' / 'ref.fmu'}" in err
    assert f"(a relative path is taken from the folder of the system description, {tmp_path})" in err


def test_extension_of_a_missing_description(capsys, tmp_path):
    check(capsys, tmp_path, {"extends": "nowhere.json"},
          f"$.extends: no system description {tmp_path / 'nowhere.json'}; the path is relative to system.json")


def test_extension_unknown_key_and_unknown_component(capsys, tmp_path):
    write(tmp_path, base(), "base.json")
    check(capsys, tmp_path, {"extends": "base.json", "parameter": {}},
          "$: unknown key 'parameter' (did you mean 'parameters'?); allowed: $schema, extends, name, description, "
          "components, parameters, connections, variants, experiment, outputs, analysis")
    check(capsys, tmp_path, {"extends": "base.json", "parameters": {"controler": {"kp": 1.0}}},
          "$.parameters.controler: base.json has no component 'controler' (did you mean 'controller'?)")
    check(capsys, tmp_path, {"extends": "base.json", "components": {"plnt": {"interface": "model-exchange"}}},
          "$.components.plnt: base.json has no component 'plnt' (did you mean 'plant'?); an extension changes "
          "only the components of the file it extends")


def test_extension_removes_a_variant_the_base_lacks(capsys, tmp_path):
    """null removes a variant (JSON merge patch); a misspelled name is an error with a did-you-mean, since
    removing nothing would leave the variant meant to go."""
    data = base()
    data["variants"] = {"NTSMC": {"description": "x"}, "NDO-PD": {"description": "y"}}
    write(tmp_path, data, "base.json")
    check(capsys, tmp_path, {"extends": "base.json", "variants": {"NTSCM": None}},
          "$.variants.NTSCM: null removes a variant, and base.json has no variant 'NTSCM' (did you mean 'NTSMC'?)")


def test_variant_changes_a_component_the_base_lacks(capsys, tmp_path):
    """A variant's component entry without an fmu changes a base component, so its name must be one; in a
    description and in an extension's variants alike."""
    data = base()
    data["variants"] = {"me": {"components": {"plnt": {"interface": "model-exchange"}}}}
    message = ("$.variants.me.components.plnt: the base system has no component 'plnt' (did you mean 'plant'?); "
               "a component that a variant adds needs an \"fmu\"")
    check(capsys, tmp_path, data, message)
    write(tmp_path, base(), "base.json")
    check(capsys, tmp_path, {"extends": "base.json", "variants": data["variants"]}, message)


def test_extension_that_extends_itself(capsys, tmp_path):
    write(tmp_path, {"extends": "system.json"}, "other.json")
    check(capsys, tmp_path, {"extends": "other.json"},
          "other.json (extended by system.json): $.extends: the descriptions extend each other: "
          "system.json -> other.json -> system.json")


def test_extension_keeps_fmu_paths_relative_to_the_extended_file(tmp_path):
    """The extended description's relative FMU paths are taken from its own folder, not the extension's; the
    extension's parameter values reach every variant."""
    folder = tmp_path / "study"
    (folder / "fmus").mkdir(parents=True)
    shutil.copy(build.fmu_path("trajectory"), folder / "fmus" / "ref.fmu")
    write_system(folder, {"ref": {"fmu": "fmus/ref.fmu"}}, experiment={"stop": 0.1, "step": 0.01})
    ext = write(tmp_path, {"extends": "study/system.json", "name": "extended",
                           "parameters": {"ref": {"omega": [2.0, 3.0]}}}, "ext.json")
    code, _, err = run_cli(ext, "-q", "--no-figures", cwd=tmp_path / "study" / "fmus")
    assert code == 0, err
    system = config.load(ext).system()
    assert system.components["ref"].parameters == {"omega[1]": 2.0, "omega[2]": 3.0}
    assert system.name == "extended" and (tmp_path / "results" / "ext" / "base.csv").exists()


def test_extension_paths_are_relative_to_the_file_that_writes_them(tmp_path):
    """An FMU path the extension writes (a component's, a new variant's) is taken from the extension's folder;
    the extended file's (its components' and its variants') stay taken from its own folder."""
    folder, other = tmp_path / "study", tmp_path / "other"
    for f in (folder / "fmus", other / "mine"):
        f.mkdir(parents=True)
        shutil.copy(build.fmu_path("trajectory"), f / "ref.fmu")
    write_system(folder, {"ref": {"fmu": "fmus/ref.fmu"}}, experiment={"stop": 0.1, "step": 0.01},
                 variants={"a": {"components": {"two": {"fmu": "fmus/ref.fmu"}}}})
    ext = write(other, {"extends": "../study/system.json", "components": {"ref": {"fmu": "mine/ref.fmu"}},
                        "variants": {"b": {"components": {"three": {"fmu": "mine/ref.fmu"}}}}}, "ext.json")
    code, _, err = run_cli(ext, "-q", "--no-figures", cwd=tmp_path)
    assert code == 0, err
    study = config.load(ext)
    a, b = study.system("a"), study.system("b")
    assert a.components["ref"].fmu == b.components["ref"].fmu == str(other / "mine" / "ref.fmu")
    assert a.components["two"].fmu == str(folder / "fmus" / "ref.fmu")
    assert b.components["three"].fmu == str(other / "mine" / "ref.fmu")


def test_every_problem_at_once(capsys, tmp_path):
    """A description with several independent mistakes gets them all in one message, not one per run."""
    data = base()
    data["connections"][0]["to"] = "controller.qdd"
    data["connections"][1]["from"] = "trajectory.dqd_"
    data["components"]["plant"]["parameters"]["mass"] = 1.0
    err = check(capsys, tmp_path, data, "3 problem(s) with the components and connections")
    assert err.count("\n  - ") == 3


def test_loader_raises_only_config_error(tmp_path):
    """In-process users get ConfigError (a CosimError), with problems listed one by one."""
    data = base()
    data["experiment"]["step"] = -1
    with pytest.raises(ConfigError) as info:
        config.load(write(tmp_path, data))
    assert info.value.problems == ["$.experiment.step: -1 is less than or equal to the minimum of 0"]
    assert info.value.exit_code == CONFIG


def test_catalogue_names_every_error_test():
    """docs/errors.md and the error tests name each other: no row without a test, no test without a row."""
    import ast
    import re

    files = sorted((ROOT / "tests").glob("test_errors_*.py")) + [ROOT / "tests" / "test_fuzz_config.py"]
    tests = {node.name for f in files for node in ast.walk(ast.parse(f.read_text()))
             if isinstance(node, ast.FunctionDef) and node.name.startswith("test_")}
    documented = set(re.findall(r"`(test_\w+)`", (ROOT / "docs" / "errors.md").read_text(encoding="utf-8")))
    assert sorted(tests - documented) == [], "tests missing from docs/errors.md"
    assert sorted(documented - tests) == [], "docs/errors.md names tests that do not exist"


def test_internal_error_is_one_line_and_debug_shows_the_traceback(capsys, tmp_path, monkeypatch):
    """A bug of the master (simulated here) is exit code 1 with one line; --debug adds the traceback."""
    def broken(path):
        raise RuntimeError("simulated bug")

    monkeypatch.setattr(config, "load", broken)
    path = write(tmp_path, base())
    code, _, err = main(capsys, path)
    assert code == 1
    assert err == "internal error: RuntimeError: simulated bug (run again with --debug for the traceback)\n"
    from cosim import master

    assert master.main([str(path), "--debug"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):") and 'raise RuntimeError("simulated bug")' in err


def test_unknown_component_in_order(capsys, tmp_path):
    data = base()
    data["experiment"]["order"] = ["plnt", "controller"]
    check(capsys, tmp_path, data, "$.experiment.order[0]: no component 'plnt' (did you mean 'plant'?)")


def test_order_contradicting_the_dependencies(capsys, tmp_path):
    """experiment.order decides only where the dependencies leave a choice."""
    data = base()
    data["experiment"]["order"] = ["controller", "trajectory"]
    check(capsys, tmp_path, data, "config error: $.experiment.order puts 'controller' before 'trajectory', but "
          "'controller' takes outputs of 'trajectory' through direct feedthrough (trajectory.qd[1] -> "
          "controller.qd[1]), so 'trajectory' must step first; change the order (or use \"algorithm\": \"jacobi\", "
          "where it does not matter)")
    data["experiment"]["order"] = ["plant", "trajectory"]     # no dependency between them: honoured
    code, out, err = main(capsys, write(tmp_path, data), "--validate")
    assert code == 0 and "order plant -> trajectory -> controller" in out, err


def test_conversion_into_a_non_real_input(capsys, tmp_path):
    from conformance.build import fmu

    cs = str(fmu("cs"))
    data = {"components": {"a": {"fmu": cs}, "b": {"fmu": cs}}, "experiment": BASE["experiment"],
            "connections": [{"from": "a.n", "to": "b.ui", "factor": 2.0}]}
    check(capsys, tmp_path, data, "$.connections[0] (a.n -> b.ui): \"factor\" and \"offset\" convert only into a "
          "Real (Float64) input (this is Integer); remove them")


# --- arms: builtin FMUs built for an arm description or a URDF ----------------------------------
def arm_system(tmp_path, arm, fmu="builtin:plant"):
    data = base()
    data["components"]["plant"] = {"fmu": fmu, "build": {"arm": arm}}
    return data


def test_arm_description_problems_all_at_once(capsys, tmp_path):
    write(tmp_path, {"name": "x", "dh": "craig", "gravity": [0, 0], "joints": [{"a": 1, "alpha": 0, "d": 0, "mass": -1}]},
          "arm.json")
    check(capsys, tmp_path, arm_system(tmp_path, "arm.json"),
          f"config error: $.components.plant: builtin:plant cannot be provided: {tmp_path}/arm.json: 3 problem(s) in "
          f"the arm description", "  - $.dh: 'craig' is not one of ['standard', 'modified']",
          "  - $.gravity: [0, 0] is too short", "  - $.joints[0].mass: -1 is less than the minimum of 0")


def test_urdf_that_is_not_a_serial_revolute_chain(capsys, tmp_path):
    write(tmp_path, '<robot name="r"><link name="a"/><link name="b"/><joint name="slide" type="prismatic">'
                    '<parent link="a"/><child link="b"/></joint></robot>', "arm.urdf")
    check(capsys, tmp_path, arm_system(tmp_path, "arm.urdf"),
          '  - <joint name="slide" type="prismatic">: only revolute, continuous and fixed joints are supported')


def test_arm_on_an_fmu_file_or_the_native_plant(capsys, tmp_path):
    arm = str(ROOT / "examples" / "arms" / "planar3.json")
    check(capsys, tmp_path, arm_system(tmp_path, arm, "plant.fmu"),
          "  - $.components.plant.build: only a builtin FMU takes build options; 'plant.fmu' is a file")
    check(capsys, tmp_path, arm_system(tmp_path, arm, "builtin:native_plant"),
          "config error: $.components.plant: builtin:native_plant cannot be provided: builtin:native_plant takes no "
          "'arm' build option: only builtin:plant, builtin:observer, builtin:controller, builtin:trajectory and their "
          "FMI 3.0 builds (builtin:plant_fmi3, ...) are built for an arm; the native plant is the paper's 2-DOF arm only")
