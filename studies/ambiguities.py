"""How each resolution of the paper's ambiguities moves the Table 2 numbers: ``python -m studies.ambiguities``.

Every choice our FMUs offer (the regularization and the matrix norm of u2, the PD's compensation)
runs as a co-simulation ensemble: 32 runs per controller from perturbed initial states
(paper_analysis.ensemble), since the switching laws are chaotic.  The printed forms the FMUs do not offer
(the Coriolis vector, the friction sign, Gamma, the sliding surface) run once each in the
independent loop of studies/reference.py.  Cells are RMS (34) over t >= 2 s and the torque's total
variation per second (TV), per joint.  This command measures and prints; docs/ambiguities.md is
written by ``python -m studies.report --only ambiguities``, which keeps the data in docs/data (the
report imports this module, never the other way round).
"""
import argparse
import copy
import math
import sys
from pathlib import Path

import numpy as np

from cosim.description import config
from cosim.sweep import DaskExecutor
from paper_analysis import ensemble

from . import reference

ROOT = Path(__file__).resolve().parent.parent
VARIANTS = ("NDO-NTSMC", "NTSMC", "NDO-PD")
SLIDING = VARIANTS[:2]
BL = {"u2_phi": 0.5, "u2_eps": 0.1}           # paper_boundary_layer.json

#: (key, label, variants, controller parameters) run as co-simulation ensembles
COSIM = [
    ("baseline", "baseline: what runs (paper.json)", VARIANTS, {}),
    ("spectral", "R4 ||A|| the spectral norm (u2_norm = 1)", SLIDING, {"u2_norm": 1}),
    ("eps-0.1", "R4 u2_eps = 0.1", SLIDING, {"u2_eps": 0.1}),
    ("eps-1e-5", "R4 u2_eps = 1e-5", SLIDING, {"u2_eps": 1e-5}),
    ("phi-0.01", "R4 boundary layer u2_phi = 0.01 rad", SLIDING, {"u2_phi": 0.01}),
    ("phi-0.05", "R4 boundary layer u2_phi = 0.05 rad", SLIDING, {"u2_phi": 0.05}),
    ("bl", "R4 u2_phi = 0.5 rad, u2_eps = 0.1 (paper_boundary_layer.json)", SLIDING, BL),
    ("bl-spectral", "R4 the same with the spectral norm", SLIDING, {**BL, "u2_norm": 1}),
    ("pd-gravity", "R8 NDO-PD + gravity compensation", VARIANTS[2:], {"pd_compensation": 1}),
    ("pd-full", "R8 NDO-PD + full model compensation", VARIANTS[2:], {"pd_compensation": 2}),
]
#: the boundary-layer scan (u2_eps = 0.1): which layer gives Table 2's ordering
SCAN = [0.05, 0.1, 0.2, 0.3, 0.5, 1.0]
#: (key, label, variants, keyword arguments of reference.simulate) run once in the reference loop
PRINTED = [
    ("reference-baseline", "baseline in the independent reference loop (one run)", VARIANTS, {}),
    ("R6", "R6 Coriolis vector as printed", VARIANTS, {"coriolis": "printed"}),
    ("R9", "R9 friction sign as printed in (1): friction aids motion", VARIANTS, {"friction_sign": +1}),
    ("R11", "R11 Gamma with chi2 |dq| (as in (30))", SLIDING, {"gamma_form": "norm"}),
    ("R1", "R1 sliding surface with e as printed (22)", SLIDING, {"surface": "printed"}),
]


def variants_study(rows):
    """paper.json with one variant per (choice, controller): 'key/controller'."""
    study = config.load(ROOT / "paper.json")
    data = copy.deepcopy(study.data)
    base = data["variants"]
    data["variants"] = {}
    for key, _, names, controller in rows:
        for v in names:
            variant = copy.deepcopy(base[v])
            variant.setdefault("parameters", {}).setdefault("controller", {}).update(controller)
            data["variants"][f"{key}/{v}"] = variant
    return config.Study(study.path, data)


def run_ensembles(rows, samples, stop=None):
    """{key/controller: {"rms": [[median, p10, p90] per joint], "tv": ...}} over ``samples`` runs each."""
    import tempfile

    study = variants_study(rows)
    with tempfile.TemporaryDirectory() as tmp:
        plan, outcome = ensemble.run(study, Path(tmp), DaskExecutor, samples,
                                     experiment={"stop": stop} if stop else None, progress=sys.stderr.isatty())
        summary = ensemble.summary(ensemble.results(Path(tmp), plan), plan)
    cells = {}
    for r in summary:
        cell = cells.setdefault(r["variant"], {"rms": [None, None], "tv": [None, None], "failed": 0})
        cell["rms" if r["metric"] == "rms" else "tv"][r["joint"] - 1] = [r["median"], r["p10"], r["p90"]]
        cell["failed"] = max(cell["failed"], r["failed"])
    return cells


