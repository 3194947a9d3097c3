"""Work done once per test run and shared by every pytest-xdist worker (the documented xdist recipe:
the first worker to take a file lock does it, the others wait for it and read its files).

``folder(tmp_path_factory, name, make)`` -> a folder that ``make(folder)`` filled, once for the whole
run: under xdist in the run's base temporary folder, which the workers share (each worker's own is a
subfolder of it), and in the plain run's own otherwise.  A ``make`` that raises leaves nothing behind
(no done mark), so the next worker to ask does the work again and meets the same error.

``shared(name, make)`` is the same for code that has no ``tmp_path_factory`` (the test-FMU builders):
it uses the folder that $COSIM_TESTS_ONCE_PER_RUN names (tests/conftest.py sets it for the run) and
returns None where that is not set (the builders used outside pytest then build in a folder of their own).
"""
import fcntl
import os
import shutil
from pathlib import Path


def root(tmp_path_factory):
    base = tmp_path_factory.getbasetemp()
    return Path(base).parent if os.environ.get("PYTEST_XDIST_WORKER") else Path(base)


#: Names the run's shared folder (root()) to the processes of the run.
ENV = "COSIM_TESTS_ONCE_PER_RUN"


def folder(tmp_path_factory, name, make):
    return _once(root(tmp_path_factory), name, make)


def shared(name, make):
    where = os.environ.get(ENV)
    return _once(Path(where), name, make) if where else None


def _once(base, name, make):
    shared = Path(base) / "once_per_run"
    shared.mkdir(exist_ok=True)
    target, done = shared / name, shared / f"{name}.done"
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)            # released when the file closes, and if this worker dies
        if not done.exists():
            shutil.rmtree(target, ignore_errors=True)
            target.mkdir()
            make(target)
            done.touch()
    return target
