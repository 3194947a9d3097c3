"""The measurements behind the README's results and the docs' numbers (studies/report.py runs them).

  measure_study      one system description as python -m cosim.master runs it: metrics, observer
                     steps (with q2 at each), figures
  measure_ensembles  the ensembles over perturbed initial states of both studies, and their figures
  measure_theory     closed forms of the observer, r M(q)^-1, at the measured friction steps
  measure_reference  the co-simulation against the independent loop of studies/reference.py
  measure_chattering the switching laws' torque variation at h = 0.1 ms
"""
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
from scipy.linalg import expm

from cosim import master
from cosim.description import config
from cosim.results.recorder import read_csv
from cosim.sweep import DaskExecutor
from fmus.shared import arm
from paper_analysis import ensemble, metrics

from . import reference

FIGURES = ("fig3_observer.png", "fig4_torque.png", "fig5_tracking.png", "fig6_error.png")
SIMULTANEOUS = 0.05     # s: friction steps of two joints this close act together on the observer


def _master(path, out, *options):
    code = master.main([str(path), "-o", str(out), "-q", *options])
    if code:
        raise RuntimeError(f"python -m cosim.master {path.name} {' '.join(options)} exited with {code}")


def measure_study(path, figures):
    """The study as the master runs it; its figures are copied into ``figures``."""
    study = config.load(path)
    analysis = study.data["analysis"]
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        _master(path, out)
        figures.mkdir(parents=True, exist_ok=True)
        for name in FIGURES:
            shutil.copyfile(out / name, figures / name)
        result = {"study": path.name, "name": study.data.get("name", path.stem), "variants": {}}
        for variant in study.variant_names:
            result["variants"][variant] = variant_data(read_csv(out / f"{variant}.csv"), analysis)
    result["paper_rms"] = analysis.get("paper_rms", {})
    result["paper_observer"] = analysis.get("paper_observer", {})
    return result


def variant_data(frame, analysis):
    """One run's metrics per joint and its observer steps, each with q2 at the step."""
    q2 = metrics.vector(frame, analysis["position"])[1]
    found = metrics.observer_steps(frame, analysis)
    steps = [{**metrics.flat_step(r), "q2": float(q2[int(np.searchsorted(frame["time"], r["time"] - 1e-12))])}
             for r in found]
    return {"joints": [{k: v for k, v in m.items() if k != "joint"}
                       for m in metrics.run_metrics(frame, analysis, found)], "steps": steps}


def measure_ensembles(root, figures, samples=None):
    """Both studies' ensembles (paper.json, paper_boundary_layer.json): summary rows and ensemble.png."""
    result = {}
    for path, folder in ((root / "paper.json", figures), (root / "paper_boundary_layer.json", figures / "boundary_layer")):
        study = config.load(path)
        spec = ensemble.settings(study)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp)
            _master(path, out, "--ensemble", str(samples or spec["samples"]))
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(out / "ensemble.png", folder / "ensemble.png")
            rows = [{k: (float(v) if k in ("median", "p10", "p90") else int(v) if k in ("joint", "runs", "failed")
                         else v) for k, v in r.items()} for r in _csv(out / "ensemble.csv")]
        result[path.name] = {"samples": samples or spec["samples"], "perturb": spec["perturb"],
                             "relative": spec["relative"], "rows": rows}
    return result


def _csv(path):
    import csv

    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# --- closed forms of the observer ------------------------------------------------------------------
def _inertia(q2, p=arm.TABLE1):
    return np.array(arm.inertia([0.0, q2], p))


def response(q2, r, zeta0, horizon=1.0, dt=1e-4):
    """zeta(t) = expm(-r M(q2)^-1 t) zeta0 on a fine grid (frozen q: the observer's error dynamics, R12)."""
    lam, vec = np.linalg.eigh(_inertia(q2))
    t = np.arange(0.0, horizon, dt)
    modes = np.exp(-np.outer(t, r / lam))                    # (time, mode)
    return t, (modes * (vec.T @ zeta0)) @ vec.T


def step_theory(q2, r, sizes, j):
    """t90, 2 % settling time, overshoot (%) of joint j's estimate, and the peak coupling into each other joint
    whose friction stays, for friction steps ``sizes`` (per joint, simultaneous) at q2 with q frozen."""
    t, zeta = response(q2, r, np.array(sizes, float))
    d = sizes[j]
    progress = 1.0 - zeta[:, j] / d                           # f_hat = f - zeta
    outside = np.flatnonzero(np.abs(zeta[:, j]) > 0.02 * abs(d))
    return {"response_time": float(t[np.argmax(progress >= 0.9)]),
            "settling_time": float(t[outside[-1] + 1]) if outside.size else 0.0,
            "overshoot_percent": max(0.0, float(np.max(zeta[:, j] * -math.copysign(1.0, d)))) / abs(d) * 100.0,
            "coupling": {k + 1: float(np.max(np.abs(zeta[:, k]))) for k in range(len(sizes)) if k != j and not sizes[k]}}


