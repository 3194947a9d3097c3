"""A study: the plan's unfinished runs, run by an executor, their rows appended to runs.csv."""
import hashlib
import json
import signal
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import Interrupted
from ..fmi import blackbox
from ..results.progress import ProgressLine
from .results import RESULTS_FILE, ResultsFile

FMUS_FILE = "fmus.json"     # SHA-256 of the FMUs runs.csv was started with


class RunProgress:
    """The study's progress line: runs done of those planned, failures, and an estimate of the time left."""

    def __init__(self, total, already, stream=None, enabled=True):
        self.total, self.done, self.failed, self.new = total, already, 0, 0
        self.line = ProgressLine("runs", total, stream, enabled)

    def update(self, status):
        self.done += 1
        self.new += 1
        self.failed += status != "ok"
        left = (self.total - self.done) * self.line.elapsed / self.new
        self.line.update(self.done, self._counts() + (f", ~{left:.0f} s left" if self.done < self.total else ""))

    def _counts(self):
        return f"{self.done}/{self.total}" + (f" ({self.failed} failed)" if self.failed else "")

    def close(self):
        self.line.end(f"{self._counts()} in {self.line.elapsed:.1f} s")


@dataclass
class Outcome:
    planned: int
    skipped: int           # finished before this call (resume)
    ran: int
    failed: int
    complete: bool
    exit_code: int = 0
    warnings: list = field(default_factory=list)


def fmu_digests(plan):
    """{FMU file name: SHA-256} of every FMU the plan uses."""
    return {f.path.name: hashlib.sha256(f.path.read_bytes()).hexdigest()
            for files in plan.files.values() for f in files.values()}


def _fmu_warnings(out, plan, resumed):
    """Record the FMUs a new results file is started with; on resume, say which ones changed since."""
    path, now = out / FMUS_FILE, fmu_digests(plan)
    if not resumed or not path.exists():
        path.write_text(json.dumps(now, indent=1, sort_keys=True) + "\n")
        return []
    before = json.loads(path.read_text())
    changed = sorted(n for n in set(before) | set(now) if before.get(n) != now.get(n))
    if not changed:
        return []
    return [f"{', '.join(changed)} changed since the runs in {out / RESULTS_FILE} were made ({path}); finished "
            f"runs are kept as they are: use another -o, or delete the folder, to run them with these FMUs"]


def _count_done(plan, done):
    """How many of the plan's runs are in ``done``: a new study starts at once however many runs it
    has (counting 10^9 took hours), a resume stops counting once every done run is found."""
    count = 0
    for r in plan.runs if done else ():
        if r.run_id in done:
            count += 1
            if count == len(done):
                break
    return count


def run_plan(plan, out, executor, retry_failed=False, progress=True, log=None):
    """Run the plan's unfinished runs with ``executor``, appending rows to out/runs.csv.

    ``log(message)`` receives the warnings before the runs start (default: print to stderr)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log = log or (lambda message: print(f"warning: {message}", file=sys.stderr))
    results = ResultsFile(out / RESULTS_FILE, plan.columns)
    warnings = _fmu_warnings(out, plan, bool(results.done))
    if results.dropped:
        warnings.append(f"{results.dropped} row(s) of {out / RESULTS_FILE} were cut short (a hard kill?) and are "
                        f"dropped; those runs are done again")
    for w in warnings:
        log(w)
    try:
        if retry_failed:
            failed_before = {i for i, status in results.done.items() if status != "ok"}
            results.forget([r.run_id for r in plan.runs if r.run_id in failed_before])
        total = len(plan.runs)
        bar = RunProgress(total, 0, enabled=progress)
        failed, exit_code, skipped = 0, 0, 0
        try:
            skipped = _count_done(plan, results.done)
            bar.done = skipped
            todo = (r for r in plan.runs if r.run_id not in results.done)     # made as they are submitted
            if skipped < total:
                if hasattr(executor, "epitaph"):     # a run that kills this process: a failed row (cosim.supervisor)
                    executor.epitaph = lambda spec: (results.path, results.line(
                        {"run_id": spec.run_id, "variant": spec.variant, **spec.point, "sample": spec.sample,
                         "status": "failed", "error": blackbox.CRASH, "steps": 0}))
                with executor:
                    for spec, row in executor.results(todo):
                        results.append({"run_id": spec.run_id, "variant": spec.variant, **spec.point,
                                        "sample": spec.sample, **row})
                        failed += row["status"] != "ok"
                        bar.update(row["status"])
        except Interrupted as stop:
            exit_code = stop.exit_code
        except KeyboardInterrupt:
            exit_code = Interrupted.SIGNALS[signal.SIGINT][1]
        bar.close()
        complete = not exit_code and all(r.run_id in results.done for r in plan.runs)
        if complete:
            results.finish([r.run_id for r in plan.runs])
        return Outcome(total, skipped, bar.new, failed, complete, exit_code, warnings)
    finally:
        results.close()


