"""Section "arms": FMUs built for an arm (fmus/arm_build.py), n = 2, 3 and 6 joints.

  step cost   each FMU's doStep + setReal + getReal per step (CPU time, one instrumented run), for
              the paper's closed-form FMUs and for the n-joint code on the paper arm (n = 2), the
              3-link planar arm and the PUMA 560; NDO-PD is smooth, NDO-NTSMC's switching law makes
              joints reverse within steps, which costs the plant crossing searches (docs/equations.md 2)
  6-DOF study every variant of examples/puma560.json, co-simulated, wall and CPU time (goal: < 30 s
              for 3 runs x 10 s at 1 ms, issue 14)
"""
from pathlib import Path

from cosim import config, execution, recorder
from studies.arm_studies import paper_with_arm

from .split import instrumented, wrapper_cost
from .timing import ROOT, Section, best_of, cosim, us

STUDIES = {"planar3": ROOT / "examples" / "planar3.json", "puma560": ROOT / "examples" / "puma560.json"}
BLOCKS = ("plant", "observer", "controller")


def step_costs(path, variant, stop, tmp):
    """{block: us per step} of one instrumented run."""
    run = execution.Run(config.load(path).system(variant, {"stop": stop}))
    n = run.system.experiment.n_steps
    _, inside = wrapper_cost()
    counters = {}
    with instrumented(counters):
        cosim(run, [recorder.CsvRecorder(Path(tmp) / "arms_split.csv")])
    return {b: us(sum(max(0.0, s - c * inside) for (name, k), (s, c) in counters.items()
                      if name == b and k in ("do_step", "set_real", "get_real")), n) for b in BLOCKS}


def measure(args, tmp, summary):
    stop = min(args.stop, 1.0)
    s = Section(f"arms: FMU step cost for n = 2, 3, 6 (one instrumented run of {stop:g} s each, CPU time)")
    s.line(f"{'arm':28s} {'n':>2s} {'variant':10s} " + " ".join(f"{b:>10s}" for b in BLOCKS) + "  [us per step]")
    cases = [("paper, closed form", 2, ROOT / "paper.json"), ("paper arm, n-joint code", 2, paper_with_arm(Path(tmp))),
             ("3-link planar", 3, STUDIES["planar3"]), ("PUMA 560", 6, STUDIES["puma560"])]
    costs = {}
    for label, n, path in cases:
        for variant in ("NDO-PD", "NDO-NTSMC"):
            c = costs[label, variant] = step_costs(path, variant, stop, tmp)
            s.line(f"{label:28s} {n:2d} {variant:10s} " + " ".join(f"{c[b]:10.1f}" for b in BLOCKS))
    summary["arms"] = costs

    s = Section(f"arms: the 6-DOF study, examples/puma560.json, every variant, stop {args.stop:g} s, no recording")
    study = config.load(STUDIES["puma560"])
    total, steps = None, 0
    for variant in study.variant_names:
        run = execution.Run(study.system(variant, {"stop": args.stop}))
        (t,) = best_of(1, lambda: cosim(run))
        steps += run.system.experiment.n_steps
        total = t if total is None else total + t
        s.line(f"{variant:12s} {t.wall:7.2f} s wall {t.cpu:7.2f} s CPU  {us(t.cpu, run.system.experiment.n_steps):7.0f} us/step")
    s.line(f"{'whole study':12s} {total.wall:7.2f} s wall {total.cpu:7.2f} s CPU  ({steps} steps; goal at 10 s: < 30 s)")
    summary["arm_study"] = {"timing": total, "steps": steps}
