"""Metrics of a tracking run, computed from its recorded signals.

  rms           eq. (34): sqrt(mean(e^2)) over the samples with t >= from_time, e = q - q_d
  max_error     max |e| over the same samples
  torque_tv     chattering: total variation of the torque per second, sum |tau_k+1 - tau_k| / T
  response_time observer: time from a step of the true disturbance (its midpoint crossing)
                until the estimate has covered 90 % of the step (mean over the steps)
  settling_time the same to 98 % of the step (the paper's 0.175 s matches the 2 % settling
                time of the observer's slowest mode, docs/equations.md R12)
  overshoot     observer: largest excursion of the estimate beyond the true disturbance after
                the step, in % of the step size (mean over the steps)
A "step" is the true disturbance moving between its two plateaus (beyond half its half-range
from mid-range): the Coulomb term switching sign at a velocity reversal, directly or through a
stuck phase.

A results "frame" is anything that maps column names to arrays and iterates over its column
names: the dict ``read_csv`` returns, a pandas DataFrame.  ``run_metrics`` gives every metric of
a run, per joint; ``metric_columns`` names them as the one-row-per-run tables (the sweep's
runs.csv) do.  The metric names below are the only list of them.
"""
import csv
import math

import numpy as np

TRACKING = ("rms", "max_error", "torque_tv")
OBSERVER = ("steps", "response_time", "settling_time", "overshoot_percent")
OBSERVER_PREFIX = "observer_"


def read_csv(path):
    """A results CSV as {column: float array} (every value exactly as written)."""
    with open(path, newline="", encoding="utf-8") as fh:
        header = next(csv.reader(fh), [])
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2) if header else np.empty((0, 0))
    if data.size == 0:
        data = np.empty((0, len(header)))
    return {name: data[:, i] for i, name in enumerate(header)}


def vector(frame, name):
    """Columns name[1], name[2], ... of a results frame, in joint order."""
    cols = [c for c in frame if c.startswith(name + "[")]
    return [np.asarray(frame[c]) for c in sorted(cols, key=lambda c: int(c[len(name) + 1:-1]))]


def run_metrics(frame, analysis):
    """Every metric of one run, per joint: [{"joint": j, "rms": ..., "observer_steps": ...}, ...].

    Tracking metrics need ``analysis.position`` and ``reference`` (else: no rows); the observer's
    are added where the run has an estimate and a disturbance."""
    if not analysis.get("position") or not analysis.get("reference"):
        return []
    rows = tracking(frame, analysis)
    estimates = {obs["joint"]: obs for obs in observer(frame, analysis)}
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
            tw, duration = tau[window], t[window][-1] - t[window][0] if e.size > 1 else math.nan
            row["torque_tv"] = float(np.sum(np.abs(np.diff(tw))) / duration) if e.size > 1 else math.nan
        rows.append(row)
    return rows


def transitions(truth, fraction=0.5):
    """Moves of the truth between its two plateaus: (level before, index of the midpoint crossing,
    first index on the new plateau, level after).  A plateau is a run of samples beyond
    ``fraction`` of the half-range from the mid-range; its level is the run's median."""
    if truth.size == 0 or np.ptp(truth) <= 0.0:
        return []
    mid, half = 0.5 * (np.max(truth) + np.min(truth)), 0.5 * np.ptp(truth)
    side = np.where(truth > mid + fraction * half, 1, np.where(truth < mid - fraction * half, -1, 0))
    runs, k = [], 0  # (side, first, last) of each plateau run
    while k < side.size:
        j = k
        while j + 1 < side.size and side[j + 1] == side[k]:
            j += 1
        if side[k] != 0:
            if runs and runs[-1][0] == side[k]:
                runs[-1] = (side[k], runs[-1][1], j)
            else:
                runs.append((side[k], k, j))
        k = j + 1
    moves = []
    for (s0, a0, b0), (s1, a1, b1) in zip(runs, runs[1:]):
        before, after = float(np.median(truth[a0:b0 + 1])), float(np.median(truth[a1:b1 + 1]))
        middle = 0.5 * (before + after)
        crossing = b0 + int(np.argmax((truth[b0:a1 + 1] - middle) * s1 >= 0))
        moves.append((before, crossing, a1, after, b1))
    return moves


def observer_response(t, truth, estimate, level=0.9, settle=0.98):
    """Response (90 %) and settling (98 %) times and overshoot (%) of the estimate after each
    plateau-to-plateau move of the truth."""
    responses, settles, overshoots = [], [], []
    for before, crossing, first, after, last in transitions(truth):
        size = after - before
        direction = math.copysign(1.0, size)
        progress = (estimate[crossing:last + 1] - before) * direction
        for share, times in ((level, responses), (settle, settles)):
            reached = np.flatnonzero(progress >= share * abs(size))
            if reached.size:
                times.append(t[crossing + reached[0]] - t[crossing])
        excess = (estimate[first:last + 1] - truth[first:last + 1]) * direction
        overshoots.append(max(0.0, float(np.max(excess))) / abs(size) * 100.0)
    mean = lambda xs: float(np.mean(xs)) if xs else math.nan  # noqa: E731
    return {"steps": len(overshoots), "response_time": mean(responses), "settling_time": mean(settles),
            "overshoot_percent": mean(overshoots)}


def observer(frame, analysis):
    """Per-joint observer metrics (empty when the run has no estimate or truth)."""
    if not analysis.get("estimate") or not analysis.get("disturbance"):
        return []
    truth, est = vector(frame, analysis["disturbance"]), vector(frame, analysis["estimate"])
    if not truth or not est:
        return []
    t = np.asarray(frame["time"])
    return [{"joint": j + 1, **observer_response(t, tr, es)} for j, (tr, es) in enumerate(zip(truth, est))]
