"""Ensembles over perturbed initial states: a chaotic result is a distribution, not one number.

A sampled switching law (the paper's NTSMC, R4) is chaotic at the level of its chattering band:
a change of 1e-12 rad in q(0) moves its RMS by more than a decade.  The system description's
``analysis.ensemble`` names the parameters to perturb (e.g. the initial state ``plant.q0``); every
element is scaled by 1 + u, u uniform in [-relative, relative] and drawn independently, and the
runs go through cosim.sweep (a dask LocalCluster, an existing cluster, or in this process).  Each
metric is then reported as its median and 10-90 % band over the runs, and two results are
compared only where their bands separate.
"""
import dataclasses
import math
from pathlib import Path

import numpy as np

from cosim.errors import ConfigError
from cosim.results.analysis import select
from cosim.sweep.plan import Plan, make_plan
from cosim.sweep.results import RESULTS_FILE, read_results
from cosim.sweep.spec import Sweep, perturbation_axes
from cosim.sweep.study import run_plan

QUANTILES = (0.1, 0.5, 0.9)
DEFAULT_SAMPLES = 32
REPORTED = ("rms", "torque_tv")    # the metrics a chaotic law makes random


def settings(study):
    """The ``analysis.ensemble`` block of a system description (None when it has none)."""
    return (study.data.get("analysis") or {}).get("ensemble")


def make_sweep(study, samples=None, variants=None, experiment=None):
    """The ensemble as a sweep of the study: one random scale axis per perturbed element."""
    spec = settings(study)
    if not spec:
        raise ConfigError(f"{study.path}: $.analysis.ensemble is missing: name the parameters to perturb, e.g. "
                          f"\"ensemble\": {{\"perturb\": [\"plant.q0\"], \"relative\": 2e-9}}")
    variants = list(variants or study.variant_names)
    axes, problems = perturbation_axes(study.system(variants[0]), spec["perturb"], spec["relative"],
                                       "$.analysis.ensemble.perturb")
    if problems:
        raise ConfigError(f"{study.path}: {problems[0]}")
    analysis = select(study.data.get("analysis"), study.path)
    return Sweep(study.path.with_name(study.path.stem + "_ensemble.json"), f"{study.data.get('name', study.path.stem)}: "
                 f"ensemble", study.path, variants, dict(experiment or {}), analysis, axes,
                 int(samples or spec.get("samples", DEFAULT_SAMPLES)), int(spec.get("seed", 0)), study)


def run(study, out, executor, samples=None, variants=None, experiment=None, progress=True, plan=None):
    """Run the ensemble into out/runs.csv (resumable, as every sweep) and return (plan, outcome)."""
    plan = with_joints(plan or make_plan(make_sweep(study, samples, variants, experiment)))
    return plan, run_plan(plan, Path(out), executor(plan), progress=progress, log=lambda message: None)


@dataclasses.dataclass
class JointPlan(Plan):
    """A sweep plan as this package's tables and figures read it: with ``joints``, the number of
    joints its metric columns (rms[1], rms[2], ...) cover."""

    @property
    def joints(self):
        return sum(1 for c in self.metric_columns if c.startswith("rms["))


def with_joints(plan):
    """The plan as a JointPlan (the same fields)."""
    if isinstance(plan, JointPlan):
        return plan
    return JointPlan(**{f.name: getattr(plan, f.name) for f in dataclasses.fields(plan)})


def summary(frame, plan, names=REPORTED):
    """Per variant, joint and metric: runs, failures, the median and the 10-90 % band over the runs."""
    rows = []
    for variant in plan.sweep.variants:
        runs = frame[frame["variant"] == variant]
        ok = runs[runs["status"] == "ok"]
        for j in range(1, plan.joints + 1):
            for name in names:
                column = f"{name}[{j}]"
                if column not in frame:
                    continue
                values = ok[column].astype(float).to_numpy()
                p10, p50, p90 = np.quantile(values, QUANTILES) if values.size else (math.nan,) * 3
                rows.append({"variant": variant, "joint": j, "metric": name, "runs": len(runs),
                             "failed": int(len(runs) - len(ok)), "median": float(p50), "p10": float(p10),
                             "p90": float(p90)})
    return rows


def results(out, plan):
    """The ensemble's runs of this plan, from out/runs.csv."""
    frame = read_results(Path(out) / RESULTS_FILE)
    return frame[frame["run_id"].isin({r.run_id for r in plan.runs})]


def separated(a, b):
    """Whether two summary rows' 10-90 % bands do not overlap: only then is one smaller than the other."""
    return a["p90"] < b["p10"] or b["p90"] < a["p10"]


def band(row, digits=2):
    """'median [p10, p90]' of a summary row, in e-notation."""
    f = f"{{:.{digits - 1}e}}"
    return f"{f.format(row['median'])} [{f.format(row['p10'])}, {f.format(row['p90'])}]"

