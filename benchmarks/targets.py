"""Section "targets": the figures of the other sections next to the targets of issues 3, 6, 13, 14, 16, 22 and 26.

``rows`` computes the table (figure, wall, CPU, target, met), ``report`` prints it; ``python -m benchmarks
--record`` stores the same rows and studies/report.py renders them into docs/performance.md."""
from .timing import Section

TITLE = "targets (issues 3, 6, 13, 14, 16, 22 and 26)"
#: the lines under the table: what met means
NOTES = ["'~ 1' is counted as met within 30 %, '~ 0' within 2 MiB.  Wall time is what the targets name; on",
         "a machine loaded by other work it exceeds the CPU time, which then is the figure to trust",
         "(docs/performance.md)"]


def report(args, summary):
    """Print the table; its rows."""
    table = rows(summary)
    s = Section(TITLE)
    s.line(f"{'figure':62s} {'wall':>7s} {'CPU':>7s} {'target':>7s}  wall / CPU")
    for r in table:
        cells = [f"{v:7.2f}" if v is not None else f"{'':7s}" for v in (r["wall"], r["cpu"])]
        if r["target"] is None:           # a figure beside the one above, no target of its own
            s.line(f"{r['figure']:62s} {cells[0]} {cells[1]}".rstrip())
        else:
            verdict = " / ".join("met" if ok else "NOT met" for ok in r["met"])
            s.line(f"{r['figure']:62s} {cells[0]} {cells[1]} {r['target']:>7s}  {verdict}")
    for line in NOTES:
        s.line(line)
    return table


def rows(summary):
    """[{"figure", "wall", "cpu", "target", "met"}]: "met" has a verdict for each of wall and CPU that is not None;
    a row with target None is a figure shown beside the row above it."""
    table = []

    def row(what, wall, cpu, target, ok):
        table.append({"figure": what, "wall": wall, "cpu": cpu, "target": target,
                      "met": [bool(ok(v)) for v in (wall, cpu) if v is not None]})

    def aside(what, wall, cpu):
        table.append({"figure": what, "wall": wall, "cpu": cpu, "target": None, "met": []})

    floor = summary.get("floor", {})
    for label, what in ((next((k for k in floor if k.startswith("paper")), None), "paper FMUs"),
                        (next((k for k in reversed(list(floor)) if k.startswith("ring of no-op (C)")), None),
                         "largest C no-op ring")):
        if label:
            f = floor[label]
            row(f"master overhead above the fmpy floor, {what} [us/FMU/step]", f["overhead"], f["overhead_cpu"],
                "<= 10", lambda v: v <= 10)
    if "c_host" in summary:
        r = summary["c_host"]["ratio"]
        row("C host (main thread) / fmpy, per FMU step, paper FMUs (issue 13)", r.wall, r.cpu, "<= 2",
            lambda v: v <= 2)
    if "libcosim" in summary:
        r = summary["libcosim"]["ratio"]
        row("ours / libcosim, same FMUs and step, one core", r.wall, r.cpu, "<= 0.8", lambda v: v <= 0.8)
        b = summary["libcosim"]["before"]
        aside("  (the same, before fmus/pyloader sped up libcosim's worker threads)", b.wall, b.cpu)
    study = summary["study"]
    r = study["cosim"] / study["inprocess"]
    row("co-simulated study / in-process loop of the same equations", r.wall, r.cpu, "<= 1.5", lambda v: v <= 1.5)
    issue16(row, summary)
    start_up(row, summary)
    if "floor_vs_inprocess" in summary:
        aside("  (the FMI call floor alone, no master, no recording: bare loop / in-process)", None,
              summary["floor_vs_inprocess"])
    full = study["steps"] == 30_000
    row(f"whole study, co-simulation time [s]{'' if full else ' (shorter: --stop)'}", study["cosim"].wall,
        study["cosim"].cpu, "< 5", lambda v: v < 5)
    if "arm_study" in summary:
        t, full = summary["arm_study"]["timing"], summary["arm_study"]["steps"] == 30_000
        row(f"6-DOF study (examples/puma560.json) [s]{'' if full else ' (shorter: --stop)'}", t.wall, t.cpu, "< 30",
            lambda v: v < 30)
    if "scaling" in summary:
        sc = summary["scaling"]
        row("linear in FMUs: marginal cost per FMU, last / first increment", None, sc["fmus"], "~ 1",
            lambda v: 0.7 <= v <= 1.3)
        row("linear in steps: marginal cost per step, last / first increment", None, sc["steps"], "~ 1",
            lambda v: 0.7 <= v <= 1.3)
    if "memory" in summary:
        g = summary["memory"]["growth_mib"]
        row(f"flat memory: RSS growth over {summary['memory']['steps']} recorded steps [MiB]", None, g, "~ 0",
            lambda v: abs(v) < 2.0)
    return table


def issue16(row, summary):
    """Issue 16: the compiled step loop against Ecos, libcosim and the in-process equations."""
    study = summary["study"]
    r = study["cosim"] / study["inprocess"]
    row("issue 16: co-simulated study / in-process loop", r.wall, r.cpu, "<= 1.2", lambda v: v <= 1.2)
    for n, m in summary.get("masters", {}).items():
        if "compiled" not in m:
            continue
        for other, rings in (("ecos", (1, 10, 50)), ("libcosim", None)):
            if other in m and (rings is None or n in rings):
                row(f"issue 16: ours / {other}, ring of {n} no-op C FMUs, per FMU-step", m["compiled"][0] / m[other][0],
                    m["compiled"][1] / m[other][1], "< 1", lambda v: v < 1)
    if "process" in summary:
        t = summary["process"]["ours, compiled loop"]
        row("issue 16: whole process, ours / libcosim (start-up included)", t.wall, t.cpu, "<= 0.8", lambda v: v <= 0.8)


def start_up(row, summary):
    """Issues 22 and 26: the start-up, the whole process against libcosim writing its results, one FMU against fmpy."""
    if "startup" in summary:
        t = summary["startup"]
        row("issue 26: start-up, paper.json -v NDO-NTSMC --stop 0.001 [s]", t.wall, t.cpu, "<= 0.30", lambda v: v <= 0.30)
    if "process_writing" in summary:
        t = summary["process_writing"]["ours, compiled loop"]
        row("issue 26: whole process, ours / libcosim, both writing results", t.wall, t.cpu, "<= 0.6",
            lambda v: v <= 0.6)
    if "one_fmu" in summary:
        t = summary["one_fmu"]
        row("issue 22: one-FMU run, ours / fmpy simulate (start-up)", t.wall, t.cpu, "<= 1", lambda v: v <= 1)
