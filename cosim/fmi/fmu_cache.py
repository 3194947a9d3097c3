"""Extracted FMUs kept between runs: an archive is unpacked once per content and checked before every use.

An FMU is extracted into ``folder()/fmus/<key>/``: ``folder()`` is the user cache that the compiled step
loops share (cosim.run.kernel_cache): $COSIM_CACHE, else $XDG_CACHE_HOME/cosim or ~/.cache/cosim; ``<key>``
is the SHA-256 of the archive's bytes, so a changed archive is a new folder, never an old one.  Hashing an
archive reads all of it (the self-contained paper FMUs each carry a Python runtime), so the key of an
archive file is remembered by its identity (device, inode, size, modification and change time:
``folder()/fmu-keys/``): a write to the file, or another file put in its place, changes its change time
(ctime), which no program can set.  An archive changed less than ``RACY`` ago is hashed at every use (a
change within the same tick of the file system's clock would keep its times).

Before every use the folder is compared with the archive it came from, by ``MANIFEST``, written at
extraction: for each entry of the archive its CRC-32 and the identity of the file it was unpacked into
(size, modification and change time, inode, device).  The folder must hold exactly the archive's entries,
each a regular file (no symbolic link) whose identity and CRC-32 are the manifest's, and nothing else; a
folder is made public only once the file system's clock has passed the times of its files, so that any
later write, truncation, replacement or change of times changes a file's identity.  A folder that
differs (cut by a crash, edited, written to by an FMU, without its manifest, or with a manifest of
another archive) is never used: it is extracted again, or, while another run uses it, this run extracts
the FMU for itself.  The manifest protects against accidents and FMUs, not against a user who rewrites
it to match an edited file (COSIM_FMU_CACHE=off extracts every run from the archive).

Processes share a folder read-only and hold a shared lock on ``<key>.lock`` while they live.  A folder is
removed only under the exclusive lock, so never under a run that uses it: a damaged one to be replaced, and
the least recently used ones beyond ``KEEP`` folders when a new one is added.  An extraction is written into
a ``.part-`` folder and renamed into place when whole: a reader sees a whole folder or none, and processes
that start at once each extract, the first rename wins.

``extract`` returns None where the cache does not serve an archive, and the caller (cosim.fmi.loader)
extracts it into a temporary folder of the process as before: an archive that unpacks to more than
``MAX_BYTES``, every archive with COSIM_FMU_CACHE=off, and whenever the cache cannot be used (a folder that
cannot be written, a full disk, a folder of another user's or one that others may write to, a damaged folder
in use, a lock that stays taken, a file system whose clock does not move).
"""
import errno
import fcntl
import json
import os
import shutil
import stat
import tempfile
import time
from pathlib import Path

from .digest import file_sha256, sha256

KEEP = 32                    # folders kept; the least recently used beyond are removed when one is added
KEYS_KEEP = 256              # remembered archive keys; the oldest beyond are removed when one is added
MAX_BYTES = 32 * 1024 ** 2   # an archive that unpacks to more is extracted for its run only
LOCK_WAIT = 2.0              # [s] to wait for a folder that another process is replacing
CLOCK_WAIT = 3.0             # [s] to wait for the file system's clock to pass an extraction's times
RACY = 2_000_000_000         # [ns] an archive changed more recently than this is hashed at every use
MANIFEST = ":manifest"       # in each folder; no archive entry has this name (cosim.fmi.loader refuses ':')
_HELD = {}                   # key -> descriptor of its lock file, locked shared until the process ends


def folder():
    """The user cache of cosim: $COSIM_CACHE, else $XDG_CACHE_HOME/cosim or ~/.cache/cosim."""
    base = os.environ.get("COSIM_CACHE") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "cosim"
    return Path(base)


def enabled(variable="COSIM_FMU_CACHE"):
    """Whether the environment variable ``variable`` leaves a part of the cache on (off, 0, no: off)."""
    return os.environ.get(variable, "").lower() not in ("off", "0", "no")


def extract(raw, infos, unpack):
    """The cached folder of the archive open as ``raw`` (a binary file; ``infos``: its checked entries),
    extracted by ``unpack(folder)`` when it is not cached yet; None when the cache does not serve it.
    An error of ``unpack`` other than an OSError (a corrupt archive) is raised, its partial folder removed."""
    if not enabled() or sum(i.file_size for i in infos) > MAX_BYTES or any(
            i.filename.lstrip("/").split("/")[0] == MANIFEST for i in infos):
        return None
    try:
        root = private_folder("fmus")
        st = os.fstat(raw.fileno())
        remembered, held = _remembered_key(st), False
        if remembered is not None:
            held = remembered in _HELD
            _lock(root, remembered)
            if _intact(root / remembered, infos):
                return root / remembered
        key = _digest(raw, st)
        if remembered not in (None, key) and not held:
            _release(remembered)           # a record of another archive's key: that folder is not this one's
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
            if _intact(entry, infos):      # another process has just renamed its extraction into place
                return entry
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
        _write_manifest(part, infos)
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


# --- the key of an archive ---------------------------------------------------------------------
def _identity(st):
    """The name under which the key of the archive file of status ``st`` is remembered."""
    text = f"{st.st_dev}:{st.st_ino}:{st.st_size}:{st.st_mtime_ns}:{st.st_ctime_ns}"
    return sha256(text.encode())[:32]


