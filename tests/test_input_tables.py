"""Input tables (cosim.description.table, cosim.run.table_source) against fmpy's own input semantics.

The oracle is fmpy: ``fmpy.simulation.Input.interpolate`` for the values of a table at any time
(random tables and times, hypothesis), and ``fmpy.simulate_fmu(..., input=...)`` for whole runs of
the C test FMU cosimerr_inputs (a continuous Real, a discrete Real, an Integer and a Boolean input
copied to outputs, and the integral of the Real one), events included.  fmpy sets the inputs at t_k
before each step from t_k, as our Jacobi does: the copies agree bit for bit (the integral to the last
bits: fmpy's step is t_k+1 - t_k, ours h); under Gauss-Seidel the FMU
steps after the table and gets its values at t_k+1: one row earlier than fmpy's.  The paper's
controller alone, driven by a table recorded from the paper loop, gives the loop's torque bit for bit.
"""
import csv
import json

import fmpy
import numpy as np
import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import ROOT, main, write_system
from fmpy.simulation import Input
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.description import table as tables
from cosim.run import table_source
from fmus import toolchain
from support.fmi_tools import FMUSIM

pytestmark = pytest.mark.skipif(toolchain.compiler() is None, reason="no C compiler for the C test FMU")
STEP, STOP = 0.01, 1.0
#: time, u (continuous), ud (discrete Real), n (Integer), b (Boolean); events at 0.3 (a stamp given
#: twice) and where a discrete column changes (0.5, 0.71, 0.9: on the grid, or fmpy would step there);
#: stamps off the grid (0.125, 0.855) for the continuous column
ROWS = [(0.0, 0.0, 1.5, 0, 0), (0.125, 2.0, 1.5, 0, 0), (0.3, 1.0, 1.5, 3, 0), (0.3, -1.0, -2.25, 7, 1),
        (0.5, 0.5, 4.0, -2, 1), (0.71, 0.25, 4.0, 5, 0), (0.855, 3.0, 4.0, 5, 0), (0.9, 1.0, 0.0, 5, 1)]
OUTPUTS = ("y_u", "y_ud", "y_n", "y_b", "x")


@pytest.fixture(scope="module")
def fmu():
    return cosimerr_builder.build_c("cosimerr_inputs", "CosimErrInputs")


def write_table(path, names, rows):
    path.write_text("\n".join([",".join(["time", *names])] + [",".join(map(repr, r)) for r in rows]) + "\n",
                    encoding="utf-8")
    return path


def system(tmp_path, fmu, algorithm, rows=ROWS):
    write_table(tmp_path / "in.csv", ["u", "ud", "n", "b"], rows)
    return write_system(tmp_path, {"rec": {"table": "in.csv"}, "dut": {"fmu": str(fmu)}},
                        [{"from": f"rec.{v}", "to": f"dut.{v}"} for v in ("u", "ud", "n", "b")],
                        {"start": 0.0, "stop": STOP, "step": STEP, "algorithm": algorithm},
                        {"variables": [f"dut.{v}" for v in OUTPUTS]})


def fmpy_run(fmu, rows=ROWS, validate=True):
    signals = np.array([tuple(r[:3]) + (r[3], bool(r[4])) for r in rows],
                       dtype=[("time", float), ("u", float), ("ud", float), ("n", np.int32), ("b", np.bool_)])
    return fmpy.simulate_fmu(str(fmu), start_time=0.0, stop_time=STOP, step_size=STEP, output_interval=STEP,
                             input=signals, output=list(OUTPUTS), validate=validate)


def ours(capsys, path, *args):
    code, _, err = main(capsys, path, "-o", path.parent / "out", "-q", *args)
    assert code == 0, err
    with open(path.parent / "out" / "base.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return {v: np.array([float(r[f"dut.{v}"]) for r in rows]) for v in OUTPUTS}, np.array(
        [float(r["time"]) for r in rows]), err


def test_jacobi_run_is_fmpys_bit_for_bit(capsys, tmp_path, fmu):
    """Every output at every point, the events at 0.3, 0.5 and 0.71 included, as fmpy.simulate_fmu gives it."""
    got, time, _ = ours(capsys, system(tmp_path, fmu, "jacobi"))
    ref = fmpy_run(fmu)
    assert np.array_equal(time, ref["time"])
    for v in OUTPUTS[:-1]:
        assert np.array_equal(got[v], ref[v].astype(float)), (v, np.flatnonzero(got[v] != ref[v]))
    # fmpy steps by t_k+1 - t_k, we by h: the sums h u differ in the last bits, by no more
    assert np.allclose(got["x"], ref["x"], rtol=1e-13, atol=0) and not np.allclose(got["x"], ref["x"] + 1e-6)
    k = round(0.3 / STEP)     # the event: the row of t = 0.3 steps from the second row's values
    assert got["y_u"][k + 1] == -1.0 and got["y_n"][k + 1] == 7 and got["y_n"][k] == 0


