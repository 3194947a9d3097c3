"""Step convergence of the paper study: ``python -m studies.step_convergence [--stop 10]``.

Runs each variant with the communication step h0, h0/2, h0/4 and a reference at h0/16, compares
the joint angles on the common grid (every h0) and prints the error and the observed order
p = log2(e(h) / e(h/2)).  The error of a sampled-data loop with a zero-order hold is O(h).
"""
import argparse
import math
from pathlib import Path

import numpy as np

from cosim.description import config
from cosim.results.recorder import MemoryRecorder
from cosim.run import execution

ROOT = Path(__file__).resolve().parent.parent


def run(study, variant, step, stop, files=None):
    system = study.system(variant, {"step": step, "stop": stop})
    r = execution.Run(system, files)
    rec = MemoryRecorder()
    result = r.execute([rec])
    if result.error:
        raise result.error
    return rec.frame(), r.files


def angles(frame, every):
    q = frame[[c for c in frame.columns if c.startswith("plant.q[")]].to_numpy()
    return q[::every]


def study_table(path, h0=1e-3, levels=3, fine=16, stop=10.0, variants=None):
    study = config.load(path)
    rows = []
    for variant in variants or study.variant_names:
        ref, files = run(study, variant, h0 / fine, stop)
        q_ref = angles(ref, fine)
        errors = []
        for level in range(levels):
            div = 2 ** level
            frame, _ = run(study, variant, h0 / div, stop, files)
            errors.append(float(np.max(np.abs(angles(frame, div) - q_ref))))
        orders = [math.log2(a / b) if b > 0 else math.nan for a, b in zip(errors, errors[1:])]
        rows.append((variant, errors, orders))
    return rows


def measure(path, h0=1e-3, stop=10.0):
    """The study as data for studies/report.py."""
    rows = study_table(path, h0, stop=stop)
    return {"h0": h0, "fine": 16, "stop": stop,
            "rows": [{"variant": v, "errors": e, "orders": o} for v, e, o in rows]}


def render(data):
    """The README's table and what it says."""
    hs = [data["h0"] / 2 ** k for k in range(len(data["rows"][0]["errors"]))]
    lines = [f"`python -m studies.step_convergence` compares the joint angles with a run at h/{data['fine']}, over "
             f"{data['stop']:g} s:", "",
             "| variant | " + " | ".join(f"h = {h * 1e3:g} ms" for h in hs) + " | observed order |",
             "| --- |" + " --- |" * (len(hs) + 1)]
    for r in data["rows"]:
        orders = ", ".join(f"{o:.1f}" for o in r["orders"])
        lines.append(f"| {r['variant']} | " + " | ".join(f"{e:.2e} rad" for e in r["errors"]) + f" | {orders} |")
    pd = next(r for r in data["rows"] if r["variant"] == "NDO-PD")
    sliding = [e for r in data["rows"] if r["variant"] != "NDO-PD" for e in r["errors"]]
    lines += ["", f"With a zero-order hold the loop is first order in h, and the smooth NDO-PD loop shows it (orders "
              f"{', '.join(f'{o:.1f}' for o in pd['orders'])}).",
              f"The switching NTSMC laws converge only to their chattering band: their trajectories differ from the "
              f"fine run by {min(sliding):.1e} to {max(sliding):.1e} rad at every step, with no clean order, and "
              f"their RMS is a distribution (the ensemble above). The default h = {data['h0'] * 1e3:g} ms keeps the "
              f"NDO-PD trajectory within {pd['errors'][0]:.1e} rad of the converged one."]
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config", nargs="?", default=str(ROOT / "paper.json"))
    p.add_argument("--stop", type=float, default=10.0)
    p.add_argument("--h0", type=float, default=1e-3)
    p.add_argument("-v", "--variant", action="append")
    args = p.parse_args(argv)
    rows = study_table(args.config, args.h0, stop=args.stop, variants=args.variant)
    hs = [args.h0 / 2 ** k for k in range(3)]
    print(f"max |q_h - q_ref| over 0..{args.stop:g} s, reference h = {args.h0 / 16:g} s")
    print("| variant | " + " | ".join(f"h = {h:g} s" for h in hs) + " | order h->h/2 | order h/2->h/4 |")
    print("|---|" + "---|" * (len(hs) + 2))
    for variant, errors, orders in rows:
        print(f"| {variant} | " + " | ".join(f"{e:.3e}" for e in errors) + " | "
              + " | ".join(f"{o:.2f}" for o in orders) + " |")


if __name__ == "__main__":
    from cosim.cli import leave_process

    leave_process(main() or 0)
