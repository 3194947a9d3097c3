"""Metrics of a tracking run, computed from its recorded signals.

  rms           eq. (34): sqrt(mean(e^2)) over the samples with t >= from_time, e = q - q_d
  max_error     max |e| over the same samples
  torque_tv     chattering: total variation of the torque per second, sum |tau_k+1 - tau_k| / T
  observer      the estimate's response to each step of the true disturbance (the Coulomb term
                switching on or changing sign), as paper_analysis.step_response defines it: steps measured
                (complete windows), steps settled, steps not measurable because the estimate chatters
                by more than the step, the means over the settled steps of the
                response time (90 %), the 2 % settling time and the overshoot (%), and the largest
                coupling (N.m) into this joint's estimate from the other joints' steps

A results "frame" is anything that maps column names to arrays and iterates over its column
names: the dict cosim.results.recorder.read_csv returns (or the recorder kept), a pandas DataFrame.
``run_metrics`` gives every metric of a run, per joint; ``metric_columns`` names them as the
one-row-per-run tables (the sweep's runs.csv) do.  The metric names below are the only list of them.
"""
import math

import numpy as np

from . import step_response

TRACKING = ("rms", "max_error", "torque_tv")
OBSERVER = ("steps", "settled", "chattering", "response_time", "settling_time", "overshoot_percent", "coupling")
OBSERVER_PREFIX = "observer_"
OBSERVER_WINDOW = 1.0       # s: the longest window a step response is measured over (analysis.observer_window)


def vector(frame, name):
    """Columns name[1], name[2], ... of a results frame, in joint order."""
    cols = [c for c in frame if c.startswith(name + "[")]
    return [np.asarray(frame[c]) for c in sorted(cols, key=lambda c: int(c[len(name) + 1:-1]))]


def run_metrics(frame, analysis, steps=None):
    """Every metric of one run, per joint: [{"joint": j, "rms": ..., "observer_steps": ...}, ...].

    Tracking metrics need ``analysis.position`` and ``reference`` (else: no rows); the observer's
    are added where the run has an estimate and a disturbance (from ``steps``, its ``observer_steps``
    when the caller has them already)."""
    if not analysis.get("position") or not analysis.get("reference"):
        return []
    rows = tracking(frame, analysis)
    estimates = {obs["joint"]: obs for obs in observer(frame, analysis, steps)}
    for row in rows:
        row.update({OBSERVER_PREFIX + k: v for k, v in estimates.get(row["joint"], {}).items() if k != "joint"})
    return rows


def metric_names(analysis):
    """The per-joint metrics ``run_metrics`` gives for this analysis, in order."""
    if not analysis.get("position") or not analysis.get("reference"):
        return []
    names = list(TRACKING if analysis.get("torque") else TRACKING[:2])
    if analysis.get("estimate") and analysis.get("disturbance"):
        names += [OBSERVER_PREFIX + k for k in OBSERVER]
    return names


def metric_columns(analysis, joints):
    """Columns of the flat, one-row-per-run form: name[j] for every metric and joint."""
    return [f"{k}[{j}]" for k in metric_names(analysis) for j in range(1, joints + 1)]


def flat(rows):
    """``run_metrics`` rows as one {name[j]: value} row."""
    return {f"{k}[{row['joint']}]": v for row in rows for k, v in row.items() if k != "joint"}


def flat_step(row):
    """A step of ``observer_steps`` as one flat row: coupling[k] for every other joint k."""
    return {**{k: v for k, v in row.items() if k != "coupling"},
            **{f"coupling[{k}]": v for k, v in sorted(row["coupling"].items())}}


def tracking(frame, analysis):
    """Per-joint tracking metrics: list of dicts."""
    t = np.asarray(frame["time"])
    window = t >= analysis.get("from_time", 0.0) - 1e-12
    q, qd = vector(frame, analysis["position"]), vector(frame, analysis["reference"])
    torque = vector(frame, analysis["torque"]) if analysis.get("torque") else [None] * len(q)
    rows = []
    for j, (qj, qdj, tau) in enumerate(zip(q, qd, torque)):
        e = (qj - qdj)[window]
        row = {"joint": j + 1, "rms": float(np.sqrt(np.mean(e * e))) if e.size else math.nan,
               "max_error": float(np.max(np.abs(e))) if e.size else math.nan}
        if tau is not None:
            row["torque_tv"] = total_variation(t[window], tau[window])
        rows.append(row)
    return rows


def total_variation(t, x):
    """Total variation of x per second, sum |x_k+1 - x_k| / (t_last - t_first) (NaN under two samples)."""
    return float(np.sum(np.abs(np.diff(x))) / (t[-1] - t[0])) if len(x) > 1 else math.nan


def _observer_signals(frame, analysis):
    """(truth, estimate) joint vectors, or None when the run has no estimate or truth."""
    if not analysis.get("estimate") or not analysis.get("disturbance"):
        return None
    truth, est = vector(frame, analysis["disturbance"]), vector(frame, analysis["estimate"])
    return (truth, est) if truth and est else None


def observer_steps(frame, analysis):
    """Every step of the true disturbance with the estimate's response (paper_analysis.step_response.steps)."""
    signals = _observer_signals(frame, analysis)
    if signals is None:
        return []
    return step_response.steps(frame["time"], *signals, analysis.get("observer_window", OBSERVER_WINDOW))


def observer(frame, analysis, steps=None):
    """Per-joint observer metrics (empty when the run has no estimate or truth), from ``steps`` (the
    run's ``observer_steps``) if given."""
    signals = _observer_signals(frame, analysis)
    if signals is None:
        return []
    rows = observer_steps(frame, analysis) if steps is None else steps
    return [{"joint": j + 1, **m} for j, m in enumerate(step_response.summary(rows, len(signals[0])))]