def measure_theory(paper, r=250.0):
    """Eigenvalues of M over q2, the decay rates of r M^-1, and the theory of every measured step."""
    q2s = np.linspace(0.0, 2.0 * math.pi, 3601)
    lam = np.array([np.linalg.eigvalsh(_inertia(q2)) for q2 in q2s])
    det = np.array([np.linalg.det(_inertia(q2)) for q2 in q2s])
    kappa = (1.0 + math.sqrt(2.0)) * arm.TABLE1["m2"] * arm.TABLE1["l1"] * arm.TABLE1["l2"]
    out = {"r": r, "lambda_min": [float(lam[:, 0].min()), float(lam[:, 0].max())],
           "lambda_max": [float(lam[:, 1].min()), float(lam[:, 1].max())], "det": [float(det.min()), float(det.max())],
           "rate_slowest": r / float(lam[:, 1].max()), "rate_fastest": r / float(lam[:, 0].min()),
           "kappa": kappa, "dq2_bound": 2.0 * r / kappa, "settle_2pct_q2_0": math.log(50.0) * float(lam[:, 1].max()) / r,
           "rk4_step_limit": 2.785 * float(lam[:, 0].min()) / r,
           "extremes_at_q2": [float(q2s[np.argmin(lam[:, 0])]), float(q2s[np.argmax(lam[:, 1])])], "steps": {}}
    for variant, data in paper["variants"].items():
        steps = [s for s in data["steps"] if s["ended_by"] != "end of run"]
        rows = []
        for s in steps:
            sizes = [0.0] * 2
            for other in data["steps"]:
                if abs(other["time"] - s["time"]) <= SIMULTANEOUS:
                    sizes[other["joint"] - 1] = other["size"]
            sizes[s["joint"] - 1] = s["size"]
            slowest = float(np.linalg.eigvalsh(_inertia(s["q2"]))[1])
            rows.append({"time": s["time"], "joint": s["joint"], "q2": s["q2"], "sizes": sizes,
                         "settle_2pct_slowest": math.log(50.0) * slowest / r,
                         **step_theory(s["q2"], r, sizes, s["joint"] - 1)})
        out["steps"][variant] = rows
    return out


# --- the independent reference loop -----------------------------------------------------------------
REFERENCE_CASES = {   # name -> (variant, controller parameters)
    "NDO-PD": ("NDO-PD", {}),
    "NTSMC with a boundary layer of 0.05 rad (u2_eps = 0.1)": ("NTSMC", {"u2_phi": 0.05, "u2_eps": 0.1}),
    "NTSMC of paper_boundary_layer.json (0.5 rad)": ("NTSMC", {"u2_phi": 0.5, "u2_eps": 0.1}),
    "NDO-NTSMC of paper_boundary_layer.json": ("NDO-NTSMC", {"u2_phi": 0.5, "u2_eps": 0.1}),
}


def _compare(args):
    path, variant, controller, stop = args
    from cosim.results.recorder import MemoryRecorder
    from cosim.run import execution

    system = config.load(path).system(variant, {"stop": stop})
    system.components["controller"].parameters.update(controller)
    rec = MemoryRecorder()
    execution.Run(system).execute([rec])
    frame = rec.frame()
    ref = reference.simulate(variant, stop=stop, controller=controller)
    t, q = frame["time"].to_numpy(), frame[["plant.q[1]", "plant.q[2]"]].to_numpy()
    gap = np.max(np.abs(q - ref["q"]), axis=1)
    window = t >= 2.0 - 1e-12
    rms = lambda e: np.sqrt(np.mean(e[window] ** 2, axis=0)).tolist()  # noqa: E731
    apart = np.flatnonzero(gap > 1e-6)
    return {"max_1s": float(gap[t <= 1.0 + 1e-12].max()), "max": float(gap.max()),
            "apart_after": float(t[apart[0]]) if apart.size else None,
            "rms_cosim": rms(q - ref["qd"]), "rms_reference": rms(ref["q"] - ref["qd"])}


def measure_reference(path, stop=10.0):
    """Each case over ``stop`` in both implementations, run in parallel on a dask LocalCluster."""
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        futures = client.map(_compare, [(path, v, c, stop) for v, c in REFERENCE_CASES.values()], pure=False)
        return {"stop": stop, "cases": dict(zip(REFERENCE_CASES, client.gather(futures)))}


def measure_chattering(path, step=1e-4, samples=8, stop=None):
    """NDO-NTSMC and NTSMC at the step ``step``: the ensemble's torque variation (it grows like 1/h)."""
    study = config.load(path)
    variants = ["NDO-NTSMC", "NTSMC"]
    experiment = {"step": step, **({"stop": stop} if stop else {})}
    with tempfile.TemporaryDirectory() as tmp:
        plan, _ = ensemble.run(study, Path(tmp), DaskExecutor, samples, variants, experiment, progress=False)
        rows = ensemble.summary(ensemble.results(Path(tmp), plan), plan)
    return {"step": step, "samples": samples, "rows": rows}

