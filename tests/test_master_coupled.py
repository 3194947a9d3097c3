"""The co-simulation master on coupled systems whose answer is known in closed form.

1. A mass-spring-damper chain split into two FMUs (no algebraic loop):
       left   m1 x1'' = -k1 x1 - c1 x1' + F                   input F, outputs x1, v1 (states)
       right  m2 x2'' = -k2 x2 - c2 x2' - F,
              F = kc (x2 - x1) + cc (x2' - x1')                inputs x1, v1, outputs x2, v2, F
   F feeds through from x1, v1, so Gauss-Seidel steps left first and hands right the new x1, v1;
   Jacobi hands right the old ones, and the F it reads after a step is the FMU's, computed with
   the x1, v1 it held over that step.  Each FMU holds its input over a step and integrates its own
   part with RK4 substeps (error ~1e-9, far below the coupling error).  The monolithic system
   is linear, X' = A X, and solved exactly with the eigen-decomposition of A.  Holding an input
   constant over a step is a first-order error in h for both algorithms.

2. Two direct-feedthrough FMUs in an algebraic loop:
       A: y_A = a u_A + b(t),  b(t) = b0 + z, z' = slope (a state kept in the FMU state)
       B: y_B = c u_B + d
       A.y -> B.u, B.y -> A.u, |a c| < 1  =>  y_A = (a d + b) / (1 - a c),  y_B = c y_A + d
"""
import math

import numpy as np
import pytest
from support.harness import description, run

from cosim.errors import ConfigError, SimulationError
from cosim.fmi import fmi2_cs

# --- 1. split mass-spring-damper --------------------------------------------------------------
LEFT = {"m1": 1.0, "k1": 10.0, "c1": 0.1, "x0": 1.0, "v0": 0.0, "n_substeps": 8}
RIGHT = {"m2": 2.0, "k2": 5.0, "c2": 0.1, "kc": 8.0, "cc": 0.3, "x0": -0.5, "v0": 0.0, "n_substeps": 8}
STOP = 2.0
STEPS = (0.02, 0.01, 0.005, 0.0025)
STATES = ("left.x1", "left.v1", "right.x2", "right.v2")
#: max |error| over the grid and the four states is below BOUND * h (measured: 8.99-9.27 for
#: Gauss-Seidel, 33.8-37.6 for Jacobi over the step sizes above).
BOUND = {"gauss-seidel": 10.0, "jacobi": 40.0}


def system_matrix():
    l, r = LEFT, RIGHT
    return np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-(l["k1"] + r["kc"]) / l["m1"], -(l["c1"] + r["cc"]) / l["m1"], r["kc"] / l["m1"], r["cc"] / l["m1"]],
        [0.0, 0.0, 0.0, 1.0],
        [r["kc"] / r["m2"], r["cc"] / r["m2"], -(r["k2"] + r["kc"]) / r["m2"], -(r["c2"] + r["cc"]) / r["m2"]],
    ])


X0 = np.array([LEFT["x0"], LEFT["v0"], RIGHT["x0"], RIGHT["v0"]])


def exact(t):
    """X(t) = V exp(Lambda t) V^-1 X0 for every time in t: rows are times, columns x1 v1 x2 v2."""
    lam, V = np.linalg.eig(system_matrix())
    coefficients = np.linalg.solve(V, X0)
    return np.real((V[None, :, :] * np.exp(np.outer(t, lam))[:, None, :]) @ coefficients)


def chain_description(h, algorithm):
    return description(
        {"left": ("mass_left", LEFT), "right": ("mass_right", RIGHT)},
        [{"from": "left.x1", "to": "right.x1"}, {"from": "left.v1", "to": "right.v1"},
         {"from": "right.F", "to": "left.F"}],
        {"start": 0.0, "stop": STOP, "step": h, "algorithm": algorithm},
        record=["right.x2", "right.v2"])


@pytest.fixture(scope="module")
def chain_runs(tmp_path_factory):
    """(algorithm, h) -> (times, states on the grid) of the co-simulation."""
    runs = {}
    for algorithm in BOUND:
        for h in STEPS:
            result, memory, _ = run(tmp_path_factory.mktemp("chain"), chain_description(h, algorithm))
            assert result.status == "ok", result.error and result.error.report()
            runs[algorithm, h] = memory["time"], np.column_stack([memory[s] for s in STATES])
    return runs


def max_error(runs, algorithm, h):
    t, states = runs[algorithm, h]
    return float(np.max(np.abs(states - exact(t))))


