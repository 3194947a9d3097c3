"""Ensembles over perturbed initial states (paper_analysis/ensemble.py): a chaotic result is a distribution.

The master's --ensemble runs the perturbed runs through cosim.sweep; here 4 runs per variant of
0.3 s, in this process.  A sampled switching law spreads its torque variation by percents within
that time from a relative perturbation of 2e-9 of q(0), while the Lipschitz PD law moves by 1e-9.
"""
import csv
import json
from pathlib import Path

import matplotlib.image
import pandas as pd
import pytest

from cosim import master
from cosim.description import config
from cosim.errors import ConfigError
from paper_analysis import ensemble, figures

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ensemble_run(tmp_path_factory):
    """The master with --ensemble 4, its figures on: the ensemble's figure is drawn, Figures 3-6 are not (half of
    the command's time; test_cli_paper.py checks that the master draws them)."""
    folder = tmp_path_factory.mktemp("ensemble")
    data = json.loads((ROOT / "paper.json").read_text())
    data["analysis"]["from_time"] = 0.1
    (folder / "paper.json").write_text(json.dumps(data))
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(figures, "all_figures", lambda runs, analysis, folder: [])
        code = master.main([str(folder / "paper.json"), "-o", str(folder / "out"), "--stop", "0.3", "--ensemble",
                            "4", "--serial", "-q"])
    with open(folder / "out" / "ensemble.csv", newline="") as fh:
        return code, folder / "out", {(r["variant"], r["joint"], r["metric"]): r for r in csv.DictReader(fh)}


def width(row):
    return (float(row["p90"]) - float(row["p10"])) / float(row["median"])


def test_master_ensemble_gives_a_band_per_variant_joint_and_metric(ensemble_run):
    code, out, rows = ensemble_run
    assert code == 0
    assert len(rows) == 3 * 2 * 2 and all(r["runs"] == "4" and r["failed"] == "0" for r in rows.values())
    for j in "12":
        assert width(rows["NDO-PD", j, "rms"]) < 1e-6 and width(rows["NDO-PD", j, "torque_tv"]) < 1e-6
        for variant in ("NDO-NTSMC", "NTSMC"):
            assert width(rows[variant, j, "torque_tv"]) > 1e-3      # chaotic: percents from 1e-9
    with open(out / "ensemble" / "runs.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 12
    assert matplotlib.image.imread(out / "ensemble.png").std() > 0.01      # a drawn figure, not a blank canvas


def test_quantiles_and_separation_of_bands():
    plan = type("Plan", (), {"sweep": type("S", (), {"variants": ["a", "b"]})(), "joints": 1})()
    frame = pd.DataFrame({"variant": ["a"] * 11 + ["b"] * 11, "status": ["ok"] * 21 + ["failed"],
                          "rms[1]": [float(v) for v in range(11)] + [20.0 + v for v in range(11)]})
    a, b = ensemble.summary(frame, plan, ("rms",))
    assert (a["median"], a["p10"], a["p90"], a["failed"]) == (5.0, 1.0, 9.0, 0)
    assert (b["runs"], b["failed"], b["median"]) == (11, 1, 24.5)    # the failed run is left out
    assert ensemble.separated(a, b) and not ensemble.separated(a, {**a, "p10": 8.0, "p90": 30.0})
    assert ensemble.band(a, 2) == "5.0e+00 [1.0e+00, 9.0e+00]"


def test_a_perturbed_parameter_the_description_does_not_give_is_a_config_error(tmp_path):
    data = json.loads((ROOT / "paper.json").read_text())
    data["analysis"]["ensemble"]["perturb"] = ["plant.dq1"]
    (tmp_path / "p.json").write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=r"perturb\[0\]: 'plant.dq1' has no value"):
        ensemble.make_sweep(config.load(tmp_path / "p.json"), 4)


def test_the_paper_perturbs_each_initial_angle_independently():
    sweep = ensemble.make_sweep(config.load(ROOT / "paper.json"))
    assert [a.targets for a in sweep.axes] == [["plant.q0[1]"], ["plant.q0[2]"]]
    assert all(a.mode == "scale" and a.distribution == ("uniform", [1 - 2e-9, 1 + 2e-9]) for a in sweep.axes)
    assert sweep.samples == 32 and sweep.variants == ["NDO-NTSMC", "NTSMC", "NDO-PD"]
