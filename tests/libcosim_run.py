"""Run an .ssp in libcosim (the Open Simulation Platform's master) and dump every Real output.

    python tests/libcosim_run.py SYSTEM.ssp STEP_NS N_STEPS OUT.json

Run as a separate process by tests/test_ssp_libcosim.py: libcosim loads the FMUs into its own
process and threads, independently of the fmpy-based master under test.  OUT.json maps
"component.variable" to the list of values after each of the N_STEPS steps.
"""
import json
import sys

from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver


def main(ssp, step_ns, n_steps, out):
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(ssp, step_size=int(step_ns))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    outputs = {}
    for info in execution.slave_infos():
        for v in execution.slave_variables(info.index):
            if v.type == CosimVariableType.REAL.value and v.causality == CosimVariableCausality.OUTPUT.value:
                outputs.setdefault(info.index, []).append((f"{info.name.decode()}.{v.name.decode()}", v.reference))
    series = {name: [] for refs in outputs.values() for name, _ in refs}
    for _ in range(int(n_steps)):
        if not execution.step(1):
            raise SystemExit(f"libcosim: step failed at t = {execution.status().current_time * 1e-9} s")
        for index, refs in outputs.items():
            for (name, _), value in zip(refs, observer.last_real_values(index, [r for _, r in refs])):
                series[name].append(value)
    with open(out, "w") as fh:
        json.dump(series, fh)


if __name__ == "__main__":
    main(*sys.argv[1:5])