def one_reference_run(args):
    variant, kwargs = args
    from paper_analysis.metrics import tracking

    try:
        with np.errstate(all="ignore"):
            out = reference.simulate(variant, **kwargs)
    except FloatingPointError as exc:             # a printed form may make the loop diverge: recorded
        return {"diverged": str(exc).replace("the loop ", "")}
    frame = {"time": out["time"], **{f"{k}[{j + 1}]": out[k][:, j] for k in ("q", "qd", "tau") for j in range(2)}}
    rows = tracking(frame, {"position": "q", "reference": "qd", "torque": "tau", "from_time": min(2.0, out["time"][-1] / 2)})
    return {"rms": [r["rms"] for r in rows], "tv": [r["torque_tv"] for r in rows]}


def run_references(rows, stop=None):
    from dask.distributed import Client, LocalCluster

    items = [(f"{key}/{v}", (v, {**kwargs, **({"stop": stop} if stop else {})})) for key, _, names, kwargs in rows
             for v in names]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        results = client.gather(client.map(one_reference_run, [a for _, a in items], pure=False))
    return {name: r for (name, _), r in zip(items, results)}


def measure(samples=32, scan_samples=8, stop=None):
    """The ensembles, the scan and the reference runs (about 15 min on 2 cores); ``stop`` shortens them (tests)."""
    scan_rows = [(f"scan-{phi:g}", f"u2_phi = {phi:g}", SLIDING, {"u2_phi": phi, "u2_eps": 0.1}) for phi in SCAN]
    return {"samples": samples, "scan_samples": scan_samples, "scan": SCAN,
            "cosim": run_ensembles(COSIM, samples, stop), "scan_cells": run_ensembles(scan_rows, scan_samples, stop),
            "reference": run_references(PRINTED, stop),
            "labels": {key: label for key, label, _, _ in COSIM + PRINTED},
            "variants": {key: list(names) for key, _, names, _ in COSIM + PRINTED},
            "paper": config.load(ROOT / "paper.json").data["analysis"]["paper_rms"]}


# --- docs/ambiguities.md ---------------------------------------------------------------------------
def _cell(values, band=True):
    if values is None:
        return "-"
    if isinstance(values[0], list):
        return "<br>".join(f"{v[0]:.2e} [{v[1]:.1e}, {v[2]:.1e}]" if band else f"{v[0]:.3g}" for v in values)
    return ", ".join(f"{v:.2e}" for v in values)


def _tv(values):
    if values is None:
        return "-"
    if isinstance(values[0], list):
        return "<br>".join(f"{v[0]:.3g} [{v[1]:.3g}, {v[2]:.3g}]" for v in values)
    return ", ".join(f"{v:.3g}" for v in values)


def render_table(data):
    head = "| choice | " + " | ".join(f"{v} RMS [rad] | {v} TV [N.m/s]" for v in VARIANTS) + " |"
    lines = [head, "|---|" + "---|---|" * len(VARIANTS),
             "| paper, Table 2 | " + " | ".join(f"{data['paper'][v][0]:.4f}, {data['paper'][v][1]:.4f} | -"
                                              for v in VARIANTS) + " |"]
    for source in ("cosim", "reference"):
        for key, label in data["labels"].items():
            if key not in {k.split("/")[0] for k in data[source]}:
                continue
            cells = []
            for v in VARIANTS:
                cell = data[source].get(f"{key}/{v}")
                if cell is None:
                    cells += ["(no effect)", ""]
                elif "diverged" in cell:
                    cells += [cell["diverged"], ""]
                else:
                    cells += [_cell(cell["rms"]), _tv(cell["tv"])]
            lines.append(f"| {_escape(label)} | " + " | ".join(_escape(c) for c in cells) + " |")
    return "\n".join(lines)


def _escape(text):
    """A table cell: a | of the text would end the cell."""
    return text.replace("|", "\\|")


def _med(data, source, key, v, metric, j):
    cell = data[source].get(f"{key}/{v}")
    value = cell[metric][j] if cell and "diverged" not in cell else None
    return value[0] if isinstance(value, list) else value


def _inside(value, band):
    return band[1] <= value <= band[2]


