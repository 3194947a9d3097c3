"""Every measured number in README.md and docs/ comes from a run: ``python -m studies.report``.

Text that reports a measurement (or a table the code owns: the exit codes of cosim.errors) sits in a
marked region of README.md or docs/*.md,

    <!-- begin NAME (written by python -m studies.report) -->
    ...
    <!-- end NAME -->

and is written from the measurements in docs/data/*.json, which this command makes (each file
records the command, the commit and the machine).  So a change in the code changes the text:

    python -m studies.report                      # measure everything (about 25 min on 2 cores, and the
                                                  # benchmark's run), write it all
    python -m studies.report --only paper ensemble   # measure these, rewrite every region
    python -m studies.report --only benchmarks    # python -m benchmarks --record (30 min at load 6-11), rewrite all
    python -m studies.report --render             # rewrite the regions from docs/data, run nothing
    python -m studies.report --check              # exit 1 when a region differs from its data

tests/test_report.py checks that every region is written here and matches its data, and runs
the cheap measurements again (the closed forms, the deterministic NDO-PD run).
"""
import argparse
import json
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

from cosim import errors

from . import (ambiguities, arm_properties, equation_checks, fmu_facts, libcosim_check, observer_integration,
               paper_runs, paper_text, single_fmu_check, step_convergence, stop_grid, sweep_text)

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "docs" / "data"
DOCUMENTS = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
REGION = re.compile(r"<!-- begin (?P<name>[\w-]+) \(written by python -m studies\.report\) -->\n(?P<body>.*?)"
                    r"(?P<indent>[ \t]*)<!-- end (?P=name) -->", re.S)      # indented in a list item

#: measurement name -> (function(measured data so far) -> JSON-able result, what it runs)
MEASUREMENTS = {
    "paper": (lambda d: paper_runs.measure_study(ROOT / "paper.json", ROOT / "docs" / "figures"),
              "python -m cosim.master paper.json, figures into docs/figures"),
    "boundary-layer": (lambda d: paper_runs.measure_study(ROOT / "paper_boundary_layer.json",
                                                            ROOT / "docs" / "figures" / "boundary_layer"),
                       "python -m cosim.master paper_boundary_layer.json, figures into docs/figures/boundary_layer"),
    "ensemble": (lambda d: paper_runs.measure_ensembles(ROOT, ROOT / "docs" / "figures"),
                 "python -m cosim.master paper.json --ensemble 32 (and paper_boundary_layer.json)"),
    "observer-theory": (lambda d: paper_runs.measure_theory(d["paper"]),
                        "closed forms of r M(q)^-1 at the paper run's friction steps"),
    "observer-integration": (lambda d: observer_integration.study(), "python -m studies.observer_integration"),
    "step-convergence": (lambda d: step_convergence.measure(ROOT / "paper.json"), "python -m studies.step_convergence"),
    "reference": (lambda d: paper_runs.measure_reference(ROOT / "paper.json"),
                  "co-simulation against studies/reference.py over 1 s and 10 s"),
    "chattering-h": (lambda d: paper_runs.measure_chattering(ROOT / "paper.json"),
                     "NDO-NTSMC and NTSMC at h = 0.1 ms, 8 perturbed runs each"),
    "ambiguities": (lambda d: ambiguities.measure(), "python -m studies.ambiguities"),
    "arm-properties": (lambda d: arm_properties.measure(), "eigenvalues of M(q) of the paper arm, planar3 and the PUMA 560"),
    "sweep-memory": (lambda d: sweep_text.measure_memory(), "python benchmarks/sweep_memory.py (10^6 runs)"),
    "fmu-states": (lambda d: fmu_facts.measure_states(), "serialized FMU states of the paper FMUs and the FMI 3.0 plant"),
    "equation-checks": (lambda d: equation_checks.measure(), "RK4 of the 2-DOF arm: naive sgn friction, printed Coriolis"),
    "libcosim": (lambda d: libcosim_check.measure(), "paper.json's SSP export in libcosim vs our Jacobi"),
    "single-fmu": (lambda d: single_fmu_check.measure(), "one FMU: cosim.simulate vs fmpy.simulate_fmu (and fmusim)"),
    "isolation": (lambda d: _isolation_cost().measure(), "python benchmarks/isolation_cost.py"),
    "benchmarks": (lambda d: _benchmarks().measure(), "python -m benchmarks --record docs/data/benchmarks.json"),
}

