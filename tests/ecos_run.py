"""Run an .ssp in Ecos (ecospy) and dump chosen Real variables after every step.

    python tests/ecos_run.py SYSTEM.ssp STEP N_STEPS PARAMETER_SET OUT.json component.variable...

Run as a child process by tests/test_ssp_ecos.py.  ecospy's library needs oneTBB (pip package tbb),
whose libtbb.so.12 lands in the interpreter's lib folder, which the dynamic loader does not search:
it is loaded globally first.  PARAMETER_SET "-" applies none (Ecos applies a parameter set by name).
"""
import ctypes
import json
import sys
from pathlib import Path


def main(ssp, step, n_steps, parameter_set, out, *names):
    tbb = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if tbb.exists():
        ctypes.CDLL(str(tbb), mode=ctypes.RTLD_GLOBAL)
    from ecospy import EcosSimulation

    sim = EcosSimulation(ssp_path=ssp, step_size=float(step))
    sim.init(parameter_set=None if parameter_set == "-" else parameter_set)
    ids = {name: name.replace(".", "::", 1) for name in names}
    series = {name: [] for name in names}
    for _ in range(int(n_steps)):
        sim.step()
        for name, identifier in ids.items():
            series[name].append(sim.get_real(identifier))
    sim.terminate()
    Path(out).write_text(json.dumps(series))


if __name__ == "__main__":
    main(*sys.argv[1:])