def test_exact_solution_agrees_with_fine_rk4():
    """The eigen-decomposition solution against an independent fine RK4 integration of X' = A X."""
    A, x, dt = system_matrix(), X0.copy(), 1e-3
    for _ in range(int(round(STOP / dt))):
        k1 = A @ x
        k2 = A @ (x + dt / 2 * k1)
        k3 = A @ (x + dt / 2 * k2)
        k4 = A @ (x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.max(np.abs(x - exact(np.array([STOP]))[0])) < 1e-9
    assert np.allclose(exact(np.array([0.0]))[0], X0, atol=1e-14)


@pytest.mark.parametrize("algorithm", list(BOUND))
def test_error_is_bounded_and_first_order(chain_runs, algorithm):
    errors = [max_error(chain_runs, algorithm, h) for h in STEPS]
    for h, e in zip(STEPS, errors):
        assert e < BOUND[algorithm] * h, f"{algorithm}, h = {h}: max error {e:.3g} > {BOUND[algorithm]} h"
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    # first order: halving h halves the error (measured ratios 2.004-2.036 and 2.015-2.124)
    assert all(1.9 < r < 2.2 for r in ratios), f"{algorithm}: error ratios per halving {ratios}"


def test_gauss_seidel_is_more_accurate_than_jacobi(chain_runs):
    """Right sees the new x1, v1 under Gauss-Seidel: about 0.25 of Jacobi's error at every h."""
    for h in STEPS:
        gs, jac = max_error(chain_runs, "gauss-seidel", h), max_error(chain_runs, "jacobi", h)
        assert gs < 0.5 * jac, f"h = {h}: Gauss-Seidel {gs:.3g}, Jacobi {jac:.3g}"


def test_gauss_seidel_and_jacobi_differ_by_order_h(chain_runs):
    """Both are O(h) approximations of one solution, so their difference is O(h) too."""
    diffs = [float(np.max(np.abs(chain_runs["gauss-seidel", h][1] - chain_runs["jacobi", h][1]))) for h in STEPS]
    ratios = [a / b for a, b in zip(diffs, diffs[1:])]
    assert all(1.9 < r < 2.2 for r in ratios), f"difference ratios per halving {ratios}"  # measured 2.02-2.14
    assert all(d < 32.0 * h for d, h in zip(diffs, STEPS))                               # measured 26.4-29.6 h


def rk4(accel, x, v, h, n):
    dt = h / n
    for _ in range(n):
        k1x, k1v = v, accel(x, v)
        k2x, k2v = v + 0.5 * dt * k1v, accel(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v)
        k3x, k3v = v + 0.5 * dt * k2v, accel(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v)
        k4x, k4v = v + dt * k3v, accel(x + dt * k3x, v + dt * k3v)
        x, v = (x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x), v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))
    return x, v


@pytest.mark.parametrize("algorithm", list(BOUND))
def test_master_follows_the_scheme_step_by_step(chain_runs, algorithm):
    """An independent loop of what each algorithm means: Gauss-Seidel gives right the x1, v1 of
    t_k+1, Jacobi those of t_k; left gets the F right computed with the x1, v1 it held.  A wrong
    order or a one-step slip shows up at O(h), not 1e-12."""
    l, r, h = LEFT, RIGHT, 0.01
    x1, v1, x2, v2 = X0
    u1, w1 = x1, v1                           # what right holds as its inputs
    expected = [X0]
    for _ in range(int(round(STOP / h))):
        force = r["kc"] * (x2 - u1) + r["cc"] * (v2 - w1)
        old = (x1, v1)
        x1, v1 = rk4(lambda x, v: (-l["k1"] * x - l["c1"] * v + force) / l["m1"], x1, v1, h, 8)
        u1, w1 = (x1, v1) if algorithm == "gauss-seidel" else old
        x2, v2 = rk4(lambda x, v: (-r["k2"] * x - r["c2"] * v - r["kc"] * (x - u1) - r["cc"] * (v - w1)) / r["m2"],
                     x2, v2, h, 8)
        expected.append((x1, v1, x2, v2))
    assert np.max(np.abs(chain_runs[algorithm, h][1] - np.array(expected))) < 1e-12


# --- 2. algebraic loop ----------------------------------------------------------------------
A_GAIN, B0, SLOPE = 0.5, 1.0, 0.7
C_GAIN, D = -0.4, 0.3
TOLERANCE = 1e-9
LOOP_EXPERIMENT = {"start": 0.0, "stop": 1.0, "step": 0.1, "loop_tolerance": TOLERANCE}


def loop_description(a=A_GAIN, c=C_GAIN, algorithm="gauss-seidel", a_fmu="affine"):
    return description(
        {"A": (a_fmu, {"gain": a, "bias": B0, "slope": SLOPE}), "B": ("affine", {"gain": c, "bias": D})},
        [{"from": "A.y", "to": "B.u"}, {"from": "B.y", "to": "A.u"}],
        {**LOOP_EXPERIMENT, "algorithm": algorithm})


def fixed_point(t, a=A_GAIN, c=C_GAIN):
    b = B0 + SLOPE * t
    y_a = (a * D + b) / (1.0 - a * c)
    return y_a, c * y_a + D


def test_loop_is_detected_with_both_connections(tmp_path):
    result, memory, prepared = run(tmp_path, loop_description())
    structure = prepared.structure
    assert structure.loops == [["A", "B"]]
    assert sorted(structure.loop_variables(["A", "B"])) == ["A.y -> B.u", "B.y -> A.u"]


