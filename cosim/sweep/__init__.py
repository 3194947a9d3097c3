"""Parameter sweeps and Monte Carlo studies of a system description, run on dask.distributed.

``python -m cosim.sweep sweeps/friction.json`` runs every combination of the sweep's grid values
and seeded random draws, for every variant (controller), and writes one row per run to
``runs.csv``: the swept values, the variant, the status, the error of a failed run and the values
of the analysis the system description names (cosim.results.analysis), which also draws the figures.  Rows are appended as runs finish; an interrupted study is resumed by running the
same command again (finished runs, keyed by a hash of their definition, are not run again).
Runs go to a dask LocalCluster (one single-threaded worker process per core) or to an existing
cluster (--scheduler); the FMUs travel to the workers as bytes, so workers need this package
installed but no file of the client.  docs/sweeps.md describes the sweep file.

Modules, in the order a study goes through them:
  spec       the sweep file: schema, axes, loading
  plan       every run of the study, checked against the FMUs, with deterministic ids
  worker     one run anywhere: the analysis's values, failures as rows, FMUs from bytes on a worker
  executors  in this process, or on dask
  results    runs.csv, appended and resumable
  study      running a plan with an executor into runs.csv
  cli        python -m cosim.sweep (light: a supervised study forks before the rest is imported)
  command    what that command does: the runs into runs.csv, the summary, the figures
"""

_FROM = {"ClusterError": "executors", "DaskExecutor": "executors", "SerialExecutor": "executors", "Plan": "plan",
         "RunSpec": "plan", "make_plan": "plan", "points": "plan", "run_id": "plan", "RESULTS_FILE": "results",
         "ResultsFile": "results", "read_results": "results", "Axis": "spec", "Sweep": "spec", "load": "spec",
         "Outcome": "study", "run_plan": "study", "bundle": "worker", "execute": "worker", "run_on_worker": "worker",
         "worker_files": "worker"}
__all__ = sorted(_FROM)


def __getattr__(name):
    """The names above from their modules, imported on first use: ``python -m cosim.sweep`` imports this
    package before its command line, which forks a supervised study before numpy and dask are imported."""
    if name not in _FROM:
        raise AttributeError(f"module 'cosim.sweep' has no attribute '{name}'")
    from importlib import import_module

    return getattr(import_module(f".{_FROM[name]}", __name__), name)
