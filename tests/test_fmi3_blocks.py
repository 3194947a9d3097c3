"""Our blocks as FMI 3.0 FMUs (builtin:NAME_fmi3, pythonfmu3): valid, with Float64 array ports and their true
dependencies, array inputs set despite pythonfmu3's numpy 2.4 trap, FMU states that round-trip, and the paper
study (all FMI 3.0, and FMI 2.0 and 3.0 mixed) byte-identical to the FMI 2.0 study."""
from importlib.metadata import version
from pathlib import Path

import pytest
from conftest import PAPER_STOP
from fmpy.validation import validate_fmu

from cosim import master
from cosim.fmi.fmi2_cs import FMI2CoSimulation
from cosim.fmi.fmi3 import FMI3CoSimulation
from cosim.fmi.loader import FmuFile
from cosim.fmi.value_types import REAL
from fmus import build

ROOT = Path(__file__).resolve().parent.parent
BLOCKS = ["plant", "observer", "controller", "trajectory"]


@pytest.fixture(scope="module")
def paths():
    names = BLOCKS + [n + build.FMI3 for n in BLOCKS]
    return {name: str(path) for name, path in build.ensure_built(names).items()}


@pytest.mark.parametrize("name", BLOCKS)
def test_fmpy_validation_passes(paths, name):
    assert validate_fmu(paths[name + build.FMI3]) == []


def test_array_ports_and_their_dependencies(paths):
    """q, dq, tau, f_hat are Float64 arrays of 2 (seen by the master as q[1], q[2] like the FMI 2.0 scalars),
    with the feedthrough of the FMI 2.0 builds: f_hat from dq, tau from every input, the plant from none."""
    files = {name: FmuFile(paths[name + build.FMI3]) for name in BLOCKS}
    q = files["plant"].variables["q[2]"]
    assert (q.type, q.size, q.index, q.unit, q.variable.name, q.causality) == ("Float64", 2, 1, "rad", "q", "output")
    assert files["controller"].variables["Kff[2,1]"].index == 2
    for name in BLOCKS:
        fmi2 = FmuFile(paths[name])
        assert set(files[name].variables) - {"time"} == set(fmi2.variables), name
        assert files[name].feedthrough() == fmi2.feedthrough(), name
    assert files["observer"].feedthrough() == {"dq[1]", "dq[2]"} and files["plant"].feedthrough() == set()


def test_pythonfmu3_default_array_setter_fails_with_numpy_2_4():
    """The trap our slave class avoids: pythonfmu3 0.3.4's own setter of an array variable calls
    np.reshape(..., newshape=...), which numpy 2.4 removed."""
    import numpy as np
    from pythonfmu3 import Dimension, Float64, Fmi3Causality, Fmi3Slave

    class Probe(Fmi3Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.u = np.zeros(2)
            self.register_variable(Float64("u", causality=Fmi3Causality.input, dimensions=[Dimension(start="2")]))

        def do_step(self, current_time, step_size):
            return True

    probe = Probe(instance_name="probe")
    trapped = version("pythonfmu3") == "0.3.4" and tuple(map(int, np.__version__.split(".")[:2])) >= (2, 4)
    if trapped:
        with pytest.raises(TypeError, match="newshape"):
            probe.set_float64([0], [1.0, 2.0])
    else:
        probe.set_float64([0], [1.0, 2.0])
        assert probe.u.tolist() == [1.0, 2.0]


def _started(component):
    component.instantiate(0.0, 1.0)
    component.enter_initialization()
    component.exit_initialization(0.0)
    return component


def test_array_inputs_of_our_fmus_are_set_and_give_the_fmi2_numbers(paths):
    """Setting the observer's q, dq and tau arrays works (our own setters, not pythonfmu3's), and f_hat
    equals the FMI 2.0 observer's, bit for bit, over 50 steps."""
    inputs = ["q[1]", "q[2]", "dq[1]", "dq[2]", "tau[1]", "tau[2]"]
    runs = []
    for component in (FMI3CoSimulation("o3", FmuFile(paths["observer_fmi3"])), FMI2CoSimulation("o2", FmuFile(paths["observer"]))):
        _started(component)
        into, values, n = component.buffer(REAL, inputs)
        out, f_hat, m = component.buffer(REAL, ["f_hat[1]", "f_hat[2]"])
        seen = []
        for k in range(50):
            values[:] = [0.5 - 0.01 * k, 0.1 * k, 0.2, -0.3 + 0.02 * k, 3.0, -1.0 * k]
            component.set_real(into, values, n)
            component.do_step(0.01 * k, 0.01)
            component.get_real(out, f_hat, m)
            seen.append(f_hat[:])
        component.close()
        runs.append(seen)
    assert runs[0] == runs[1] and runs[0][-1] != runs[0][0]


def test_fmu_state_round_trips_bit_identically(paths):
    """Plant: save (and serialize) the state, step, perturb, restore: the same steps again give the same q,
    directly and through deserialize."""
    plant = _started(FMI3CoSimulation("p", FmuFile(paths["plant_fmi3"])))
    tau, torque, n = plant.buffer(REAL, ["tau[1]", "tau[2]"])
    q, angles, m = plant.buffer(REAL, ["q[1]", "q[2]"])

    def steps(k0, count, offset=0.0):
        seen = []
        for k in range(k0, k0 + count):
            torque[:] = [20.0 * (k % 7) + offset, -15.0 + offset]
            plant.set_real(tau, torque, n)
            plant.do_step(0.001 * k, 0.001)
            plant.get_real(q, angles, m)
            seen.append(angles[:])
        return seen

    steps(0, 30)
    state = plant.save_state()
    blob = plant.serialize_state(state)
    continuation = steps(30, 30)
    steps(60, 7, offset=123.0)
    plant.restore_state(state)
    assert steps(30, 30) == continuation
    restored = plant.deserialize_state(blob)
    steps(60, 7, offset=99.0)
    plant.restore_state(restored)
    assert steps(30, 30) == continuation
    print(f"plant_fmi3 serialized state: {len(blob)} bytes")
    for s in (state, restored):
        plant.free_state(s)
    plant.close()


@pytest.mark.parametrize("study, variant", [("examples/paper_fmi3.json", None),
                                            ("examples/mixed_fmi2_fmi3.json", "NDO-NTSMC")])
def test_paper_study_with_fmi3_blocks_is_byte_identical(paper_study, tmp_path, capsys, study, variant):
    """All blocks FMI 3.0, and trajectory and observer FMI 3.0 beside an FMI 2.0 plant and controller: the CSV
    files of the command line (run in this process) are those of paper.json's (a child process), byte for byte."""
    done, reference = paper_study
    assert done.returncode == 0, done.stderr
    args = [str(ROOT / study), "-o", str(tmp_path), "-q", "--no-figures", "--stop", str(PAPER_STOP)] + (
        ["-v", variant] if variant else [])
    code = master.main(args)
    assert code == 0, capsys.readouterr().err
    names = [f"{variant}.csv"] if variant else ["NDO-NTSMC.csv", "NTSMC.csv", "NDO-PD.csv", "metrics.csv"]
    for name in names:
        assert (tmp_path / name).read_bytes() == (reference / name).read_bytes(), name
