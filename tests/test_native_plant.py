"""The native C plant FMU against the Python plant: same interface, same numbers.

The C code is an independent translation of fmus/shared/plant.py; both are run with the same
integrator settings (RK4, n_substeps) and must agree bit for bit, open loop through fmpy and
closed loop in the paper study.  Only the plant in degrees differs, by the rounding of the
deg -> rad round trip.
"""
import math
import zipfile

import pytest
from conftest import PAPER_STOP, read_rows
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from cosim.description import config
from cosim.results.recorder import Observer
from cosim.run import execution
from fmus import build_native, toolchain
from fmus.build import ensure_built
from fmus.shared import arm, plant, plant_interface

NO_COMPILER = ("no C compiler (tried $CC, cc, gcc, clang): the native plant FMU cannot be built; "
               "install one, e.g. apt-get install gcc")
ROOT = build_native.SOURCE_DIR.parent.parent
DEGREES_TOLERANCE = 1e-9   # the deg -> rad round trip rounds at 1e-16; the NDO-PD loop keeps that size


@pytest.fixture(scope="module")
def fmus():
    if toolchain.compiler() is None:
        pytest.skip(NO_COMPILER)
    return ensure_built(["plant", "native_plant", "native_plant_deg"])


class Rows(Observer):
    """Keeps every recorded row in memory."""

    def start(self, columns, n_samples):
        self.columns, self.rows = ["time"] + list(columns), []

    def sample(self, k, row):
        self.rows.append(row)

    def column(self, name):
        i = self.columns.index(name)
        return [r[i] for r in self.rows]


def run(path, variant, stop, **overrides):
    study = config.load(path)
    rows = Rows()
    result = execution.Run(study.system(variant, {"stop": stop, **overrides})).execute([rows])
    assert result.status == "ok", result.error and result.error.report()
    return rows


def test_same_interface_as_the_python_plant(fmus):
    py = {v.name: v for v in read_model_description(str(fmus["plant"])).modelVariables}
    md = read_model_description(str(fmus["native_plant"]))
    native = {v.name: v for v in md.modelVariables}
    assert md.coSimulation is not None and md.modelExchange is not None
    assert md.coSimulation.modelIdentifier == md.modelExchange.modelIdentifier   # one binary, both interfaces
    for name, v in py.items():
        n = native[name]
        assert (n.valueReference, n.type, n.causality, n.variability, n.unit, n.description) == \
               (v.valueReference, v.type, v.causality, v.variability, v.unit, v.description), name
        assert (float(n.start) if n.start is not None else None) == \
               (float(v.start) if v.start is not None else None), name
    extra = set(native) - set(py)
    assert extra == {"der(q[1])", "der(q[2])", "der(dq[1])", "der(dq[2])"}
    assert [o.variable.name for o in md.outputs] == [o.variable.name for o in read_model_description(
        str(fmus["plant"])).outputs]
    for o in md.outputs:   # no direct feedthrough, as in the Python plant
        assert not [d for d in o.dependencies if d.causality == "input"], o.variable.name


def test_standard_fmu_without_python(fmus):
    for name in ("native_plant", "native_plant_deg"):
        assert validate_fmu(str(fmus[name])) == [], name
        with zipfile.ZipFile(fmus[name]) as zf:
            names = zf.namelist()
        model_id = read_model_description(str(fmus[name])).coSimulation.modelIdentifier
        assert f"binaries/linux64/{model_id}.so" in names
        assert {"sources/arm_plant.c", "sources/fmi2_glue.c"} <= set(names)
        assert not [n for n in names if n.endswith(".py")]
        with zipfile.ZipFile(fmus[name]) as zf:
            assert b"libpython" not in zf.read(f"binaries/linux64/{model_id}.so")


def open_loop(fmu, n_substeps, unzipdir, steps=4000, h=1e-3):
    """Drive the native CS plant and plant.step with the same torques (velocity reversals, sticking):
    (the native outputs q, dq, tau_f of every step, the same from plant.step, friction mode changes)."""
    md = read_model_description(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), unzipdir=str(unzipdir)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="native")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setInteger([23], [n_substeps])
    slave.exitInitializationMode()
    q, dq = [0.5, 0.5], [0.0, 0.0]
    native, python, events = [], [], 0
    for k in range(steps):
        t = k * h
        tau = [60.0 * math.sin(1.3 * t) + 30.0, 25.0 * math.sin(2.1 * t + 1.0) + 10.0 * math.cos(7.0 * t)]
        slave.setReal([0, 1], tau)
        slave.doStep(t, h)
        before = dq
        q, dq, tau_f = plant.step(q, dq, tau, h, n_substeps, arm.TABLE1, [0.5, 0.5], [10.0, 10.0])
        events += sum(1 for a, b in zip(before, dq) if a * b < 0.0 or (a != 0.0) != (b != 0.0))
        native.append(slave.getReal([2, 3, 4, 5, 6, 7]))
        python.append(q + dq + tau_f)
    slave.terminate()
    slave.freeInstance()
    return native, python, events


def max_diff(rows_a, rows_b):
    return max(abs(a - b) for ra, rb in zip(rows_a, rows_b) for a, b in zip(ra, rb))


@pytest.mark.parametrize("n_substeps", [1, 3])
def test_open_loop_matches_python_plant(fmus, n_substeps, tmp_path):
    native, python, events = open_loop(fmus["native_plant"], n_substeps, tmp_path / "native_plant")
    print(f"native vs Python plant, open loop, n_substeps={n_substeps}: max |diff| = {max_diff(native, python):.3g} "
          f"({events} friction mode changes)")
    assert events >= 3   # the comparison covers stick-slip, not only smooth sliding
    assert native == python


