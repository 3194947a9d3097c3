"""The metrics of the paper study's runs next to the paper's Table 2 (``analysis.paper_rms`` and
``analysis.paper_observer`` of paper.json, the one place its values are written): the rows of
metrics.csv and observer_steps.csv, and the printed table."""
import csv
import math

from cosim.results.output import atomic_write

from . import metrics


def observer_steps(frames, analysis):
    """{variant: metrics.observer_steps of its frame}: what ``rows`` and ``step_rows`` are made from."""
    return {variant: metrics.observer_steps(frame, analysis) for variant, frame in frames.items()}


def rows(frames, unfinished, analysis, steps=None):
    """metrics.csv: per variant and joint the tracking metrics, the paper's RMS and the relative
    difference, then the observer's metrics (from ``steps``, ``observer_steps(frames, analysis)``, if
    given); a run that did not finish is marked "unfinished"."""
    paper = analysis.get("paper_rms", {})
    out = []
    for variant, frame in frames.items():
        for m in metrics.run_metrics(frame, analysis, None if steps is None else steps[variant]):
            j = m.pop("joint")
            ref = paper.get(variant, [math.nan] * j)[j - 1] if j <= len(paper.get(variant, [])) else math.nan
            tracking = {k: m.pop(k) for k in metrics.TRACKING if k in m}
            out.append({"variant": variant, "joint": j, **tracking, "paper_rms": ref,
                        "rms_relative_difference": (tracking["rms"] - ref) / ref if ref == ref and ref else math.nan,
                        **m, **({"unfinished": unfinished[variant]} if variant in unfinished else {})})
    return out


def step_rows(steps):
    """observer_steps.csv: every step of the true disturbance with the estimate's response (``steps``:
    ``observer_steps``)."""
    return [{"variant": variant, **metrics.flat_step(r)} for variant, rows in steps.items() for r in rows]


def write_table(path, rows):
    """Rows of dicts as CSV, every key a column (atomic: never a truncated file)."""
    with atomic_write(path, newline="") as fh:
        keys = list(dict.fromkeys(k for r in rows for k in r))
        writer = csv.DictWriter(fh, keys, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def print_table(rows, analysis):
    """The tracking errors beside the paper's Table 2, then the observer's step responses."""
    start = analysis.get("from_time", 0.0)
    paper_obs = analysis.get("paper_observer", {})
    print(f"\nTracking error, eq. (34), t >= {start:g} s  (ours vs. the paper's Table 2)")
    print(f"  {'variant':12s} {'joint':>5s} {'RMS [rad]':>11s} {'paper':>8s} {'ours/paper':>10s} "
          f"{'max|e| [rad]':>12s} {'TV(tau) [N.m/s]':>15s}")
    for r in rows:
        ratio = r["rms"] / r["paper_rms"] if r["paper_rms"] == r["paper_rms"] and r["paper_rms"] else math.nan
        print(f"  {r['variant']:12s} {r['joint']:5d} {r['rms']:11.3e} {r['paper_rms']:8.4f} {ratio:10.3g} "
              f"{r['max_error']:12.3e} {r.get('torque_tv', math.nan):15.4g}")
    obs = [r for r in rows if "observer_steps" in r]
    if obs:
        print(f"\nObserver after each friction step (paper: {paper_obs.get('response_time', math.nan)} s, "
              f"{paper_obs.get('overshoot_percent', math.nan)} % overshoot); means over the settled steps, "
              f"each measured until the next change of the friction; chattering: not measurable, the estimate "
              f"overshoots by more than the step (observer_steps.csv gives each step's outcome)")
        print(f"  {'variant':12s} {'joint':>5s} {'steps':>5s} {'settled':>7s} {'chattering':>10s} {'t90 [s]':>8s} "
              f"{'t2% [s]':>8s} {'overshoot [%]':>13s} {'coupling [N.m]':>14s}")
        for r in obs:
            print(f"  {r['variant']:12s} {r['joint']:5d} {r['observer_steps']:5d} {r['observer_settled']:7d} "
                  f"{r['observer_chattering']:10d} {r['observer_response_time']:8.3f} {r['observer_settling_time']:8.3f} "
                  f"{r['observer_overshoot_percent']:13.2f} {r['observer_coupling']:14.3g}")
