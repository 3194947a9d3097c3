"""A co-simulation master for FMI 2.0 and 3.0 FMUs (co-simulation and model exchange), built on fmpy.

Four floors, from the ground up; a floor imports only the floors below it (and ``errors``, the
ground every floor stands on).  The one documented exception: ``description.ssp_export`` builds
the system structure (``run.system``) to write resolved connections, writes through
``results.output`` and is a command (``cli``).

  fmi/          the FMUs: loader (paths, builtin:NAME providers), value types, FMI 2.0 co-simulation
                and model exchange, FMI 3.0, the class factory, isolation in a process of its own
  description/  what the user wrote: the JSON system description and its schemas, SSP import and export
  run/          one run: the system structure, master algorithms, algebraic loops, the step loop
                (compiled C and Python), execution, the watchdog
  results/      where a run's results go: the result-observer interface, CSV and memory recorders,
                the output folder, the progress line, the analysis plug-in interface (analysis)
  sweep/        parameter sweeps and Monte Carlo studies on dask (python -m cosim.sweep)
  errors        the errors users see, with their exit codes
  cli           what every command shares: exit codes, signals, --debug
  supervisor    crash containment: the command a parent that outlives the process doing the run
  master        python -m cosim.master system.json (or model.fmu): the entry point, light (forks first)
  command       ... what that command does: its options, the runs of the variants, the summary
  api           cosim.simulate and cosim.run_description: the master from Python (results as arrays)

A run flows description -> fmi.loader -> run.system -> run.algorithms -> run.execution -> results.
The master knows neither this project's FMUs nor its analyses: FMUs reach it as builtin:NAME through
the entry point group cosim.builtin_fmus (cosim.fmi.loader), analyses of the runs (this project's is
paper_analysis) as "analysis": {"plugin": NAME} through the group cosim.analyses (cosim.results.analysis).

A command (python -m cosim.master, ...) takes SIGINT and SIGTERM from this first import on, and makes its
imports without garbage collection (cosim.cli).
"""
from .cli import start_command

start_command()


def __getattr__(name):
    """``cosim.simulate`` and ``cosim.run_description`` (cosim.api), imported on first use: ``import cosim``
    stays cheap for the commands, which do not need them."""
    if name in ("simulate", "run_description"):
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'cosim' has no attribute '{name}'")
