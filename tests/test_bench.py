"""Smoke test of the benchmark: ``python -m benchmarks`` runs and prints every section.

No figure is checked (timings are printed, never asserted).  What is checked can fail for a
reason: a section missing or crashing, and the in-process loop of benchmarks/inprocess_paper.py
computing other numbers than the co-simulation (it must write the same CSV, byte for byte: when
an FMU's equations or the master's initialization change on purpose, that loop must follow),
also where it takes every parameter from the FMUs' defaults.

The default run is the whole report on the smallest sizes that still exercise every code path
(SMALL: two ring sizes and two step counts, so that the marginal costs exist; one sweep sample
of one variant); ``--quick`` as a user runs it is the same check, marked slow (.ci/run runs it).
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SECTIONS = ["== machine", "== paper study", "== per-step split", "== FMI call floor", "== C host", "== C host, FMI 3.0 blocks", "== self-contained FMUs", "== masters",
            "== scaling", "== memory", "== libcosim", "== arms", "== whole process", "== sweep throughput",
            "== start-up: fresh processes", "== start-up: import time of each part", "== start-up: the rest", "== targets"]

#: ``python -m benchmarks --quick --no-pin`` with the sizes of the report cut down: parse_args's results
#: are replaced (every section reads its sizes from them), and the sweep section's Monte Carlo study
#: gets one sample of one variant (it sets its --quick sizes itself, in the file it writes), run
#: --in-process (its --serial runs would start a process per FMU and run; isolated serial sweeps are
#: tests/test_errors_sweep.py's, and the quick benchmark's own commands the slow test's below), and its three
#: commands run in this process through cosim.sweep.cli.main, timed as the section times a child (a child
#: Python each only added start-up and imports of dask and pandas, 1-2 CPU-s; ``python -m cosim.sweep --serial
#: --in-process`` as a process is tests/test_errors_sweep.py's and test_sweep.py's; the sweep's own printout,
#: not the report's, is set aside; the Python loop through step_loop.python_loop as the section's
#: COSIM_STEP_LOOP=python does in a child).  The fresh processes of "whole process" and "start-up" (the
#: -X importtime run too) run once each, without the unmeasured warm-up run before the timed one
#: (process.warm_up: it only steadies a figure this test does not read; the slow test keeps it).
SMALL = """
import contextlib, io, json, sys, time
from pathlib import Path
from benchmarks import __main__ as bench, process
from benchmarks.timing import Timing
from cosim.run import step_loop
from cosim.sweep import cli as sweep_cli

parse_args, run_process = bench.parse_args, process._process


def small(argv):
    args = parse_args(argv)
    args.stop, args.chains, args.rings, args.chain_steps = 0.02, [1, 2], [1], 20
    args.steps, args.memory_steps = [20, 40], 200
    return args


def one_sample(argv, env=None):
    if "cosim.sweep" not in argv:
        return run_process(argv, env)
    path = Path(argv[2])
    source = json.loads(path.read_text())
    study = json.loads(Path(source["system"]).read_text())
    source.update(samples=1, variants=[next(iter(study["variants"]))], experiment={"stop": 0.02},
                  analysis={"from_time": 0.01})
    path.write_text(json.dumps(source))
    if "--in-process" not in argv:
        argv = [*argv, "--in-process"]
    assert argv[:2] == ["-m", "cosim.sweep"] and env in (None, process.PYTHON_LOOP), (argv, env)

    def go():
        w0, c0 = time.perf_counter(), time.process_time()
        with contextlib.redirect_stdout(io.StringIO()), step_loop.python_loop() if env else contextlib.nullcontext():
            code = sweep_cli.main([str(a) for a in argv[2:]])
        if code != 0:
            raise SystemExit(f"benchmarks: python {' '.join(map(str, argv))} failed: exit {code}")
        return Timing(time.perf_counter() - w0, time.process_time() - c0)
    return go


