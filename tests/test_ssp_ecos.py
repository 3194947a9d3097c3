"""Our SSP export in a third master, Ecos (ecospy): it applies one parameter set by name, so the export
binds every component's parameters in one set named after the system (before, one set per component
with different names let the exported NDO-PD run as the FMU defaults, the NTSMC law).  Ecos steps all
FMUs from the outputs of t_k (Jacobi) and accumulates its time: with the step 2^-9 s every k h is exact,
so it must agree with our Jacobi bit for bit.  Ecos hands the new outputs to the inputs right after a
step, so a direct-feedthrough output it reports (the controller's tau) is the one our Jacobi records a
step later (ours is read with the inputs still at t_k, docs/interop.md): the states agree at the same
step, tau one step on."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from test_native_plant import ROOT, run
from test_ssp_libcosim import EXACT_STEP, export

RUNNER = Path(__file__).resolve().parent / "ecos_run.py"
STATES = ["plant.q[1]", "plant.q[2]", "plant.dq[1]", "plant.dq[2]"]
FEEDTHROUGH = ["controller.tau[1]", "controller.tau[2]"]
SIGNALS = STATES + FEEDTHROUGH


def ecos(ssp, step, n_steps, parameter_set, tmp_path):
    out = tmp_path / f"{ssp.stem}_{parameter_set}_ecos.json"
    done = subprocess.run([sys.executable, str(RUNNER), str(ssp), repr(step), str(n_steps), parameter_set, str(out),
                           *SIGNALS], capture_output=True, text=True, timeout=600)
    if "No module named 'ecospy'" in done.stderr or "libtbb" in done.stderr:
        pytest.skip(f"Ecos (pip install ecospy tbb) cannot be loaded: {done.stderr.strip().splitlines()[-1]}")
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(out.read_text())


def test_ecos_runs_our_export_like_our_jacobi(tmp_path):
    ssp = export(tmp_path, ROOT / "paper.json", "NDO-PD", 2.0, EXACT_STEP)
    ours = run(ROOT / "paper.json", "NDO-PD", 2.0, algorithm="jacobi", step=EXACT_STEP)
    n = 1024
    theirs = ecos(ssp, EXACT_STEP, n, "NDO-PD", tmp_path)
    worst = max(max(abs(a - b) for a, b in zip(ours.column(s)[1:], theirs[s])) for s in STATES)
    worst = max([worst] + [max(abs(a - b) for a, b in zip(ours.column(s)[2:], theirs[s])) for s in FEEDTHROUGH])
    defaults = ecos(ssp, EXACT_STEP, n, "-", tmp_path)        # no set applied: the FMUs' own start values
    off = max(abs(a - b) for a, b in zip(ours.column("plant.q[1]")[1:], defaults["plant.q[1]"]))
    print(f"Ecos vs ours (Jacobi), NDO-PD, h = 2^-9 s, 2 s: max |diff| {worst:.3g}; "
          f"without the parameter set q[1] is off by up to {off:.3g} rad")
    assert worst == 0.0
    assert off > 1e-3
