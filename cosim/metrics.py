"""Metrics of a tracking run, computed from its recorded signals.

  rms           eq. (34): sqrt(mean(e^2)) over the samples with t >= from_time, e = q - q_d
  max_error     max |e| over the same samples
  torque_tv     chattering: total variation of the torque per second, sum |tau_k+1 - tau_k| / T
  response_time observer: time from a step of the true disturbance until the estimate has
                covered 90 % of that step (mean over the steps)
  overshoot     observer: largest excursion of the estimate beyond the true disturbance after a
                step, in % of the step size (mean over the steps)
A "step" of the disturbance is a jump between two samples larger than half its range (the
Coulomb term switching sign at a velocity reversal).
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


def observer_response(t, truth, estimate, level=0.9):
    """Response time and overshoot (%) of the estimate after each step of the truth."""
    jumps = np.abs(np.diff(truth))
    span = np.ptp(truth) if truth.size else 0.0
    steps = np.flatnonzero(jumps > 0.5 * span) + 1 if span > 0 else np.array([], dtype=int)
    responses, overshoots = [], []
    for n, k in enumerate(steps):
        end = steps[n + 1] if n + 1 < len(steps) else len(t)
        before, after = truth[k - 1], truth[k]
        size = after - before
        direction = math.copysign(1.0, size)
        progress = (estimate[k:end] - estimate[k - 1]) * direction
        reached = np.flatnonzero(progress >= level * abs(size))
        if reached.size:
            responses.append(t[k + reached[0]] - t[k - 1])
        excess = (estimate[k:end] - truth[k:end]) * direction
        overshoots.append(max(0.0, float(np.max(excess))) / abs(size) * 100.0)
    mean = lambda xs: float(np.mean(xs)) if xs else math.nan  # noqa: E731
    return {"steps": len(steps), "response_time": mean(responses), "overshoot_percent": mean(overshoots)}


def observer(frame, analysis):
    """Per-joint observer metrics (empty when the run has no estimate or truth)."""
    if not analysis.get("estimate") or not analysis.get("disturbance"):
        return []
    truth, est = vector(frame, analysis["disturbance"]), vector(frame, analysis["estimate"])
    if not truth or not est:
        return []
    t = frame["time"].to_numpy()
    return [{"joint": j + 1, **observer_response(t, tr, es)} for j, (tr, es) in enumerate(zip(truth, est))]
