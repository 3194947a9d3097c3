"""docs/interop.md's measured libcosim difference: ``python -m studies.report --only libcosim``.

The same runs as tests/test_ssp_libcosim.py (which asserts the bound, 1e-9): paper.json's NDO-NTSMC at h = 2^-9 s
over 3 s and NDO-PD at the paper's 1 ms over 2 s, exported to SSP (python -m cosim.description.ssp_export), run by
libcosim in its own process (tests/libcosim_run.py) and by our master with "algorithm": "jacobi"; the largest
|difference| over every output both record, after every step.  Seconds.
"""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from cosim.description import config
from cosim.results.recorder import MemoryRecorder
from cosim.run import execution

ROOT = Path(__file__).resolve().parent.parent
RUNNER = ROOT / "tests" / "libcosim_run.py"
#: variant -> (stop [s], step [s]): 2^-9 s is exact in seconds and in libcosim's integer nanoseconds
CASES = {"NDO-NTSMC": (3.0, 2.0 ** -9), "NDO-PD": (2.0, 1e-3)}


def measure():
    study, found = config.load(ROOT / "paper.json"), {}
    with tempfile.TemporaryDirectory() as folder:
        for variant, (stop, step) in CASES.items():
            ssp, out = Path(folder) / f"{variant}.ssp", Path(folder) / f"{variant}.json"
            subprocess.run([sys.executable, "-m", "cosim.description.ssp_export", str(ROOT / "paper.json"), "-v",
                            variant, "-o", str(ssp), "--stop", repr(stop), "--step", repr(step)],
                           cwd=ROOT, check=True, capture_output=True)
            steps = round(stop / step)
            subprocess.run([sys.executable, str(RUNNER), str(ssp), str(round(step * 1e9)), str(steps), str(out)],
                           check=True, capture_output=True)
            theirs = json.loads(out.read_text())
            rec = MemoryRecorder()
            result = execution.Run(study.system(variant, {"stop": stop, "step": step, "algorithm": "jacobi"})).execute([rec])
            assert result.status == "ok", result.error and result.error.report()
            ours = rec.frame()
            common = [name for name in theirs if name in ours.columns]
            worst = max(float(abs(ours[name].to_numpy()[1:] - theirs[name]).max()) for name in common)
            found[variant] = {"stop": stop, "step": step, "outputs": len(common), "max_difference": worst}
    return found


def step_text(step):
    return "2^-9 s" if step == 2.0 ** -9 else f"{step * 1e3:g} ms"


def render(data):
    cases = "; ".join(f"{variant}, h = {step_text(c['step'])}, {c['stop']:g} s, {c['outputs']} outputs: "
                      f"{c['max_difference']:.2g}" for variant, c in data.items())
    return (f"Measured (`python -m studies.report --only libcosim`, the runs of the libcosim rows), max "
            f"\\|difference\\|: {cases}.")
