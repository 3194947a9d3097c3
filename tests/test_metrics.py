"""Metrics against closed forms: RMS of a sinusoid; the observer step responses on synthetic responses with
known values (first order, second order with damping zeta, a symmetric coupling gain) and their independence of
the stop time."""
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from paper_analysis import metrics, step_response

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


# --- observer step responses (paper_analysis.step_response) on synthetic responses with known values -------------
H = 1e-4
WINDOW = 1.0


def respond(t, truth, step_at, shape):
    """An estimate that follows ``truth`` with the unit-step response ``shape(s)`` after a jump at step_at."""
    before, after = truth[0], truth[-1]
    s = np.clip(t - step_at, 0.0, None)
    return np.where(t < step_at, before, before + (after - before) * shape(s))


def one(t, truth, est, window=WINDOW):
    rows = [r for r in step_response.steps(t, [truth], [est], window) if r["ended_by"] != "end of run"]
    assert len(rows) == 1, rows
    return rows[0]


@pytest.mark.parametrize("tau", [0.01, 0.05])
def test_first_order_response_settling_and_no_overshoot(tau):
    t = np.arange(0.0, 1.6, H)
    truth = np.where(t < 0.3, -10.0, 10.0)
    r = one(t, truth, respond(t, truth, 0.3, lambda s: 1.0 - np.exp(-s / tau)))
    assert r["time"] == pytest.approx(0.3, abs=H)
    assert r["size"] == 20.0
    assert r["response_time"] == pytest.approx(tau * math.log(10), abs=1.01 * H)     # 90 %
    assert r["settling_time"] == pytest.approx(tau * math.log(50), abs=1.01 * H)     # stays within 2 %
    assert r["overshoot_percent"] == 0.0
    assert r["ended_by"] == "horizon" and r["window"] == pytest.approx(WINDOW, abs=1.01 * H)
    assert r["outcome"] == "settled"


def second_order(zeta, wn):
    wd = wn * math.sqrt(1 - zeta ** 2)
    return lambda s: 1 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * s))


@pytest.mark.parametrize("zeta", [0.2, 0.45, 0.7])
def test_second_order_overshoot_response_and_settling_times_are_the_closed_forms(zeta):
    from scipy.optimize import brentq

    wn, t = 60.0, np.arange(0.0, 1.6, H)
    truth = np.where(t < 0.2, 0.0, 5.0)
    y = second_order(zeta, wn)
    r = one(t, truth, respond(t, truth, 0.2, y))
    assert r["overshoot_percent"] == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), rel=1e-5)
    assert r["outcome"] == "settled"
    assert r["response_time"] == pytest.approx(brentq(lambda s: y(s) - 0.9, 0.0, math.pi / wn), abs=1.01 * H)
    dense = np.arange(0.0, 1.0, 1e-6)                 # the last time |y - 1| > 2 %, from the closed form (to H / 100)
    assert r["settling_time"] == pytest.approx(dense[np.flatnonzero(np.abs(y(dense) - 1.0) > 0.02)[-1]], abs=1.01 * H)


def test_the_window_ends_before_the_next_change():
    """The truth steps up, then (0.5 s later) jumps back down as Coulomb friction does when a joint sticks; the
    lagging estimate after that second jump is the next step's response, not overshoot of the first."""
    t = np.arange(0.0, 2.0, H)
    truth = np.where(t < 0.3, -10.0, np.where(t < 0.8, 10.0, np.where(t < 0.81, 4.0, -10.0)))
    tau = 0.02
    est = np.where(t < 0.3, -10.0, 10.0 - 20.0 * np.exp(-(t - 0.3) / tau))
    est = np.where(t < 0.8, est, est[np.searchsorted(t, 0.8)] + (-10.0 - 10.0) * (1 - np.exp(-(t - 0.8) / tau)))
    first, second = [r for r in step_response.steps(t, [truth], [est], WINDOW) if r["ended_by"] != "end of run"]
    assert first["ended_by"] == "joint 1" and first["window"] == pytest.approx(0.5 - H, abs=1.01 * H)
    assert first["overshoot_percent"] == 0.0
    assert first["settling_time"] == pytest.approx(tau * math.log(50), abs=1.01 * H)
    assert second["time"] == pytest.approx(0.81, abs=1.01 * H)    # where the drop 10 -> 4 -> -10 crosses its middle
    assert second["overshoot_percent"] == pytest.approx(0.0, abs=1e-6)