def _remembered_key(st):
    """The key remembered for the archive file of status ``st``, or None."""
    key = recall("fmu-keys", _identity(st), 33)
    return key.decode() if key is not None and len(key) == 32 and all(c in b"0123456789abcdef" for c in key) \
        else None


def _digest(raw, st):
    """The key of the archive open as ``raw`` (status ``st`` before reading): the SHA-256 of its bytes,
    remembered when the file was not changed while it was read nor just before (``RACY``)."""
    raw.seek(0)
    key = file_sha256(raw)[:32]
    now = os.fstat(raw.fileno())
    if (now.st_ino, now.st_size, now.st_mtime_ns, now.st_ctime_ns) == (st.st_ino, st.st_size, st.st_mtime_ns,
                                                                        st.st_ctime_ns) \
            and time.time_ns() - st.st_ctime_ns > RACY:
        remember("fmu-keys", _identity(st), key.encode(), KEYS_KEEP)
    return key


# --- small files remembered between runs (the keys of archives, cosim.fmi.entry_points, valid_cache, ...) ---
def recall(name, key, limit=1 << 24):
    """The bytes (at most ``limit``) remembered under ``key`` in the folder ``name`` of the user cache, or
    None."""
    try:
        with open(private_folder(name) / key, "rb") as f:
            return f.read(limit)
    except (OSError, ValueError):
        return None


def remember(name, key, data, keep):
    """Remember the bytes ``data`` under ``key`` in the folder ``name`` of the user cache (written whole or
    not at all; nothing when the cache cannot be written); the least recently written beyond ``keep``
    files are removed."""
    try:
        root = private_folder(name)
        fd, partial = tempfile.mkstemp(prefix=".part-", dir=root)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(partial, root / key)
        finally:
            if os.path.exists(partial):
                os.unlink(partial)
        names = os.listdir(root)
        if len(names) > keep:
            for old in sorted(names, key=lambda n: _mtime(root / n))[:len(names) - keep]:
                os.unlink(root / old)
    except OSError:
        pass


# --- locks ----------------------------------------------------------------------------------------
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


# --- the manifest of a folder -----------------------------------------------------------------------
def _expected(infos):
    """({relative path: entry} of the files, {relative path} of the folders) that ``infos`` unpack to."""
    files, folders = {}, set()
    for info in infos:
        name = "/".join(p for p in info.filename.split("/") if p not in ("", "."))    # as pathlib joins them
        if info.is_dir():
            folders.add(name)
        else:
            files[name] = info             # a name given twice: the last one is what was extracted
        at = name.rfind("/")
        while at > 0 and name[:at] not in folders:      # the folders above it
            folders.add(name[:at])
            at = name.rfind("/", 0, at)
    return files, folders


def _record(info, st):
    """What the manifest says of the file of status ``st`` unpacked from the entry ``info``."""
    return [info.CRC, st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, st.st_dev]


def _write_manifest(part, infos):
    """Write the MANIFEST of the extraction ``part``, then wait until the file system's clock has passed
    the change times of its files (OSError when it does not within CLOCK_WAIT)."""
    files, _ = _expected(infos)
    records = {}
    for name, info in files.items():
        st = os.lstat(os.path.join(part, name))
        if not stat.S_ISREG(st.st_mode) or st.st_size != info.file_size:
            raise OSError(errno.EIO, "an extracted file is not what its entry declares", name)
        records[name] = _record(info, st)
    path = os.path.join(part, MANIFEST)
    with open(path, "x", encoding="utf-8") as f:
        json.dump({"files": records}, f, separators=(",", ":"))
    newest, deadline = max((r[3] for r in records.values()), default=0), time.monotonic() + CLOCK_WAIT
    while os.lstat(path).st_ctime_ns <= newest:    # a later write in the same tick would keep a file's times
        if time.monotonic() > deadline:
            raise OSError(errno.EAGAIN, "the file system's clock does not move", path)
        time.sleep(0.001)
        os.utime(path)


def _intact(entry, infos):
    """Whether the folder ``entry`` holds exactly what the archive's entries ``infos`` unpack to, each
    file as its manifest says it was written."""
    files, folders = _expected(infos)
    try:
        st = os.lstat(entry)
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.geteuid():
            return False
        found_files, found_folders = {}, set()
        _walk(str(entry), "", found_files, found_folders)
        if found_files.keys() != files.keys() | {MANIFEST} or found_folders != folders:
            return False
        fd = os.open(os.path.join(entry, MANIFEST), os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
        with open(fd, "rb") as f:
            records = json.loads(f.read())["files"]
        return all(records.get(name) == _record(info, found_files[name]) and info.file_size == found_files[name].st_size
                   for name, info in files.items())
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return False


def _walk(folder, prefix, files, folders):
    """The relative paths of the regular files (with their status) and of the folders under ``folder``,
    into ``files`` and ``folders``; anything else (a symbolic link, a FIFO) goes into ``files`` under a
    name that no archive has."""
    with os.scandir(folder) as it:
        for item in it:
            name = prefix + item.name
            if item.is_dir(follow_symlinks=False):
                folders.add(name)
                _walk(item.path, name + "/", files, folders)
            elif item.is_file(follow_symlinks=False):
                files[name] = item.stat(follow_symlinks=False)
            else:
                files[name + "/(not a regular file)"] = None


# --- removal ------------------------------------------------------------------------------------------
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
        used = {k: _mtime(root / f"{k}.lock") for k in keys}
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


def _mtime(path):
    try:
        return os.stat(path).st_mtime_ns
    except OSError:
        return 0