def render_intro(data):
    n, cosim = data["samples"], data["cosim"]
    inside = sum(_inside(data["reference"][f"reference-baseline/{v}"]["rms"][j], cosim[f"baseline/{v}"]["rms"][j])
                 for v in SLIDING for j in range(2))
    return (f"Each choice our FMUs offer runs as a co-simulation ensemble: {n} runs per controller from initial\n"
            f"angles perturbed by a relative 2e-9 (`python -m cosim.master --ensemble`), since the switching laws\n"
            f"are chaotic at the level of their chattering band. A cell gives the median and the 10-90 % band,\n"
            f"joint 1 above joint 2. The printed forms our FMUs deliberately do not offer (the Coriolis vector, the\n"
            f"friction sign, Gamma with |dq|, the sliding surface with e) run once each in the independent loop\n"
            f"`studies/reference.py`. For a switching law one run is one sample: the reference loop's own baseline\n"
            f"run falls inside the co-simulation's 10-90 % band in {inside} of the 4 sliding-law RMS cells, so only\n"
            f"differences well beyond that band mean anything in those rows.")


def render_findings(data):
    cosim, ref = data["cosim"], data["reference"]
    m = lambda key, v, metric, j, source="cosim": _med(data, source, key, v, metric, j)  # noqa: E731
    out = []
    r1 = [ref[f"R1/{v}"].get("diverged", "does not diverge") for v in SLIDING]
    out.append(f"* **R1, the sliding surface.** Printed with the position error e instead of the velocity error,\n"
               f"  (22) makes both sliding controllers diverge: NDO-NTSMC {r1[0]}, NTSMC {r1[1]}. Only the\n"
               f"  velocity-error form, which the paper's own derivation (29)-(30) needs, is a working controller.")
    literal = [m(k, v, "rms", j) for k in ("baseline", "eps-0.1", "eps-1e-5", "spectral") for v in SLIDING for j in range(2)]
    tv = [m(k, v, "tv", j) for k in ("baseline", "eps-0.1", "eps-1e-5", "spectral") for v in SLIDING for j in range(2)]
    out.append(f"* **R4, the regularization of u2**, decides everything about the sliding controllers.\n"
               f"  * The printed switching law (`u2_phi = 0`) keeps both on the surface, medians {min(literal):.1e} to\n"
               f"    {max(literal):.1e} rad whatever u2_eps is (1e-5 to 0.1) and whichever matrix norm; the torque\n"
               f"    chatters at {min(tv):.1e} to {max(tv):.1e} N.m/s of total variation.")
    for key in ("phi-0.01", "phi-0.05", "bl"):
        cuts = {v: [m("baseline", v, "tv", j) / m(key, v, "tv", j) for j in range(2)] for v in SLIDING}
        orders = {v: round(math.log10(min(c))) if min(c) > 0 else 0 for v, c in cuts.items()}
        out.append(f"  * {data['labels'][key][3:]}: the torque variation drops by a factor "
                   f"{cuts['NDO-NTSMC'][0]:.0f} / {cuts['NDO-NTSMC'][1]:.0f} for NDO-NTSMC ({_orders(orders['NDO-NTSMC'])})\n"
                   f"    and {cuts['NTSMC'][0]:.0f} / {cuts['NTSMC'][1]:.0f} for NTSMC ({_orders(orders['NTSMC'])}); the errors rise to "
                   f"{m(key, 'NDO-NTSMC', 'rms', 0):.1e} / {m(key, 'NDO-NTSMC', 'rms', 1):.1e} (NDO-NTSMC) and\n"
                   f"    {m(key, 'NTSMC', 'rms', 0):.1e} / {m(key, 'NTSMC', 'rms', 1):.1e} rad (NTSMC).")
    out.append("  * " + _ordering(data))
    benefit = [100 * (1 - m("bl", "NDO-NTSMC", "rms", j) / m("bl", "NTSMC", "rms", j)) for j in range(2)]
    table2 = data["paper"]   # Table 2: paper.json's analysis.paper_rms, recorded with the measurement
    paper = [100 * (1 - table2["NDO-NTSMC"][j] / table2["NTSMC"][j]) for j in range(2)]
    out.append(f"  * With that layer the observer's benefit is {benefit[0]:.1f} % / {benefit[1]:.1f} % less error "
               f"(the paper: {paper[0]:.1f} % / {paper[1]:.1f} %).\n"
               f"    No setting reproduces Table 2 cell by cell, and nothing in the paper states a boundary layer.")
    out.append("* **R4, the matrix norm in u2.** " + _norm(data, m))
    pd = [m(k, "NDO-PD", "rms", j) for k in ("baseline", "pd-gravity", "pd-full") for j in range(2)]
    out.append(f"* **R8, the PD law's compensation terms.** The PD law as printed, with only the observer\n"
               f"  feed-forward, gives {pd[0]:.2g} / {pd[1]:.2g} rad (Table 2: {table2['NDO-PD'][0]:g} / "
               f"{table2['NDO-PD'][1]:g}). Adding gravity compensation\n  gives {pd[2]:.2g} / {pd[3]:.2g}, "
               f"and full model compensation {pd[4]:.2g} / {pd[5]:.2g}. "
               f"`paper.json` keeps the printed law.")
    r11 = [m("R11", v, "rms", j, "reference") / m("reference-baseline", v, "rms", j, "reference")
           for v in SLIDING for j in range(2)]
    out.append(f"* **R11, Gamma with chi2 |dq| as in (30)** instead of chi2 |dq|^2: one run each, the RMS is "
               f"{min(r11):.2g} to {max(r11):.2g}\n  times the reference loop's baseline run. Here |dq| < 1, so "
               f"|dq| > |dq|^2 and Gamma, the switching amplitude, is larger.")
    r69 = [m(k, v, "rms", j, "reference") / m("reference-baseline", v, "rms", j, "reference")
           for k in ("R6", "R9") for v in VARIANTS for j in range(2)]
    out.append(f"* **R6 and R9**, the printed Coriolis vector and the printed friction sign: one run each, the RMS is "
               f"{min(r69):.2g} to\n  {max(r69):.2g} times the reference baseline's. The observer estimates whatever "
               f"friction acts and cancels it, and the\n  sliding term rejects the rest: these two resolutions matter "
               f"for the physics (energy conservation,\n  friction opposing motion), within the chattering band for Table 2.")
    return "\n".join(out)


