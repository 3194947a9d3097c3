"""Figures of a sweep: the metrics of eq. (34) against each swept parameter, per controller (PNG).

  <axis>.png        per joint: RMS tracking error (and torque total variation, a chattering
                    measure) against the axis; a grid axis shows the median over the other axes
                    with a min-max band, or, when the sweep has replicates (an ensemble per grid
                    point), every replicate as a dot with the median and the 10-90 % band; a random
                    axis every run as a dot; failed runs are marked x along the top; the dotted
                    line is the nominal value
  distribution.png  (random axes) empirical CDF of the RMS error over the sampled plants
  map.png           (exactly two grid axes) the RMS error over the grid, per controller and joint
"""
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

from cosim.results.output import atomic_write  # noqa: E402

from .style import STYLE, colors  # noqa: E402

BAND = (0.1, 0.9)     # the quantiles of the band over a grid point's replicates
METRICS = {"rms": "RMS error, eq. (34) [rad]", "torque_tv": "torque variation TV($\\tau$) [N.m/s]"}


def label(plan, axis):
    unit = plan.units.get(axis.name, "")
    if axis.label:
        return axis.label
    if axis.mode == "scale":
        return f"{axis.name} (x nominal {', '.join(axis.targets)})"
    return f"{axis.name} [{unit}]" if unit else axis.name


def _slug(name):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "axis"


def _save(fig, path):
    with atomic_write(path, "wb") as fh:   # never a truncated PNG under its name
        fig.savefig(fh, format="png")
    plt.close(fig)
    return path


def _legend(fig, axes):
    """One legend for the figure, below the panels."""
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=len(handles), frameon=False, markerscale=2)


def axis_figure(plan, frame, axis, path):
    """Metrics against one axis, per variant and joint."""
    kinds = [k for k in METRICS if f"{k}[1]" in frame.columns]
    joints, replicates = plan.joints, plan.sweep.replicates
    ok = frame[frame["status"] == "ok"]
    failed = frame[frame["status"] != "ok"]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(joints, len(kinds), figsize=(5.2 * len(kinds), 3.0 * joints + 0.6), squeeze=False,
                                 sharex=True, layout="constrained")
        fig.suptitle(f"{plan.sweep.name}\nmetrics against {axis.name}"
                     + (f"  ({len(failed)} failed run(s), marked x)" if len(failed) else ""), fontsize=10)
        for variant, color in colors(plan.sweep.variants).items():
            rows = ok[ok["variant"] == variant]
            for j in range(joints):
                for k, kind in enumerate(kinds):
                    ax = axes[j, k]
                    x, y = rows[axis.name].to_numpy(float), rows[f"{kind}[{j + 1}]"].to_numpy(float)
                    if axis.kind == "random":
                        ax.plot(x, y, ".", ms=4, alpha=0.6, color=color, label=variant)
                    elif len(x):
                        xs = np.unique(x)
                        groups = [y[x == v] for v in xs]
                        if replicates:
                            ax.plot(x, y, ".", ms=2.5, alpha=0.45, color=color)
                        ax.plot(xs, [np.median(g) for g in groups], "o-", ms=3.5, lw=1.2, color=color, label=variant)
                        if max(len(g) for g in groups) > 1:
                            low, high = zip(*[np.quantile(g, BAND) if replicates else (g.min(), g.max()) for g in groups])
                            ax.fill_between(xs, low, high, color=color, alpha=0.2 if replicates else 0.15, lw=0)
                    bad = failed[failed["variant"] == variant][axis.name].to_numpy(float)
                    if len(bad):
                        ax.plot(bad, np.full(len(bad), 0.97), "x", ms=6, color=color, transform=ax.get_xaxis_transform(),
                                clip_on=False)
        for j in range(joints):
            for k, kind in enumerate(kinds):
                ax = axes[j, k]
                if ax.has_data() and (ok[f"{kind}[{j + 1}]"].astype(float) > 0).any():
                    ax.set_yscale("log")
                if axis.log:
                    ax.set_xscale("log")
                nominal = plan.nominal.get(axis.name)
                if nominal is not None:
                    ax.axvline(nominal, color="0.4", ls=":", lw=1)
                ax.set_ylabel(f"joint {j + 1}: {METRICS[kind]}", fontsize=8)
        for ax in axes[-1]:
            ax.set_xlabel(label(plan, axis) + ("   (dotted: nominal)" if axis.name in plan.nominal else ""))
        _legend(fig, axes)
        studied = _studied(plan)
        if axis.kind == "grid" and replicates:
            others = "".join(f" and {a.name}" for a in studied if a is not axis)
            axes[0, -1].set_title(f"dots: {replicates} replicates per point; line: median over them{others}; "
                                  f"band: 10-90 %", fontsize=8)
        elif len(studied) > 1 and axis.kind == "grid":
            others = ", ".join(a.name for a in studied if a is not axis)
            axes[0, -1].set_title(f"line: median over {others}; band: min-max", fontsize=8)
        return _save(fig, path)


