"""The n-joint studies and the paper arm through the n-joint code: ``python -m studies.arm_studies``.

Writes docs/arms.md (every number in it) and docs/figures/<study>/fig*.png:
  * examples/planar3.json and examples/puma560.json, every variant, 10 s: metrics (eq. 34, torque
    total variation, observer response) and Figures 3-6, with each run's time;
  * the same with FMI 3.0 blocks (examples/planar3_fmi3.json, the PUMA 560 by the same substitution,
    with_fmi3_blocks): whether the CSV files are byte-identical, the largest difference, the time ratio;
  * paper.json with every FMU built for examples/arms/paper2.json: NDO-PD against the closed-form FMUs
    (max |q - q_closed| over 10 s), and for the chaotic switching laws (NDO-NTSMC, NTSMC) the RMS and
    torque total variation of an ensemble of runs with q0 moved by k 1e-12 rad (k = 0..K-1), for
    both codes: the closed form's ensemble spread is the band the n-joint runs must fall in.
``--quick`` runs 2 s and an ensemble of 3 (a smoke run: docs are written to --out, not docs/).
"""
import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cosim.description import config
from cosim.results.recorder import CsvRecorder, read_csv
from cosim.run import execution
from fmus.build import FMI3
from paper_analysis import figures, metrics

ROOT = Path(__file__).resolve().parent.parent
STUDIES = ("planar3", "puma560")
SWITCHING = ("NDO-NTSMC", "NTSMC")


def run(path, variant, stop, csv_path, q0_shift=0.0):
    study = config.load(path)
    system = study.system(variant, {"stop": stop})
    if q0_shift:
        plant = system.components["plant"].parameters
        plant["q0[1]"] = plant.get("q0[1]", 0.5) + q0_shift
    t0 = time.process_time()
    result = execution.Run(system).execute([CsvRecorder(csv_path)])
    if result.status != "ok":
        sys.exit(f"{path.name} {variant}: {result.error.report()}")
    return read_csv(csv_path), time.process_time() - t0


def paper_with_arm(folder):
    """paper.json with every FMU built for examples/arms/paper2.json (the n-joint code, n = 2), in ``folder``."""
    data = json.loads((ROOT / "paper.json").read_text())
    for component in data["components"].values():
        component["build"] = {"arm": str(ROOT / "examples" / "arms" / "paper2.json")}
    for name in ("m1", "m2", "l1", "l2", "J1", "J2", "g"):
        del data["components"]["plant"]["parameters"][name]
    path = folder / "paper_arm.json"
    path.write_text(json.dumps(data))
    return path


def with_fmi3_blocks(data, base=None):
    """A system description's data with every block the FMI 3.0 build for its arm (builtin:NAME_fmi3), the
    arm paths taken from the folder ``base`` when given (for a copy written elsewhere)."""
    data = json.loads(json.dumps(data))
    for component in data["components"].values():
        component["fmu"] += FMI3
        if base is not None:
            component["build"] = {"arm": str(Path(base) / component["build"]["arm"])}
    return data


