"""Section "arms": FMUs built for an arm (fmus/arm_build.py), n = 2, 3 and 6 joints.

  model cost  one evaluation of M(q) and C dq + G by the generic RNEA and CRBA and by the code traced
              from them for the arm (fmus/shared/specialized.py), and one forward dynamics, in us
  plant alone the PUMA 560 plant on the torques of an NDO-NTSMC run, the regula falsi and the dense crossing
              search (docs/equations.md 2) with the generic and the specialized model, interleaved:
              forward-dynamics evaluations, crossings and us per step, and the two searches' distance
  step cost   each FMU's doStep + setReal + getReal per step (CPU time, one instrumented run), for
              the paper's closed-form FMUs and for the n-joint code on the paper arm (n = 2), the
              3-link planar arm (also with FMI 3.0 blocks, examples/planar3_fmi3.json, and their cost
              over the FMI 2.0 blocks') and the PUMA 560; NDO-PD is smooth, NDO-NTSMC's switching law
              makes joints reverse within steps, which costs the plant crossing searches (docs/equations.md 2)
  6-DOF study every variant of examples/puma560.json, co-simulated, wall and CPU time (goal: < 30 s
              for 3 runs x 10 s at 1 ms, issue 14)
"""
import random
import time
from pathlib import Path

from cosim.description import config
from cosim.results import recorder
from cosim.run import execution, step_loop
from fmus import arms
from fmus.shared import chain, plant
from studies.arm_studies import paper_with_arm

from .split import instrumented, wrapper_cost
from .timing import ROOT, Section, best_of, cosim, us

STUDIES = {"planar3": ROOT / "examples" / "planar3.json", "puma560": ROOT / "examples" / "puma560.json",
           "planar3_fmi3": ROOT / "examples" / "planar3_fmi3.json"}
BLOCKS = ("plant", "observer", "controller")


def step_costs(path, variant, stop, tmp):
    """{block: us per step} of one instrumented run."""
    run = execution.Run(config.load(path).system(variant, {"stop": stop}))
    n = run.system.experiment.n_steps
    _, inside = wrapper_cost()
    counters = {}
    with instrumented(counters), step_loop.python_loop():   # the compiled loop makes its calls in C, unseen
        cosim(run, [recorder.CsvRecorder(Path(tmp) / "arms_split.csv")])
    return {b: us(sum(max(0.0, s - c * inside) for (name, k), (s, c) in counters.items()
                      if name == b and k in ("do_step", "set_real", "get_real")), n) for b in BLOCKS}


def model_costs(name, repeat):
    """(generic M + C dq + G, specialized (mass_and_rest), forward dynamics) in us per evaluation, CPU time,
    best of ``repeat`` over 500 random states."""
    model = chain.Chain(arms.load(ROOT / "examples" / "arms" / f"{name}.json"))
    rng = random.Random(14)
    states = [([rng.uniform(-3, 3) for _ in range(model.n)], [rng.uniform(-1, 1) for _ in range(model.n)])
              for _ in range(500)]
    mode, tau = [1] * model.n, [1.0] * model.n

    def generic(q, dq):                     # the rotations of q are made once and shared, as in the generic code
        return model.crba(q), model.rnea(q, dq, None)

    def forward(q, dq):
        return plant.accelerations(q, dq, mode, tau, model, model.viscous, model.coulomb)

    found = []
    for fn in (generic, lambda q, dq: model.mass_and_rest(q, dq, tau), forward):
        best = float("inf")
        for _ in range(repeat):
            c0 = time.process_time()
            for q, dq in states:
                fn(q, dq)
            best = min(best, time.process_time() - c0)
        found.append(us(best, len(states)))
    return found


def plant_replays(stop, repeat):
    """{(dense search, specialized model): (evaluations of M and C dq + G, crossings, CPU us) per step} of the
    PUMA plant alone on the torques of an NDO-NTSMC run (best of ``repeat``, interleaved; the counting wrappers
    cost well under 1 %), the largest |q| difference between the two searches on the specialized model, and
    whether that with the dense search gave the co-simulated plant's states (it is the FMU's code)."""
    run = execution.Run(config.load(STUDIES["puma560"]).system("NDO-NTSMC", {"stop": stop}))
    memory = recorder.MemoryRecorder()
    cosim(run, [memory])
    frame, h = memory.frame(), run.system.experiment.step
    taus, qs, dqs = (frame[[f"{v}[{i}]" for i in range(1, 7)]].to_numpy().tolist()
                     for v in ("controller.tau", "plant.q", "plant.dq"))
    counts = {}

    def counted(what, fn):
        def wrapped(*a):
            counts[what] += 1
            return fn(*a)
        return wrapped

    def replay(dense, specialized):
        m = chain.Chain(arms.load(ROOT / "examples" / "arms" / "puma560.json"))
        m.dense_crossings = dense
        generic = (lambda q, dq: (m.crba(q), m.rnea(q, dq, None)))
        m._mass_and_bias = counted("evaluations", m._mass_and_bias if specialized else generic)
        q, dq, states = qs[0], dqs[0], [(qs[0], dqs[0])]
        for tau in taus[:-1]:
            q, dq, _ = plant.step(q, dq, tau, h, 1, m, m.viscous, m.coulomb)
            states.append((q, dq))
        return states

    cases = [(dense, specialized) for dense in (False, True) for specialized in (False, True)]
    found, trajectories, steps = {}, {}, len(taus) - 1
    searches = {name: getattr(plant, name) for name in ("_dense_crossing", "_bracketed_crossing")}
    for name, search in searches.items():
        setattr(plant, name, counted("crossings", search))
    try:
        for _ in range(repeat):
            for case in cases:
                counts.update(evaluations=0, crossings=0)
                c0 = time.process_time()
                trajectories[case] = replay(*case)
                cost = us(time.process_time() - c0, steps)
                found[case] = (counts["evaluations"] / steps, counts["crossings"] / steps,
                               min(cost, found.get(case, (0, 0, cost))[2]))
    finally:
        for name, search in searches.items():
            setattr(plant, name, search)
    apart = max(abs(a - b) for (qa, _), (qb, _) in zip(trajectories[True, True], trajectories[False, True])
                for a, b in zip(qa, qb))
    return found, apart, trajectories[True, True] == list(zip(qs, dqs))


