"""The paper's Figures 3-6 from recorded runs (PNG files)."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cosim.results.output import atomic_write  # noqa: E402

from .metrics import vector  # noqa: E402

COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
STYLE = {"figure.dpi": 110, "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
         "axes.spines.right": False, "legend.frameon": False, "font.size": 9}


def _joint_axes(n, title, rows=1):
    fig, axes = plt.subplots(rows * n if rows > 1 else n, 1, figsize=(8, 2.6 * n * rows), sharex=True,
                             squeeze=False)
    fig.suptitle(title, fontsize=11)
    return fig, axes[:, 0]


TITLE_GAP = 0.15      # inches between a figure's title and its top axes, at least


def _save(fig, path):
    fig.tight_layout()
    if fig._suptitle is not None:     # tight_layout lets a tall figure's top axes touch the title
        height = fig.get_figheight()
        gap = fig._suptitle.get_window_extent().y0 / fig.dpi - max(ax.get_position().y1 for ax in fig.axes) * height
        if gap < TITLE_GAP:
            fig.subplots_adjust(top=fig.subplotpars.top - (TITLE_GAP - gap) / height)
    with atomic_write(path, "wb") as fh:   # never a truncated PNG under its name
        fig.savefig(fh, format="png")
    plt.close(fig)
    return path


def observer(runs, analysis, path, zoom=(0.3, 0.7)):
    """Figure 3: observer estimate against the friction torque acting on each joint (right: a zoom on
    the first reversals, where one joint's friction step moves the other joint's estimate)."""
    frames = {v: f for v, f in runs.items() if any(c.startswith(analysis["estimate"] + "[") for c in f)}
    if not frames or not analysis.get("disturbance"):
        return None
    n = len(vector(next(iter(frames.values())), analysis["disturbance"]))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(n, 2, figsize=(11, 2.8 * n), squeeze=False, gridspec_kw={"width_ratios": [2, 1]})
        fig.suptitle("Figure 3 - disturbance observer: estimate vs. true friction torque (right: zoom)", fontsize=11)
        for variant, f in frames.items():
            c = list(runs).index(variant)          # each controller keeps its colour across the figures
            t = np.asarray(f["time"])
            sel = (t >= zoom[0]) & (t <= zoom[1])
            for j in range(n):
                truth, estimate = vector(f, analysis["disturbance"])[j], vector(f, analysis["estimate"])[j]
                for ax, keep in ((axes[j, 0], slice(None)), (axes[j, 1], sel)):
                    ax.plot(t[keep], truth[keep], color=COLORS[c], lw=1.0, alpha=0.45,
                            label=f"true friction ({variant})")
                    ax.plot(t[keep], estimate[keep], color=COLORS[c], lw=0.9, ls="--",
                            label=f"estimate $\\hat f$ ({variant})")
                axes[j, 0].set_ylabel(f"joint {j + 1} torque [N.m]")
        for j in range(n):
            axes[j, 0].axvspan(*zoom, color="0.85", alpha=0.5, lw=0)
            axes[j, 1].set_xlim(*zoom)
        axes[0, 0].legend(loc="upper right", ncol=2)
        axes[-1, 0].set_xlabel("time [s]")
        axes[-1, 1].set_xlabel("time [s]")
        return _save(fig, path)


def torques(runs, analysis, path, zoom=(2.3, 2.9)):
    """Figure 4: controller torques (left) and a zoom around the velocity reversal at t = 2.5 s (right)."""
    n = len(vector(next(iter(runs.values())), analysis["torque"]))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(n, 2, figsize=(11, 2.8 * n), squeeze=False, gridspec_kw={"width_ratios": [2, 1]})
        fig.suptitle("Figure 4 - controller output torque (right: zoom on the velocity reversal)", fontsize=11)
        for j in range(n):
            full, detail = axes[j]
            for c, (variant, f) in enumerate(runs.items()):
                tau = vector(f, analysis["torque"])[j]
                t = np.asarray(f["time"])
                full.plot(t, tau, color=COLORS[c], lw=0.6, alpha=0.85, label=variant)
                sel = (t >= zoom[0]) & (t <= zoom[1])
                detail.plot(t[sel], tau[sel], color=COLORS[c], lw=0.7, alpha=0.9)
            body = np.concatenate([vector(f, analysis["torque"])[j][np.asarray(f["time"]) > 0.5]
                                   for f in runs.values()])
            if not body.size:      # a run that ends before 0.5 s: its whole record
                body = np.concatenate([vector(f, analysis["torque"])[j] for f in runs.values()])
            lo, hi = np.percentile(body, [0.5, 99.5])
            pad = 0.15 * (hi - lo + 1e-9)
            full.set_ylim(lo - pad, hi + pad)
            detail.set_ylim(lo - pad, hi + pad)
            full.axvspan(*zoom, color="0.85", alpha=0.5, lw=0)
            full.set_ylabel(f"$\\tau_{j + 1}$ [N.m]")
            detail.set_xlim(*zoom)
        axes[0, 0].legend(loc="upper right", ncol=len(runs))
        axes[-1, 0].set_xlabel("time [s]  (y-range: 0.5-99.5 % of t > 0.5 s; the start-up transient is in the CSV)")
        axes[-1, 1].set_xlabel("time [s]")
        return _save(fig, path)


def tracking(runs, analysis, path):
    """Figure 5: (a) joint positions and (b) velocities against the reference."""
    first = next(iter(runs.values()))
    n = len(vector(first, analysis["position"]))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(n, 2, figsize=(11, 2.8 * n), sharex=True, squeeze=False)
        fig.suptitle("Figure 5 - trajectory tracking: (a) position, (b) velocity", fontsize=11)
        t0 = first["time"]
        for j in range(n):
            axes[j, 0].plot(t0, vector(first, analysis["reference"])[j], color="0.2", lw=1.4, label="reference")
            if analysis.get("reference_velocity"):
                axes[j, 1].plot(t0, vector(first, analysis["reference_velocity"])[j], color="0.2", lw=1.4,
                                label="reference")
            for c, (variant, f) in enumerate(runs.items()):
                axes[j, 0].plot(f["time"], vector(f, analysis["position"])[j], color=COLORS[c], lw=0.9,
                                ls="--", label=variant)
                if analysis.get("velocity"):
                    axes[j, 1].plot(f["time"], vector(f, analysis["velocity"])[j], color=COLORS[c], lw=0.9,
                                    ls="--", label=variant)
            axes[j, 0].set_ylabel(f"$q_{j + 1}$ [rad]")
            axes[j, 1].set_ylabel(f"$\\dot q_{j + 1}$ [rad/s]")
        axes[0, 0].legend(loc="upper right")
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        return _save(fig, path)


def errors(runs, analysis, path):
    """Figure 6: tracking error |e| per joint on a log scale (the controllers differ by decades)."""
    n = len(vector(next(iter(runs.values())), analysis["position"]))
    with plt.rc_context(STYLE):
        fig, axes = _joint_axes(n, "Figure 6 - tracking error $|e| = |q - q_d|$")
        for c, (variant, f) in enumerate(runs.items()):
            for j, ax in enumerate(axes):
                e = np.abs(vector(f, analysis["position"])[j] - vector(f, analysis["reference"])[j])
                ax.semilogy(f["time"], np.maximum(e, 1e-12), color=COLORS[c], lw=0.8, label=variant)
        for j, ax in enumerate(axes):
            ax.axvline(analysis.get("from_time", 0.0), color="0.5", ls=":", lw=1)
            ax.set_ylabel(f"$|e_{j + 1}|$ [rad]")
        axes[0].legend(loc="upper right", ncol=len(runs))
        axes[-1].set_xlabel("time [s]  (dotted: start of the RMS window)")
        return _save(fig, path)


def ensemble(frame, plan, analysis, path):
    """The ensemble over perturbed initial states: every run's RMS and torque variation per variant and
    joint (log scale), the median and the 10-90 % band, and the paper's Table 2."""
    variants, joints = plan.sweep.variants, plan.joints
    ok = frame[frame["status"] == "ok"]
    rng = np.random.default_rng(0)
    paper = analysis.get("paper_rms", {})
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, joints, figsize=(4.2 * joints, 6.4), squeeze=False)
        fig.suptitle(f"Ensemble: {plan.sweep.samples} runs per variant from perturbed initial states "
                     f"(median, 10-90 % band" + ("; x: the paper's Table 2)" if paper else ")"), fontsize=11)
        for row, (name, label) in enumerate((("rms", "RMS error, eq. (34) [rad]"),
                                             ("torque_tv", "torque variation TV($\\tau$) [N.m/s]"))):
            for j in range(joints):
                ax = axes[row, j]
                for c, variant in enumerate(variants):
                    values = ok.loc[ok["variant"] == variant, f"{name}[{j + 1}]"].astype(float).to_numpy()
                    values = values[np.isfinite(values) & (values > 0)]
                    if not values.size:
                        continue
                    p10, p50, p90 = np.quantile(values, (0.1, 0.5, 0.9))
                    ax.scatter(c + rng.uniform(-0.18, 0.18, values.size), values, s=9, color=COLORS[c], alpha=0.5, lw=0)
                    ax.plot([c + 0.28, c + 0.28], [p10, p90], color=COLORS[c], lw=3, solid_capstyle="butt")
                    ax.plot([c - 0.3, c + 0.36], [p50, p50], color=COLORS[c], lw=1.5)
                    if name == "rms" and len(paper.get(variant, [])) > j:
                        ax.plot([c], [paper[variant][j]], marker="x", ms=8, mew=2, color="0.15")
                ax.set_yscale("log")
                ax.set_xticks(range(len(variants)), variants)
                ax.set_xlim(-0.6, len(variants) - 0.4)
                ax.set_title(f"joint {j + 1}")
                if j == 0:
                    ax.set_ylabel(label)
        return _save(fig, path)


def all_figures(runs, analysis, folder):
    """Write every figure the recorded signals allow; return their paths."""
    made = []
    if analysis.get("estimate") and analysis.get("disturbance"):
        made.append(observer(runs, analysis, folder / "fig3_observer.png"))
    if analysis.get("torque"):
        made.append(torques(runs, analysis, folder / "fig4_torque.png"))
    made.append(tracking(runs, analysis, folder / "fig5_tracking.png"))
    made.append(errors(runs, analysis, folder / "fig6_error.png"))
    return [p for p in made if p]