#: region name -> (renderer, the measurements it reads)
REGIONS = {
    "results": (paper_text.render_results, ["paper", "ensemble"]),
    "boundary-layer-results": (paper_text.render_boundary, ["boundary-layer", "ensemble"]),
    "observer": (paper_text.render_observer, ["paper", "observer-theory"]),
    "findings": (paper_text.render_findings, ["paper", "ensemble", "boundary-layer", "ambiguities"]),
    "step-convergence": (step_convergence.render, ["step-convergence"]),
    "checks": (paper_text.render_checks, ["reference"]),
    "observer-modes": (paper_text.render_modes, ["observer-theory"]),
    "inertia-bounds": (paper_text.render_inertia, ["observer-theory"]),
    "observer-integration": (observer_integration.render, ["observer-integration"]),
    "r4-chattering": (paper_text.render_chattering, ["ensemble", "chattering-h", "ambiguities"]),
    "r12-rates": (paper_text.render_r12, ["observer-theory"]),
    "ambiguities-intro": (ambiguities.render_intro, ["ambiguities"]),
    "ambiguities-table": (ambiguities.render_table, ["ambiguities"]),
    "ambiguities-findings": (ambiguities.render_findings, ["ambiguities"]),
    "arm-properties": (arm_properties.render, ["arm-properties"]),
    "sweep-durations": (sweep_text.render_durations, ["benchmarks"]),
    "sweep-memory": (sweep_text.render_memory, ["sweep-memory"]),
    "fmu-state-sizes": (fmu_facts.render_states, ["fmu-states"]),
    "observer-substep": (fmu_facts.render_substep, ["arm-properties"]),
    "stiction-why": (equation_checks.render_stiction, ["equation-checks"]),
    "coriolis-energy": (equation_checks.render_energy, ["equation-checks"]),
    "libcosim-measured": (libcosim_check.render, ["libcosim"]),
    "single-fmu-fmpy": (single_fmu_check.render, ["single-fmu"]),
    "exit-codes": (lambda: errors.render_table(kinds=False), []),      # no measurement: the table of cosim.errors
    "exit-codes-catalogue": (errors.render_table, []),
    "stop-grid": (stop_grid.render, []),                              # no measurement: config.Experiment's grid
    "isolation-cost": (lambda data: _isolation_cost().render(data), ["isolation"]),
}


def _isolation_cost():
    """benchmarks/isolation_cost.py (the benchmarks are not installed: from the checkout)."""
    from benchmarks import isolation_cost

    return isolation_cost


def _benchmarks():
    """benchmarks/record.py: ``python -m benchmarks --record`` and the text written from its figures."""
    from benchmarks import record

    return record


#: region name -> its renderer in benchmarks/record.py; each reads the recording "benchmarks"
BENCHMARK_REGIONS = {"benchmark-targets": "render_targets", "benchmark-sections": "render_sections",
                     "benchmark-summary": "render_summary", "arm-speed": "render_arm_speed",
                     "c-host-cost": "render_c_host", "c-host-table": "render_c_host_table"}
REGIONS.update({region: ((lambda name: lambda data: getattr(_benchmarks(), name)(data))(renderer), ["benchmarks"])
                for region, renderer in BENCHMARK_REGIONS.items()})


def load_data(names=None):
    """{measurement: result} from docs/data."""
    return {n: json.loads((DATA / f"{n}.json").read_text(encoding="utf-8"))["result"]
            for n in (names or MEASUREMENTS) if (DATA / f"{n}.json").exists()}


def measure(names):
    """Run the measurements, in the registry's order, and write docs/data/NAME.json for each."""
    DATA.mkdir(parents=True, exist_ok=True)
    data = load_data()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    for name in [n for n in MEASUREMENTS if n in names]:
        function, what = MEASUREMENTS[name]
        t0 = time.perf_counter()
        print(f"measuring {name}: {what}", file=sys.stderr, flush=True)
        data[name] = function(data)
        record = {"measured_by": f"python -m studies.report --only {name}", "what": what,
                  "commit": commit.strip(), "machine": f"{platform.machine()} Python {platform.python_version()}",
                  "seconds": round(time.perf_counter() - t0, 1), "result": data[name]}
        (DATA / f"{name}.json").write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    return data


def regions(text):
    """{name: body} of the marked regions of a document."""
    return {m["name"]: m["body"] for m in REGION.finditer(text)}


def rendered(name, data):
    renderer, needs = REGIONS[name]
    return renderer(*[data[n] for n in needs]).rstrip("\n") + "\n"


def write(data, check=False):
    """Rewrite (or, with check, compare) every marked region; return the names that differ."""
    differ = []
    for path in DOCUMENTS:
        text = path.read_text(encoding="utf-8")

        def body(match):
            name = match["name"]
            new = rendered(name, data) if name in REGIONS else match["body"]
            if new != match["body"]:
                differ.append(f"{path.relative_to(ROOT)}: {name}")
            return f"<!-- begin {name} (written by python -m studies.report) -->\n{new}{match['indent']}<!-- end {name} -->"

        new_text = REGION.sub(body, text)
        if not check and new_text != text:
            path.write_text(new_text, encoding="utf-8")
    return differ


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m studies.report", description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=list(MEASUREMENTS), metavar="NAME",
                   help=f"measure only these: {', '.join(MEASUREMENTS)}")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--render", action="store_true", help="rewrite the regions from docs/data; measure nothing")
    what.add_argument("--check", action="store_true", help="exit 1 if a region differs from its data")
    args = p.parse_args(argv)
    data = load_data() if args.render or args.check else measure(args.only or list(MEASUREMENTS))
    missing = sorted({n for _, needs in REGIONS.values() for n in needs} - set(data))
    if missing:
        sys.exit(f"no data for {', '.join(missing)}: run python -m studies.report --only {' '.join(missing)}")
    differ = write(data, check=args.check)
    for d in differ:
        print(("differs: " if args.check else "wrote: ") + d)
    return 1 if args.check and differ else 0


if __name__ == "__main__":
    from cosim.cli import leave_process

    leave_process(main())   # pythonfmu libraries can corrupt the heap at interpreter teardown
