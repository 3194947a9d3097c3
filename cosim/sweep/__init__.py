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
  cli        python -m cosim.sweep
"""
from .executors import ClusterError, DaskExecutor, SerialExecutor
from .plan import Plan, RunSpec, make_plan, points, run_id
from .results import RESULTS_FILE, ResultsFile, read_results
from .spec import Axis, Sweep, load
from .study import Outcome, run_plan
from .worker import bundle, execute, run_on_worker, worker_files

__all__ = ["Axis", "ClusterError", "DaskExecutor", "Outcome", "Plan", "RESULTS_FILE", "ResultsFile", "RunSpec",
           "SerialExecutor", "Sweep", "bundle", "execute", "load", "make_plan", "points", "read_results", "run_id",
           "run_on_worker", "run_plan", "worker_files"]
