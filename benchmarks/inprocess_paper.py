"""The paper study's closed loop with no FMI at all: the FMUs' model code called in one Python loop.

The loop calls the same functions of fmus/shared that the four FMUs call, with the same
parameter values (from the system description), in the order and with the data flow of the
Gauss-Seidel master: per step plant, observer, trajectory, controller, each reading the
freshest outputs.  It therefore computes the co-simulation's numbers (the benchmark checks that
every recorded value is equal) and its time is the cost of the equations alone: the
co-simulation's time above it is what FMI, pythonfmu and the master cost.
Only the paper topology is supported (trajectory, plant, controller, optional observer).
"""
import csv

from fmus.shared import arm, control, ndo, plant, trajectory

INTEGER = {"law", "beta", "alpha", "pd_compensation", "n_substeps"}
COLUMNS = (["trajectory." + f"{v}[{i}]" for v in ("qd", "dqd", "ddqd") for i in (1, 2)]
           + ["plant." + f"{v}[{i}]" for v in ("q", "dq", "tau_f") for i in (1, 2)])


def _parameters(component, defaults):
    """Parameter name -> value (vectors as lists, Kff as rows), typed as the FMU's variables are."""
    values = dict(defaults)
    for name, value in component.parameters.items():
        base, _, index = name.partition("[")
        value = int(value) if base in INTEGER else float(value)
        if not index:
            values[base] = value
        elif "," in index:
            i, j = (int(x) - 1 for x in index[:-1].split(","))
            values[base][i][j] = value
        else:
            values[base][int(index[:-1]) - 1] = value
    return values


def prepare(system):
    """Everything the loop needs from a cosim.config.System of the paper study."""
    comps = system.components
    physics = {k: float(v) for k, v in arm.TABLE1.items()}
    traj = _parameters(comps["trajectory"], {"amplitude": [1.0] * 2, "omega": [0.0] * 2, "phase": [0.0] * 2,
                                             "offset": [0.0] * 2})
    pl = _parameters(comps["plant"], {**physics, "eta_v": [0.5, 0.5], "mu_c": [10.0, 10.0], "q0": [0.5, 0.5],
                                      "dq0": [0.0, 0.0], "n_substeps": 1})
    ctl = _parameters(comps["controller"], {**physics, "law": 0, "c1": [0.9, 0.9], "beta": 5, "alpha": 3,
                                            "chi0": 10.0, "chi1": 20.0, "chi2": 30.0, "u2_eps": 1e-3,
                                            "u2_phi": 0.0, "kp": 400.0, "kd": 100.0, "pd_compensation": 0,
                                            "Kff": [[1.0, 0.0], [0.0, 1.0]]})
    obs = None
    if "observer" in comps:
        obs = _parameters(comps["observer"], {**physics, "r": 250.0, "f_hat0": [0.0, 0.0], "n_substeps": 1})
    return traj, pl, ctl, obs


def _torque(c, q, dq, qd, dqd, ddqd, f_hat):
    p = {name: c[name] for name in arm.TABLE1}
    if c["law"] == control.PD:
        tau = control.pd(q, dq, qd, dqd, ddqd, p, c["kp"], c["kd"], c["pd_compensation"])
    else:
        tau = control.ntsmc(q, dq, qd, dqd, ddqd, p, c["c1"], c["beta"], c["alpha"],
                            (c["chi0"], c["chi1"], c["chi2"]), c["u2_eps"], c["u2_phi"])
    return control.feedforward(tau, c["Kff"], f_hat)


def run(system, out=None):
    """Run the loop over the system's time grid; write the CSV rows to the open file ``out`` (or
    keep none) and return the last row.  Columns: time, the trajectory and plant outputs, then
    observer.f_hat[i] when there is an observer, then controller.tau[i]."""
    exp = system.experiment
    traj, pl, ctl, obs = prepare(system)
    tp = {name: pl[name] for name in arm.TABLE1}
    op = {name: obs[name] for name in arm.TABLE1} if obs else None
    start, h, n = exp.start, exp.step, exp.n_steps
    writer = csv.writer(out, lineterminator="\n") if out is not None else None

    ref = trajectory.reference(start, traj["amplitude"], traj["omega"], traj["phase"], traj["offset"])
    q, dq = list(pl["q0"]), list(pl["dq0"])
    tau_f = arm.sliding_friction(dq, [(v > 0) - (v < 0) for v in dq], pl["eta_v"], pl["mu_c"])
    z = ndo.initial_state(dq, obs["f_hat0"], obs["r"]) if obs else None   # as the observer FMU at t0
    f_hat = ndo.estimate(z, dq, obs["r"]) if obs else [0.0, 0.0]
    tau = _torque(ctl, q, dq, ref[0], ref[1], ref[2], f_hat)
    row = [start, *ref[0], *ref[1], *ref[2], *q, *dq, *tau_f] + (f_hat if obs else []) + tau
    if writer:
        writer.writerow(["time"] + COLUMNS + (["observer.f_hat[1]", "observer.f_hat[2]"] if obs else [])
                        + ["controller.tau[1]", "controller.tau[2]"])
        writer.writerow(row)
    for k in range(1, n + 1):
        t = start + (k - 1) * h
        q, dq, tau_f = plant.step(q, dq, tau, h, pl["n_substeps"], tp, pl["eta_v"], pl["mu_c"])
        if obs:
            z = ndo.step(z, q, dq, tau, h, obs["n_substeps"], op, obs["r"])
            f_hat = ndo.estimate(z, dq, obs["r"])
        ref = trajectory.reference(t + h, traj["amplitude"], traj["omega"], traj["phase"], traj["offset"])
        tau = _torque(ctl, q, dq, ref[0], ref[1], ref[2], f_hat)
        row = [start + k * h, *ref[0], *ref[1], *ref[2], *q, *dq, *tau_f] + (f_hat if obs else []) + tau
        if writer:
            writer.writerow(row)
    return row
