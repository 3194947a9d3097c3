"""A sweep's replicates (``"replicates"`` in the sweep file): an ensemble of perturbed runs at every grid point,
drawn as the master's --ensemble draws them, and the sweep figure's median and 10-90 % band over them."""
import json
from pathlib import Path

import numpy as np
import pytest

from cosim import sweep
from cosim.description import config
from cosim.errors import ConfigError
from paper_analysis import ensemble, sweep_figures

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "paper.json"
REPLICATES = {"samples": 4, "perturb": ["plant.q0"], "relative": 2e-9, "seed": 1}


def plan_of(folder, **spec):
    spec = {"system": str(PAPER), "experiment": {"stop": 0.3}, "analysis": {"from_time": 0.1}, **spec}
    path = Path(folder) / "sweep.json"
    path.write_text(json.dumps(spec))
    return sweep.make_plan(sweep.load(path))


def test_every_grid_point_gets_the_ensembles_perturbations(tmp_path):
    """3 values of r x 4 replicates: at every value the 4 runs scale q0[1] and q0[2] by the factors that paper.json's
    ensemble with the same seed and relative draws (one per element, each within 1 +- relative)."""
    plan = plan_of(tmp_path, variants=["NDO-PD"], parameters={"observer.r": {"grid": [25, 250, 1000]}},
                   replicates=REPLICATES)
    assert len(plan.runs) == 12 and plan.sweep.replicates == 4
    reference = sweep.make_plan(ensemble.make_sweep(config.load(PAPER), 4, ["NDO-PD"], {"stop": 0.3}))
    expected = [r.parameters["plant"] for r in reference.runs]
    nominal = config.load(PAPER).system("NDO-PD").components["plant"].parameters
    for r_value in (25, 250, 1000):
        runs = [r for r in plan.runs if r.point["observer.r"] == r_value]
        assert [r.parameters["plant"] for r in runs] == expected
        assert [r.parameters["observer"] for r in runs] == [{"r": float(r_value)}] * 4
    for q in expected:
        factors = [q[f"q0[{j}]"] / nominal[f"q0[{j}]"] for j in (1, 2)]
        assert all(abs(f - 1.0) <= 2e-9 * (1 + 1e-12) for f in factors) and factors[0] != factors[1]
    assert len({r.run_id for r in plan.runs}) == 12


@pytest.mark.parametrize("spec, expected", [
    ({"parameters": {"observer.r": {"grid": [25]}}, "replicates": {**REPLICATES, "perturb": ["plant.dq1"]}},
     "$.replicates.perturb[0]: 'plant.dq1' has no value in the system description"),
    ({"samples": 2, "parameters": {"observer.r": {"random": {"uniform": [25, 250]}}}, "replicates": REPLICATES},
     "$.replicates: a sweep with random axes samples already"),
    ({"parameters": {"observer.r": {"grid": [25]}}, "replicates": {"samples": 4, "perturb": ["plant.q0"]}},
     "relative"),
])
def test_bad_replicates_are_reported_with_their_place(tmp_path, spec, expected):
    with pytest.raises(ConfigError) as info:
        plan_of(tmp_path, variants=["NDO-PD"], **spec)
    assert expected in info.value.report()


def test_the_figure_shows_every_replicate_with_the_median_and_the_10_90_band(tmp_path, monkeypatch):
    plan = plan_of(tmp_path, variants=["NDO-NTSMC"], parameters={"observer.r": {"grid": [25, 250]}},
                   replicates={**REPLICATES, "samples": 10})
    import pandas as pd

    rng = np.random.default_rng(3)
    frame = pd.DataFrame([{"run_id": r.run_id, "variant": r.variant, **r.point, "sample": r.sample, "status": "ok",
                           **{c: float(rng.lognormal(-7, 1)) for c in plan.metric_columns}} for r in plan.runs])
    kept = []
    monkeypatch.setattr(sweep_figures, "_save", lambda fig, path: kept.append(fig) or Path(path))
    made = sweep_figures.all_figures(ensemble.with_joints(plan), frame, tmp_path)
    assert [p.name for p in made] == ["observer.r.png"]              # no figure per perturbed element
    ax = kept[0].axes[0]                                              # joint 1, RMS
    groups = [frame.loc[frame["observer.r"] == v, "rms[1]"].to_numpy() for v in (25.0, 250.0)]
    dots, median = ax.get_lines()[:2]
    assert sorted(dots.get_ydata()) == sorted(np.concatenate(groups))
    assert list(median.get_ydata()) == [np.median(g) for g in groups]
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    for g in groups:
        for q in np.quantile(g, (0.1, 0.9)):
            assert np.isclose(band, q).any()
    assert "10 replicates per point" in kept[0].axes[1].get_title()


def test_a_replicated_sweep_runs_and_its_replicates_differ(tmp_path):
    """Two replicates at one grid point run as two runs of their own (sample 0 and 1) whose perturbation reaches the
    plant: their RMS differ."""
    plan = plan_of(tmp_path, variants=["NDO-NTSMC"], parameters={"observer.r": {"grid": [250]}},
                   replicates={**REPLICATES, "samples": 2})
    sweep.run_plan(plan, tmp_path / "out", sweep.SerialExecutor(plan), progress=False, log=lambda message: None)
    from cosim.sweep.results import read_results

    rows = read_results(tmp_path / "out" / "runs.csv")
    assert list(rows["status"]) == ["ok", "ok"] and list(rows["sample"]) == [0, 1]
    assert rows["rms[1]"].iloc[0] != rows["rms[1]"].iloc[1]