def test_a_change_that_starts_as_a_ramp_enters_the_window_by_at_most_the_band():
    """A slow start of the next change is seen once the truth has left the 2 % band: what the lagging estimate shows
    meanwhile is bounded by the band, instead of growing with the ramp (the old window ran to the next plateau)."""
    t = np.arange(0.0, 2.0, H)
    truth = np.interp(t, [0.0, 0.3, 0.3 + H, 1.0, 1.2, 2.0], [-10.0, -10.0, 10.0, 10.0, -10.0, -10.0])
    est = np.empty_like(t)
    est[0] = -10.0
    for k in range(1, t.size):                                    # a first-order filter of the truth, tau = 30 ms
        est[k] = est[k - 1] + (truth[k] - est[k - 1]) * (1 - math.exp(-H / 0.03))
    first = [r for r in step_response.steps(t, [truth], [est], WINDOW) if r["ended_by"] != "end of run"][0]
    assert 0.0 <= first["overshoot_percent"] <= step_response.BAND * 100
    assert first["window"] < 0.7 + 0.02 * 0.2                     # the ramp left the band after 2 % of its 0.2 s


def test_a_step_through_a_stuck_phase_is_timed_at_its_midpoint():
    t = np.arange(0.0, 2.0, 1e-4)
    truth = np.interp(t, [0.0, 0.4, 0.5, 2.0], [-10.0, -10.0, 10.0, 10.0])  # a ramp, not a jump
    est = np.interp(t, [0.0, 0.45, 0.55, 2.0], [-10.0, -10.0, 10.0, 10.0])
    r = one(t, truth, est)
    # midpoint of the truth at 0.45 s; the estimate reaches 90 % (8 N.m) at 0.45 + 0.09 s
    assert r["time"] == pytest.approx(0.45, abs=1e-4)
    assert r["response_time"] == pytest.approx(0.09, abs=2e-4)


def test_a_flip_back_and_forth_is_no_response_and_an_unfinished_window_is_not_measured():
    t = np.arange(0.0, 1.5, 1e-3)
    truth = np.where(t < 0.1, 0.0, 10.0)
    truth[600] = -10.0                                             # one sample of chatter at 0.6 s
    est = respond(t, truth, 0.1, lambda s: 1.0 - np.exp(-s / 0.02))
    rows = step_response.steps(t, [truth], [est], WINDOW)
    assert [r["ended_by"] for r in rows] == ["joint 1", "joint 1", "end of run"]
    assert math.isnan(rows[1]["settling_time"]) and math.isnan(rows[1]["response_time"])   # the estimate never left
    assert math.isnan(rows[2]["settling_time"])                    # 0.6 s + 1 s window > 1.5 s: incomplete
    assert [r["outcome"] for r in rows] == ["settled", "not settled", "incomplete"]   # a window of one sample
    summary = step_response.summary(rows, 1)[0]
    assert summary["steps"] == 2 and summary["settled"] == 1 and summary["chattering"] == 0


def test_an_estimate_that_is_at_the_truth_already_is_no_response():
    t = np.arange(0.0, 1.6, 1e-3)
    truth = np.where(t < 0.2, 0.0, 10.0)
    r = one(t, truth, truth + 0.1)                                 # 1 % off: inside the 2 % band at the step
    assert r["outcome"] == "no response" and all(math.isnan(r[k]) for k in ("response_time", "settling_time"))


def chattering(t, truth, est, amplitude, start):
    """est plus a sample-rate square wave of +-amplitude after ``start`` (a switching law's chattering)."""
    return est + np.where(t >= start, amplitude * (-1.0) ** np.arange(t.size), 0.0)


