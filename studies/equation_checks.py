"""docs/equations.md's figures: why the plant needs its stick-slip logic (R9), and the printed Coriolis vector's
energy drift (R2).  Fixed-step RK4 of the 2-DOF arm (fmus/shared/arm.py, Table 1) in numpy; well under a second.

* stiction: q = (0.5, 0.5) at rest, tau = (30, 5) N.m held, h = 1 ms, 2 s; a plain RK4 with sgn(dq) in the right-hand
  side against the plant's step (fmus/shared/plant.py): how far joint 1 creeps, how often dq2 changes sign, and
  the friction the plant reports.
* energy: 5 s of free motion without friction from q = (0.5, 0.5), dq = (1, -2), RK4 at 1 ms, with the Coriolis
  vector as printed in Section 5 and as derived (arm.coriolis): the drift of the total energy.
"""
import math

import numpy as np

from fmus.shared import arm, plant

P = arm.TABLE1
H = 1e-3


def printed_coriolis(q, dq):
    """Section 5's vector as printed: dq1^2 and dq2^2 swapped against the Christoffel derivation."""
    h = P["m2"] * P["l1"] * P["l2"] * math.sin(q[1])
    return [-h * dq[0] ** 2 - 2.0 * h * dq[0] * dq[1], h * dq[1] ** 2]


def rk4(x, tau, coriolis, friction, steps):
    """States of M ddq + coriolis + G = tau + friction(dq), fixed-step RK4 at H."""
    def f(x):
        q, dq = list(x[:2]), list(x[2:])
        rhs = np.array(tau) + np.array(friction(dq)) - np.array(coriolis(q, dq)) - np.array(arm.gravity(q, P))
        return np.concatenate([x[2:], np.linalg.solve(np.array(arm.inertia(q, P)), rhs)])

    states = [np.array(x, float)]
    for _ in range(steps):
        x = states[-1]
        k1 = f(x)
        k2 = f(x + 0.5 * H * k1)
        k3 = f(x + 0.5 * H * k2)
        k4 = f(x + H * k3)
        states.append(x + H / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
    return np.array(states)


def energy(x):
    return arm.kinetic_energy(list(x[:2]), list(x[2:]), P) + arm.potential_energy(list(x[:2]), P)


def measure():
    eta, mu = arm.FRICTION["eta_v"], arm.FRICTION["mu_c"]
    q0, tau, steps = [0.5, 0.5], [30.0, 5.0], 2000
    naive = rk4([*q0, 0.0, 0.0], tau, lambda q, dq: arm.coriolis(q, dq, P),
                lambda dq: [-e * v - m * np.sign(v) for v, e, m in zip(dq, eta, mu)], steps)
    q, dq, f = list(q0), [0.0, 0.0], None
    moved = 0.0
    for _ in range(steps):
        q, dq, f = plant.step(q, dq, tau, H, 1, P, list(eta), list(mu))
        moved = max(moved, max(abs(a - b) for a, b in zip(q, q0)), max(map(abs, dq)))
    signs = np.sign(naive[1:, 3])
    stiction = {"q0": q0, "tau": tau, "stop": steps * H, "h": H,
                "holding": [t - g for t, g in zip(tau, arm.gravity(q0, P))], "mu_c": mu,
                "naive_creep_q1": float(np.max(np.abs(naive[:, 0] - q0[0]))),
                "naive_dq2_sign_changes": int(np.count_nonzero(signs[1:] * signs[:-1] < 0)),
                "plant_moved": moved, "plant_friction": f}
    x0, steps = [0.5, 0.5, 1.0, -2.0], 5000
    free = {"x0": x0, "stop": steps * H, "h": H, "energy": energy(x0)}
    for name, coriolis in (("printed", printed_coriolis), ("derived", lambda q, dq: arm.coriolis(q, dq, P))):
        x = rk4(x0, [0.0, 0.0], coriolis, lambda dq: [0.0, 0.0], steps)
        free[name] = float(energy(x[-1]) - free["energy"])
    return {"stiction": stiction, "energy": free}


def render_stiction(data):
    s = data["stiction"]
    hold = ", ".join(f"{abs(v):.2f}" for v in s["holding"])
    rest = "keeps both joints exactly at rest" if s["plant_moved"] == 0.0 else \
        f"moves the joints by at most {s['plant_moved']:.1e}"
    return (f"**Why.** Integrating $\\operatorname{{sgn}}(\\dot q)$ directly with a fixed step chatters. At "
            f"$q = ({s['q0'][0]:g}, {s['q0'][1]:g})$ with\n$\\tau = ({s['tau'][0]:g}, {s['tau'][1]:g})$ N·m, the arm "
            f"should stick, because $\\lvert\\tau - G\\rvert = ({hold}) < {min(s['mu_c']):g}$ N·m. A plain RK4 with\n"
            f"$h = {s['h'] * 1e3:g}$ ms and $\\operatorname{{sgn}}$ in the right-hand side lets joint 1 creep by "
            f"{s['naive_creep_q1'] * 1e3:.2g} mrad in {s['stop']:g} s and\nflips the sign of $\\dot q_2$ "
            f"{s['naive_dq2_sign_changes']} times. The stick-slip plant {rest} and reports\n"
            f"$f = ({', '.join(f'{v:.2f}' for v in s['plant_friction'])})$ N·m (`studies/equation_checks.py`).")


def tex(x, digits=2):
    """x in LaTeX: -14.1 -> -14.1, 3.4e-12 -> 3.4\\times10^{-12}."""
    if 1e-3 <= abs(x) < 1e4:
        return f"{x:.{digits + 1}g}"
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    return f"{mantissa}\\times10^{{{int(exponent)}}}"


def render_energy(data):
    e = data["energy"]
    return (f"  - {e['stop']:g} s of free motion without friction from $q = ({e['x0'][0]:g}, {e['x0'][1]:g})$, "
            f"$\\dot q = ({e['x0'][2]:g}, {e['x0'][3]:g})$ (total energy {e['energy']:.2f} J): RK4 at "
            f"{e['h'] * 1e3:g} ms drifts by ${tex(e['printed'])}$ J with the printed vector and by "
            f"${tex(e['derived'])}$ J with the derived one (`studies/equation_checks.py`).")
