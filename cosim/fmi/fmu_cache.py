"""Extracted FMUs kept between runs: an archive is unpacked once per content and checked before every use.

An FMU is extracted into ``folder()/fmus/<key>/``: ``folder()`` is the user cache that the compiled step
loops share (cosim.run.kernel_cache): $COSIM_CACHE, else $XDG_CACHE_HOME/cosim or ~/.cache/cosim; ``<key>``
is the SHA-256 of the archive's bytes, so a changed archive is a new folder, never an old one.  Before every
use the folder is compared with the archive it came from: each entry is there as a regular file (no symbolic
link) of its declared size and CRC-32, and nothing else is.  A folder that differs (cut by a crash, edited,
written to by an FMU) is never used: it is extracted again, or, while another run uses it, this run
extracts the FMU for itself.

Processes share a folder read-only and hold a shared lock on ``<key>.lock`` while they live.  A folder is
removed only under the exclusive lock, so never under a run that uses it: a damaged one to be replaced, and
the least recently used ones beyond ``KEEP`` folders when a new one is added.  An extraction is written into
a ``.part-`` folder and renamed into place when whole: a reader sees a whole folder or none, and processes
that start at once each extract, the first rename wins.

``extract`` returns None where the cache does not serve an archive, and the caller (cosim.fmi.loader)
extracts it into a temporary folder of the process as before: an archive that unpacks to more than
``MAX_BYTES``, every archive with COSIM_FMU_CACHE=off, and whenever the cache cannot be used (a folder that
cannot be written, a full disk, a folder of another user's or one that others may write to, a damaged folder
in use, a lock that stays taken).
"""
import errno
import fcntl
import hashlib
import os
import shutil
import stat
import tempfile
import time
import zlib
from pathlib import Path

KEEP = 32                    # folders kept; the least recently used beyond are removed when one is added
MAX_BYTES = 32 * 1024 ** 2   # an archive that unpacks to more is extracted for its run only
LOCK_WAIT = 2.0              # [s] to wait for a folder that another process is replacing
_HELD = {}                   # key -> descriptor of its lock file, locked shared until the process ends


def folder():
    """The user cache of cosim: $COSIM_CACHE, else $XDG_CACHE_HOME/cosim or ~/.cache/cosim."""
    base = os.environ.get("COSIM_CACHE") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "cosim"
    return Path(base)


def enabled():
    return os.environ.get("COSIM_FMU_CACHE", "").lower() not in ("off", "0", "no")


def extract(raw, infos, unpack):
    """The cached folder of the archive open as ``raw`` (a binary file; ``infos``: its checked entries),
    extracted by ``unpack(folder)`` when it is not cached yet; None when the cache does not serve it.
    An error of ``unpack`` other than an OSError (a corrupt archive) is raised, its partial folder removed."""
    if not enabled() or sum(i.file_size for i in infos) > MAX_BYTES:
        return None
    try:
        root = private_folder("fmus")
        raw.seek(0)
        key = hashlib.file_digest(raw, "sha256").hexdigest()[:32]
        lock = _lock(root, key)
    except OSError:
        return None
    entry = root / key
    if _intact(entry, infos):
        return entry
    if os.path.lexists(entry):             # damaged: replaced only if no other process uses it
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            _release(key)                  # in use: this run extracts for itself
            return None
        try:
            _discard(root, entry)
        except OSError:
            _release(key)
            return None
        fcntl.flock(lock, fcntl.LOCK_SH)
    try:
        part = Path(tempfile.mkdtemp(prefix=".part-", dir=root))
    except OSError:
        return None
    try:
        unpack(part)
        os.rename(part, entry)
    except OSError:                        # a full disk; or another process renamed its extraction first
        shutil.rmtree(part, True)
        if _intact(entry, infos):
            return entry
        _release(key)
        return None
    except BaseException:
        shutil.rmtree(part, True)
        raise
    _prune(root)
    return entry


def private_folder(name):
    """The folder ``name`` of the user cache, made if missing; OSError when it is not this user's alone (a
    folder that others may write to could hold anything)."""
    root = folder() / name
    root.mkdir(mode=0o700, parents=True, exist_ok=True)
    st = os.stat(root)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.geteuid() or st.st_mode & 0o022:
        raise OSError(errno.EPERM, "not a folder of this user's alone", str(root))
    return root