def test_an_estimate_that_chatters_by_more_than_the_step_is_not_measurable_and_not_averaged():
    """A first-order response (tau = 20 ms) with +-15 N.m of chattering on a 10 N.m step: the excursion beyond the
    truth is 150 % of the step, which no step response shows; the step is counted as chattering, and the summary's
    overshoot is that of the one clean step, not a mean with 150 %."""
    t = np.arange(0.0, 2.5, 1e-3)
    truth = np.where(t < 0.2, 0.0, np.where(t < 1.1, 10.0, 0.0))
    est = respond(t, np.where(t < 1.1, truth, 10.0), 0.2, lambda s: 1.0 - np.exp(-s / 0.02))
    est = np.where(t < 1.1, est, 10.0 * np.exp(-(t - 1.1) / 0.02))           # the clean way back down
    rows = step_response.steps(t, [truth], [chattering(t, truth, est, 15.0, 0.25) * (t < 1.1) + est * (t >= 1.1)],
                               WINDOW)
    done = [r for r in rows if r["outcome"] != "incomplete"]
    assert [r["outcome"] for r in done] == ["chattering", "settled"]
    assert all(math.isnan(done[0][k]) for k in ("response_time", "settling_time", "overshoot_percent"))
    summary = step_response.summary(rows, 1)[0]
    assert (summary["steps"], summary["settled"], summary["chattering"]) == (2, 1, 1)
    assert summary["overshoot_percent"] == done[1]["overshoot_percent"] == 0.0
    assert summary["settling_time"] == pytest.approx(0.02 * math.log(50), abs=1.01e-3)


def test_an_estimate_that_chatters_by_less_than_the_step_never_settles_but_reaches_90_percent():
    """+-3 N.m of chattering on a 10 N.m step (30 %, more than the 2 % band, less than the step): the response
    time is the clean response's ln(10) tau up to the ripple, the settling time NaN (not settled)."""
    t = np.arange(0.0, 1.6, 1e-4)
    truth = np.where(t < 0.2, 0.0, 10.0)
    est = respond(t, truth, 0.2, lambda s: 1.0 - np.exp(-s / 0.02))
    r = one(t, truth, chattering(t, truth, est, 3.0, 0.2 + 0.02 * math.log(10) + 1e-3))
    assert r["outcome"] == "not settled" and math.isnan(r["settling_time"])
    assert r["response_time"] == pytest.approx(0.02 * math.log(10), abs=1.01 * H)
    assert r["overshoot_percent"] == pytest.approx(30.0, abs=0.5)


@pytest.mark.parametrize("drift", [-3.0, -1.0, 1.0, 3.0])
def test_the_response_time_and_the_settling_time_share_their_reference(drift):
    """The truth does not stay on a level after its step (the viscous part ramps, as on the arm): the 90 % time is
    measured against the truth as the settling time is, so a settled step has reached 90 % first.  (Against the
    plateau's median level the 90 % line can lie outside the 2 % band, and the arm's chattering steps gave t90 NaN
    beside a finite settling time.)"""
    t = np.arange(0.0, 1.6, 1e-4)
    truth = np.where(t < 0.2, 0.0, 10.0 + drift * np.exp(-np.clip(t - 0.2, 0.0, None) / 0.05))
    est = np.empty_like(t)
    est[0] = 0.0
    for k in range(1, t.size):                                    # a first-order filter of the truth, tau = 10 ms
        est[k] = est[k - 1] + (truth[k] - est[k - 1]) * (1 - math.exp(-H / 0.01))
    r = one(t, truth, est)
    assert r["outcome"] == "settled"
    assert 0.0 < r["response_time"] < r["settling_time"]
    gap = truth - est                                             # the definitions, read off the signals directly
    k90 = np.flatnonzero((gap <= 0.1 * r["size"]) & (t >= r["time"]))[0]
    assert r["response_time"] == pytest.approx(t[k90] - r["time"], abs=1e-12)


def test_the_measurements_do_not_depend_on_the_stop_time():
    """Steps every 0.35-0.9 s with first- and second-order responses; every truncation of the record gives the same
    numbers for every step it holds completely, and leaves out the ones it cuts."""
    t = np.arange(0.0, 6.0, 1e-3)
    times = [0.2, 1.1, 1.45, 2.3, 3.2, 3.6, 4.4]
    truth, est, level = np.full(t.size, -10.0), np.full(t.size, -10.0), -10.0
    for i, t0 in enumerate(times):
        level = -level
        k = np.searchsorted(t, t0)
        shape = second_order(0.5, 50.0) if i % 2 else (lambda s: 1.0 - np.exp(-s / 0.03))
        start = est[k - 1]
        truth[k:] = level
        est[k:] = start + (level - start) * shape(t[k:] - t[k])
    full = step_response.steps(t, [truth], [est], WINDOW)
    for stop in (1.3, 2.0, 2.9, 3.7, 4.5, 5.0, 5.5):
        n = np.searchsorted(t, stop)
        part = [r for r in step_response.steps(t[:n], [truth[:n]], [est[:n]], WINDOW) if r["ended_by"] != "end of run"]
        assert part == [r for r in full if r["ended_by"] != "end of run" and r["time"] + r["window"] < stop - 1e-3]