def measure(args, tmp, summary):
    stop = min(args.stop, 1.0)
    found, apart, same = plant_replays(stop, args.repeat)
    s = Section(f"arms: the PUMA 560 plant alone on the torques of a {stop:g} s NDO-NTSMC run (CPU time)")
    s.line(f"{'crossing search, model':34s} {'evaluations':>11s} {'crossings':>10s} {'us':>8s}  [per step]")
    replay = summary["arm_replay"] = {}
    for (dense, specialized), (evaluations, crossings, cost) in found.items():
        label = f"{'dense' if dense else 'regula falsi'}, {'specialized' if specialized else 'generic'}"
        replay[label] = {"evaluations": evaluations, "crossings": crossings, "us": cost}
        label += {(False, False): " (before)", (True, True): " (the FMU's)"}.get((dense, specialized), "")
        s.line(f"{label:34s} {evaluations:11.2f} {crossings:10.2f} {cost:8.1f}")
    s.line(f"largest |q| difference of the two searches over the run: {apart:.1e} rad; the FMU's code gives the "
           f"co-simulated states: {'identical' if same else 'NOT identical'}")
    s = Section("arms: one evaluation of the n-joint model (CPU time, us)")
    s.line(f"{'arm':10s} {'n':>2s} {'M, C dq + G generic':>20s} {'specialized':>12s} {'ratio':>6s} "
           f"{'forward dynamics':>17s}")
    costs = summary["arm_model"] = {}
    for name, n in (("paper2", 2), ("planar3", 3), ("puma560", 6)):
        g, sp, fd = model_costs(name, args.repeat)
        costs[name] = {"generic": g, "specialized": sp, "forward_dynamics": fd}
        s.line(f"{name:10s} {n:2d} {g:20.1f} {sp:12.1f} {g / sp:6.2f} {fd:17.1f}")
    s = Section(f"arms: FMU step cost for n = 2, 3, 6 (one instrumented run of {stop:g} s each, CPU time)")
    s.line(f"{'arm':28s} {'n':>2s} {'variant':10s} " + " ".join(f"{b:>10s}" for b in BLOCKS) + "  [us per step]")
    cases = [("paper, closed form", 2, ROOT / "paper.json"), ("paper arm, n-joint code", 2, paper_with_arm(Path(tmp))),
             ("3-link planar", 3, STUDIES["planar3"]), ("3-link planar, FMI 3.0", 3, STUDIES["planar3_fmi3"]),
             ("PUMA 560", 6, STUDIES["puma560"])]
    costs = {}
    for label, n, path in cases:
        for variant in ("NDO-PD", "NDO-NTSMC"):
            c = costs[label, variant] = step_costs(path, variant, stop, tmp)
            s.line(f"{label:28s} {n:2d} {variant:10s} " + " ".join(f"{c[b]:10.1f}" for b in BLOCKS))
    for variant in ("NDO-PD", "NDO-NTSMC"):
        fmi3, fmi2 = costs["3-link planar, FMI 3.0", variant], costs["3-link planar", variant]
        s.line(f"FMI 3.0 / FMI 2.0 blocks, 3-link planar, {variant:10s} " + " ".join(
            f"{b} {fmi3[b] / fmi2[b]:.2f}" for b in BLOCKS) + f"; all three {sum(fmi3.values()) / sum(fmi2.values()):.2f}")
    summary["arms"] = costs

    s = Section(f"arms: the 6-DOF study, examples/puma560.json, every variant, stop {args.stop:g} s, no recording")
    study = config.load(STUDIES["puma560"])
    total, steps, each = None, 0, {}
    for variant in study.variant_names:
        run = execution.Run(study.system(variant, {"stop": args.stop}))
        (t,) = best_of(1, lambda: cosim(run))
        each[variant] = t
        steps += run.system.experiment.n_steps
        total = t if total is None else total + t
        s.line(f"{variant:12s} {t.wall:7.2f} s wall {t.cpu:7.2f} s CPU  {us(t.cpu, run.system.experiment.n_steps):7.0f} us/step")
    s.line(f"{'whole study':12s} {total.wall:7.2f} s wall {total.cpu:7.2f} s CPU  ({steps} steps; goal at 10 s: < 30 s)")
    summary["arm_study"] = {"timing": total, "steps": steps, "variants": each}
