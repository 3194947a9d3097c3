"""Step responses of an estimate to a disturbance that switches between two levels (Figure 3).

The textbook definitions (e.g. Ogata, Modern Control Engineering, sec. 5-3), per step of size d,
each against the truth f and in units of |d| (e = estimate - f):
  response_time  from the step until the estimate first covers RISE (90 %) of it: until
                 (f - estimate) sign(d) <= (1 - RISE) |d|  (ln 10 tau for a first-order response)
  settling_time  from the step until the estimate stays within BAND (2 %) of the truth,
                 |e| <= BAND |d|, for the rest of the window  (ln 50 tau for a first-order response)
  overshoot      largest excursion of the estimate beyond the truth once the truth has reached
                 its new level, max(e sign(d)) / |d| in %  (0 for a first-order response,
                 exp(-pi zeta / sqrt(1 - zeta^2)) for a second-order one)
  coupling       per other joint, the largest change of that joint's estimation error from just
                 before the step until that joint's own next change, if its estimate had settled:
                 what this step does to the others' estimates (through r M^-1)
Both times are measured against the same truth, so a settled step has reached 90 % first:
response_time <= settling_time.  Each step gets an ``outcome``, and its three measurements are
NaN exactly where the outcome says so:
  settled        all three are numbers
  not settled    the estimate is outside the band at the window's end: settling_time NaN
                 (response_time NaN too when the estimate never covered 90 %)
  no response    the estimate was within the band at the step already (a flip back and forth):
                 nothing to measure, all NaN
  chattering     the estimate goes beyond the truth by more than the step, overshoot > 100 %: it
                 is not following the step (no stable second-order response overshoots by 100 %;
                 a switching law's chattering does), so it is not measurable: all NaN
  incomplete     the end of the record cuts the window: not measured, all NaN
The summary counts the outcomes and averages each measurement over the settled steps only.
A step is a move of the truth between its two plateaus (beyond half its half-range from
mid-range), or from the first sample to the first plateau when the record starts in between
(a disturbance that switches on).  Its time origin is the truth's midpoint crossing, so a move
through a stuck phase (a ramp) is timed at its middle.  The window of a step runs from the
origin to the onset of the next change of the truth on any joint (the truth leaves the BAND of
that change's size around its plateau level), and at most ``horizon`` long.  A step whose window
the end of the record cuts is incomplete and not measured: nothing depends on the stop time.
"""
import math
from dataclasses import dataclass

import numpy as np

RISE, BAND = 0.9, 0.02
CHATTERING = 100.0     # %: an overshoot beyond this is not a step response (see above)
OUTCOMES = ("settled", "not settled", "no response", "chattering", "incomplete")


@dataclass
class Transition:
    before: float      # plateau level before
    after: float       # plateau level after
    onset: int         # first sample that left the band around the level before
    origin: int        # midpoint crossing
    first: int         # first sample on the new plateau
    final: bool        # both levels are fixed: later samples cannot change them

    @property
    def size(self):
        return self.after - self.before


def _plateau_runs(truth, fraction):
    """(side, first, last) of each run of samples beyond ``fraction`` of the half-range from the
    mid-range; runs on the same side with only mid-range samples between them are one run."""
    mid, half = 0.5 * (np.max(truth) + np.min(truth)), 0.5 * np.ptp(truth)
    side = np.where(truth > mid + fraction * half, 1, np.where(truth < mid - fraction * half, -1, 0))
    edges = np.flatnonzero(np.diff(side)) + 1
    runs = []
    for a, b in zip(np.r_[0, edges], np.r_[edges, side.size] - 1):
        s = int(side[a])
        if s == 0:
            continue
        if runs and runs[-1][0] == s:
            runs[-1] = (s, runs[-1][1], int(b))
        else:
            runs.append((s, int(a), int(b)))
    if runs and runs[0][1] > 0 and side[0] == 0:
        runs.insert(0, (0, 0, 0))     # the record starts between the plateaus
    return runs


def _level(t, truth, a, b, horizon):
    """Median of a plateau over its first ``horizon`` (or all of it), and whether it is final."""
    stop = min(b, int(np.searchsorted(t, t[a] + horizon, side="right")) - 1)
    return _median(truth[a:stop + 1]), b < truth.size - 1 or t[-1] >= t[a] + horizon


