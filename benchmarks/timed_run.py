"""One timed co-simulation in a fresh process, for the benchmark's comparison with libcosim
(benchmarks/libcosim.py), run from the repository root:

    python -m benchmarks.timed_run libcosim SYSTEM.ssp STEP_NS N_STEPS [RESULTS_DIR]
    python -m benchmarks.timed_run ecos SYSTEM.ssp STEP N_STEPS
    python -m benchmarks.timed_run ours CONFIG.json VARIANT STOP STEP ALGORITHM

Prints one JSON line: the wall and CPU time of the stepping (loading the FMUs is not timed), the number
of steps and the final value of every Real output (Ecos: none).  All run without recording:
libcosim with no observer but the last-value one that reads the final values after the clock
stops (and, given a RESULTS_DIR, its file observer writing every variable's values there: libcosim
writing its results), Ecos with none, ours with an observer that only takes the time (COSIM_STEP_LOOP=python
in the environment: the Python step loop).  libcosim instantiates and initializes the FMUs in
from_ssp_file and its first step, Ecos in init (not timed); ours in execute, which the clock
starts after.
"""
import json
import sys
import time


def libcosim(ssp, step_ns, n_steps, results_dir=None):
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(ssp, step_size=int(step_ns))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    if results_dir is not None:
        execution.add_observer(CosimObserver.create_to_dir(results_dir))
    t0, c0 = time.perf_counter(), time.process_time()
    ok = execution.step(int(n_steps))
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    if not ok:
        raise SystemExit(f"libcosim: stepping failed at t = {execution.status().current_time * 1e-9} s")
    final = {}
    for info in execution.slave_infos():
        refs = [(v.name.decode(), v.reference) for v in execution.slave_variables(info.index)
                if v.type == CosimVariableType.REAL.value and v.causality == CosimVariableCausality.OUTPUT.value]
        values = observer.last_real_values(info.index, [r for _, r in refs])
        final.update({f"{info.name.decode()}.{name}": v for (name, _), v in zip(refs, values)})
    return {"seconds": seconds, "cpu_seconds": cpu, "steps": int(n_steps), "final": final}


def ecos(ssp, step, n_steps):
    import ctypes
    from pathlib import Path

    tbb = Path(sys.prefix) / "lib" / "libtbb.so.12"   # oneTBB (pip package tbb), which ecospy's library needs
    if tbb.exists():
        ctypes.CDLL(str(tbb), mode=ctypes.RTLD_GLOBAL)
    from ecospy import EcosSimulation

    sim = EcosSimulation(ssp_path=ssp, step_size=float(step))
    sim.init()
    t0, c0 = time.perf_counter(), time.process_time()
    sim.step(int(n_steps))
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    sim.terminate()
    return {"seconds": seconds, "cpu_seconds": cpu, "steps": int(n_steps), "final": {}}


def ours(config_path, variant, stop, step, algorithm):
    from cosim.description import config
    from cosim.results.recorder import Observer
    from cosim.run import execution

    class Clock(Observer):
        def start(self, columns, n_samples):
            self.columns, self.t0, self.c0 = columns, time.perf_counter(), time.process_time()

        def sample(self, k, row):
            self.row = row

        def samples(self, first, rows):
            self.row = rows[-1]

        def end(self, status):
            self.seconds, self.cpu = time.perf_counter() - self.t0, time.process_time() - self.c0

    system = config.load(config_path).system(variant, {"stop": float(stop), "step": float(step),
                                                       "algorithm": algorithm})
    run = execution.Run(system)
    clock = Clock()
    result = run.execute([clock])
    if result.status != "ok":
        raise SystemExit(result.error.report())
    return {"seconds": clock.seconds, "cpu_seconds": clock.cpu, "steps": result.steps,
            "final": dict(zip(clock.columns, clock.row[1:]))}


if __name__ == "__main__":
    kind, args = sys.argv[1], sys.argv[2:]
    print(json.dumps({"libcosim": libcosim, "ecos": ecos, "ours": ours}[kind](*args)))
