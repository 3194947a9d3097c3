"""Writing results: the output folder is checked and locked before anything runs, result names
stay inside it, and a file appears under its final name only when it is complete (written to
``<name>.part``, then renamed)."""
import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

from ..errors import OutputError
from ..fmi import blackbox


def check_writable(folder):
    """Refuse an output folder that cannot be written, before any run starts."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"cannot write results to {folder}: {exc.strerror}; choose another folder with -o") from None


def partial_path(path):
    """Where ``path`` is written until it is complete."""
    return path.with_name(path.name + ".part")


LOCK_FILE = ".cosim.lock"


@contextmanager
def lock_folder(folder):
    """``with lock_folder(folder)``: this process is the only writer of ``folder``; a second run into it
    is refused (exit 5).  The lock is a flock on ``folder/.cosim.lock``, which the kernel releases
    when the process ends, however it ends; the file is removed when the block ends.

    Removing it is safe: the owner unlinks the file while it still holds the lock, and a process
    that locked a file it opened before that unlink sees that the path no longer names the file it
    holds, and opens the path again.  A file left by a process that was killed is locked anew."""
    path = folder / LOCK_FILE
    while True:
        fh = open(path, "a+")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            owner = fh.read().strip() or "another process"
            fh.close()
            raise OutputError(f"{folder} is being written by another run ({owner}); wait for it to end or "
                              f"choose another folder with -o") from None
        if _same_file(fh, path):
            break
        fh.close()                  # its owner removed it after we opened it: the lock of a file no one sees
    fh.seek(0)
    fh.truncate()
    fh.write(f"process {os.getpid()}\n")
    fh.flush()
    blackbox.locked(folder)                 # a supervising parent removes the file if this process dies
    try:
        yield
    finally:
        try:
            path.unlink(missing_ok=True)    # before the lock is released (see above)
        finally:
            fh.close()
            blackbox.locked(None)


def _same_file(fh, path):
    """Whether ``path`` still names the file open as ``fh``."""
    try:
        named = os.stat(path)
    except FileNotFoundError:
        return False
    held = os.fstat(fh.fileno())
    return (named.st_dev, named.st_ino) == (held.st_dev, held.st_ino)


def result_path(folder, name, suffix, reserved=()):
    """``folder/<name><suffix>`` for a name that comes from the input: refused (config error) when it
    would leave the folder or take the name of another output."""
    from ..errors import ConfigError

    if name.lower() in reserved:
        raise ConfigError(f"the name '{name}' is taken by an output of its own ({name}{suffix}); rename the variant")
    path = folder / f"{name}{suffix}"
    if "/" in name or "\\" in name or name in (".", "..") or path.resolve().parent != folder.resolve():
        raise ConfigError(f"'{name}' cannot name a result file: it would be written outside {folder}")
    return path


class AtomicFile:
    """A file written as ``<path>.part`` and renamed to ``path`` by ``commit``; ``discard`` removes it."""

    def __init__(self, path, mode="w", **open_kwargs):
        self.path = Path(path)
        self.partial = partial_path(self.path)
        self.file = open(self.partial, mode, **open_kwargs)

    def commit(self, whole_lines=False, keep_empty=True):
        """Close and rename; with ``whole_lines``, a last line cut by a failed write is dropped first.
        Without ``keep_empty`` a file left empty is removed instead.  Whether a file is under ``path``."""
        try:
            self.file.close()
        except OSError:             # the buffer could not be written: what is on disk stays
            pass
        if whole_lines:
            _cut_to_last_newline(self.partial)
        if not keep_empty and os.path.getsize(self.partial) == 0:
            self.partial.unlink()
            return False
        os.replace(self.partial, self.path)
        return True

    def discard(self):
        self.file.close()
        self.partial.unlink(missing_ok=True)


def commit_partial(path):
    """``<path>.part`` cut to its whole lines and renamed to ``path`` (also by cosim.supervisor, for the
    file of a process that died)."""
    _cut_to_last_newline(partial_path(Path(path)))
    os.replace(partial_path(Path(path)), path)


def _cut_to_last_newline(path):
    """Truncate a text file after its last newline (a row cut by a full disk is not a row)."""
    with open(path, "rb+") as fh:
        end = fh.seek(0, os.SEEK_END)
        position = end
        while position > 0:
            start = max(0, position - 4096)
            fh.seek(start)
            chunk = fh.read(position - start)
            cut = chunk.rfind(b"\n")
            if cut >= 0:
                if start + cut + 1 != end:
                    fh.truncate(start + cut + 1)
                return
            position = start
        fh.truncate(0)


@contextmanager
def atomic_write(path, mode="w", **open_kwargs):
    """``with atomic_write(path) as fh``: ``path`` holds what was written once the block ends without
    an exception; after one, the earlier file (if any) is left as it was.  A write that fails (a
    full disk, a file size limit) is an OutputError that names the file."""
    try:
        with atomic_path(path) as partial, open(partial, mode, **open_kwargs) as fh:
            yield fh
    except OSError as exc:
        raise OutputError(f"writing {path} failed: {exc.strerror or exc}; free space or choose another "
                          f"output folder") from None


@contextmanager
def atomic_path(path):
    """``with atomic_path(path) as partial``: the same for a tool that writes a file by name (a
    compiler, zipfile): ``partial`` becomes ``path`` only if the block completes."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = partial_path(path)
    try:
        yield partial
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
