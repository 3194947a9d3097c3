"""Where the runs of a study happen: one after another in this process, or on dask.distributed.

Dask gets at most ``IN_FLIGHT_PER_WORKER`` runs per worker at a time, each as the variant's
system (sent once) and the run's parameters: the client's memory stays flat however many runs
the study has, and results are written as they arrive.
"""
import itertools
import logging
import os
import signal
import threading
import time

from ..errors import CosimError, code_of
from ..fmi import blackbox
from .worker import bundle, execute, one_line, run_on_worker

CONNECT_TIMEOUT = "10s"     # to reach an existing dask scheduler, handshake included
CONNECT_GRACE = 2.0         # [s] after it, for distributed to report its own error before the connection is given up
IN_FLIGHT_PER_WORKER = 4
#: A LocalCluster's workers without the background work that costs a run CPU and changes none of its results
#: (issue 26: 5-9 % of a run's CPU on a worker, 1-2 % with these): dask's statistical profiler (a stack
#: sample every 10 ms), its GIL monitor, the event-loop tick every 20 ms and the system monitor every 0.5 s.
#: The memory monitor stays as it is: it ends a worker whose run eats the machine's memory (a failed row).
QUIET_WORKERS = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.gil.enabled": False,
                 "distributed.admin.tick.interval": "1s", "distributed.admin.system-monitor.interval": "1s"}
LOST = ("the worker running this run crashed ({}): an FMU may have killed its process; --isolate runs the "
        "FMUs in processes of their own and reports what they did")


class SerialExecutor:
    """Runs one after another in this process: the reference the cluster must reproduce.  The CLI
    runs the FMUs isolated (a crash then fails one run, not the study)."""

    name = "serial (in-process)"

    def __init__(self, plan):
        self.plan = plan
        self.epitaph = None       # spec -> (path, line): the failed row of a run that kills the process (supervised)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def results(self, runs):
        try:
            for spec in runs:
                if self.epitaph is not None:
                    blackbox.epitaph(*self.epitaph(spec))
                yield spec, execute(self.plan.system(spec), self.plan.files[spec.variant], self.plan.sweep.analysis)
        finally:
            blackbox.epitaph(None, "")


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
                self.client = _connect(Client, self.scheduler)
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
            # Worker processes ignore SIGINT (dask_setup below, run by each worker as its preload): Ctrl-C
            # in the terminal reaches the whole process group, and only the client should act on it.
            # The client's own SIGINT is never ignored, not even while the cluster starts.
            import dask

            # a worker holds only the run it is running, so a run that kills its worker is the one to blame:
            # it is reported at once, not retried on three more workers
            settings = {"distributed.scheduler.allowed-failures": 0, "distributed.scheduler.worker-saturation": 1.0,
                        "distributed.worker.preload": [*dask.config.get("distributed.worker.preload", []), __name__],
                        **QUIET_WORKERS}
            with dask.config.set(settings):
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                            dashboard_address=":0", silence_logs=logging.CRITICAL)
            self.client = Client(self.cluster)
            self.client.register_plugin(die_with_client(os.getpid()), name="cosim-die-with-client")
            self.name = f"dask LocalCluster, {n} worker process(es)"
        self._bundle, self.keys = bundle(self.plan)
        self._scatter()
        self.in_flight = IN_FLIGHT_PER_WORKER * max(1, len(self.client.scheduler_info().get("workers", {})))
        return self

    def _scatter(self):
        """Send the FMUs and the variants' systems to every worker, once (and again after a worker that
        held the only copy died).  The bundle is not hashed for its key (hash=False): its archives are keyed by
        their SHA-256 already, and dask's token of tens of MB took 1-2 s of the client's CPU per study."""
        self.fmus = self.client.scatter(self._bundle, broadcast=True, hash=False)
        self.bases = self.client.scatter(self.plan.bases, broadcast=True)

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
        if exc[0] is not None and self.cluster is not None:   # the study ends: runs in progress are abandoned
            self._kill_workers()
        for closable in (self.client, self.cluster):
            if closable is not None:
                try:
                    closable.close()
                except Exception:  # noqa: BLE001 - closing after Ctrl-C may find things half gone
                    pass
        return False

    def _kill_workers(self):
        """End the local worker processes at once: a worker stuck in an FMU call would hold the
        cluster's close for seconds, and the command's exit with it."""
        for nanny in list(getattr(self.cluster, "workers", {}).values()):
            pid = getattr(getattr(nanny, "process", None), "pid", None)
            if pid:
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:       # gone already
                    pass

    def results(self, runs):
        from dask.distributed import as_completed

        analysis, runs, futures = self.plan.sweep.analysis, iter(runs), {}

        def submit(spec):
            future = self.client.submit(run_on_worker, self.bases[spec.variant], self.keys[spec.variant], self.fmus,
                                        analysis, spec.parameters, key=f"cosim-run-{spec.run_id}", pure=False)
            futures[future.key] = (future, spec)
            return future

        from concurrent.futures import CancelledError

        queue = as_completed([submit(spec) for spec in itertools.islice(runs, self.in_flight)])
        resubmitted = set()
        try:
            for future in queue:
                _, spec = futures.pop(future.key)
                try:
                    row = future.result()
                except CancelledError:   # its inputs were lost with a worker that died of another run
                    if spec.run_id not in resubmitted:
                        resubmitted.add(spec.run_id)
                        if self.fmus.status != "finished" or any(f.status != "finished" for f in self.bases.values()):
                            self._scatter()
                        queue.add(submit(spec))
                        continue
                    row = {"status": "failed", "error": LOST.format("its inputs were lost twice"), "steps": 0,
                           "wall_s": 0.0}
                except Exception as exc:  # noqa: BLE001 - KilledWorker: the worker died running it
                    row = {"status": "failed", "error": LOST.format(type(exc).__name__), "steps": 0, "wall_s": 0.0}
                yield spec, row
                following = next(runs, None)
                if following is not None:
                    queue.add(submit(following))
        finally:
            if futures:
                self.client.cancel([f for f, _ in futures.values()])


