"""How often the master's time grid t_k = t_0 + k h rounds past the stop time (docs/interop.md).

No measurement: the count follows from cosim.description.config.Experiment, on the (stop, step) pairs
that tests/test_conformance.py checks one by one (the last step shortened to land on stop exactly).
"""
from cosim.description import config

#: 9 stop times [s] x 13 communication steps [s]
STOPS = (1, 2, 3, 5, 10, 20, 30, 60, 100)
STEPS = (1e-4, 2e-4, 2.5e-4, 5e-4, 1e-3, 2e-3, 2.5e-3, 5e-3, 1e-2, 2e-2, 2.5e-2, 5e-2, 0.1)


def pairs_past():
    """The (stop, step) pairs whose t_n-1 + h, computed as the grid computes it, exceeds stop."""
    past = []
    for stop in STOPS:
        for step in STEPS:
            exp = config.Experiment(stop=float(stop), step=step)
            if exp.time(exp.n_steps - 1) + step > stop:
                past.append((stop, step))
    return past


def render():
    """The bullet of docs/interop.md on the stop time."""
    past = pairs_past()
    example = next((p for p in past if p[0] == 10), past[0])
    stops = ", ".join(map(str, STOPS))
    return ("* **The stop time.** The master's grid is t_k = t_0 + k h; t_n-1 + h rounds past the stop time for\n"
            f"  {len(past)} of the {len(STOPS) * len(STEPS)} pairs of stop ({stops} s) and step "
            f"({STEPS[0]:g} ... {STEPS[-1]:g} s) tested,\n"
            f"  e.g. stop {example[0]}, step {example[1]:g}.  Strict FMUs (OpenModelica's CS FMUs) refuse a time past "
            "the stop\n"
            "  time of `fmi2SetupExperiment`, so the last step is shortened by the ulp that lands it exactly\n"
            "  on stop, and the last row is at stop; every other step is h, so runs stay bit-identical.\n")
