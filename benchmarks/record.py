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
        figures = ", ".join(f"{k} {cell(r[k])}" for k in ("wall", "cpu") if r[k] is not None)
        which = " / ".join("met" if ok else "NOT met" for ok in r["met"])
        out.append(f"* {r['figure']}: {figures} (target {r['target']}; wall / CPU: {which})")
    return "\n".join(out) + "\n"
