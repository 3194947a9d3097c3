"""What a component reports: its own FMU log messages, and where a value went non-finite."""
import ctypes
from pathlib import Path

import pytest

from cosim.description import config
from cosim.errors import FmuError
from cosim.fmi.fmi2_cs import FMI2CoSimulation
from cosim.fmi.loader import load_fmus
from cosim.run import execution

ROOT = Path(__file__).resolve().parent.parent


def test_a_failing_fmu_reports_its_own_log_and_no_other_component_gets_it():
    system = config.load(ROOT / "paper.json").system("NDO-PD", {"stop": 0.01})
    system.components["plant"].parameters["m2"] = -1.0
    run = execution.Run(system)
    result = run.execute([])
    assert result.status == "failed"
    assert "component 'plant'" in str(result.error)
    assert any("m2 = -1.0 must be > 0" in p for p in result.error.problems)


def test_messages_of_two_instances_stay_apart():
    system = config.load(ROOT / "paper.json").system("NDO-PD", {"stop": 0.01})
    system.components["plant"].parameters["m2"] = -1.0
    system.components["observer"].parameters["r"] = -5.0
    components = {}
    files = load_fmus(system)
    for name in ("plant", "observer"):  # both exist before either logs
        components[name] = FMI2CoSimulation(name, files[name])
        components[name].instantiate(0.0, 0.01)
    for name, c in components.items():
        c.enter_initialization()
        c.set_start_values(system.components[name].parameters)
        with pytest.raises(FmuError):
            c.exit_initialization(0.0)
    plant_log, observer_log = (" ".join(components[n].messages) for n in ("plant", "observer"))
    assert "m2 = -1.0" in plant_log and "r = -5.0" not in plant_log
    assert "r = -5.0" in observer_log and "m2 = -1.0" not in observer_log
    for c in components.values():
        c.close()


def test_a_non_finite_output_during_initialization_names_the_variable():
    """Before the first step an FMU has no time yet: the message says 'during initialization'."""
    system = config.load(ROOT / "paper.json").system("NDO-PD", {"stop": 0.01})
    system.components["trajectory"].parameters.update({"amplitude[1]": 1e308, "omega[1]": 1e10})
    result = execution.Run(system).execute([])
    assert result.status == "failed"
    assert str(result.error).startswith("trajectory.dqd[1] = inf during initialization")


def test_later_instances_load_the_functions_fmpy_types_for_the_first():
    """cosim.fmi.fmi2_cs._remembering: the second and later fmpy objects of a class take the FMI
    functions' types from the first (no inspection), each function from its own binary, as fmpy types them."""
    from fmpy.fmi2 import FMU2Slave

    files = load_fmus(config.load(ROOT / "paper.json").system("NDO-PD", {"stop": 0.01}))
    plant, again, observer = (FMI2CoSimulation(n, files[k]) for n, k in (("a", "plant"), ("b", "plant"),
                                                                           ("c", "observer")))
    md = files["observer"].md
    plain = FMU2Slave(guid=md.guid, unzipDirectory=str(files["observer"].unzip_dir),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="d")
    assert type(observer.fmu).__name__ == "FMU2Slave" and isinstance(observer.fmu, FMU2Slave)
    assert observer.fmu._functions.keys() == plain._functions.keys()
    for name, f in plain._functions.items():
        ours = observer.fmu._functions[name]
        assert (ours.argnames, ours.argtypes, ours.restype) == (f.argnames, f.argtypes, f.restype), name
        assert ctypes.cast(ours, ctypes.c_void_p).value == ctypes.cast(f, ctypes.c_void_p).value, name
        assert ctypes.cast(ours, ctypes.c_void_p).value != ctypes.cast(plant.fmu._functions[name], ctypes.c_void_p).value
    for c in (plant, again, observer):
        c.instantiate(0.0, 0.01)
        c.close()