def dask_setup(worker):
    """The preload of a LocalCluster's worker processes (see DaskExecutor): SIGINT is the client's."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _connect(client_class, address):
    """A client of the scheduler at ``address``, or TimeoutError after CONNECT_TIMEOUT: the connect
    timeout of distributed does not cover a peer that accepts and stays silent, so the whole
    connection (handshake included) runs in a thread that is given up on."""
    import dask

    found = {}

    def connect():
        try:
            found["client"] = client_class(address, timeout=CONNECT_TIMEOUT)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller
            found["error"] = exc

    seconds = dask.utils.parse_timedelta(CONNECT_TIMEOUT)
    thread = threading.Thread(target=connect, daemon=True, name="cosim-connect")
    thread.start()
    thread.join(seconds + CONNECT_GRACE)
    if "error" in found:
        raise found["error"]
    if "client" not in found:
        raise TimeoutError(f"no answer within {seconds:g} s (the port accepts connections but does not speak dask)")
    return found["client"]


def die_with_client(client_pid):
    """A dask worker plugin, DieWithClient: the worker processes of a LocalCluster end when their client's
    process does, even when it was killed (SIGKILL leaves no time to close the cluster).  Its class is made
    here, not at import: a serial study imports this module but never distributed (a second of start-up)."""
    from distributed import WorkerPlugin

    class DieWithClient(WorkerPlugin):
        def setup(self, worker):
            threading.Thread(target=_watch_client, args=(client_pid,), daemon=True,
                             name="cosim-die-with-client").start()

    return DieWithClient()


def _watch_client(pid):
    """Leave this process once the process ``pid`` is gone (polled every second)."""
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            os._exit(1)
        except PermissionError:
            pass
        time.sleep(1.0)


class ClusterError(CosimError):
    """The dask cluster cannot be reached or used."""

    exit_code = code_of("cluster error")
    kind = "cluster error"


