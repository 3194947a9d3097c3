"""The paper's figures: one colour per controller in every figure (paper_analysis/style.py), and a Figure 4 that
compares the controllers (one panel each, a shared torque scale per joint, the chattering stated), checked on
synthetic runs with known values."""
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from paper_analysis import figures, metrics, style, sweep_figures

ANALYSIS = {"position": "p.q", "reference": "r.qd", "torque": "c.tau", "from_time": 2.0}
H = 1e-3


@pytest.fixture
def drawn(monkeypatch):
    """The figures the functions draw, kept open instead of saved: [figure, ...]."""
    kept = []
    for module in (figures, sweep_figures):
        monkeypatch.setattr(module, "_save", lambda fig, path: kept.append(fig) or Path(path))
    return kept


def run(t, tau):
    """A synthetic 1-joint run: the position tracks a sine with a small error, the torque is ``tau``."""
    return pd.DataFrame({"time": t, "p.q[1]": np.sin(t) + 1e-3, "r.qd[1]": np.sin(t), "c.tau[1]": tau})


def test_a_controller_keeps_its_colour_whatever_the_other_variants():
    alone = style.colors(["NDO-PD"])
    assert alone["NDO-PD"] == style.CONTROLLERS["NDO-PD"] == style.colors(["NDO-NTSMC", "NDO-PD"])["NDO-PD"]
    mixed = style.colors(["mine", "NTSMC", "yours"])
    assert mixed["NTSMC"] == style.CONTROLLERS["NTSMC"]
    assert len({mixed["mine"], mixed["yours"], *style.CONTROLLERS.values()}) == 5    # the others are told apart


def test_figure_6_and_the_sweep_figure_draw_a_controller_in_the_same_colour(drawn, tmp_path):
    """NDO-PD was red in the sweep figure (second of its variants) and green in Figures 3-6 (third)."""
    t = np.arange(0.0, 3.0, H)
    figures.errors({v: run(t, np.sin(t)) for v in ("NDO-NTSMC", "NTSMC", "NDO-PD")}, ANALYSIS, tmp_path / "f6.png")

    class Plan:   # what sweep_figures.axis_figure reads of a plan
        joints, units, nominal = 1, {}, {}
        sweep = type("S", (), {"name": "s", "variants": ["NDO-NTSMC", "NDO-PD"], "axes": [], "replicates": 0})

    axis = type("A", (), {"name": "observer.r", "kind": "grid", "label": "r", "mode": "set", "log": False,
                          "replicate": False})()
    frame = pd.DataFrame([{"variant": v, "observer.r": r, "status": "ok", "rms[1]": 1e-3 * r, "torque_tv[1]": 1.0}
                          for v in Plan.sweep.variants for r in (25.0, 250.0)])
    sweep_figures.axis_figure(Plan, frame, axis, tmp_path / "r.png")
    seen = [{line.get_label(): line.get_color() for ax in fig.axes for line in ax.get_lines()
             if not line.get_label().startswith("_")} for fig in drawn]
    assert seen[0]["NDO-PD"] == seen[1]["NDO-PD"] == style.CONTROLLERS["NDO-PD"]
    assert seen[0]["NDO-NTSMC"] == seen[1]["NDO-NTSMC"] == style.CONTROLLERS["NDO-NTSMC"]


def test_figure_4_gives_each_controller_a_panel_on_a_shared_scale_and_states_its_chattering(drawn, tmp_path):
    """A smooth law and a law that chatters +-A at the sample rate around the same torque: each has its panel, the
    row shares one y-range, and the panel states TV as metrics.csv has it and the ripple A about the moving mean."""
    t = np.arange(0.0, 4.0, H)
    smooth = 5.0 * np.sin(t)
    chatter = smooth + 30.0 * (-1.0) ** np.arange(t.size)
    runs = {"NDO-PD": run(t, smooth), "NTSMC": run(t, chatter)}
    figures.torques(runs, ANALYSIS, tmp_path / "fig4.png")
    fig, = drawn
    panels = [ax for ax in fig.axes if ax.get_title(loc="left")]
    assert len(fig.axes) == 3 and len(panels) == 2                  # a panel per controller, and the zoom
    assert len({ax.get_ylim() for ax in fig.axes}) == 1              # one torque scale for the joint
    for ax, (variant, frame) in zip(panels, runs.items()):
        tv = metrics.tracking(frame, ANALYSIS)[0]["torque_tv"]
        assert ax.get_title(loc="left").startswith(f"{variant}: TV {tv:.3g} N.m/s")
    ripple = [float(ax.get_title(loc="left").split("ripple ")[1].split(" ")[0]) for ax in panels]
    assert ripple[0] == pytest.approx(0.0, abs=0.01) and ripple[1] == pytest.approx(30.0, rel=1e-2)
    assert math.isclose(metrics.tracking(runs["NTSMC"], ANALYSIS)[0]["torque_tv"], 60.0 / H, rel_tol=1e-2)


def test_a_tall_figure_4_keeps_its_panel_titles_below_the_figure_title(monkeypatch, tmp_path):
    """Six joints (the PUMA 560): the top panels' titles stay TITLE_GAP below the figure's title (they touched it)."""
    kept = []
    monkeypatch.setattr(figures.plt, "close", kept.append)
    t = np.arange(0.0, 3.0, H)
    frame = pd.DataFrame({"time": t, **{f"c.tau[{j}]": np.sin(j * t) for j in range(1, 7)}})
    figures.torques({v: frame for v in ("NDO-NTSMC", "NTSMC", "NDO-PD")}, ANALYSIS, tmp_path / "fig4.png")
    fig, = kept
    titles = max(ax._left_title.get_window_extent().y1 for ax in fig.axes if ax.get_title(loc="left"))
    assert (fig._suptitle.get_window_extent().y0 - titles) / fig.dpi >= figures.TITLE_GAP - 1e-6
