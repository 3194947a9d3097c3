"""Model-exchange FMUs integrated by the master (cosim.fmi.fmi2_me, CVODE with root finding).

The native plant exposes its Coulomb friction switches as state events.  Checked against a
closed form (a sliding joint coming to rest), against the co-simulation interface of the same
FMU (whose RK4 is an independent integrator of the same equations), and in the paper study.
"""
import math
import zipfile

import pytest
from test_native_plant import ROOT, Rows, run

from cosim.description import config
from cosim.errors import FmuError
from cosim.fmi.fmi2_cs import FMI2CoSimulation
from cosim.fmi.fmi2_me import FMI2ModelExchange
from cosim.fmi.loader import FmuFile
from cosim.run import execution
from fmus import toolchain
from fmus.build import ensure_built
from fmus.shared import arm

OUTPUTS = ["q[1]", "q[2]", "dq[1]", "dq[2]", "tau_f[1]", "tau_f[2]"]


@pytest.fixture(scope="module")
def native():
    if toolchain.compiler() is None:
        pytest.skip("no C compiler (tried $CC, cc, gcc, clang): the native plant FMU cannot be built")
    return FmuFile(ensure_built(["native_plant"])["native_plant"])


def started(component, stop, values):
    component.instantiate(0.0, stop)
    component.enter_initialization()
    component.set_start_values(values)
    component.exit_initialization(0.0)
    return component


def drive(components, steps, h, torque):
    """Step the components side by side with the same torques; the outputs after every step."""
    ports = [(c.real_buffer(["tau[1]", "tau[2]"]), c.real_buffer(OUTPUTS)) for c in components]
    history = [[] for _ in components]
    for k in range(steps):
        t = k * h
        for c, ((ivr, ival, ni), (ovr, oval, no)), out in zip(components, ports, history):
            ival[0], ival[1] = torque(t)
            c.set_real(ivr, ival, ni)
            c.do_step(t, h)
            c.get_real(ovr, oval, no)
            out.append(list(oval))
    return history


def test_sliding_joint_stops_at_the_closed_form_time(native):
    """g = 0, tau = 0, joint 2 stuck: M11 dq1' = -eta dq1 - mu_c until dq1 = 0, then it sticks."""
    p = dict(arm.TABLE1, g=0.0)
    eta, mu, v0, q0 = 0.5, 10.0, 1.0, 0.5
    m11 = arm.inertia([q0, q0], p)[0][0]
    t_stop = m11 / eta * math.log(1.0 + eta * v0 / mu)

    def q1(t):
        t = min(t, t_stop)
        return q0 + (v0 + mu / eta) * m11 / eta * (1.0 - math.exp(-eta * t / m11)) - mu / eta * t

    values = {"g": 0.0, "dq0[1]": v0}
    me = started(FMI2ModelExchange("me", native, tolerance=1e-12), 1.5, values)
    cs = started(FMI2CoSimulation("cs", native), 1.5, values)
    h = 0.01
    out_me, out_cs = drive([me, cs], 150, h, lambda t: (0.0, 0.0))
    err_me = max(abs(row[0] - q1((k + 1) * h)) for k, row in enumerate(out_me))
    err_cs = max(abs(row[0] - q1((k + 1) * h)) for k, row in enumerate(out_cs))
    print(f"stop at t* = {t_stop:.6f} s: max |q1 - closed form| ME {err_me:.2e}, CS {err_cs:.2e} rad")
    assert me.state_events == 1                     # the velocity reversal, located by CVODE
    assert err_me < 5e-9 and err_cs < 1e-12
    after = [row for k, row in enumerate(out_me) if (k + 1) * h > t_stop]
    assert all(row[2] == 0.0 and row[3] == 0.0 for row in after)   # stuck exactly, no creeping
    assert after[-1][4] == 0.0                      # no holding torque needed without gravity


