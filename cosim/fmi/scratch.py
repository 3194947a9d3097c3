"""Temporary folders of a process (extracted FMUs, a sweep worker's files), removed at its exit and, if it
is killed first, by a later process: each process holds a lock on a file named like its folders.

Light on purpose (the standard library only): cosim.supervisor's parent, which imports no FMU code,
removes the folders of killed runs while its child runs.
"""
import atexit
import fcntl
import os
import shutil
import tempfile
from pathlib import Path

SCRATCH_PREFIX = "cosim-"
_OWNER = []    # this process's lock file: its folders are removed by the next process once it is dead


def scratch_folder(label):
    """A new temporary folder of this process, removed at exit, and by a later process if this one is
    killed first (it holds a lock on a file named like it; a dead process's lock is free)."""
    if not _OWNER:
        remove_orphans()
        fd, name = tempfile.mkstemp(prefix=SCRATCH_PREFIX, suffix=".lock")
        fcntl.flock(fd, fcntl.LOCK_EX)
        _OWNER.append((fd, name))
        atexit.register(os.unlink, name)
    folder = Path(tempfile.mkdtemp(prefix=f"{Path(_OWNER[0][1]).stem}_{label}"))
    atexit.register(shutil.rmtree, folder, True)
    return folder


def remove_orphans(before=None):
    """Remove the folders of processes that were killed before they could remove them (also called by
    cosim.supervisor, while its child runs and when that child has died).  With ``before`` (a
    time.time()), only those of lock files made before it: a process that began later may be between
    making its lock file and locking it.  One listing of the temporary folder (it may hold thousands
    of files of others), no pattern matching."""
    root = tempfile.gettempdir()
    with os.scandir(root) as entries:
        ours = [e.name for e in entries if e.name.startswith(SCRATCH_PREFIX)]
    for lock in ours:
        if not lock.endswith(".lock"):
            continue
        try:
            fd = os.open(os.path.join(root, lock), os.O_RDWR)
        except OSError:
            continue
        try:
            if before is not None and os.fstat(fd).st_ctime >= before:
                raise OSError("made since")
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:     # its process is alive (or may be)
            os.close(fd)
            continue
        prefix = lock[:-len(".lock")] + "_"
        for folder in ours:
            if folder.startswith(prefix):
                shutil.rmtree(os.path.join(root, folder), True)
        try:
            os.unlink(os.path.join(root, lock))
        except FileNotFoundError:
            pass
        os.close(fd)
