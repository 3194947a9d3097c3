"""Section "scaling": rings of 1 to 30 copies of a small pythonfmu FMU, and runs of 1e3 to 1e5 steps:
the marginal cost of one more FMU and of one more step."""
from cosim.description import config
from cosim.run import execution

from .timing import Section, best_of, chain_config, recorded, us


def measure(args, bench_fmus, tmp, summary):
    s = Section("scaling: rings of a small pythonfmu FMU (first-order lag), CSV recording")
    lag = bench_fmus["lag"]
    params = lambda i: {"T": 0.05 + 0.01 * i, "y0": 1.0 if i == 0 else 0.0}  # noqa: E731

    def ring(n_fmus, steps):
        run = execution.Run(config.load(chain_config(tmp, lag, n_fmus, steps * 1e-3, params=params)).system())
        (t,) = best_of(args.repeat if steps <= 10_000 else 1, recorded(run, tmp / "ring.csv"))
        s.line(f"{n_fmus:5d} {steps:7d} {t.wall:8.3f} {t.cpu:8.3f} {us(t.cpu, steps):9.1f} "
               f"{us(t.cpu, steps * n_fmus):12.2f}")
        return t.cpu

    s.line(f"{'FMUs':>5s} {'steps':>7s} {'wall':>8s} {'CPU':>8s} {'us/step':>9s} {'us/FMU/step':>12s}  (CPU time)")
    by_fmus = {n: ring(n, args.chain_steps) for n in args.chains}
    by_steps = {n: ring(3, n) for n in args.steps}

    def increments(times, per):
        keys = sorted(times)
        return [(a, b, us(times[b] - times[a], (b - a) * per)) for a, b in zip(keys, keys[1:])]

    fmu_inc = increments(by_fmus, args.chain_steps)
    step_inc = increments(by_steps, 3)
    s.line("marginal cost of one more FMU [us/FMU/step]: " + ", ".join(f"{a}->{b}: {c:.2f}" for a, b, c in fmu_inc))
    s.line("marginal cost of one more step [us/FMU/step]: " + ", ".join(f"{a:.0e}->{b:.0e}: {c:.2f}"
                                                                      for a, b, c in step_inc))
    s.line("linear = the marginal costs are equal; the first FMU also pays the per-step cost of the master")
    s.line("(loop, row, CSV line), the first steps the instantiation")
    summary["scaling"] = {"fmus": fmu_inc[-1][2] / fmu_inc[0][2], "steps": step_inc[-1][2] / step_inc[0][2]}
