"""Model-exchange FMUs as exporters make them (tests/conformance/conf_me.c, Van der Pol): a time event
exactly on a communication point, a discrete input, accuracy that does not degrade as the
communication step shrinks (against a tight DOP853 solution and fmpy's own CVODE master), and the
Gauss-Seidel order of two components that the dependencies leave open."""
import math

import numpy as np
import pytest
from conformance.build import fmu
from scipy.integrate import solve_ivp
from test_conformance import experiment, fmpy_simulate, prepare, run

from cosim.fmi.fmi2_me import FMI2ModelExchange
from cosim.fmi.loader import FmuFile

T = 10.0


@pytest.fixture(scope="module")
def me():
    return str(fmu("me"))


@pytest.fixture(scope="module")
def reference():
    """Van der Pol, mu = 1, x(0) = (2, 0), by DOP853 at rtol = atol = 1e-13."""
    return solve_ivp(lambda t, x: [x[1], (1 - x[0] ** 2) * x[1] - x[0]], (0, T), [2.0, 0.0], method="DOP853",
                     rtol=1e-13, atol=1e-13, dense_output=True).sol


def test_time_event_on_a_communication_point(me, tmp_path):
    """The FMU announces a time event at 3.0 = 15 x 0.2: CVODE stops there, the event is handled once,
    and the FMU's time stays on the master's grid (2.8 + 0.2 is 3.0000000000000004)."""
    assert 2.8000000000000003 + 0.2 != 3.0
    prepared = prepare(tmp_path, {"m": {"fmu": me, "parameters": {"t_event": 3.0}}}, exp=experiment(4.0, 0.2),
                       record=["m.events", "m.y"])
    from support.harness import Memory
    memory = Memory()
    result = prepared.execute([memory])
    assert result.status == "ok", result.error and result.error.report()
    events = list(memory["m.events"])
    assert events == [0] * 15 + [1] * 6           # counted at t = 3.0, the 16th point, once


def test_discrete_input_is_set_in_event_mode(me, tmp_path):
    """ud is a discrete Real input (the FMU rejects it in continuous-time mode, as FMI 2.0 allows): the
    master sets it in event mode, and the FMU samples it there into yd."""
    cs = str(fmu("cs"))
    result, memory = run(tmp_path, {"c": {"fmu": cs, "parameters": {"slope": 2.0}}, "m": {"fmu": me}},
                         [{"from": "c.y", "to": "m.ud"}], record=["m.yd"])
    assert result.status == "ok", result.error and result.error.report()
    assert np.allclose(memory["m.yd"], memory["c.y"], rtol=0, atol=1e-15)


def errors_by_step(me, reference, steps, tolerance=1e-8):
    f = FmuFile(me)
    out = {}
    for h in steps:
        c = FMI2ModelExchange("m", f, tolerance=tolerance)
        c.instantiate(0.0, T)
        c.enter_initialization()
        c.exit_initialization(0.0)
        vr, value, n = c.real_buffer(["y"])
        every, worst = int(round(0.1 / h)), 0.0
        for k in range(int(round(T / h))):
            c.do_step(k * h, h)
            if (k + 1) % every == 0:
                c.get_real(vr, value, n)
                worst = max(worst, abs(value[0] - reference((k + 1) * h)[0]))
        out[h] = (worst, c.restarts)
        c.close()
    return out


def test_accuracy_does_not_degrade_with_the_communication_step(me, reference):
    """With no input and no event CVODE is not restarted at the communication points, so the error is
    CVODE's own at rtol 1e-8, whatever the step; fmpy's CVODE master at the same rtol for scale."""
    ours = errors_by_step(me, reference, (0.1, 0.01, 0.001))
    theirs = fmpy_simulate(me, fmi_type="ModelExchange", relative_tolerance=1e-8, output_interval=0.1, stop_time=T,
                           output=["y"])
    fmpy_error = max(abs(y - reference(t)[0]) for t, y in zip(theirs["time"], theirs["y"]))
    print("Van der Pol, rtol 1e-8, max error at the 0.1 s points: " +
          ", ".join(f"h = {h:g}: {e:.2e} ({r} CVODE start(s))" for h, (e, r) in ours.items()) +
          f"; fmpy ME: {fmpy_error:.2e}")
    assert all(restarts == 1 for _, restarts in ours.values())
    assert ours[0.001][0] <= 2 * ours[0.1][0]
    assert ours[0.001][0] <= 3 * fmpy_error


def test_order_the_dependencies_leave_open(me, tmp_path):
    """Two coupled oscillators with no direct feedthrough: Gauss-Seidel steps them in declaration
    order, or in experiment.order; the explicit order makes the result independent of the keys."""
    def components(reverse):
        c = {"p": {"fmu": me}, "q": {"fmu": me, "parameters": {"mu": 0.5, "x1_0": 1.0}}}
        return dict(reversed(c.items())) if reverse else c

    links = [{"from": "p.y", "to": "q.u"}, {"from": "q.y", "to": "p.u"}]
    runs = {}
    for reverse in (False, True):
        for order in (None, ["q", "p"]):
            exp = experiment(1.0, 0.01, **({"order": order} if order else {}))
            prepared = prepare(tmp_path, components(reverse), links, exp, record=["p.y"])
            from support.harness import Memory
            memory = Memory()
            assert prepared.execute([memory]).status == "ok"
            runs[reverse, bool(order)] = (prepared.structure.order, memory["p.y"])
    assert runs[False, False][0] == ["p", "q"] and runs[True, False][0] == ["q", "p"]
    difference = float(np.max(np.abs(runs[False, False][1] - runs[True, False][1])))
    print(f"declaration order p, q vs q, p: max |p.y difference| {difference:.3g}")
    assert difference > 1e-6                       # the order matters here, so it must be a stated one
    assert runs[False, True][0] == runs[True, True][0] == ["q", "p"]
    assert np.array_equal(runs[False, True][1], runs[True, True][1])


def test_a_cvode_failure_is_one_message(me, tmp_path):
    """mu = 1e300 makes CVODE's corrector fail at once: the master's one message (component, interval,
    CVODE's reason, a fix) and not SUNDIALS' own raw error line, which it prints to the process's
    stderr besides (model_exchange._quiet); exit 4, the steps before written."""
    from errorfmus.cosimerr_harness import run_cli, write_system

    system = write_system(tmp_path, {"m": {"fmu": me, "interface": "model-exchange", "parameters": {"mu": 1e300}}},
                          experiment=experiment(1.0, 0.1), outputs={"variables": ["m.y"]})
    code, _, err = run_cli(system, "-q", "-o", tmp_path / "out")
    assert code == 4, err
    assert "simulation error: component 'm': CVODE failed between t = 0 s and 0.1 s: At t = 0" in err, err
    assert "the corrector convergence test failed" in err, err
    assert err.count("corrector convergence") == 1 and "[ERROR]" not in err and "cvode.c" not in err, err
    assert (tmp_path / "out" / "base.csv").exists()
