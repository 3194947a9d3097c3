"""The paper's Figures 3-6 from recorded runs (PNG files); paper_analysis.style gives their look and colours."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cosim.results.output import atomic_write  # noqa: E402

from .metrics import total_variation, vector  # noqa: E402
from .style import STYLE, colors  # noqa: E402

SMOOTH = 0.02         # s: the moving mean of Figure 4 (the torque the chattering averages to)
RIPPLE = 99.0         # %: Figure 4's chattering amplitude is this percentile of |tau - moving mean|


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
        top = max([ax.get_position().y1 * height for ax in fig.axes]     # the axes, or their titles above them
                  + [t.get_window_extent().y1 / fig.dpi for ax in fig.axes
                     for t in (ax.title, ax._left_title, ax._right_title) if t.get_text()])
        gap = fig._suptitle.get_window_extent().y0 / fig.dpi - top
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
        color = colors(runs)
        for variant, f in frames.items():
            t = np.asarray(f["time"])
            sel = (t >= zoom[0]) & (t <= zoom[1])
            for j in range(n):
                truth, estimate = vector(f, analysis["disturbance"])[j], vector(f, analysis["estimate"])[j]
                for ax, keep in ((axes[j, 0], slice(None)), (axes[j, 1], sel)):
                    ax.plot(t[keep], truth[keep], color=color[variant], lw=1.0, alpha=0.45,
                            label=f"true friction ({variant})")
                    ax.plot(t[keep], estimate[keep], color=color[variant], lw=0.9, ls="--",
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
    """Figure 4: each controller's torque in its own panel, on a scale shared by the joint's row, with its
    moving mean over SMOOTH (what the chattering averages to) and a statement of its chattering (the
    total variation TV of eq. (34)'s window, as in metrics.csv, and the ripple: the RIPPLE percentile
    of |tau - moving mean|); the last column overlays the moving means around the reversal at 2.5 s."""
    n = len(vector(next(iter(runs.values())), analysis["torque"]))
    start, color, k = analysis.get("from_time", 0.0), colors(runs), len(runs)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(n, k + 1, figsize=(3.4 * k + 2.8, 2.3 * n + 0.9), squeeze=False, sharey="row",
                                 gridspec_kw={"width_ratios": [2] * k + [1.4]})
        fig.suptitle(f"Figure 4 - controller output torque, one panel per controller (dark: {1e3 * SMOOTH:g} ms "
                     f"moving mean; TV and ripple over t >= {start:g} s); right: the means around the reversal",
                     fontsize=10)
        for j in range(n):
            body = []
            for c, (variant, f) in enumerate(runs.items()):
                t, tau = np.asarray(f["time"]), vector(f, analysis["torque"])[j]
                mean = _moving_mean(t, tau)
                ax = axes[j, c]
                ax.plot(t, tau, color=color[variant], lw=0.4, alpha=0.35)
                ax.plot(t, mean, color=color[variant], lw=1.1)
                window = t >= start - 1e-12
                ripple = float(np.percentile(np.abs(tau - mean)[window], RIPPLE)) if window.any() else np.nan
                ax.set_title(f"{variant}: TV {total_variation(t[window], tau[window]):.3g} N.m/s, ripple {ripple:.3g} N.m",
                             fontsize=8, loc="left", color=color[variant])
                ax.axvspan(*zoom, color="0.85", alpha=0.5, lw=0)
                sel = (t >= zoom[0]) & (t <= zoom[1])
                axes[j, k].plot(t[sel], mean[sel], color=color[variant], lw=1.2, label=variant)
                body.append(tau[t > 0.5] if (t > 0.5).any() else tau)   # a run that ends before 0.5 s: all of it
            lo, hi = np.percentile(np.concatenate(body), [0.5, 99.5])
            pad = 0.15 * (hi - lo + 1e-9)
            axes[j, 0].set_ylim(lo - pad, hi + pad)
            axes[j, 0].set_ylabel(f"$\\tau_{j + 1}$ [N.m]")
            axes[j, k].set_xlim(*zoom)
        axes[0, k].legend(loc="upper right", fontsize=7)
        for ax in axes[-1, :k]:
            ax.set_xlabel("time [s]")
        axes[-1, k].set_xlabel("time [s] (zoom)")
        fig.text(0.01, 0.005, "y-range: 0.5-99.5 % of t > 0.5 s over the row's controllers; the start-up transient "
                 "is in the CSV", fontsize=7)
        return _save(fig, path)


def _moving_mean(t, x):
    """The centred moving mean of x over SMOOTH seconds (the ends average over what there is)."""
    from scipy.ndimage import uniform_filter1d

    h = float(np.median(np.diff(t))) if t.size > 1 else SMOOTH
    return uniform_filter1d(np.asarray(x, float), max(1, int(round(SMOOTH / h))), mode="nearest")


def tracking(runs, analysis, path):
    """Figure 5: (a) joint positions and (b) velocities against the reference."""
    first = next(iter(runs.values()))
    n = len(vector(first, analysis["position"]))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(n, 2, figsize=(11, 2.8 * n), sharex=True, squeeze=False)
        fig.suptitle("Figure 5 - trajectory tracking: (a) position, (b) velocity", fontsize=11)
        t0, color = first["time"], colors(runs)
        for j in range(n):
            axes[j, 0].plot(t0, vector(first, analysis["reference"])[j], color="0.2", lw=1.4, label="reference")
            if analysis.get("reference_velocity"):
                axes[j, 1].plot(t0, vector(first, analysis["reference_velocity"])[j], color="0.2", lw=1.4,
                                label="reference")
            for variant, f in runs.items():
                axes[j, 0].plot(f["time"], vector(f, analysis["position"])[j], color=color[variant], lw=0.9,
                                ls="--", label=variant)
                if analysis.get("velocity"):
                    axes[j, 1].plot(f["time"], vector(f, analysis["velocity"])[j], color=color[variant], lw=0.9,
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
        color = colors(runs)
        for variant, f in runs.items():
            for j, ax in enumerate(axes):
                e = np.abs(vector(f, analysis["position"])[j] - vector(f, analysis["reference"])[j])
                ax.semilogy(f["time"], np.maximum(e, 1e-12), color=color[variant], lw=0.8, label=variant)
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
    paper, color = analysis.get("paper_rms", {}), colors(variants)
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
                    ax.scatter(c + rng.uniform(-0.18, 0.18, values.size), values, s=9, color=color[variant], alpha=0.5, lw=0)
                    ax.plot([c + 0.28, c + 0.28], [p10, p90], color=color[variant], lw=3, solid_capstyle="butt")
                    ax.plot([c - 0.3, c + 0.36], [p50, p50], color=color[variant], lw=1.5)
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
