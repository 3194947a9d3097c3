"""The cache of compiled step-loop kernels: built once per source, checked before every use.

A kernel is built into ``folder()``, the user cache of cosim (cosim.fmi.fmu_cache: $COSIM_CACHE, else
$XDG_CACHE_HOME/cosim or ~/.cache/cosim; it also keeps the extracted FMUs), as ``cosim_kernel_<hash>.so``,
the hash of the source, the flags, the compiler and the platform (a changed .c is a new file), and ``<name>.sha256`` beside it holds the hash of the library as built.
A library that is missing, or no longer the file that was built (cut by a crash or a full disk,
changed since), is built again.  Processes that build at once (dask workers) each compile into a
file of their own that is renamed into place: a reader sees a whole library or none.  Each use
touches the hash file; a build removes the least recently used kernels beyond ``KEEP`` (each source
and checkout of cosim makes its own), and libraries without a hash file an hour old (a build killed
between its two renames).  Removing a library that a process has loaded is safe: it stays mapped.
"""
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from ..fmi.digest import sha256
from ..fmi.fmu_cache import folder  # noqa: F401 - kernel_cache.folder(): the one user cache
from . import compiler

KEEP = 8          # kernels kept in a cache folder (two per checkout: step_loop.c, isolation/shared.c)
ORPHAN_AGE = 3600  # [s] a library without its hash file is removed at this age


def build(where, source_file, flags, force=False):
    """The path of the library built from ``source_file`` in the folder ``where``, built when missing,
    damaged or ``force``d; raises compiler.CompileError or OSError."""
    cc = compiler.compiler()
    if cc is None:
        raise compiler.CompileError(compiler.NO_COMPILER)
    source = Path(source_file).read_bytes()
    key = sha256(b"\0".join([source, " ".join(flags).encode(), cc.encode(), platform.machine().encode(),
                             platform.system().encode()]))[:16]
    suffix = ".dll" if sys.platform == "win32" else ".dylib" if sys.platform == "darwin" else ".so"
    where = Path(where)
    target = where / f"cosim_kernel_{key}{suffix}"
    if force or not intact(target):
        try:
            where.mkdir(parents=True, exist_ok=True)
            partial, digest = _partial(where, target.name), _partial(where, digest_path(target).name)
        except OSError:
            if force or not target.exists():
                raise
            return target      # a cache this process cannot write (shared, read-only): load() checks the symbols
        try:
            compiler.shared_library([Path(source_file)], partial, flags=flags)
            Path(digest).write_text(_digest(partial))
            os.replace(partial, target)      # a reader in between sees a new library and an old hash: it builds too
            os.replace(digest, digest_path(target))
        finally:
            Path(partial).unlink(missing_ok=True)
            Path(digest).unlink(missing_ok=True)
        prune(where, target)
    else:
        try:
            os.utime(digest_path(target))    # used now (what prune orders by)
        except OSError:
            pass
    return target


def prune(where, keep):
    """Remove from the folder ``where`` the least recently used kernels beyond KEEP, never ``keep``, and
    the libraries without a hash file older than ORPHAN_AGE; what cannot be removed (Windows: loaded) stays."""
    now = time.time()
    try:
        used = {p: p.stat().st_mtime for p in Path(where).glob("cosim_kernel_*.sha256")}
        orphans = [p for p in Path(where).glob("cosim_kernel_*") if not p.name.endswith((".sha256", ".part"))
                   and not digest_path(p).exists() and now - p.stat().st_mtime > ORPHAN_AGE]
    except OSError:
        return
    stale = sorted(used, key=used.get, reverse=True)[KEEP:]
    for path in orphans + [p for d in stale for p in (d.with_name(d.name[:-len(".sha256")]), d)]:
        if path != keep and path != digest_path(keep):
            try:
                path.unlink(missing_ok=True)
            except OSError:
                pass


def digest_path(target):
    """Where the hash of the library ``target`` as built is kept."""
    return target.with_name(target.name + ".sha256")


def intact(target):
    """Whether the library ``target`` is there and is the file that was built (its recorded hash)."""
    try:
        return digest_path(target).read_text().strip() == _digest(target)
    except OSError:
        return False


def _partial(where, name):
    fd, partial = tempfile.mkstemp(prefix=name + ".", suffix=".part", dir=where)
    os.close(fd)
    return partial


def _digest(path):
    return sha256(Path(path).read_bytes())
