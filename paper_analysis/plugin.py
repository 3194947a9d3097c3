"""The paper's analysis as a plug-in of the master and the sweep: ``ANALYSIS``, the entry point
``ndo-ntsmc`` of the group ``cosim.analyses`` (pyproject.toml), named by a description's
``"analysis": {"plugin": "ndo-ntsmc", ...}``.  Its settings are checked by settings.schema.json
next to this file; cosim.results.analysis documents the methods and the order they are called in.
"""
import json
import signal
from pathlib import Path

from cosim.errors import ConfigError, Interrupted

from . import metrics, table2

SCHEMA_PATH = Path(__file__).with_name("settings.schema.json")
#: The signals the metrics cannot do without: a run that lacks one is a config error.
REQUIRED_SIGNALS = ("position", "reference")


class PaperAnalysis:
    """Metrics of eq. (34), the observer's step responses, Figures 3-6, Table 2, ensembles, sweep figures."""

    outputs = ("metrics", "observer_steps", "ensemble")

    def schema(self):
        return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))

    def check(self, settings, runs):
        """Settings that cannot give metrics: signals no run records, a window after the stop time."""
        warnings = []
        for key, name in settings.items():
            if not isinstance(name, str) or key == "plugin":
                continue
            missing = [r.system.variant for r in runs if not _records(r, name)]
            if missing and key in REQUIRED_SIGNALS:
                raise ConfigError(f"$.analysis.{key}: '{name}' is not a signal of variant(s) {', '.join(missing)}; "
                                  f"name a connected or recorded vector, e.g. plant.q")
            if missing and len(missing) == len(runs):
                warnings.append(f"$.analysis.{key}: '{name}' is recorded by no run; its metrics are left out")
        for r in runs:
            exp = r.system.experiment
            if settings.get("from_time", exp.start) > exp.stop:
                warnings.append(f"$.analysis.from_time = {settings['from_time']:g} s is after the stop time "
                                f"{exp.stop:g} s of variant '{r.system.variant}': its metrics are NaN; lower "
                                f"from_time or raise the stop time")
        return warnings

    def report(self, settings, finished, out, figures):
        """metrics.csv (next to Table 2, printed), observer_steps.csv and Figures 3-6, from the CSVs
        this command wrote (never an earlier run's)."""
        frames = {r.variant: r.frame() for r in finished if r.path is not None}
        unfinished = {r.variant: f"{r.status} after {r.steps} steps" for r in finished if r.status != "ok"}
        steps = table2.observer_steps(frames, settings)       # once per run: for both tables
        rows = table2.rows(frames, unfinished, settings, steps)
        table2.write_table(out / "metrics.csv", rows)
        step_rows = table2.step_rows(steps)
        if step_rows:
            table2.write_table(out / "observer_steps.csv", step_rows)
        table2.print_table(rows, settings)
        note = ("  (one run per variant: where a law is chaotic, its RMS and TV are one sample of a distribution; "
                "--ensemble 32 gives the median and 10-90 % band over perturbed initial states)")
        notes = [note] if settings.get("ensemble") else []
        if not figures:
            return [], notes
        from . import figures as paper_figures

        return paper_figures.all_figures(frames, settings, out), notes

    def ensemble(self, settings, study, request, out):
        """N runs per variant from perturbed initial states: ensemble.csv, its table and its figure."""
        from . import ensemble

        plan, outcome = ensemble.run(study, out / "ensemble", request.executor, request.samples, request.variants,
                                     request.overrides, progress=request.progress)
        if not outcome.complete:
            signum = signal.SIGTERM if outcome.exit_code == 143 else signal.SIGINT
            raise Interrupted(signum, f"the finished ensemble runs are in {out / 'ensemble'}; the same command "
                                      f"resumes", "during the ensemble")
        frame = ensemble.results(out / "ensemble", plan)
        rows = ensemble.summary(frame, plan)
        table2.write_table(out / "ensemble.csv", rows)
        spec = ensemble.settings(study)
        print(f"\nEnsemble: {request.samples} runs per variant, {', '.join(spec['perturb'])} x (1 +- "
              f"{spec['relative']:g}); median [10 %, 90 %]")
        print(f"  {'variant':12s} {'joint':>5s} {'RMS [rad]':>30s} {'TV(tau) [N.m/s]':>30s} {'failed':>6s}")
        cells = {(r["variant"], r["joint"], r["metric"]): r for r in rows}
        for variant in plan.sweep.variants:
            for j in range(1, plan.joints + 1):
                rms, tv = (cells.get((variant, j, m)) for m in ("rms", "torque_tv"))
                print(f"  {variant:12s} {j:5d} {ensemble.band(rms, 3) if rms else '-':>30s} "
                      f"{ensemble.band(tv, 3) if tv else '-':>30s} {rms['failed'] if rms else 0:6d}")
        if not request.figures:
            return []
        from . import figures as paper_figures

        return [paper_figures.ensemble(frame, plan, settings, out / "ensemble.png")]

    def columns(self, settings, runs):
        """name[j] for every metric and joint; the joints are the elements of ``position``."""
        joints = len(runs[0].structure.resolve(settings["position"], "$.analysis.position", []))
        return metrics.metric_columns(settings, joints)

    def values(self, settings, frame):
        return metrics.flat(metrics.run_metrics(frame, settings))

    def summary_columns(self, settings, columns):
        return {c: c + " min/median/max [rad]" for c in columns if c.startswith("rms[")}

    def live_signals(self, settings, run):
        """The live scope's plots (q and q_d per joint, tau, f_hat against tau_f) and the arm's stick drawing."""
        from . import live

        return live.offer(settings, run)

    def sweep_figures(self, settings, plan, frame, out):
        from . import ensemble, sweep_figures

        return sweep_figures.all_figures(ensemble.with_joints(plan), frame, out)


def _records(run, name):
    recorded = {f"{c}.{v}" for c, v in run.structure.recorded}
    return name in recorded or any(c.startswith(name + "[") for c in recorded)


ANALYSIS = PaperAnalysis()