def test_model_exchange_agrees_with_co_simulation(native):
    """Open loop, torques that reverse and stick both joints.  The reference is the CS interface
    with 16 RK4 sub-steps (its own error is below 1e-8 rad here).  The ME result must approach
    it as CVODE's tolerance shrinks: CVODE restarts at every communication point (the input
    jumps), so its global error is a few thousand times rtol over these 3000 steps."""
    def torque(t):
        return 60.0 * math.sin(1.3 * t) + 30.0, 25.0 * math.sin(2.1 * t + 1.0) + 10.0 * math.cos(7.0 * t)

    cs = started(FMI2CoSimulation("cs", native), 3.0, {"n_substeps": 16})
    reference, = drive([cs], 3000, 1e-3, torque)
    errors = {}
    for tolerance in (1e-8, 1e-10, 1e-12):
        me = started(FMI2ModelExchange("me", native, tolerance=tolerance), 3.0, {})
        out, = drive([me], 3000, 1e-3, torque)
        q = max(abs(a[i] - b[i]) for a, b in zip(out, reference) for i in (0, 1))
        dq = max(abs(a[i] - b[i]) for a, b in zip(out, reference) for i in (2, 3))
        errors[tolerance] = q
        print(f"ME (CVODE rtol {tolerance:g}) vs CS (RK4, 16 sub-steps), 3 s open loop, {me.state_events} state "
              f"events: max |q diff| {q:.2e} rad, |dq diff| {dq:.2e} rad/s")
        assert me.state_events >= 3
    assert errors[1e-8] > 30 * errors[1e-10] > 900 * errors[1e-12]
    assert errors[1e-12] < 1e-7


def test_paper_study_with_the_model_exchange_plant(native):
    cs = run(ROOT / "examples" / "native_plant.json", "NDO-PD", 3.0)
    me = run(ROOT / "examples" / "native_plant.json", "NDO-PD-ME", 3.0)
    assert cs.columns == me.columns
    worst = max(max(abs(a - b) for a, b in zip(cs.column(f"plant.q[{i}]"), me.column(f"plant.q[{i}]")))
                for i in (1, 2))
    print(f"paper study NDO-PD, 3 s: ME plant vs CS plant max |q diff| = {worst:.2e} rad")
    assert worst < 1e-6


def test_fmu_without_co_simulation_runs_through_model_exchange(native, tmp_path):
    """An FMU exported for model exchange only is picked up without any setting."""
    me_only = tmp_path / "me_only_plant.fmu"
    with zipfile.ZipFile(native.path) as src, zipfile.ZipFile(me_only, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                start, end = text.index("<CoSimulation"), text.index("</CoSimulation>") + len("</CoSimulation>")
                data = (text[:start] + text[end:]).encode()
            dst.writestr(item, data)
    assert FmuFile(me_only).md.coSimulation is None
    study = config.load(ROOT / "examples" / "native_plant.json")
    system = study.system("NDO-PD-ME", {"stop": 0.5})
    system.components["plant"].fmu = str(me_only)
    system.components["plant"].interface = None
    rows = Rows()
    assert execution.Run(system).execute([rows]).status == "ok"
    reference = run(ROOT / "examples" / "native_plant.json", "NDO-PD-ME", 0.5)
    assert rows.rows == reference.rows
    system.components["plant"].interface = "co-simulation"
    result = execution.Run(system).execute()
    assert result.status == "failed" and "has no CoSimulation interface" in str(result.error)


def test_model_exchange_asked_of_a_co_simulation_only_fmu():
    study = config.load(ROOT / "paper.json")
    system = study.system("NDO-PD", {"stop": 0.01})
    system.components["plant"].interface = "model-exchange"
    result = execution.Run(system).execute()
    assert result.status == "failed" and isinstance(result.error, FmuError)
    assert "component 'plant'" in str(result.error) and "has no ModelExchange interface" in str(result.error)


def test_save_and_restore_state(native):
    """Rolling back (algebraic loops) repeats a step exactly."""
    me = started(FMI2ModelExchange("me", native, tolerance=1e-10), 1.0, {})
    (ivr, ival, ni), (ovr, oval, no) = me.real_buffer(["tau[1]", "tau[2]"]), me.real_buffer(OUTPUTS)
    ival[0], ival[1] = 40.0, -5.0
    me.set_real(ivr, ival, ni)
    me.do_step(0.0, 0.05)
    state = me.save_state()
    me.do_step(0.05, 0.05)
    me.get_real(ovr, oval, no)
    first = list(oval)
    me.restore_state(state)
    me.do_step(0.05, 0.05)
    me.get_real(ovr, oval, no)
    me.free_state(state)
    assert list(oval) == first