def test_gauss_seidel_gives_the_table_at_the_end_of_the_step(capsys, tmp_path, fmu):
    """The copies see the table at t_k+1 (fmpy's next row); the integral then sums u(t_k+1)."""
    got, _, _ = ours(capsys, system(tmp_path, fmu, "gauss-seidel"))
    ref = fmpy_run(fmu)
    for v in ("y_u", "y_ud", "y_n", "y_b"):
        assert np.array_equal(got[v][:-1], ref[v][1:].astype(float)), v
    assert got["x"][1] == STEP * got["y_u"][1] != ref["x"][1]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 40), st.floats(-1e3, 1e3)), min_size=1, max_size=12),
       st.lists(st.tuples(st.integers(-5, 50), st.sampled_from([1.0, 1 + 1e-10, 1 - 1e-10, 1 + 4e-9])).map(
           lambda kf: kf[0] * 0.025 * kf[1]), min_size=1, max_size=8), st.booleans())
def test_values_are_fmpys_interpolation(rows, times, discrete):
    """At any time, on a stamp, within fmpy's closeness of one (1e-10), just outside it (4e-9), before, after,
    at an event: the values of fmpy's Input.interpolate."""
    rows = sorted(rows)
    t = np.array([k * 0.025 for k, _ in rows])
    values = np.array([[v for _, v in rows]])
    table = tables.Table("t.csv", ["c"], t, values)
    file = table_source.TableFile("rec", table)
    file.variables["c"].variability = "discrete" if discrete else "continuous"
    source = file.component("rec")
    for time in times:
        expected, _ = Input.interpolate(time, t, values, discrete=discrete, after_event=True)
        assert source.values_at(time)[0] == float(np.ravel(expected)[0]), (time, rows)   # exact (0.0 == -0.0)


def test_paper_controller_alone_reproduces_the_loop_torque(tmp_path, capsys):
    """The controller driven by what it received in the paper loop (Gauss-Seidel: the plant's and the
    observer's outputs at t_k+1, which the loop's CSV holds in the row of t_k+1) gives the loop's tau
    (both runs: the command line in this process)."""
    code, _, err = main(capsys, ROOT / "paper.json", "-v", "NDO-PD", "--stop", "1", "-o", tmp_path / "loop", "-q",
                        "--no-figures")
    assert code == 0, err
    with open(tmp_path / "loop" / "NDO-PD.csv", encoding="utf-8") as fh:
        loop = list(csv.DictReader(fh))
    feeds = ("qd", "dqd", "ddqd", "q", "dq", "f_hat")
    columns = [c for c in loop[0] if c.split(".")[0] in ("trajectory", "plant", "observer") and "tau_f" not in c]
    with open(tmp_path / "rec.csv", "w", encoding="utf-8") as fh:
        fh.write(",".join(["time"] + [c.split(".", 1)[1] for c in columns]) + "\n")
        fh.writelines(",".join([r["time"]] + [r[c] for c in columns]) + "\n" for r in loop)
    paper = json.loads((ROOT / "paper.json").read_text(encoding="utf-8"))
    controller = paper["components"]["controller"]
    controller["parameters"].update(paper["variants"]["NDO-PD"]["parameters"]["controller"])
    path = write_system(tmp_path, {"rec": {"table": "rec.csv"}, "controller": controller},
                        [{"from": f"rec.{v}", "to": f"controller.{v}"} for v in feeds],
                        {"start": 0.0, "stop": 1.0, "step": paper["experiment"]["step"]},
                        {"variables": ["controller.tau"]})
    code, _, err = main(capsys, path, "-o", tmp_path / "alone", "-q")
    assert code == 0, err
    with open(tmp_path / "alone" / "base.csv", encoding="utf-8") as fh:
        alone = list(csv.DictReader(fh))
    assert len(alone) == len(loop) == 1001
    for j in ("1", "2"):
        assert [r[f"controller.tau[{j}]"] for r in alone] == [r[f"controller.tau[{j}]"] for r in loop]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_kernel_leaves_the_table_to_python_with_the_same_results(capsys, tmp_path, fmu, monkeypatch, algorithm):
    """A table among compiled ports (Real signals only): the kernel steps the FMU, Python the table (a
    callback), and the CSV is the Python loop's."""
    from cosim.run import step_loop

    if step_loop.library() is None:
        pytest.skip(f"no compiled step loop: {step_loop.why()}")
    write_table(tmp_path / "in.csv", ["u", "ud"], [r[:3] for r in ROWS])
    path = write_system(tmp_path, {"rec": {"table": "in.csv"}, "dut": {"fmu": str(fmu)}},
                        [{"from": f"rec.{v}", "to": f"dut.{v}"} for v in ("u", "ud")],
                        {"start": 0.0, "stop": STOP, "step": STEP, "algorithm": algorithm},
                        {"variables": ["dut.y_u", "dut.y_ud", "dut.x"]})
    made = []
    real_make = step_loop.CompiledLoop.make.__func__
    monkeypatch.setattr(step_loop.CompiledLoop, "make",
                        classmethod(lambda cls, *a: made.append(real_make(cls, *a)) or made[-1]))

    def run(name):
        code, _, err = main(capsys, path, "-o", tmp_path / name, "-q")
        assert code == 0, err
        return (tmp_path / name / "base.csv").read_text(encoding="utf-8")

    compiled = run("compiled")
    assert made[-1] is not None and made[-1]._python.count(None) == 1 == len(made[-1]._python) - 1   # one of each
    with step_loop.python_loop():
        python = run("python")
    assert made[-1] is None and compiled == python


