"""How exactly does the observer integrate?  ``python -m studies.observer_integration``.

A co-simulation run of the paper study (NDO-PD and NDO-NTSMC, h = 1 ms) gives the plant's state at
every communication point and the torque held over each step.  Each step is integrated again by
the plant's own model in ``FINE`` sub-steps, and along that trajectory the continuous observer,
d f_hat/dt = r M(q)^-1 (f - f_hat) with f the friction acting, is integrated exactly for the
sub-step means: the converged estimate.  Three integrations of one observer step are then fed
the co-simulation's samples (q, dq at the step's end, dq at its start, tau held) and compared
with it at every communication point (docs/equations.md §3):

  frozen   (7) with every input frozen at the end of the step, integrated exactly (before issue 15)
  euler    an explicit Euler step of (7) on the state at the start of the step
  momentum the step that runs: the estimate follows the mean disturbance of the momentum balance
"""
import argparse
import math
import sys
from pathlib import Path

import numpy as np

from cosim.description import config
from cosim.results.recorder import MemoryRecorder
from cosim.run import execution
from fmus.shared import arm, ndo, plant
from paper_analysis import metrics

ROOT = Path(__file__).resolve().parent.parent
FINE = 32
SCHEMES = ("frozen", "euler", "momentum")


def record(variant, stop, path=ROOT / "paper.json"):
    """The co-simulated run: time, q, dq, tau (held over each step), friction, as arrays."""
    system = config.load(path).system(variant, {"stop": stop})
    rec = MemoryRecorder()
    result = execution.Run(system).execute([rec])
    if result.error:
        raise result.error
    frame = rec.frame()
    stack = (lambda name: np.array(metrics.vector(frame, name)).T)  # noqa: E731
    params = system.components["observer"].parameters
    return (frame["time"].to_numpy(), stack("plant.q"), stack("plant.dq"), stack("controller.tau"),
            stack("plant.tau_f"), float(params.get("r", 250.0)), system.components["plant"].parameters)


def _decay(q, r, dt, p):
    """expm(-r M(q)^-1 dt) from the eigen-decomposition of the symmetric M."""
    lam, vec = np.linalg.eigh(np.array(arm.inertia(list(q), p)))
    return (vec * np.exp(-r * dt / lam)) @ vec.T


def converged(t, q, dq, tau, r, plant_parameters, p=arm.TABLE1, fine=FINE):
    """The continuous observer along the plant's trajectory, re-integrated in ``fine`` sub-steps per step."""
    eta = [plant_parameters.get(f"eta_v[{i}]", v) for i, v in enumerate(arm.FRICTION["eta_v"], 1)]
    mu = [plant_parameters.get(f"mu_c[{i}]", v) for i, v in enumerate(arm.FRICTION["mu_c"], 1)]
    h = float(t[1] - t[0])
    out, f_hat, deviation = np.zeros_like(q), np.zeros(2), 0.0
    friction = np.zeros(2)                        # the friction output before the first step: 0 at rest
    for k in range(len(t) - 1):
        qa, va = [float(x) for x in q[k]], [float(x) for x in dq[k]]
        held = [float(x) for x in tau[k]]
        for _ in range(fine):
            qb, vb, fb = plant.step(qa, va, held, h / fine, 1, p, eta, mu)
            mean_f = 0.5 * (friction + np.array(fb))
            f_hat = mean_f + _decay(0.5 * (np.array(qa) + qb), r, h / fine, p) @ (f_hat - mean_f)
            qa, va, friction = qb, vb, np.array(fb)
        deviation = max(deviation, float(np.max(np.abs(np.array(qa) - q[k + 1]))))
        out[k + 1] = f_hat
    return out, deviation


def schemes(t, q, dq, tau, r, p=arm.TABLE1):
    """The estimate at every communication point by each integration, from the co-simulation's samples."""
    h = float(t[1] - t[0])
    model = (lambda qq, vv: np.array(arm.coriolis(list(qq), list(vv), p)) + np.array(arm.gravity(list(qq), p)))  # noqa: E731
    z = {name: np.zeros(2) for name in SCHEMES}
    out = {name: np.zeros_like(q) for name in SCHEMES}
    for k in range(len(t) - 1):
        q0, v0, q1, v1, u = q[k], dq[k], q[k + 1], dq[k + 1], tau[k]
        b1 = model(q1, v1) - u - r * v1
        z["frozen"] = b1 + _decay(q1, r, h, p) @ (z["frozen"] - b1)
        b0 = model(q0, v0) - u - r * v0
        z["euler"] = z["euler"] + h * r * np.linalg.solve(np.array(arm.inertia(list(q0), p)), b0 - z["euler"])
        z["momentum"] = np.array(ndo.step(list(z["momentum"]), list(q1), list(v1), list(v0), list(u), h, 1, p, r))
        for name in SCHEMES:
            out[name][k + 1] = z[name] + r * v1
    return out


