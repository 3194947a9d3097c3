"""The benchmark's figures as data, and the text written from them.

``python -m benchmarks --record FILE`` writes ``write``'s file: every section's printed lines, the targets table
(benchmarks/targets.py), the figures the sections hand the table (``summary``), and the machine, load average,
date and commit of the run.  ``python -m studies.report --only benchmarks`` runs that (``measure``) into
docs/data/benchmarks.json and writes the regions below from it: the figures are computed by the sections,
stored by the JSON and rendered here; no figure of docs/performance.md is typed.
"""
import datetime
import json
import os
import subprocess
import sys
from pathlib import Path

from . import targets
from .timing import PRINTED, ROOT, as_data, versions

#: the command that records docs/data/benchmarks.json (what ``python -m studies.report --only benchmarks`` runs)
COMMAND = [sys.executable, "-m", "benchmarks"]


def commit():
    """The checkout's commit, '-dirty' when tracked files differ from it (what the figures were measured on)."""
    done = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=7"], cwd=ROOT, capture_output=True,
                          text=True)
    return done.stdout.strip() or "unknown"


def write(path, args, machine, summary, table, seconds):
    """The file of ``--record``, in the form of a measurement of studies/report.py (the figures in "result")."""
    command = " ".join(["python -m benchmarks", *map(str, args.argv)])
    result = {"command": command, "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
              "commit": args.commit, "quick": args.quick, "stop": args.stop, "repeat": args.repeat, "skipped": args.skip,
              "machine": machine, "versions": versions(), "load_end": "%.1f %.1f %.1f" % os.getloadavg(),
              "seconds": round(seconds), "targets": table, "target_notes": targets.NOTES, "sections": PRINTED,
              "figures": as_data(summary)}
    data = {"measured_by": command, "what": "python -m benchmarks", "commit": result["commit"],
            "machine": f"{machine['cpu']}, nproc {machine['nproc']}, Python {machine['python']}",
            "seconds": round(seconds, 1), "result": result}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")


def measure(path=ROOT / "docs" / "data" / "benchmarks.json"):
    """Run ``python -m benchmarks --record PATH`` in a process of its own (it pins itself to a core; its report goes
    to stderr) and return its figures.  PATH is written at the end of the run only: a failed run leaves it as it was."""
    shown = Path(path).relative_to(ROOT) if Path(path).is_relative_to(ROOT) else path
    done = subprocess.run([*COMMAND, "--record", str(shown)], cwd=ROOT, stdout=sys.stderr)
    if done.returncode != 0:
        raise SystemExit(f"python -m benchmarks --record {shown} failed (exit code {done.returncode}); its report is "
                         f"above")
    return json.loads(Path(path).read_text(encoding="utf-8"))["result"]


# --- the regions ------------------------------------------------------------------------------
def recording(data):
    """One paragraph: what run the figures come from."""
    m = data["machine"]
    kind = (f"a **quick smoke run** (`--quick`: stop {data['stop']:g} s, best of {data['repeat']}, small rings and "
            f"step counts; its figures show that every section runs, they are not the machine's real figures)"
            if data["quick"] else f"a full run (stop {data['stop']:g} s, best of {data['repeat']})")
    skipped = f", sections skipped: {', '.join(data['skipped'])}" if data["skipped"] else ""
    return (f"Recorded {data['date']} at commit {data['commit']} by `{data['command']}`, {kind}{skipped}; "
            f"{m['cpu']}, nproc {m['nproc']}, pinned to {m['affinity']}; load average {m['load']} at the start "
            f"and {data['load_end']} at the end (1, 5 and 15 min); Python {m['python']} on {m['platform']}; "
            f"{data['versions']}; {data['seconds']} s in all.")


def cell(value):
    return "" if value is None else f"{value:.2f}"


def render_targets(data):
    """docs/performance.md's region benchmark-targets: the recording and the targets table."""
    out = [recording(data), "", "| figure | wall | CPU | target | met (wall / CPU) |", "| --- | --- | --- | --- | --- |"]
    for r in data["targets"]:
        if r["target"] is None:
            out.append(f"| &nbsp;&nbsp;{r['figure'].strip()} | {cell(r['wall'])} | {cell(r['cpu'])} | | |")
        else:
            verdict = " / ".join("met" if ok else "**NOT met**" for ok in r["met"])
            out.append(f"| {r['figure']} | {cell(r['wall'])} | {cell(r['cpu'])} | {r['target']} | {verdict} |")
    out += ["", " ".join(line.strip() for line in data["target_notes"])]
    return "\n".join(out) + "\n"


def render_sections(data):
    """docs/performance.md's region benchmark-sections: every section's lines as the benchmark printed them."""
    out = []
    for s in data["sections"]:
        if s["title"] in ("machine", targets.TITLE):        # the recording paragraph and the targets table
            continue
        out += [f"**{s['title']}**", "", "```", *s["lines"], "```", ""]
    return "\n".join(out)


def render_summary(data):
    """README.md's region benchmark-summary: which targets the recorded run meets."""
    rows = [r for r in data["targets"] if r["target"] is not None]
    missed = [r for r in rows if not all(r["met"])]
    when = f"{data['date']}, commit {data['commit']}, load average {data['machine']['load']} at the start"
    kind = "a quick smoke run, not the real figures" if data["quick"] else "a full run"
    out = [f"The recorded run ({kind}; {when}) meets {len(rows) - len(missed)} of its {len(rows)} targets (in wall "
           f"and in CPU time, where both are measured)" + ("." if not missed else "; not met:"), ""]
    for r in missed:
        figures = ", ".join(f"{label} {cell(r[k])}" for k, label in (("wall", "wall"), ("cpu", "CPU")) if r[k] is not None)
        which = " / ".join("met" if ok else "NOT met" for ok in r["met"])
        out.append(f"* {r['figure']}: {figures} (target {r['target']}; wall / CPU: {which})")
    return "\n".join(out) + "\n"