def _orders(n):
    return {0: "less than one order of magnitude", 1: "one order of magnitude"}.get(n, f"{n} orders of magnitude")


def ordering(data):
    """The scan's layers (u2_eps = 0.1) whose bands give NDO-NTSMC < NDO-PD < NTSMC on both joints."""
    pd = data["cosim"]["baseline/NDO-PD"]["rms"]
    good = []
    for phi in data["scan"]:
        a, b = data["scan_cells"][f"scan-{phi:g}/NDO-NTSMC"]["rms"], data["scan_cells"][f"scan-{phi:g}/NTSMC"]["rms"]
        if all(a[j][2] < pd[j][1] and pd[j][2] < b[j][1] for j in range(2)):
            good.append(phi)
    return good


def _ordering(data):
    good = ordering(data)
    scan = ", ".join(f"{p:g}" for p in data["scan"])
    if not good:
        return f"No layer of the scan (u2_phi = {scan} rad, u2_eps = 0.1) orders the bands as Table 2 does."
    return (f"Table 2's ordering, NDO-NTSMC < NDO-PD < NTSMC with the 10-90 % bands apart on both joints, needs a "
            f"wide layer:\n    of the scan u2_phi = {scan} rad (u2_eps = 0.1, {data['scan_samples']} runs each) it "
            f"holds from {good[0]:g} rad on; `paper_boundary_layer.json` uses {BL['u2_phi']:g} rad.")


def _norm(data, m):
    cosim = data["cosim"]
    parts = []
    for base, other, name in (("baseline", "spectral", "printed switching law"), ("bl", "bl-spectral", "boundary layer of 0.5 rad")):
        apart = [not (cosim[f"{base}/{v}"]["rms"][j][2] < cosim[f"{other}/{v}"]["rms"][j][1]
                      or cosim[f"{other}/{v}"]["rms"][j][2] < cosim[f"{base}/{v}"]["rms"][j][1])
                 for v in SLIDING for j in range(2)]
        ratios = [m(other, v, "rms", j) / m(base, v, "rms", j) for v in SLIDING for j in range(2)]
        parts.append(f"With the {name}, the spectral norm changes the RMS medians by factors of {min(ratios):.2f} to "
                     f"{max(ratios):.2f}; the bands overlap in {sum(apart)} of 4 cells.")
    return ("The paper does not say which norm ||A|| is; the spectral norm is never larger than the\n  Frobenius "
            "norm, so it gives a smaller |u2| for the same bound (30). " + " ".join(parts))


def main(argv=None):
    """Measure and print what docs/ambiguities.md shows (python -m studies.report --only ambiguities writes it)."""
    p = argparse.ArgumentParser(prog="python -m studies.ambiguities", description=__doc__.splitlines()[0],
                                epilog="to measure and write docs/ambiguities.md: python -m studies.report --only "
                                       "ambiguities")
    p.add_argument("--samples", type=int, default=32, help="runs per ensemble (default: 32)")
    p.add_argument("--stop", type=float, help="a shorter stop time [s] (a quick look; not the documented numbers)")
    args = p.parse_args(argv)
    data = measure(args.samples, min(8, args.samples), args.stop)
    print("\n\n".join([render_intro(data), render_table(data), render_findings(data)]))
    return 0


if __name__ == "__main__":
    from cosim.cli import leave_process

    leave_process(main())