def test_source_connects_columns_by_input_name(tmp_path):
    """The single-FMU command line's entry: a column per named input, the others a warning."""
    write_table(tmp_path / "in.csv", ["u", "q[1]", "extra"], [(0.0, 1.0, 2.0, 3.0)])
    components, connections, warnings = tables.source(tmp_path / "in.csv", "model", ["u", "q[1]", "v"])
    assert components == {"input": {"table": str(tmp_path / "in.csv")}}
    assert connections == [{"from": "input.u", "to": "model.u"}, {"from": "input.q[1]", "to": "model.q[1]"}]
    assert len(warnings) == 1 and "'extra' names no input of model" in warnings[0]


def test_a_million_rows_are_read(tmp_path):
    """A 10^6-row table is read (its size is within the limits) and holds what was written.  The numbers are
    short (eighths, small integers: exact in decimal and binary), which halves the time to write and parse 2 x
    10^6 of them; 17-digit values are read bit for bit in test_paper_controller_alone_reproduces_the_loop_torque."""
    n = 10 ** 6
    t, u = np.arange(n) / 8, np.arange(n) % 7 - 3.0
    (tmp_path / "big.csv").write_text("time,u\n" + "".join(map("{},{}\n".format, t.tolist(), u.tolist())))
    table = tables.read(tmp_path / "big.csv")
    assert table.values.shape == (1, n) and np.array_equal(table.time, t) and np.array_equal(table.values[0], u)




@pytest.mark.skipif(not FMUSIM.exists(), reason=f"no fmusim ({FMUSIM}, see shared/tools/README.md)")
def test_fmusim_reads_the_same_table_alike(capsys, tmp_path, fmu):
    """A third opinion: the reference importer's --input-file agrees with our Jacobi run, to its %.16g and
    its own interpolation's rounding (v0 + (v1 - v0) s, not fmpy's w0 v0 + w1 v1)."""
    import subprocess

    got, time, _ = ours(capsys, system(tmp_path, fmu, "jacobi"))
    r = subprocess.run([str(FMUSIM), "--interface-type", "cs", "--stop-time", str(STOP), "--output-interval",
                        str(STEP), "--input-file", str(tmp_path / "in.csv"), "--output-file",
                        str(tmp_path / "fmusim.csv"), str(fmu)], check=False, capture_output=True, text=True, timeout=60)
    if r.returncode == 127 or "error while loading shared libraries" in r.stderr:
        pytest.skip(f"fmusim cannot run here: {r.stderr.strip()[:200]}")
    assert r.returncode == 0, r.stderr
    ref = np.genfromtxt(tmp_path / "fmusim.csv", delimiter=",", names=True)
    assert np.allclose(ref["time"], time, rtol=1e-15, atol=0)
    for v in OUTPUTS:
        assert np.allclose(ref[v], got[v], rtol=1e-13, atol=1e-15), v
