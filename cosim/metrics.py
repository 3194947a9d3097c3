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
"""
import math

import numpy as np


def vector(frame, name):
    """Columns name[1], name[2], ... of a results frame, in joint order."""
    cols = [c for c in frame.columns if c.startswith(name + "[")]
    return [frame[c].to_numpy() for c in sorted(cols, key=lambda c: int(c[len(name) + 1:-1]))]


def tracking(frame, analysis):
    """Per-joint tracking metrics: list of dicts."""
    t = frame["time"].to_numpy()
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
    t = frame["time"].to_numpy()
    return [{"joint": j + 1, **observer_response(t, tr, es)} for j, (tr, es) in enumerate(zip(truth, est))]