def _median(x):
    """``float(np.median(x))`` of a non-empty 1-D float array, computed as np.median computes it (the same
    partition, the mean of the middle one or two, NaN if any), without the numpy.ma that np.median imports
    (a tenth of the start-up of a short run, issue 26)."""
    n = x.size
    kth = [n // 2 - 1, n // 2] if n % 2 == 0 else [(n - 1) // 2]
    part = np.partition(x, kth + [-1])
    if np.isnan(part[-1]):
        return math.nan
    middle = [part[n // 2]] if n % 2 else [part[n // 2 - 1], part[n // 2]]
    return float(sum(middle, 0.0) / len(middle))         # np.mean: a sum from 0.0, then the division


def transitions(t, truth, horizon, band=BAND, fraction=0.5):
    """Every move of ``truth`` between its plateaus, in time order, and the onset of a change
    still in progress at the end of the record (or None)."""
    t, truth = np.asarray(t, float), np.asarray(truth, float)
    if truth.size == 0 or not np.ptp(truth) > 0.0:
        return [], None
    runs = _plateau_runs(truth, fraction)
    levels = [_level(t, truth, a, b, horizon) for _, a, b in runs]
    moves = []
    for (s0, a0, b0), (s1, a1, b1), (before, fixed0), (after, fixed1) in zip(runs, runs[1:], levels, levels[1:]):
        crossing = b0 + int(np.argmax((truth[b0:a1 + 1] - 0.5 * (before + after)) * s1 >= 0))
        moves.append(Transition(before, after, _left(truth, a0, crossing, before, band * abs(after - before)),
                                crossing, a1, fixed0 and fixed1))
    pending = None
    if moves and abs(truth[-1] - moves[-1].after) > band * abs(moves[-1].size):
        pending = _left(truth, runs[-1][1], truth.size, moves[-1].after, band * abs(moves[-1].size))
    return moves, pending


def _left(truth, a, b, level, tolerance):
    """The first sample of [a, b) after which the truth stays outside level +- tolerance."""
    inside = np.flatnonzero(np.abs(truth[a:b] - level) <= tolerance)
    return a + int(inside[-1]) + 1 if inside.size else a


def _first(mask):
    hits = np.flatnonzero(mask)
    return int(hits[0]) if hits.size else None


def steps(t, truths, estimates, horizon, band=BAND, rise=RISE):
    """Every step of every joint with its measurements: a list of dicts in time order.

    ``ended_by`` says what closed the window: ``"joint j"`` (the next change of joint j's
    disturbance), ``"horizon"``, or ``"end of run"`` (incomplete: not measured)."""
    t = np.asarray(t, float)
    truths = [np.asarray(x, float) for x in truths]
    estimates = [np.asarray(x, float) for x in estimates]
    errors = [e - x for e, x in zip(estimates, truths)]
    found = [transitions(t, x, horizon, band) for x in truths]
    onsets = [np.array([m.onset for m in ms] + ([pending] if pending is not None else []), int)
              for ms, pending in found]
    rows = []
    for j, (ms, _) in enumerate(found):
        for m in ms:
            ends = []
            for k, ks in enumerate(onsets):
                later = ks[ks > m.origin] if k == j else ks[ks > m.first]
                if later.size:
                    ends.append((int(later.min()), f"joint {k + 1}"))
            cap = _first(t >= t[m.origin] + horizon - 1e-9 * max(1.0, horizon))
            if cap is not None:
                ends.append((cap, "horizon"))
            end, ended_by = min(ends) if ends else (t.size, "end of run")
            # incomplete: a level not fixed yet, an empty window, or a change in progress at the end of the
            # record that began before the window's end (it may close the window once it completes)
            if not m.final or end <= m.origin or any(p is not None and p <= end for _, p in found):
                end, ended_by = t.size, "end of run"
            row = {"joint": j + 1, "time": float(t[m.origin]), "size": m.size, "window": float(t[end - 1] - t[m.origin]),
                   "ended_by": ended_by, "outcome": "incomplete", "response_time": math.nan,
                   "settling_time": math.nan, "overshoot_percent": math.nan, "coupling": {}}
            if ended_by != "end of run":
                row.update(_measure(t, m, end, estimates[j], errors[j], band, rise))
                row["coupling"] = {k + 1: c for k in range(len(truths)) if k != j
                                   for c in [_coupling(m, end, found[k][0], onsets[k], errors[k], band)] if c is not None}
            rows.append(row)
    return sorted(rows, key=lambda r: (r["time"], r["joint"]))


def _coupling(move, end, other_moves, other_onsets, error, band):
    """The largest change of another joint's estimation error while this step acts on it alone: from
    the sample before the step's onset to that joint's next change; None when its own estimate had
    not settled."""
    o = max(move.onset - 1, 0)
    last = [m for m in other_moves if m.origin <= o]
    if not last or abs(error[o]) > band * abs(last[-1].size):
        return None
    later = other_onsets[other_onsets > o]
    stop = min(end, int(later.min())) if later.size else end
    return float(np.max(np.abs(error[o:stop] - error[o])))


def _measure(t, move, end, estimate, error, band, rise):
    """The outcome of one complete step and, where it is measurable, its three measurements."""
    size, o = move.size, move.origin
    if abs(error[o]) <= band * abs(size):    # the estimate is there already (a flip back and forth): no response
        return {"outcome": "no response"}
    ahead = error[o:end] * math.copysign(1.0, size)     # > 0: beyond the truth, < 0: short of it
    excess = ahead[move.first - o:]
    overshoot = max(0.0, float(np.max(excess))) / abs(size) * 100.0 if excess.size else math.nan
    if overshoot > CHATTERING:
        return {"outcome": "chattering"}
    reached = _first(ahead >= -(1.0 - rise) * abs(size))
    outside = np.flatnonzero(np.abs(ahead) > band * abs(size))
    settled = outside.size == 0 or outside[-1] < end - o - 1
    settle = 0 if outside.size == 0 else int(outside[-1]) + 1
    return {"outcome": "settled" if settled else "not settled",
            "response_time": float(t[o + reached] - t[o]) if reached is not None else math.nan,
            "settling_time": float(t[o + settle] - t[o]) if settled else math.nan,
            "overshoot_percent": overshoot}


def summary(rows, joints):
    """Per joint: complete steps, settled steps, steps not measurable because the estimate chatters,
    the means over the settled steps, and the largest coupling into this joint's estimate from the
    other joints' steps."""
    out = []
    for j in range(1, joints + 1):
        mine = [r for r in rows if r["joint"] == j and r["outcome"] != "incomplete"]
        settled = [r for r in mine if r["outcome"] == "settled"]
        into = [r["coupling"][j] for r in rows if j in r["coupling"]]
        mean = (lambda key: float(np.mean([r[key] for r in settled])) if settled else math.nan)  # noqa: E731
        out.append({"steps": len(mine), "settled": len(settled),
                    "chattering": sum(r["outcome"] == "chattering" for r in mine),
                    "response_time": mean("response_time"), "settling_time": mean("settling_time"),
                    "overshoot_percent": mean("overshoot_percent"), "coupling": max(into) if into else math.nan})
    return out
