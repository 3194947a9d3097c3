"""Metrics against closed forms: RMS of a sinusoid, first- and second-order step responses."""
import math

import numpy as np
import pandas as pd
import pytest

from cosim import metrics

ANALYSIS = {"position": "p.q", "reference": "r.qd", "torque": "c.tau", "from_time": 2.0,
            "disturbance": "p.f", "estimate": "o.f"}


def frame(t, **columns):
    return pd.DataFrame({"time": t, **columns})


def test_rms_of_a_sinusoidal_error_over_whole_periods():
    t = np.linspace(0.0, 10.0, 80001)
    amplitude = 0.003
    e = amplitude * np.sin(2 * math.pi * t)  # 8 whole periods in [2, 10]
    f = frame(t, **{"p.q[1]": e + 1.0, "r.qd[1]": np.ones_like(t), "c.tau[1]": 5 * np.sin(2 * math.pi * t)})
    m = metrics.tracking(f, ANALYSIS)[0]
    assert m["rms"] == pytest.approx(amplitude / math.sqrt(2), rel=1e-4)
    assert m["max_error"] == pytest.approx(amplitude, rel=1e-6)
    assert m["torque_tv"] == pytest.approx(4 * 5 * 1.0, rel=1e-3)  # 4 amplitudes per period, 1 period/s


@pytest.mark.parametrize("tau", [0.01, 0.05])
def test_first_order_step_response_times(tau):
    t = np.arange(0.0, 1.0, 1e-5)
    step_at = 0.3
    truth = np.where(t < step_at, -10.0, 10.0)
    est = np.where(t < step_at, -10.0, 10.0 - 20.0 * np.exp(-(t - step_at) / tau))
    r = metrics.observer_response(t, truth, est)
    assert r["steps"] == 1
    assert r["response_time"] == pytest.approx(tau * math.log(10), abs=2e-5)
    assert r["settling_time"] == pytest.approx(tau * math.log(50), abs=2e-5)
    assert r["overshoot_percent"] == pytest.approx(0.0, abs=1e-9)


def test_second_order_overshoot():
    zeta, wn = 0.3, 60.0
    t = np.arange(0.0, 1.0, 1e-5)
    step_at = 0.2
    s = np.clip(t - step_at, 0, None)
    wd = wn * math.sqrt(1 - zeta ** 2)
    y = 1 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * s))
    truth = np.where(t < step_at, 0.0, 1.0)
    r = metrics.observer_response(t, truth, y)
    assert r["overshoot_percent"] == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)),
                                                   rel=1e-3)


def test_a_step_through_a_stuck_phase_is_timed_at_its_midpoint():
    t = np.arange(0.0, 1.0, 1e-4)
    truth = np.interp(t, [0.0, 0.4, 0.5, 1.0], [-10.0, -10.0, 10.0, 10.0])  # a ramp, not a jump
    est = np.interp(t, [0.0, 0.45, 0.55, 1.0], [-10.0, -10.0, 10.0, 10.0])
    r = metrics.observer_response(t, truth, est)
    assert r["steps"] == 1
    # midpoint of the truth at 0.45 s; the estimate reaches 90 % (8 N.m) at 0.45 + 0.09 s
    assert r["response_time"] == pytest.approx(0.09, abs=2e-4)