def _lock(root, key):
    """The descriptor of ``<key>.lock``, locked shared (held until the process ends), its time of use now."""
    if key in _HELD:
        return _HELD[key]
    path, deadline = root / f"{key}.lock", time.monotonic() + LOCK_WAIT
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            if os.fstat(fd).st_ino == os.lstat(path).st_ino:
                break                      # else pruned meanwhile: lock the file that is there now
        except (BlockingIOError, FileNotFoundError):
            if time.monotonic() > deadline:
                os.close(fd)
                raise OSError(errno.EWOULDBLOCK, "the cached folder stays locked", str(path)) from None
            time.sleep(0.01)
        os.close(fd)
    os.utime(fd)
    _HELD[key] = fd
    return fd


def _release(key):
    """This process no longer uses the folder ``key`` (a run that extracts for itself instead)."""
    os.close(_HELD.pop(key))


def _intact(entry, infos):
    """Whether the folder ``entry`` holds exactly what the archive's entries ``infos`` unpack to."""
    files, folders = {}, set()
    for info in infos:
        parts = [p for p in info.filename.split("/") if p not in ("", ".")]    # as pathlib joins them
        folders.update("/".join(parts[:i]) for i in range(1, len(parts)))
        if info.is_dir():
            folders.add("/".join(parts))
        else:
            files["/".join(parts)] = info  # a name given twice: the last one is what was extracted
    try:
        st = os.lstat(entry)
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.geteuid():
            return False
        found_files, found_folders = set(), set()
        _walk(str(entry), "", found_files, found_folders)
        if found_files != files.keys() or found_folders != folders:
            return False
        for name, info in files.items():
            with open(os.path.join(entry, name), "rb", buffering=0) as f:
                data = f.read(info.file_size + 1)
            if len(data) != info.file_size or zlib.crc32(data) != info.CRC:
                return False
    except OSError:
        return False
    return True


def _walk(folder, prefix, files, folders):
    """The relative paths of the regular files and the folders under ``folder``, into ``files`` and
    ``folders``; anything else (a symbolic link, a FIFO) goes into ``files`` under a name that no archive
    has."""
    with os.scandir(folder) as it:
        for item in it:
            name = prefix + item.name
            if item.is_dir(follow_symlinks=False):
                folders.add(name)
                _walk(item.path, name + "/", files, folders)
            elif item.is_file(follow_symlinks=False):
                files.add(name)
            else:
                files.add(name + "/(not a regular file)")


def _discard(root, entry):
    """Remove the folder (or whatever is there) ``entry``: renamed out of the way first, then deleted."""
    if os.path.isdir(entry) and not os.path.islink(entry):
        trash = Path(tempfile.mkdtemp(prefix=".trash-", dir=root))
        os.rename(entry, trash / "entry")
        shutil.rmtree(trash, True)
    else:
        os.unlink(entry)


def _prune(root):
    """Remove the least recently used folders beyond KEEP that no process uses, with their lock files, and
    the partial folders that processes killed while extracting left (an hour old)."""
    try:
        names = [p.name for p in root.iterdir()]
        for name in names:
            if name.startswith((".part-", ".trash-")) and time.time() - os.lstat(root / name).st_mtime > 3600:
                shutil.rmtree(root / name, True)
        keys = [n for n in names if not n.startswith(".") and not n.endswith(".lock")]
        if len(keys) <= KEEP:
            return
        used = {k: _used(root / f"{k}.lock") for k in keys}
    except OSError:
        return
    for key in sorted(keys, key=used.get)[:len(keys) - KEEP]:
        path = root / f"{key}.lock"
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if os.fstat(fd).st_ino == os.lstat(path).st_ino:
                _discard(root, root / key)
                os.unlink(path)
        except OSError:                    # in use (or gone meanwhile): kept
            pass
        finally:
            os.close(fd)


def _used(lock):
    try:
        return os.stat(lock).st_mtime_ns
    except OSError:
        return 0