def python_plant_study(paper_study, variant):
    """The Python plant's paper study (the session's shared 3 s run), as Rows."""
    done, out = paper_study
    assert done.returncode == 0, done.stderr
    rows = Rows()
    rows.columns, rows.rows = read_rows(out / f"{variant}.csv")
    return rows


@pytest.mark.parametrize("variant", ["NDO-NTSMC", "NDO-PD"])
def test_paper_study_native_matches_python(fmus, paper_study, variant):
    py = python_plant_study(paper_study, variant)
    native = run(ROOT / "examples" / "native_plant.json", variant, PAPER_STOP)
    assert py.columns == native.columns
    print(f"native vs Python plant, {variant}, 3 s closed loop: max |diff| over all signals = "
          f"{max_diff(py.rows, native.rows):.3g}")
    assert len(py.rows) == len(native.rows) == 3001
    assert py.rows == native.rows


def test_renamed_plant_in_degrees(fmus, paper_study):
    """An 'exported' plant with other names and angles in degrees, mapped by the config.

    The deg -> rad round trip rounds at the 1e-16 level.  The PD loop keeps that size; the NTSMC
    loop amplifies any such perturbation (even of q0 by 1e-15 rad) to ~1e-4 rad at friction and
    sliding-mode switches (docs/interop.md), so the bit-level comparison runs NDO-PD.
    """
    py = python_plant_study(paper_study, "NDO-PD")
    deg = run(ROOT / "examples" / "native_plant_renamed.json", "NDO-PD", PAPER_STOP)
    worst = 0.0
    for i in (1, 2):
        q = py.column(f"plant.q[{i}]")
        phi = deg.column(f"plant.phi[{i}]")
        worst = max(worst, max(abs(a - b * math.pi / 180.0) for a, b in zip(q, phi)))
    print(f"renamed plant in degrees vs Python plant: max |q diff| = {worst:.3g} rad")
    assert worst <= DEGREES_TOLERANCE


def test_unit_mismatch_without_conversion_names_both_ends(fmus, tmp_path):
    import json

    data = config.load(ROOT / "examples" / "native_plant_renamed.json").data   # the extension, merged
    for c in data["connections"]:
        c.pop("factor", None)
    path = tmp_path / "no_conversion.json"
    path.write_text(json.dumps(data))
    study = config.load(path)
    with pytest.raises(Exception) as info:
        execution.Run(study.system("NDO-NTSMC"))
    text = info.value.report()
    assert "plant.phi[1] -> controller.q[1]" in text and "'deg' -> 'rad'" in text
    assert "plant.w[2] -> observer.dq[2]" in text and "'deg/s' -> 'rad/s'" in text
    assert '"factor": 0.017453292519943295' in text          # the conversion the unit definitions imply


def test_conversion_contradicting_the_unit_definitions(fmus, tmp_path):
    import json

    data = config.load(ROOT / "examples" / "native_plant_renamed.json").data   # the extension, merged
    data["connections"][3]["factor"] = 180.0 / math.pi        # rad -> deg: the wrong way round
    path = tmp_path / "wrong_conversion.json"
    path.write_text(json.dumps(data))
    with pytest.raises(Exception) as info:
        execution.Run(config.load(path).system("NDO-NTSMC"))
    assert len(info.value.problems) == 2                      # q[1] and q[2] of that one connection
    assert all("plant.phi[" in p and "contradicts the FMUs' unit definitions" in p for p in info.value.problems)


def test_build_without_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(toolchain, "compiler", lambda: None)
    with pytest.raises(toolchain.BuildError, match="no C compiler found"):
        build_native.build("native_plant", tmp_path / "x.fmu")


# --- the same parameter checks --------------------------------------------------------------------
#: Values on either side of each check of the plant's table: (refused, accepted).
EDGES = {"> 0": ([0.0, -1.0, math.nan, -math.inf], [5e-324, 1.0]),
         ">= 0": ([-5e-324, -1.0, math.nan, -math.inf], [0.0, 2.5]),
         "finite": ([math.inf, -math.inf, math.nan], [-1e300, 0.0]),
         ">= 1": ([0, -3], [1, 2])}
PARAMETER_CASES = [(s.name, s.label, s.variable.check, value, refused)
                   for s in plant_interface.scalars() if s.variable.check
                   for refused, values in zip((True, False), EDGES[s.variable.check]) for value in values]


def test_every_check_has_edge_values():
    assert set(EDGES) == set(plant_interface.CHECKS)


def refusal(fmu, name, value):
    """The error the FMU logs when fmi2ExitInitializationMode refuses ``name = value``, or None."""
    try:
        fmu.initialize({name: value})
    except FMICallException as exc:
        assert exc.function == "fmi2ExitInitializationMode"
        return " ".join(m for status, _, m in fmu.log if status >= 3)
    return None


@pytest.mark.parametrize("name, label, check, value, refused", PARAMETER_CASES,
                         ids=[f"{c[0]}={c[3]!r}" for c in PARAMETER_CASES])
def test_python_and_native_plants_refuse_the_same_parameters(open_fmu, name, label, check, value, refused):
    if toolchain.compiler() is None:
        pytest.skip(NO_COMPILER)
    for plant in ("plant", "native_plant"):
        message = refusal(open_fmu(plant, logging_on=True), name, value)
        if refused:
            assert message and f"{label} = " in message and f"must be {check}" in message, (plant, message)
        else:
            assert message is None, (plant, message)
