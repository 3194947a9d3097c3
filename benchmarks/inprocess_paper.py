"""The paper study's closed loop with no FMI at all: the FMUs' model code called in one Python loop.

The loop calls the same functions of fmus/shared that the four FMUs call, with the same
parameter values (the system description's, over the FMUs' own start values), in the order and
with the data flow of the Gauss-Seidel master: per step plant, observer, trajectory, controller,
each reading the freshest outputs.  It therefore computes the co-simulation's numbers (the
benchmark checks that the CSV it writes is the co-simulation's, byte for byte) and its time is
the cost of the equations alone: the co-simulation's time above it is what FMI, pythonfmu and the
master cost.  Only the paper topology is supported (trajectory, plant, controller, optional observer).
"""
import csv

from fmus.shared import arm, control, ndo, plant, trajectory

COLUMNS = (["trajectory." + f"{v}[{i}]" for v in ("qd", "dqd", "ddqd") for i in (1, 2)]
           + ["plant." + f"{v}[{i}]" for v in ("q", "dq", "tau_f") for i in (1, 2)])


def parameters(prepared, name):
    """Parameter name -> value of component ``name`` of a prepared run (cosim.run.execution.Run): the
    start values of its FMU's model description, with the system description's values over them;
    vectors as lists, matrices as lists of rows, typed as the FMU's variables."""
    variables = prepared.files[name].variables
    given = {v.name: v.start for v in variables.values() if v.causality == "parameter"}
    given.update(prepared.structure.start_values[name])
    values, elements = {}, {}
    for vname, value in given.items():
        value = int(value) if variables[vname].type == "Integer" else float(value)
        base, _, index = vname.partition("[")
        if index:
            elements.setdefault(base, {})[tuple(int(i) - 1 for i in index[:-1].split(","))] = value
        else:
            values[base] = value
    for base, items in elements.items():
        shape = [1 + max(key[d] for key in items) for d in range(len(next(iter(items))))]
        values[base] = ([items[(i,)] for i in range(shape[0])] if len(shape) == 1 else
                        [[items[(i, j)] for j in range(shape[1])] for i in range(shape[0])])
    return values


def _torque(c, q, dq, qd, dqd, ddqd, f_hat):
    p = {name: c[name] for name in arm.TABLE1}
    if c["law"] == control.PD:
        tau = control.pd(q, dq, qd, dqd, ddqd, p, c["kp"], c["kd"], c["pd_compensation"])
    else:
        tau = control.ntsmc(q, dq, qd, dqd, ddqd, p, c["c1"], c["beta"], c["alpha"],
                            (c["chi0"], c["chi1"], c["chi2"]), c["u2_eps"], c["u2_phi"], c["u2_norm"])
    return control.feedforward(tau, c["Kff"], f_hat)


def run(prepared, out=None):
    """Run the loop of a prepared run (cosim.run.execution.Run) over its time grid; write the CSV rows
    to the open file ``out`` (or keep none) and return the last row.  Columns: time, the trajectory
    and plant outputs, then observer.f_hat[i] when there is an observer, then controller.tau[i]."""
    exp = prepared.system.experiment
    traj, pl, ctl = (parameters(prepared, name) for name in ("trajectory", "plant", "controller"))
    obs = parameters(prepared, "observer") if "observer" in prepared.system.components else None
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
        dq_start = dq
        q, dq, tau_f = plant.step(q, dq, tau, h, pl["n_substeps"], tp, pl["eta_v"], pl["mu_c"])
        if obs:
            z = ndo.step(z, q, dq, dq_start, tau, h, obs["n_substeps"], op, obs["r"])
            f_hat = ndo.estimate(z, dq, obs["r"])
        ref = trajectory.reference(t + h, traj["amplitude"], traj["omega"], traj["phase"], traj["offset"])
        tau = _torque(ctl, q, dq, ref[0], ref[1], ref[2], f_hat)
        row = [start + k * h, *ref[0], *ref[1], *ref[2], *q, *dq, *tau_f] + (f_hat if obs else []) + tau
        if writer:
            writer.writerow(row)
    return row
