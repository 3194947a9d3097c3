"""Metrics of a tracking run, computed from its recorded signals.

  rms           eq. (34): sqrt(mean(e^2)) over the samples with t >= from_time, e = q - q_d
  max_error     max |e| over the same samples
  torque_tv     chattering: total variation of the torque per second, sum |tau_k+1 - tau_k| / T
  response_time observer: time from a step of the true disturbance (its midpoint crossing)
                until the estimate has covered 90 % of the step (mean over the steps)
  overshoot     observer: largest excursion of the estimate beyond the true disturbance after
                the step, in % of the step size (mean over the steps)
A "step" is the true disturbance moving between its two plateaus (|f| > half its maximum):
the Coulomb term switching sign at a velocity reversal, directly or through a stuck phase.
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
    """Sample indices where the truth moves from one plateau to the other (|value| > fraction * max|value|),
    taken at its midpoint crossing: a Coulomb step, or a smooth pass through a stuck phase."""
    level = fraction * np.max(np.abs(truth)) if truth.size else 0.0
    if level <= 0.0:
        return []
    side = np.where(truth > level, 1, np.where(truth < -level, -1, 0))
    out, current, last_plateau = [], 0, 0
    for k, sd in enumerate(side):
        if sd != 0:
            if current and sd != current:
                mid = 0.5 * (truth[last_plateau] + truth[k])
                crossing = last_plateau + int(np.argmax((truth[last_plateau:k + 1] - mid) * sd >= 0))
                out.append((last_plateau, crossing, k))
            current, last_plateau = sd, k
    return out


def observer_response(t, truth, estimate, level=0.9):
    """Response time and overshoot (%) of the estimate after each plateau-to-plateau move of the truth."""
    moves = transitions(truth)
    responses, overshoots = [], []
    for n, (before, crossing, after) in enumerate(moves):
        end = moves[n + 1][0] + 1 if n + 1 < len(moves) else len(t)
        size = truth[after] - truth[before]
        direction = math.copysign(1.0, size)
        progress = (estimate[crossing:end] - truth[before]) * direction
        reached = np.flatnonzero(progress >= level * abs(size))
        if reached.size:
            responses.append(t[crossing + reached[0]] - t[crossing])
        excess = (estimate[after:end] - truth[after:end]) * direction
        overshoots.append(max(0.0, float(np.max(excess))) / abs(size) * 100.0 if excess.size else 0.0)
    mean = lambda xs: float(np.mean(xs)) if xs else math.nan  # noqa: E731
    return {"steps": len(moves), "response_time": mean(responses), "overshoot_percent": mean(overshoots)}


def observer(frame, analysis):
    """Per-joint observer metrics (empty when the run has no estimate or truth)."""
    if not analysis.get("estimate") or not analysis.get("disturbance"):
        return []
    truth, est = vector(frame, analysis["disturbance"]), vector(frame, analysis["estimate"])
    if not truth or not est:
        return []
    t = frame["time"].to_numpy()
    return [{"joint": j + 1, **observer_response(t, tr, es)} for j, (tr, es) in enumerate(zip(truth, est))]