def study_section(name, stop, tmp, fig_dir, cpu):
    """The lines of one study; ``cpu`` gets each variant's run time."""
    path = ROOT / "examples" / f"{name}.json"
    study = config.load(path)
    analysis = study.data["analysis"]
    frames, lines = {}, []
    for variant in study.variant_names:
        frames[variant], cpu[variant] = run(path, variant, stop, tmp / f"{name}_{variant}.csv")
    lines += [f"### {study.data['name']}", "", f"`python -m cosim.master examples/{name}.json` "
              f"(arm: `examples/{study.data['components']['plant']['arm']}`), {stop:g} s at h = 1 ms. "
              f"RMS is eq. (34) over t >= {analysis['from_time']:g} s.", "",
              "| controller | joint | RMS [rad] | max abs e [rad] | torque TV [N.m/s] | observer steps: settled / chattering "
              "/ all | observer t2% [s] | overshoot [%] |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for variant, frame in frames.items():
        for m in metrics.run_metrics(frame, analysis):
            steps = (f"{m['observer_settled']} / {m['observer_chattering']} / {m['observer_steps']}"
                     if "observer_steps" in m else "no observer")
            lines.append(f"| {variant} | {m['joint']} | {m['rms']:.2e} | {m['max_error']:.2e} | {m['torque_tv']:.3g} | "
                         f"{steps} | {m.get('observer_settling_time', float('nan')):.3f} | "
                         f"{m.get('observer_overshoot_percent', float('nan')):.1f} |")
    lines += ["", "The observer's t2% and overshoot are means over the settled steps (docs/equations.md, R15: a step "
              "whose estimate chatters by more than the step is not measurable and counted apart; nan: no settled "
              "step)."]
    lines += ["", "Run time (CPU, co-simulation with CSV recording): "
              + ", ".join(f"{v} {t:.1f} s" for v, t in cpu.items()) + f"; the study {sum(cpu.values()):.1f} s.", ""]
    fig_dir.mkdir(parents=True, exist_ok=True)
    for figure in figures.all_figures(frames, analysis, fig_dir):
        lines.append(f"![{figure.stem}](figures/{name}/{figure.name})")
    return lines + [""]


def fmi3_section(stop, tmp, cpu):
    """Each study again with FMI 3.0 blocks, against its FMI 2.0 run's CSV file (in ``tmp``) and time (``cpu``)."""
    lines = ["### FMI 3.0 blocks", "",
             "Each study with every block the FMI 3.0 build for its arm (`builtin:NAME_fmi3` with `\"build\": {\"arm\": ...}`, Float64 "
             f"arrays of n; `examples/planar3_fmi3.json`, and the PUMA 560 by the same substitution), {stop:g} s, "
             "against the FMI 2.0 run above:", "",
             "| study | controller | CSV file | max abs difference | CPU time FMI 3.0 / FMI 2.0 |", "| --- | --- | --- | --- | --- |"]
    for name in STUDIES:
        path = ROOT / "examples" / f"{name}_fmi3.json"
        if not path.exists():
            path = tmp / f"{name}_fmi3.json"
            path.write_text(json.dumps(with_fmi3_blocks(json.loads((ROOT / "examples" / f"{name}.json").read_text()),
                                                        ROOT / "examples")))
        for variant in config.load(path).variant_names:
            fmi2, fmi3 = tmp / f"{name}_{variant}.csv", tmp / f"{name}_fmi3_{variant}.csv"
            frame, seconds = run(path, variant, stop, fmi3)
            reference = read_csv(fmi2)
            assert list(frame) == list(reference), f"{name} {variant}: other columns with FMI 3.0 blocks"
            apart = np.abs(np.array([frame[c] for c in frame]) - np.array([reference[c] for c in reference]))
            same = "byte-identical" if fmi2.read_bytes() == fmi3.read_bytes() else "differs"
            lines.append(f"| {name} | {variant} | {same} | {np.max(apart, initial=0.0, where=~np.isnan(apart)):.1e} | "
                         f"{seconds / cpu[name][variant]:.2f} |")
    return lines + [""]


def agreement_section(stop, ensemble, tmp):
    arm_path, analysis = paper_with_arm(tmp), json.loads((ROOT / "paper.json").read_text())["analysis"]
    closed, _ = run(ROOT / "paper.json", "NDO-PD", stop, tmp / "c.csv")
    general, _ = run(arm_path, "NDO-PD", stop, tmp / "g.csv")
    worst = max(float(np.max(np.abs(closed[f"plant.q[{j}]"] - general[f"plant.q[{j}]"]))) for j in (1, 2))
    lines = ["### The paper's arm through the n-joint code", "",
             f"paper.json with every FMU built for `examples/arms/paper2.json` (n-joint RNEA/CRBA/Cholesky code) "
             f"against the closed-form FMUs, {stop:g} s:", "",
             f"* NDO-PD: max |q - q_closed| = {worst:.1e} rad over the whole run.",
             f"* The switching laws are chaotic (a 1e-12 rad change of q0 changes the run), so each code runs "
             f"an ensemble of {ensemble} runs with q1(0) moved by k 1e-12 rad, k = 0..{ensemble - 1}; "
             f"the table gives each ensemble's range [min, max].", "",
             "| controller | joint | RMS closed form | RMS n-joint code | TV closed form [N.m/s] | TV n-joint code [N.m/s] |",
             "| --- | --- | --- | --- | --- | --- |"]
    for variant in SWITCHING:
        values = {}
        for code, path in (("closed", ROOT / "paper.json"), ("general", arm_path)):
            rows = [metrics.run_metrics(run(path, variant, stop, tmp / f"{code}.csv", k * 1e-12)[0], analysis)
                    for k in range(ensemble)]
            values[code] = [[(r[j]["rms"], r[j]["torque_tv"]) for r in rows] for j in range(2)]
        for j in range(2):
            cells = []
            for k in (0, 1):
                for code in ("closed", "general"):
                    xs = [v[k] for v in values[code][j]]
                    cells.append(f"[{min(xs):.3g}, {max(xs):.3g}]")
            lines.append(f"| {variant} | {j + 1} | {cells[0]} | {cells[1]} | {cells[2]} | {cells[3]} |")
    return lines + [""]


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m studies.arm_studies", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="2 s runs, an ensemble of 3, output to --out")
    p.add_argument("--out", help="folder for arms.md and figures/ (default: docs/, with --quick a temporary one)")
    args = p.parse_args(argv)
    stop, ensemble = (2.0, 3) if args.quick else (10.0, 8)
    out = Path(args.out) if args.out else (Path(tempfile.mkdtemp(prefix="arm_studies_")) if args.quick else ROOT / "docs")
    with tempfile.TemporaryDirectory(prefix="arm_studies_") as folder:
        tmp = Path(folder)
        lines = ["# n-joint arms: the shipped studies", "",
                 "Written by `python -m studies.arm_studies` (do not edit by hand); README section "
                 "\"Any serial arm\" explains the choices.", ""]
        cpu = {name: {} for name in STUDIES}
        for name in STUDIES:
            lines += study_section(name, stop, tmp, out / "figures" / name, cpu[name])
        lines += fmi3_section(stop, tmp, cpu)
        lines += agreement_section(stop, ensemble, tmp)
    (out / "arms.md").write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {out / 'arms.md'}")
    return 0


if __name__ == "__main__":
    from cosim.cli import leave_process

    leave_process(main())