def test_gauss_seidel_solves_the_loop_at_every_step(tmp_path):
    result, memory, _ = run(tmp_path, loop_description())
    assert result.status == "ok", result.error and result.error.report()
    t = memory["time"]
    assert len(t) == 11
    y_a, y_b = fixed_point(t)
    # the fixed-point iteration stops when the loop inputs change by <= tol (1 + |u|) in one pass;
    # its contraction per pass is max(|a|, |c|) = 0.5, so the remaining error is below that
    assert np.all(np.abs(memory["A.y"] - y_a) <= TOLERANCE * (1 + np.abs(y_a)))
    assert np.all(np.abs(memory["B.y"] - y_b) <= TOLERANCE * (1 + np.abs(y_b)))
    # the answer changes with time (b ramps), so a step that advanced z more than once would show
    assert y_a[-1] - y_a[0] > 0.5


def test_loop_answer_needs_the_state_rollback(tmp_path, monkeypatch):
    """Control: if the master did not roll A back, z would advance once more per iteration,
    the loop inputs would never settle, and the first step would fail."""
    monkeypatch.setattr(fmi2_cs.FMI2CoSimulation, "restore_state", lambda self, state: None)
    result, memory, _ = run(tmp_path, loop_description())
    assert result.status == "failed" and "did not converge at t = 0 s" in str(result.error)


def test_loop_with_gain_above_one_is_solved(tmp_path):
    """|a c| = 1.8: plain fixed-point iteration diverges; the accelerated passes find the fixed point."""
    result, memory, _ = run(tmp_path, loop_description(a=2.0, c=0.9))
    assert result.status == "ok", result.error and result.error.report()
    y_a, _ = fixed_point(memory["time"], a=2.0, c=0.9)
    assert np.all(np.abs(memory["A.y"] - y_a) <= 10 * TOLERANCE * (1 + np.abs(y_a)))


def test_loop_without_a_fixed_point_is_a_simulation_error_naming_the_loop(tmp_path):
    result, memory, _ = run(tmp_path, loop_description(a=2.0, c=0.5))   # a c = 1: y_A = y_A + 2 d + b, no solution
    assert result.status == "failed"
    assert isinstance(result.error, SimulationError)
    report = result.error.report()
    assert "algebraic loop did not converge" in report
    assert "A.y -> B.u" in report and "B.y -> A.u" in report


def test_loop_through_an_fmu_without_state_is_refused_before_running(tmp_path):
    with pytest.raises(ConfigError) as caught:
        run(tmp_path, loop_description(a_fmu="affine_nostate"))
    message = caught.value.report()
    assert "algebraic loop through A, B" in message
    assert "A cannot save and restore its state" in message
    assert "A.y -> B.u" in message and "B.y -> A.u" in message
    assert "jacobi" in message


@pytest.mark.parametrize("a_fmu", ["affine", "affine_nostate"])
def test_jacobi_runs_the_loop_with_a_one_step_delay(tmp_path, a_fmu):
    """Jacobi: y_A[k+1] = a y_B[k] + b0 + z[k+1], y_B[k+1] = c y_A[k] + d, from the t0 fixed point.
    No state is saved, so it also runs an FMU that cannot save its state."""
    result, memory, _ = run(tmp_path, loop_description(algorithm="jacobi", a_fmu=a_fmu))
    assert result.status == "ok", result.error and result.error.report()
    y_a, y_b = memory["A.y"], memory["B.y"]
    first_a, first_b = fixed_point(0.0)
    assert abs(y_a[0] - first_a) <= TOLERANCE * (1 + abs(first_a))
    assert abs(y_b[0] - first_b) <= TOLERANCE * (1 + abs(first_b))
    z, h = 0.0, LOOP_EXPERIMENT["step"]
    for k in range(len(y_a) - 1):
        z += SLOPE * h                        # the FMU's own update, so the comparison is exact
        assert y_a[k + 1] == A_GAIN * y_b[k] + B0 + z, k
        assert y_b[k + 1] == C_GAIN * y_a[k] + D, k
    # and the delayed loop is not the fixed point: Jacobi's answer lags the ramp
    assert not math.isclose(y_a[-1], fixed_point(1.0)[0], rel_tol=1e-6)


def test_gauss_seidel_solves_a_self_loop(tmp_path):
    """One FMU feeding its own feedthrough input: y = a y + b0 + z  =>  y = (b0 + z) / (1 - a)."""
    data = description({"A": ("affine", {"gain": A_GAIN, "bias": B0, "slope": SLOPE})},
                       [{"from": "A.y", "to": "A.u"}], LOOP_EXPERIMENT)
    result, memory, prepared = run(tmp_path, data)
    assert prepared.structure.loops == [["A"]]
    assert result.status == "ok", result.error and result.error.report()
    expected = (B0 + SLOPE * memory["time"]) / (1.0 - A_GAIN)
    assert np.all(np.abs(memory["A.y"] - expected) <= TOLERANCE * (1 + np.abs(expected)))