def test_coupling_through_a_symmetric_gain_is_the_off_diagonal_of_its_exponential():
    """zeta' = -L zeta with L = r M^-1: joint 2's disturbance jumps by d at t0 while joint 1's stays, so joint 1's
    estimate moves by d [expm(-L (t - t0))]_12, and its peak is the coupling."""
    from scipy.linalg import expm

    L = 250.0 * np.linalg.inv(np.array([[8.2, 2.1], [2.1, 5.96]]))
    t = np.arange(0.0, 2.0, 1e-4)
    d = -20.0
    truth1, truth2 = np.full(t.size, 10.0), np.where(t < 0.5, 10.0, 10.0 + d)
    truth1[:10] = 0.0                                              # both switch on at the start
    truth2[:10] = 0.0
    lam, vectors = np.linalg.eigh(L)                 # the signal at every sample from L's eigenvalues; expm: the peak
    zeta = (vectors * np.exp(-np.outer(np.maximum(t - 0.5, 0.0), lam))[:, None, :]) @ vectors.T @ [0.0, d]
    zeta[t < 0.5] = 0.0
    rows = step_response.steps(t, [truth1, truth2], [truth1 - zeta[:, 0], truth2 - zeta[:, 1]], WINDOW)
    step = [r for r in rows if r["joint"] == 2 and r["time"] == pytest.approx(0.5, abs=1e-4)][0]
    dense = np.linspace(0.0, 0.3, 30001)
    peak = max(abs(d * expm(-L * s)[0, 1]) for s in dense[::100])
    assert step["coupling"][1] == pytest.approx(peak, rel=2e-3)
    assert step_response.summary(rows, 2)[0]["coupling"] == step["coupling"][1]


# --- the paper's NDO-PD run ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def paper_ndo_pd():
    from cosim.description import config
    from cosim.results.recorder import MemoryRecorder
    from cosim.run import execution

    system = config.load(Path(__file__).resolve().parents[1] / "paper.json").system("NDO-PD", {"stop": 4.0})
    recorder = MemoryRecorder()
    assert execution.Run(system).execute([recorder]).status == "ok"
    return recorder.frame()


def test_paper_observer_metrics_do_not_depend_on_the_stop_time(paper_ndo_pd):
    """The old window ran to the end of each friction plateau, into the next reversal: its overshoot grew with
    the stop time.  Every truncation of a 4 s run gives the 4 s run's numbers for the steps it holds."""
    analysis = {"disturbance": "plant.tau_f", "estimate": "observer.f_hat"}
    full = metrics.observer_steps(paper_ndo_pd, analysis)
    assert sum(r["ended_by"] != "end of run" for r in full) >= 5
    for stop in (1.0, 3.0, 3.6):
        part = metrics.observer_steps(paper_ndo_pd[paper_ndo_pd["time"] <= stop + 1e-9], analysis)
        done = [r for r in part if r["ended_by"] != "end of run"]
        assert done and all(r in full for r in done)
    assert all(r["overshoot_percent"] < 2.0 for r in full if r["ended_by"] != "end of run")


@given(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1.0])),
                min_size=1, max_size=40))
@settings(max_examples=300, deadline=None)
def test_the_plateau_median_is_numpys_bit_for_bit(values):
    """step_response's median (which spares the run numpy.ma's import) is np.median's, signed zeros and NaN included."""
    x = np.array(values, dtype=float)
    with np.errstate(all="ignore"):              # inf - inf and overflow: both give NaN or inf, quietly here
        ours, numpy_s = step_response._median(x.copy()), float(np.median(x))
    assert (math.isnan(ours) and math.isnan(numpy_s)) or (ours == numpy_s and
                                                          math.copysign(1, ours) == math.copysign(1, numpy_s))
