"""How each resolution of the paper's ambiguities moves the Table 2 numbers.

``python -m studies.ambiguities [--stop 10] [--out docs/ambiguities.md]`` runs the independent
reference loop (studies/reference.py, which agrees with the co-simulation to ~1e-9 rad where
the law is Lipschitz) once per choice and prints a markdown table of RMS (34) per controller
and joint, t >= 2 s, plus the torque chattering (total variation per second).
"""
import argparse
import math
import sys
import time

import numpy as np

from . import reference

VARIANTS = ("NDO-NTSMC", "NTSMC", "NDO-PD")
PAPER = {"NDO-NTSMC": (0.0049, 0.0017), "NTSMC": (0.0677, 0.0545), "NDO-PD": (0.0236, 0.0149)}

#: (label, variants it affects, keyword arguments of reference.simulate)
CHOICES = [
    ("baseline: what runs (paper.json)", VARIANTS, {}),
    ("R6 Coriolis vector as printed", VARIANTS, {"coriolis": "printed"}),
    ("R9 friction sign as printed in (1): friction aids motion", VARIANTS, {"friction_sign": +1}),
    ("R11 Gamma with chi2 |dq| (as in (30))", VARIANTS[:2], {"gamma_form": "norm"}),
    ("R4 u2_eps = 0.1", VARIANTS[:2], {"controller": {"u2_eps": 0.1}}),
    ("R4 u2_eps = 1e-5", VARIANTS[:2], {"controller": {"u2_eps": 1e-5}}),
    ("R4 boundary layer u2_phi = 0.01 rad", VARIANTS[:2], {"controller": {"u2_phi": 0.01}}),
    ("R4 boundary layer u2_phi = 0.05 rad", VARIANTS[:2], {"controller": {"u2_phi": 0.05}}),
    ("R8 NDO-PD + gravity compensation", VARIANTS[2:], {"controller": {"pd_compensation": 1}}),
    ("R8 NDO-PD + full model compensation", VARIANTS[2:], {"controller": {"pd_compensation": 2}}),
    ("R1 sliding surface with e as printed (22)", VARIANTS[:2], {"surface": "printed"}),
]


def metrics(out, from_time=2.0):
    window = out["time"] >= from_time - 1e-12
    e = (out["q"] - out["qd"])[window]
    tau = out["tau"][window]
    duration = out["time"][window][-1] - out["time"][window][0]
    finite = np.all(np.isfinite(out["q"]))
    rms = np.sqrt(np.mean(e ** 2, axis=0)) if finite else np.full(2, math.nan)
    tv = np.sum(np.abs(np.diff(tau, axis=0)), axis=0) / duration if finite else np.full(2, math.nan)
    return rms, tv


def run_all(stop):
    results = {}
    for label, variants, kwargs in CHOICES:
        for v in variants:
            t0 = time.perf_counter()
            try:
                with np.errstate(all="ignore"):
                    results[label, v] = metrics(reference.simulate(v, stop=stop, **kwargs))
            except FloatingPointError as exc:  # a printed form may make the loop diverge: record it, go on
                results[label, v] = (str(exc).replace("the loop ", ""), None)
            print(f"  {label} / {v}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return results


def table(results):
    head = "| choice | " + " | ".join(f"{v} RMS q1, q2 [rad] | {v} TV(tau) [N.m/s]" for v in VARIANTS) + " |"
    lines = [head, "|---|" + "---|---|" * len(VARIANTS)]
    lines.append("| paper, Table 2 | " + " | ".join(f"{PAPER[v][0]:.4f}, {PAPER[v][1]:.4f} | -" for v in VARIANTS) + " |")
    for label, _, _ in CHOICES:
        cells = []
        for v in VARIANTS:
            if (label, v) not in results:
                cells += ["(no effect)", ""]
                continue
            rms, tv = results[label, v]
            if tv is None:
                cells += [rms, ""]
            elif not np.all(np.isfinite(rms)):
                cells += ["diverges", ""]
            else:
                cells += [f"{rms[0]:.2e}, {rms[1]:.2e}", f"{tv[0]:.3g}, {tv[1]:.3g}"]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stop", type=float, default=10.0)
    args = p.parse_args(argv)
    print(table(run_all(args.stop)))


if __name__ == "__main__":
    main()
