"""Our system in another master: SSP 1.0 export (python -m cosim.description.ssp_export) run by libcosim.

libcosim (Open Simulation Platform, package libcosimpy) loads the .ssp with its own SSP parser
and steps the FMUs with its fixed-step algorithm, which is Jacobi: every FMU steps from the
outputs of t_k.  Ours run with "algorithm": "jacobi" and the same step must give the same
numbers.  libcosim counts time in integer nanoseconds and hands the FMUs k*h_ns/1e9, which
differs from our t0 + k*h by an ulp at some k; the NDO-NTSMC loop amplifies ulp-sized
differences (tests/test_native_plant.py) to ~1e-4 rad, so the NTSMC comparison uses the step
2^-9 s, whose multiples are exact in both representations.  NDO-PD runs at the paper's 1 ms.
"""
import contextlib
import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from test_native_plant import ROOT, run

from cosim.description import ssp_export
from fmus import toolchain

pytest.importorskip("libcosimpy", reason="libcosimpy (the Open Simulation Platform's libcosim) is not installed")
RUNNER = Path(__file__).resolve().parent / "libcosim_run.py"
EXACT_STEP = 2.0 ** -9         # 1.953125 ms: k*h is exact in seconds and in integer nanoseconds
TOLERANCE = 1e-9


def export(tmp_path, config, variant, stop, step):
    """python -m cosim.description.ssp_export, in this process (as a process: tests/test_ssp_import.py and
    test_export_errors_are_one_message)."""
    out, printed, err = tmp_path / f"{variant}.ssp", io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(err):
        code = ssp_export.main([str(config), "-v", variant, "-o", str(out), "--stop", repr(stop), "--step", repr(step)])
    assert code == 0, err.getvalue()
    assert printed.getvalue().strip() == str(out)
    return out


def libcosim(ssp, step, n_steps, tmp_path):
    out = tmp_path / (ssp.stem + "_libcosim.json")
    done = subprocess.run([sys.executable, str(RUNNER), str(ssp), str(round(step * 1e9)), str(n_steps), str(out)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(out.read_text())


def compare(ours, theirs):
    """Max |difference| over every output both record, from the first step on."""
    common = [name for name in theirs if name in ours.columns]
    assert len(common) >= 16     # trajectory, plant, observer, controller outputs
    return max(max(abs(a - b) for a, b in zip(ours.column(name)[1:], theirs[name])) for name in common)


def test_ssp_is_standard(tmp_path):
    from fmpy.ssp.ssd import read_ssd

    ssp = export(tmp_path, ROOT / "paper.json", "NDO-PD", 1.0, 1e-3)
    ssd = read_ssd(str(ssp), validate=True)      # fmpy's reader, with the SSP 1.0 XML schema
    names = {e.name: e.source for e in ssd.system.elements}
    assert names == {n: f"resources/{n}.fmu" for n in ("trajectory", "plant", "observer", "controller")}
    assert len(ssd.system.connections) == 20     # vector connections written element by element
    with zipfile.ZipFile(ssp) as zf:
        assert set(zf.namelist()) == {"SystemStructure.ssd", *names.values()}
        text = zf.read("SystemStructure.ssd").decode()
    assert '<ssv:Parameter name="law">' in text and '<ssv:Integer value="1" />' in text   # the variant's PD law
    assert 'baseStepSize="0.001"' in text


def test_libcosim_runs_ndo_ntsmc_like_our_jacobi(tmp_path):
    ssp = export(tmp_path, ROOT / "paper.json", "NDO-NTSMC", 3.0, EXACT_STEP)
    theirs = libcosim(ssp, EXACT_STEP, 1536, tmp_path)
    ours = run(ROOT / "paper.json", "NDO-NTSMC", 3.0, algorithm="jacobi", step=EXACT_STEP)
    worst = compare(ours, theirs)
    print(f"libcosim vs ours (Jacobi), NDO-NTSMC, h = 2^-9 s, 3 s: max |diff| over all outputs = {worst:.3g}")
    assert worst <= TOLERANCE


def test_libcosim_runs_ndo_pd_at_the_paper_step(tmp_path):
    ssp = export(tmp_path, ROOT / "paper.json", "NDO-PD", 2.0, 1e-3)
    theirs = libcosim(ssp, 1e-3, 2000, tmp_path)
    ours = run(ROOT / "paper.json", "NDO-PD", 2.0, algorithm="jacobi")
    worst = compare(ours, theirs)
    print(f"libcosim vs ours (Jacobi), NDO-PD, h = 1 ms, 2 s: max |diff| over all outputs = {worst:.3g}")
    assert worst <= TOLERANCE


def test_libcosim_runs_the_renamed_native_plant_with_unit_conversions(tmp_path):
    if toolchain.compiler() is None:
        pytest.skip("no C compiler: the native FMUs cannot be built")
    config = ROOT / "examples" / "native_plant_renamed.json"
    ssp = export(tmp_path, config, "NDO-NTSMC", 1.0, EXACT_STEP)
    with zipfile.ZipFile(ssp) as zf:
        assert "<ssc:LinearTransformation factor=\"0.017453292519943295\"" in zf.read("SystemStructure.ssd").decode()
    theirs = libcosim(ssp, EXACT_STEP, 512, tmp_path)
    ours = run(config, "NDO-NTSMC", 1.0, algorithm="jacobi", step=EXACT_STEP)
    worst = compare(ours, theirs)
    print(f"libcosim vs ours (Jacobi), native plant in degrees, deg->rad on the connections: max |diff| = {worst:.3g}")
    assert worst <= TOLERANCE


def test_export_errors_are_one_message(tmp_path):
    done = subprocess.run([sys.executable, "-m", "cosim.description.ssp_export", str(ROOT / "paper.json"), "-v", "NDO-NTMSC",
                           "-o", str(tmp_path / "x.ssp")], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2
    assert "no variant 'NDO-NTMSC'" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "x.ssp").exists()