def study(variants=("NDO-PD", "NDO-NTSMC"), stop=10.0, fine=FINE):
    """Per variant and integration: the largest and the RMS deviation from the converged estimate, per joint."""
    result = {"fine": fine, "stop": stop, "variants": {}}
    for variant in variants:
        t, q, dq, tau, _, r, pp = record(variant, stop)
        reference, deviation = converged(t, q, dq, tau, r, pp, fine=fine)
        coarser, _ = converged(t, q, dq, tau, r, pp, fine=fine // 2)   # how far the converged estimate is converged
        rows = {}
        for name, est in schemes(t, q, dq, tau, r).items():
            d = est - reference
            worst = int(np.argmax(np.max(np.abs(d), axis=1)))
            rows[name] = {"max": np.max(np.abs(d), axis=0).tolist(), "rms": np.sqrt(np.mean(d ** 2, axis=0)).tolist(),
                          "at": float(t[worst])}
        result["variants"][variant] = {"h": float(t[1] - t[0]), "r": r, "plant_reintegration": deviation,
                                       "reference_convergence": float(np.max(np.abs(coarser - reference))),
                                       "reference_convergence_rms": float(np.sqrt(np.mean((coarser - reference) ** 2))),
                                       "schemes": rows}
    return result


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stop", type=float, default=10.0)
    args = p.parse_args(argv)
    result = study(stop=args.stop)
    for variant, data in result["variants"].items():
        print(f"{variant}: |f_hat - converged| [N.m], joints 1, 2 (re-integrated plant within "
              f"{data['plant_reintegration']:.1e} rad of the co-simulation; h/{result['fine']} and "
              f"h/{result['fine'] // 2} agree to {data['reference_convergence']:.1e} N.m)")
        for name, row in data["schemes"].items():
            print(f"  {name:9s} max {row['max'][0]:.3g}, {row['max'][1]:.3g} (at t = {row['at']:.3f} s)   "
                  f"rms {row['rms'][0]:.3g}, {row['rms'][1]:.3g}")
    return 0 if all(math.isfinite(v) for d in result["variants"].values() for r in d["schemes"].values()
                    for v in r["max"]) else 1


if __name__ == "__main__":
    from cosim.cli import leave_process

    leave_process(main())


LABELS = {"frozen": "(7), every input frozen at the step's end (before issue 15)",
          "euler": "explicit Euler on the start-of-step state", "momentum": "momentum balance (what runs)"}


def render(data):
    """The table of docs/equations.md §3."""
    lines = ["| run | integration of a step | max [N.m], joint 1, 2 | RMS [N.m], joint 1, 2 |", "| --- | --- | --- | --- |"]
    for variant, d in data["variants"].items():
        for name in SCHEMES:
            row = d["schemes"][name]
            lines.append(f"| {variant}, h = {d['h'] * 1e3:g} ms | {LABELS[name]} | {row['max'][0]:.2g}, {row['max'][1]:.2g} "
                         f"| {row['rms'][0]:.2g}, {row['rms'][1]:.2g} |")
    worst = max(d["reference_convergence"] for d in data["variants"].values())
    worst_rms = max(d["reference_convergence_rms"] for d in data["variants"].values())
    ratio = min(d["schemes"]["frozen"][k][j] / d["schemes"]["momentum"][k][j]
                for d in data["variants"].values() for k in ("max", "rms") for j in (0, 1))
    return "\n".join(lines + ["", f"Over {data['stop']:g} s. The momentum step's error is at least {ratio:.0f} times "
                              f"smaller than the frozen step's in every cell, and down to the resolution of the "
                              f"converged estimate itself, which moves by up to {worst:.1g} N.m ({worst_rms:.1g} N.m "
                              f"RMS) between h/{data['fine'] // 2} and h/{data['fine']}, where a friction jump falls "
                              f"inside a sub-step. This is the integration that runs."])