def distribution(plan, frame, path):
    """Empirical CDF of the RMS error per controller: the robustness answer of a Monte Carlo study."""
    ok = frame[frame["status"] == "ok"]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, plan.joints, figsize=(5.2 * plan.joints, 3.6), squeeze=False,
                                 layout="constrained")
        n = len(frame) // max(len(plan.sweep.variants), 1)
        fig.suptitle(f"{plan.sweep.name}\nRMS error over {n} sampled systems (seed {plan.sweep.seed})", fontsize=10)
        for variant, color in colors(plan.sweep.variants).items():
            all_rows = frame[frame["variant"] == variant]
            for j, ax in enumerate(axes[0]):
                y = np.sort(ok.loc[ok["variant"] == variant, f"rms[{j + 1}]"].to_numpy(float))
                if not len(y):
                    continue
                share = np.arange(1, len(y) + 1) / len(all_rows)   # failed runs never reach the top
                ax.step(y, share, where="post", color=color, lw=1.4,
                        label=f"{variant} (median {np.median(y):.2e})")
        for j, ax in enumerate(axes[0]):
            ax.set_xscale("log")
            ax.set_ylim(0, 1.02)
            ax.set_xlabel(f"joint {j + 1}: RMS error, eq. (34) [rad]")
            ax.set_ylabel("share of runs with RMS <= x")
            ax.legend(loc="lower right", fontsize=8)
        return _save(fig, path)


def grid_map(plan, frame, path):
    """RMS error over a two-axis grid: one panel per controller (columns) and joint (rows)."""
    a, b = plan.sweep.grid_axes
    variants = plan.sweep.variants
    ok = frame[frame["status"] == "ok"]
    values = ok[[f"rms[{j + 1}]" for j in range(plan.joints)]].to_numpy(float)
    positive = values[values > 0]
    if not positive.size:
        return None
    norm = LogNorm(vmin=positive.min(), vmax=positive.max())
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(plan.joints, len(variants), figsize=(3.8 * len(variants) + 1.2, 3.3 * plan.joints + 0.5),
                                 squeeze=False, layout="constrained")
        fig.suptitle(f"{plan.sweep.name}\nRMS error, eq. (34), over {a.name} x {b.name} (white: failed)", fontsize=10)
        for c, variant in enumerate(variants):
            rows = ok[ok["variant"] == variant]
            for j in range(plan.joints):
                grid = np.full((len(b.values), len(a.values)), np.nan)
                for _, r in rows.iterrows():
                    grid[b.values.index(r[b.name]) if r[b.name] in b.values else _near(b.values, r[b.name]),
                         a.values.index(r[a.name]) if r[a.name] in a.values else _near(a.values, r[a.name])] = \
                        r[f"rms[{j + 1}]"]
                ax = axes[j, c]
                image = ax.imshow(grid, origin="lower", aspect="auto", norm=norm, cmap="viridis")
                ax.set_xticks(range(len(a.values)), [f"{v:.3g}" for v in a.values], rotation=45, fontsize=7)
                ax.set_yticks(range(len(b.values)), [f"{v:.3g}" for v in b.values], fontsize=7)
                ax.grid(False)
                ax.set_title(f"{variant}, joint {j + 1}", fontsize=9)
                ax.set_xlabel(label(plan, a), fontsize=8)
                ax.set_ylabel(label(plan, b), fontsize=8)
        fig.colorbar(image, ax=axes, label="RMS error [rad]", shrink=0.9)
        return _save(fig, path)


def _studied(plan):
    """The axes a figure is about: all but the replicates' perturbations."""
    return [a for a in plan.sweep.axes if not a.replicate]


def _near(values, v):
    return int(np.argmin(np.abs(np.asarray(values, float) - float(v))))


def all_figures(plan, frame, folder):
    """Every figure the study allows; returns their paths."""
    if not plan.metric_columns or frame.empty:
        return []
    studied = _studied(plan)
    made = [axis_figure(plan, frame, axis, folder / f"{_slug(axis.name)}.png") for axis in studied]
    if any(a.kind == "random" for a in studied):
        made.append(distribution(plan, frame, folder / "distribution.png"))
    if len(plan.sweep.grid_axes) == 2 and not plan.sweep.random_axes:
        made.append(grid_map(plan, frame, folder / "map.png"))
    return [p for p in made if p]
