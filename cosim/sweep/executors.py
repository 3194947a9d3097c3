"""Where the runs of a study happen: one after another in this process, or on dask.distributed."""
import logging
import os
import signal

from ..errors import CosimError
from .worker import bundle, execute, one_line, run_on_worker

CONNECT_TIMEOUT = "10s"     # to reach an existing dask scheduler


class SerialExecutor:
    """Runs one after another in this process: the reference the cluster must reproduce."""

    name = "serial (in-process)"

    def __init__(self, plan):
        self.plan = plan

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def results(self, runs):
        for spec in runs:
            yield spec, execute(self.plan.system(spec), self.plan.files[spec.variant], self.plan.sweep.analysis)


class DaskExecutor:
    """Runs on dask.distributed: a LocalCluster of single-threaded worker processes, or a scheduler."""

    def __init__(self, plan, scheduler=None, workers=None):
        self.plan, self.scheduler, self.workers = plan, scheduler, workers
        self.cluster = self.client = None

    def __enter__(self):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ClusterError("dask.distributed is not installed: pip install \"dask[distributed]\", "
                               "or run with --serial") from None
        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ClusterError(f"cannot reach the dask scheduler at {self.scheduler}: {one_line(exc)}; "
                                   f"start one with 'dask scheduler' (workers: 'dask worker {self.scheduler}') "
                                   f"or leave out --scheduler for a local cluster") from None
            self._check_workers()
            self.name = f"dask scheduler {self.scheduler}"
        else:
            n = self.workers or os.cpu_count() or 1
            # processes: each pythonfmu FMU runs inside its host's Python interpreter, so every
            # worker gets an interpreter of its own; one thread, as FMU instances are not thread-safe.
            # Worker processes start with SIGINT ignored (the setting is inherited): Ctrl-C in the
            # terminal reaches the whole process group, and only the client should act on it.
            try:
                previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            except ValueError:  # not the main thread
                previous = None
            try:
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                            dashboard_address=":0", silence_logs=logging.CRITICAL)
            finally:
                if previous is not None:
                    signal.signal(signal.SIGINT, previous)
            self.client = Client(self.cluster)
            self.name = f"dask LocalCluster, {n} worker process(es)"
        fmus, self.keys = bundle(self.plan)
        self.fmus = self.client.scatter(fmus, broadcast=True)
        return self

    def _check_workers(self):
        import importlib.util

        info = self.client.scheduler_info()
        if not info.get("workers"):
            raise ClusterError(f"the dask scheduler at {self.scheduler} has no workers; start some with "
                               f"'dask worker {self.scheduler}'")
        for module in ("cosim", "fmpy", "pythonfmu"):
            found = self.client.run(importlib.util.find_spec, module)
            missing = sorted(w for w, spec in found.items() if spec is None)
            if missing:
                raise ClusterError(f"worker(s) {', '.join(missing)} cannot import '{module}': install this project "
                                   f"on every worker (pip install <this project>); the FMUs are sent to them")

    def __exit__(self, *exc):
        for closable in (self.client, self.cluster):
            if closable is not None:
                try:
                    closable.close()
                except Exception:  # noqa: BLE001 - closing after Ctrl-C may find things half gone
                    pass
        return False

    def results(self, runs):
        from dask.distributed import as_completed

        analysis = self.plan.sweep.analysis
        futures = {}
        for spec in runs:
            future = self.client.submit(run_on_worker, self.plan.system(spec), self.keys[spec.variant], self.fmus, analysis,
                                        key=f"cosim-run-{spec.run_id}", pure=False)
            futures[future.key] = (future, spec)
        try:
            for future in as_completed([f for f, _ in futures.values()]):
                _, spec = futures.pop(future.key)
                try:
                    row = future.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the FMU crashed its process
                    row = {"status": "failed", "error": "worker lost: " + one_line(exc), "steps": 0, "wall_s": 0.0}
                yield spec, row
        finally:
            if futures:
                self.client.cancel([f for f, _ in futures.values()])


class ClusterError(CosimError):
    """The dask cluster cannot be reached or used."""

    exit_code = 6
    kind = "cluster error"