def run_kind(data):
    """How the recorded run is described beside a figure quoted from it."""
    quick = "a quick smoke run, not the real figures; " if data["quick"] else ""
    return f"{quick}recorded {data['date']}, load average {data['machine']['load']} at the start"


def render_arm_speed(data):
    """README.md's region arm-speed: the 6-DOF study, the crossings and the specialized code, from the arms sections."""
    f = data["figures"]
    study, replay, model = f["arm_study"], f["arm_replay"], f["arm_model"]
    each = ", ".join(f"{v} {t['cpu']:.1f} s" for v, t in study["variants"].items())
    stop = "" if study["steps"] == 30_000 else f" (stop {data['stop']:g} s: shorter than the goal's 10 s)"
    ratio = {name: m["generic"] / m["specialized"] for name, m in model.items()}
    planar = sorted(v for k, v in ratio.items() if k != "puma560")
    return (f"In the recorded run ({run_kind(data)}) the whole 6-DOF study took {study['timing']['cpu']:.1f} s of CPU "
            f"time without recording{stop}, against the goal of 30 s for 3 runs x 10 s at 1 ms: {each}. The switching "
            f"laws make the PUMA's light wrist joints reverse inside a step {replay['dense, specialized']['crossings']:.1f} "
            f"times per step, and each reversal is an event of the stick-slip plant (§2 of equations.md). The n-joint "
            f"plant locates it on the RK4 step's continuous extension and reaches it with one RK4 step, which brings a "
            f"step from {replay['regula falsi, generic']['evaluations']:.0f} evaluations of the dynamics to "
            f"{replay['dense, generic']['evaluations']:.0f} (4 without a reversal). M and C dq + G run as code "
            f"specialized for the arm (the generic algorithms without their operations on exact zeros and ones, with "
            f"the same numbers), {ratio['puma560']:.1f} times faster for the PUMA and {planar[0]:.1f}-{planar[-1]:.1f} "
            f"times for the planar arms.\n")


def _c_host_figures(data):
    """The sections "C host" and "C host, FMI 3.0 blocks" of a recording: (FMI 2.0 figures, FMI 3.0 figures)."""
    return data["figures"]["c_host"], data["figures"]["c_host_fmi3"]


def render_c_host(data):
    """README.md's region c-host-cost: our FMUs in the C host against the same loop through fmpy, per FMU and step."""
    fmi2, fmi3 = _c_host_figures(data)
    return (f"In a C host (its main thread) the FMI 3.0 blocks cost {fmi3['C host, main thread']:.1f} us CPU per FMU and "
            f"step, {fmi3['ratio']['cpu']:.2f} of the same loop through fmpy (the FMI 2.0 blocks: "
            f"{fmi2['C host, main thread']:.1f} us, {fmi2['ratio']['cpu']:.2f}; `python -m benchmarks`, section "
            f"\"C host\"; {run_kind(data)}).\n")


def render_c_host_table(data):
    """docs/interop.md's region c-host-table: sections "C host" and "C host, FMI 3.0 blocks" side by side (CPU)."""
    fmi2, fmi3 = _c_host_figures(data)
    rows2, rows3 = ([k for k in d if k != "ratio"] for d in (fmi2, fmi3))
    out = [f"In the recorded run ({run_kind(data)}; NDO-NTSMC to {data['stop']:g} s, best of {data['repeat']}, pinned "
           f"to one core), us CPU per FMU and step (set inputs, doStep, get outputs):", "",
           "| host | FMI 2.0 blocks | FMI 3.0 blocks |", "| --- | --- | --- |"]
    for k, (two, three) in enumerate(zip(rows2, rows3)):
        label = "fmpy, the same calls from Python (FMI 2.0: the floor section's bare loop)" if k == 0 else two
        bold = "**" if two == "C host, main thread" else ""
        out.append(f"| {label} | {bold}{fmi2[two]:.1f}{bold} | {bold}{fmi3[three]:.1f}{bold} |")
    main, worker = "C host, main thread", "C host, worker thread"
    out += ["", f"C host main thread / fmpy: {fmi2['ratio']['cpu']:.2f} (FMI 2.0), {fmi3['ratio']['cpu']:.2f} (FMI 3.0); "
                f"worker / main thread: {fmi2[worker] / fmi2[main]:.2f}, {fmi3[worker] / fmi3[main]:.2f}."]
    before = "before: pythonfmu's binary, worker thread"
    if before in fmi2 and before in fmi3:
        out[-1] += (f"  Without the loader, each call from a thread without a Python thread state cost "
                    f"{(fmi2[before] - fmi2[worker]) / 3:.0f} us (FMI 2.0) and {(fmi3[before] - fmi3[worker]) / 3:.0f} us "
                    f"(FMI 3.0) for the thread state pythonfmu created and destroyed (3 calls per FMU step).")
    more = "more" if fmi3[main] > fmi2[main] else "less"
    out[-1] += f"  The FMI 3.0 blocks cost {more} per step than the FMI 2.0 ones in the C host."
    return "\n".join(out) + "\n"