bench.parse_args, process._process, process.warm_up = small, one_sample, lambda *runs: None
sys.argv[1:] = ["--quick", "--no-pin", *sys.argv[1:]]
bench.cli()
"""


def section(out, title):
    """The lines of one section of the report."""
    return out.split(f"\n== {title}", 1)[1].split("\n== ", 1)[0]


def check_report(done):
    """Every section printed, the in-process loop and the plant replay computing the co-simulation's numbers."""
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    out = done.stdout
    missing = [s for s in SECTIONS if s not in out]
    assert not missing, f"sections missing: {missing}\n{out}"
    study = section(out, "paper study")
    runs = [line for line in study.splitlines() if line.strip().startswith(("NDO-NTSMC", "NTSMC", "NDO-PD"))]
    assert len(runs) == 3, study
    assert all(line.rstrip().endswith("identical") for line in runs), \
        f"the in-process loop (benchmarks/inprocess_paper.py) or a step loop computes other numbers:\n{study}"
    for name in ("trajectory", "plant", "observer", "controller"):
        assert f"\n  {name} " in section(out, "per-step split"), name
    assert "co-simulated states: identical" in section(out, "arms: the PUMA 560 plant alone"), \
        "the plant replay of benchmarks/arms.py no longer runs the plant FMU's code"
    assert "last outputs, C host vs fmpy's loop: identical" in section(out, "C host, FMI 3.0 blocks")
    for fmi in (2, 3):
        assert "step cost self-contained / without = " in section(out, f"self-contained FMUs, FMI {fmi}.0 blocks")
    parts = section(out, "start-up: import time of each part")
    for part in ("numpy", "fmpy (lxml, attrs)", "cosim (the standard library it imports)", "all imports"):
        assert f"\n  {part} " in parts, f"{part}:\n{parts}"
    table = section(out, "targets")
    for figure in ("master overhead above the fmpy floor", "co-simulated study / in-process loop",
                   "whole study, co-simulation time", "linear in FMUs", "linear in steps", "flat memory",
                   "C host (main thread) / fmpy",
                   "issue 16: co-simulated study / in-process loop", "issue 16: ours / ecos, ring of 1",
                   "issue 16: ours / libcosim, ring of 1", "issue 16: whole process", "issue 26: start-up",
                   "issue 26: whole process, ours / libcosim, both writing", "issue 22: one-FMU run"):
        assert figure in table, figure


def test_benchmark_prints_every_section(tmp_path):
    done = subprocess.run([sys.executable, "-c", SMALL, "--record", str(tmp_path / "b.json")], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    check_report(done)
    sections = json.loads((tmp_path / "b.json").read_text())["result"]["sections"]   # --record keeps what it printed
    printed = done.stdout.splitlines()
    assert [line[2:] for line in printed if line.startswith("  ")] == [line for s in sections for line in s["lines"]]
    titles = [line for line in printed if line.startswith("== ")]
    assert len(titles) == len(sections) and all(t.startswith(f"== {s['title']} ") for t, s in zip(titles, sections))


@pytest.mark.slow
def test_quick_benchmark_prints_every_section():
    """``python -m benchmarks --quick`` exactly as docs/performance.md gives it (pinned, its own sizes)."""
    check_report(subprocess.run([sys.executable, "-m", "benchmarks", "--quick"], cwd=ROOT, capture_output=True,
                                text=True, timeout=600))


def test_inprocess_loop_takes_the_defaults_of_the_fmus(tmp_path):
    """With no parameter set in the system description, the loop runs on the FMUs' own defaults."""
    from benchmarks import inprocess_paper
    from cosim.description import config
    from cosim.results import recorder
    from cosim.run import execution

    data = json.loads((ROOT / "paper.json").read_text())
    for component in data["components"].values():
        component["parameters"] = {}
    (tmp_path / "defaults.json").write_text(json.dumps(data))
    study = config.load(tmp_path / "defaults.json")
    same = {}
    for variant in study.variant_names:
        run = execution.Run(study.system(variant, {"stop": 0.2}))
        run.execute([recorder.CsvRecorder(tmp_path / "cosim.csv")])
        with open(tmp_path / "loop.csv", "w", newline="", encoding="utf-8") as out:
            inprocess_paper.run(run, out)
        same[variant] = (tmp_path / "cosim.csv").read_bytes() == (tmp_path / "loop.csv").read_bytes()
    assert same == {"NDO-NTSMC": True, "NTSMC": True, "NDO-PD": True}


@pytest.mark.slow
def test_before_after_runs_each_variant_in_both_checkouts():
    """``python -m benchmarks.before_after`` (docs/performance.md) against this checkout itself: its timed
    script runs the current package layout (it imported modules that had moved), one row per variant."""
    r = subprocess.run([sys.executable, "-m", "benchmarks.before_after", str(ROOT), "--config", "paper.json",
                        "--stop", "0.01", "--repeat", "1", "--cpu", str(min(os.sched_getaffinity(0)))],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = [line.split()[0] for line in r.stdout.splitlines()[2:-1]]
    assert rows == ["NDO-NTSMC", "NTSMC", "NDO-PD", "whole"], r.stdout


def test_isolation_floor_counts_one_wait_at_most_per_side_and_round_trip():
    """The floor of isolation (benchmarks/isolation_floor.c) runs shared.c's own handshake: each side sleeps about
    once per round trip at most (a side that never slept, or spun on its futex, would count more; a wait slice
    that runs out on a loaded machine counts one more now and then), on one core and on two, hosts in turn and
    at once."""
    from benchmarks import isolation_floor

    for master, host in isolation_floor.placements().values():
        for hosts, at_once in ((1, False), (3, True)):
            got = isolation_floor.round_trip(300, hosts, at_once, master, host)
            assert got["wall_us"] > 0 and got["cpu_us"] > 0
            assert 0 <= got["master_waits"] <= 1.1 and 0 <= got["host_waits"] <= 1.1, got
