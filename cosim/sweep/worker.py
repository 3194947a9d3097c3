"""One run of a study, wherever it happens (in this process or on a dask worker): the system is
run, the analysis's values of it computed (cosim.results.analysis), and every failure turned into
a result row."""
import hashlib
import time
from dataclasses import dataclass

from ..errors import CosimError, FmuError, Interrupted
from ..fmi.loader import FmuFile
from ..fmi.scratch import scratch_folder
from ..results.recorder import SeriesRecorder
from ..run import execution
from .plan import with_parameters


class ValuesObserver(SeriesRecorder):
    """The run's recorded values (SeriesRecorder) and, when it ends well, the analysis's values of them
    (``analysis``: a cosim.results.analysis.Selected); ``problem`` says why there are none."""

    def __init__(self, analysis):
        self.analysis, self.values, self.problem = analysis, {}, ""

    def end(self, status):
        if status == "ok":
            frame = self.frame()
            if frame is None:
                self.problem = "no analysis values: a recorded signal is not a number (a String or Binary)"
            else:
                self.values = dict(self.analysis.plugin.values(self.analysis.settings, frame))
        self.data = None


def execute(system, files, analysis):
    """Run one system and return its result row {status, error, steps, wall_s, metrics...}.

    A failure of any kind is a row, never an exception: only a signal stopping the run raises
    ``Interrupted``.
    """
    t0 = time.perf_counter()
    observer = ValuesObserver(analysis)
    wanted = analysis is not None and analysis.supports("values")   # else no samples are kept
    try:
        result = execution.Run(system, files).execute([observer] if wanted else [])
        status, steps, error = result.status, result.steps, one_line(result.error) if result.error else observer.problem
        if status == "interrupted":
            raise result.error
    except CosimError as exc:
        status, steps, error = "failed", 0, one_line(exc)
    except Exception as exc:  # noqa: BLE001 - a bug here or in a library: recorded, the study goes on
        status, steps, error = "failed", 0, "internal error: " + one_line(exc)
    return {"status": status, "error": error, "steps": steps, "wall_s": round(time.perf_counter() - t0, 4),
            **observer.values}


def one_line(exc):
    """The error of a failed run as one line: message and the FMU's log, whitespace collapsed."""
    if isinstance(exc, CosimError):
        text = f"{exc.kind}: {exc}" + (" " + " | ".join(map(str, exc.problems)) if exc.problems else "")
    else:
        text = f"{type(exc).__name__}: {exc}"
    text = " ".join(text.split())
    return text if len(text) <= 500 else text[:497] + "..."


@dataclass
class FmuBundle:
    """The FMU archives of a study as bytes, keyed by their SHA-256: what workers receive."""
    blobs: dict
    names: dict


def bundle(plan):
    """The bundle of every FMU the plan uses, and per variant {component: key}."""
    blobs, names, keys = {}, {}, {}
    for variant, files in plan.files.items():
        keys[variant] = {}
        for comp, f in files.items():
            data = f.path.read_bytes()
            key = hashlib.sha256(data).hexdigest()
            blobs[key], names[key] = data, f.path.name
            keys[variant][comp] = key
    return FmuBundle(blobs, names), keys


_WORKER_FILES = {}   # FMU key -> FmuFile, extracted once per worker process
_WORKER_MODELS = {}  # model identifier -> FMU key loaded under it in this process


def worker_files(keys, fmus):
    """The FmuFiles of a run in this process, written from the bundle's bytes (never the client's paths).

    A pythonfmu FMU imports its script into the process by module name, so a second build of the
    same model in one process would silently run the first build's code: that is refused.
    """
    for key in set(keys.values()) - set(_WORKER_FILES):
        folder = scratch_folder("sweep_")
        archive = folder / fmus.names[key]
        archive.write_bytes(fmus.blobs[key])
        fmu = FmuFile(archive)
        model = (fmu.md.coSimulation or fmu.md.modelExchange).modelIdentifier
        if _WORKER_MODELS.setdefault(model, key) != key:
            raise FmuError(f"this worker process already ran another build of {fmus.names[key]} (model "
                           f"'{model}'); a process runs one build of a pythonfmu model: restart the "
                           f"workers (Client.restart()) after rebuilding FMUs")
        _WORKER_FILES[key] = fmu
    return {comp: _WORKER_FILES[key] for comp, key in keys.items()}


def run_on_worker(system, keys, fmus, analysis, parameters=None):
    """The task a worker executes: one run (the variant's ``system`` with the run's ``parameters``)
    from the FMU bytes; every failure becomes a result row."""
    try:
        files = worker_files(keys, fmus)
    except CosimError as exc:
        return {"status": "failed", "error": one_line(exc), "steps": 0, "wall_s": 0.0}
    try:
        return execute(with_parameters(system, parameters or {}), files, analysis)
    except Interrupted:
        return {"status": "failed", "error": "a signal stopped the run on its worker", "steps": 0, "wall_s": 0.0}


