"""The cache of extracted FMUs (cosim.fmi.fmu_cache), treated as hostile (docs/errors.md has a row for
each test): a folder that differs from its archive in any way (a changed, cut, replaced, missing, extra or
linked file, one changed with its times set back, a link for the folder, a partial extraction), a
manifest that is missing or lies, a remembered key of an archive that was changed or that lies, a full
disk, a folder of the cache that others may write to, a damaged folder that another run uses, processes
that start at once, an archive too big to keep, a cache over its size.  Each is either used as the
archive's exact content or not used (the run extracts for itself); never a stale file."""
import fcntl
import json
import os
import subprocess
import sys
import tempfile
import zipfile
import zlib
from pathlib import Path
from types import SimpleNamespace

import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import command, env, write_system

from cosim.fmi import fmu_cache, loader

ENTRIES = {"modelDescription.xml": b"<fmiModelDescription/>", "resources/model.py": b"GAIN = 1\n",
           "resources/data/table.txt": b"1 2 3\n" * 100, "binaries/linux64/m.so": bytes(range(256)) * 40}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache folder of this test's; the process's temporary folder an empty one of its own."""
    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("COSIM_FMU_CACHE", raising=False)
    monkeypatch.setattr(fmu_cache, "_HELD", {})
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    yield tmp_path / "cache" / "fmus"
    forget()


def forget():
    """This process uses no cached folder any more (as a process that starts next)."""
    for key in list(fmu_cache._HELD):
        fmu_cache._release(key)


def archive(path, entries=ENTRIES, **changes):
    """An archive of ``entries`` with ``changes``; the same entries always give the same bytes (no clock)."""
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in {**entries, **changes}.items():
            zf.writestr(zipfile.ZipInfo(name, (2024, 1, 1, 0, 0, 0)), data, zipfile.ZIP_DEFLATED)
    return path


def extract(path):
    return loader.safe_extract(path, cached=True)


def contents(folder):
    """{name: bytes} of the regular files under ``folder`` but the cache's manifest; anything else there (a
    folder that no file is in, a link, a FIFO) is a key with the value None."""
    found = {p.relative_to(folder).as_posix(): p.read_bytes() if p.is_file() and not p.is_symlink() else None
             for p in Path(folder).rglob("*") if p.relative_to(folder).as_posix() != fmu_cache.MANIFEST}
    return {k: v for k, v in found.items() if v is not None or not any(n.startswith(k + "/") for n in found)}


def test_an_archive_is_extracted_once_and_found_by_its_content(cache, tmp_path):
    first = extract(archive(tmp_path / "a.fmu"))
    assert first.parent == cache and contents(first) == ENTRIES
    forget()                                                  # as in the next process
    assert extract(archive(tmp_path / "copy.fmu")) == first  # same bytes elsewhere: the same folder
    changed = extract(archive(tmp_path / "a.fmu", **{"resources/model.py": b"GAIN = 2\n"}))
    assert changed != first and contents(changed)["resources/model.py"] == b"GAIN = 2\n"
    assert sorted(p.name for p in cache.iterdir()) == sorted([first.name, f"{first.name}.lock", changed.name,
                                                              f"{changed.name}.lock"])
    assert not list((tmp_path / "scratch").iterdir())        # nothing extracted for the process alone


def _same_size(path):
    path.write_bytes(b"GAIN = 9\n")


def _cut(path):
    path.write_bytes(path.read_bytes()[:100])


def _linked(path):
    target = path.with_name("elsewhere")
    target.write_bytes(path.read_bytes())
    path.unlink()
    path.symlink_to(target)


@pytest.mark.parametrize("damage", [
    pytest.param(lambda e: _same_size(e / "resources/model.py"), id="changed"),
    pytest.param(lambda e: _cut(e / "resources/data/table.txt"), id="cut"),
    pytest.param(lambda e: (e / "binaries/linux64/m.so").unlink(), id="missing"),
    pytest.param(lambda e: (e / "resources/written_by_an_fmu.log").write_text("x"), id="extra file"),
    pytest.param(lambda e: (e / "resources/cache").mkdir(), id="extra folder"),
    pytest.param(lambda e: _linked(e / "resources/model.py"), id="symbolic link"),
    pytest.param(lambda e: os.mkfifo(e / "resources/fifo"), id="FIFO"),
    pytest.param(lambda e: _times_kept(e / "resources/model.py", _same_size), id="changed, its times set back"),
    pytest.param(lambda e: _times_kept(e / "resources/data/table.txt", _cut), id="cut, its times set back"),
    pytest.param(lambda e: _replaced(e / "resources/model.py"), id="replaced, same size and times"),
    pytest.param(lambda e: (e / "extra.txt").write_text("x"), id="extra file at the top"),
    pytest.param(lambda e: (e / fmu_cache.MANIFEST).unlink(), id="no manifest"),
    pytest.param(lambda e: _manifest(e, lambda m: m["files"]["resources/model.py"].__setitem__(0, 1)),
                 id="manifest with another CRC-32"),
    pytest.param(lambda e: _manifest(e, lambda m: m["files"].pop("resources/model.py")), id="manifest without a file"),
    pytest.param(lambda e: _manifest(e, lambda m: m["files"]["binaries/linux64/m.so"].__setitem__(4, 1)),
                 id="manifest with another inode"),
    pytest.param(lambda e: (e / fmu_cache.MANIFEST).write_text("{"), id="manifest not JSON"),
    pytest.param(lambda e: (e / fmu_cache.MANIFEST).write_text("[]"), id="manifest not an object"),
    pytest.param(lambda e: _linked(e / fmu_cache.MANIFEST), id="manifest a symbolic link"),
])
def test_a_damaged_folder_is_extracted_again(cache, tmp_path, damage):
    fmu = archive(tmp_path / "a.fmu")
    entry = extract(fmu)
    damage(entry)
    forget()
    assert extract(fmu) == entry and contents(entry) == ENTRIES and not (entry / "resources/elsewhere").exists()
    assert not [p for p in cache.iterdir() if p.name.startswith(".")]       # no partial or discarded folder left
    assert true_manifest(entry, fmu)


def _times_kept(path, change):
    """``change(path)``, then its access and modification times set back to what they were."""
    before = path.stat()
    change(path)
    os.utime(path, ns=(before.st_atime_ns, before.st_mtime_ns))


def _replaced(path):
    """Another file of the same size and times renamed into the place of ``path``."""
    before = path.stat()
    other = path.with_name("elsewhere")
    other.write_bytes(b"GAIN = 8\n")
    os.utime(other, ns=(before.st_atime_ns, before.st_mtime_ns))
    os.replace(other, path)


def _manifest(entry, change):
    """The manifest of the folder ``entry`` rewritten after ``change(manifest)``."""
    path = entry / fmu_cache.MANIFEST
    manifest = json.loads(path.read_text())
    change(manifest)
    path.write_text(json.dumps(manifest))


def true_manifest(entry, fmu):
    """Whether the manifest of ``entry`` says of each file what the archive ``fmu`` and the file system
    say: the entry's CRC-32 (of the file's bytes too), then the file's size, times, inode and device."""
    with zipfile.ZipFile(fmu) as zf:
        crcs = {i.filename: i.CRC for i in zf.infolist() if not i.is_dir()}
    records = json.loads((entry / fmu_cache.MANIFEST).read_text())["files"]
    if records.keys() != crcs.keys():
        return False
    for name, record in records.items():
        st = os.lstat(entry / name)
        if record != [crcs[name], st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, st.st_dev] or \
                zlib.crc32((entry / name).read_bytes()) != crcs[name]:
            return False
    return True


@pytest.fixture
def digests(monkeypatch):
    """The archives that an extraction hashed (cosim.fmi.fmu_cache._digest), by the name of their file."""
    hashed, real = [], fmu_cache._digest
    monkeypatch.setattr(fmu_cache, "_digest", lambda raw, st: hashed.append(Path(raw.name).name) or real(raw, st))
    return hashed


def test_an_archive_changed_just_now_is_hashed_at_every_use(cache, tmp_path, digests):
    fmu = archive(tmp_path / "a.fmu")
    entry = extract(fmu)
    forget()
    assert extract(fmu) == entry and digests == ["a.fmu", "a.fmu"]
    assert not list((cache.parent / "fmu-keys").iterdir())       # its key is not remembered


def test_the_key_of_an_archive_is_remembered_until_the_file_changes(cache, tmp_path, digests, monkeypatch):
    monkeypatch.setattr(fmu_cache, "RACY", -10 ** 12)     # as if every archive had been written long ago
    fmu = archive(tmp_path / "a.fmu")
    entry = extract(fmu)
    forget()
    assert extract(fmu) == entry and digests == ["a.fmu"]           # the second use: not hashed
    forget()
    before = fmu.stat()
    archive(fmu, **{"resources/model.py": b"GAIN = 7\n"})           # rewritten in place: same size, same inode
    os.utime(fmu, ns=(before.st_atime_ns, before.st_mtime_ns))
    assert (fmu.stat().st_size, fmu.stat().st_ino) == (before.st_size, before.st_ino)
    changed = extract(fmu)
    assert changed != entry and contents(changed)["resources/model.py"] == b"GAIN = 7\n"
    assert digests == ["a.fmu", "a.fmu"]
    forget()
    other = archive(tmp_path / "other.fmu")                          # another file in its place
    os.utime(other, ns=(before.st_atime_ns, before.st_mtime_ns))
    os.replace(other, fmu)
    assert extract(fmu) == entry and contents(entry) == ENTRIES and digests == ["a.fmu"] * 3
    forget()
    before = fmu.stat()
    with zipfile.ZipFile(fmu, "a") as zf:       # the same entries, other bytes (a comment): another key
        zf.comment = b"x"
    os.utime(fmu, ns=(before.st_atime_ns, before.st_mtime_ns))
    commented = extract(fmu)
    assert commented not in (entry, changed) and contents(commented) == ENTRIES and digests == ["a.fmu"] * 4
    forget()
    with zipfile.ZipFile(fmu, "a") as zf:       # the same size, inode and times: only its change time differs
        zf.comment = b"y"
    os.utime(fmu, ns=(before.st_atime_ns, before.st_mtime_ns))
    assert fmu.stat().st_size == before.st_size + 1 and fmu.stat().st_ino == before.st_ino
    assert extract(fmu) not in (entry, changed, commented) and digests == ["a.fmu"] * 5


def test_a_file_system_whose_clock_does_not_move_is_not_cached(cache, tmp_path, monkeypatch):
    """A folder is made public only once the clock of its file system has passed its files' change times
    (a write in the same tick would keep them); a clock that stays put makes the run extract for itself."""
    real = os.lstat

    def stopped(path, *args, **kwargs):
        st = real(path, *args, **kwargs)
        return SimpleNamespace(st_ctime_ns=0) if os.path.basename(path) == fmu_cache.MANIFEST else st
    monkeypatch.setattr(fmu_cache.os, "lstat", stopped)
    monkeypatch.setattr(fmu_cache, "CLOCK_WAIT", 0.05)
    folder = extract(archive(tmp_path / "a.fmu"))
    assert folder.parent == tmp_path / "scratch" and contents(folder) == ENTRIES
    assert not [p for p in cache.iterdir() if p.is_dir()]       # the extraction is not left in the cache


@pytest.mark.parametrize("lie", ["another archive's key", "not a key", "empty"])
def test_a_remembered_key_that_lies_is_not_believed(cache, tmp_path, monkeypatch, lie):
    monkeypatch.setattr(fmu_cache, "RACY", -10 ** 12)
    fmu, other = archive(tmp_path / "a.fmu"), archive(tmp_path / "b.fmu", **{"resources/model.py": b"GAIN = 5\n"})
    entry, elsewhere = extract(fmu), extract(other)
    forget()
    inodes = {p: p.stat().st_ino for p in elsewhere.rglob("*")}
    (record,) = [p for p in (cache.parent / "fmu-keys").iterdir() if p.read_text() == entry.name]
    record.write_text({"another archive's key": elsewhere.name, "not a key": "../" + "0" * 29, "empty": ""}[lie])
    assert extract(fmu) == entry and contents(entry) == ENTRIES
    assert {p: p.stat().st_ino for p in elsewhere.rglob("*")} == inodes     # the other folder is left alone
    assert record.read_text() == entry.name                                  # the record is right again


def test_a_link_in_place_of_the_folder_is_not_followed(cache, tmp_path):
    fmu = archive(tmp_path / "a.fmu")
    entry = extract(fmu)
    decoy = tmp_path / "decoy"
    entry.rename(decoy)
    entry.symlink_to(decoy)                   # the same files, but somewhere that anyone might change
    forget()
    assert extract(fmu) == entry and not entry.is_symlink() and contents(entry) == ENTRIES
    assert contents(decoy) == ENTRIES         # what it pointed to is left alone


def test_a_partial_extraction_is_never_used_and_old_ones_are_removed(cache, tmp_path):
    fmu = archive(tmp_path / "a.fmu")
    entry = extract(fmu)
    cut = cache / ".part-killed"              # a process killed while extracting
    cut.mkdir()
    (cut / "modelDescription.xml").write_bytes(b"<fmi")
    os.utime(cut, (0, 0))
    fresh = cache / ".part-running"           # one extracting now
    fresh.mkdir()
    forget()
    assert extract(fmu) == entry
    extract(archive(tmp_path / "b.fmu", **{"resources/model.py": b"GAIN = 3\n"}))   # a new folder: tidying
    assert not cut.exists() and fresh.exists()


def test_a_corrupt_archive_leaves_nothing_in_the_cache(cache, tmp_path):
    fmu = tmp_path / "a.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:          # stored, not deflated: a changed byte is a bad CRC-32
        for name, data in ENTRIES.items():
            zf.writestr(name, data)
    data = fmu.read_bytes()
    at = data.find(ENTRIES["binaries/linux64/m.so"]) + 1000
    fmu.write_bytes(data[:at] + bytes([data[at] ^ 1]) + data[at + 1:])
    with pytest.raises(loader.FmuError, match="corrupt archive: Bad CRC-32 for file 'binaries/linux64/m.so'"):
        extract(fmu)
    assert not [p for p in cache.iterdir() if p.is_dir()]


def test_a_full_disk_falls_back_to_an_extraction_of_the_run(cache, tmp_path, monkeypatch):
    real = loader._unpack

    def full(path, zf, infos, target):
        if Path(target).parent == cache:
            (Path(target) / "modelDescription.xml").write_bytes(b"<fmi")
            raise OSError(28, "No space left on device")
        return real(path, zf, infos, target)

    monkeypatch.setattr(loader, "_unpack", full)
    folder = extract(archive(tmp_path / "a.fmu"))
    assert folder.parent == tmp_path / "scratch" and contents(folder) == ENTRIES
    assert not [p for p in cache.iterdir() if p.is_dir()]      # the partial folder removed


@pytest.mark.parametrize("why", ["others may write", "not a folder", "off", "too big"])
def test_where_the_cache_cannot_serve_the_run_extracts_for_itself(cache, tmp_path, monkeypatch, why):
    if why == "others may write":
        cache.mkdir(parents=True)
        cache.chmod(0o777)
    elif why == "not a folder":
        cache.parent.mkdir()
        cache.write_text("")
    elif why == "off":
        monkeypatch.setenv("COSIM_FMU_CACHE", "off")
    else:
        monkeypatch.setattr(fmu_cache, "MAX_BYTES", 1000)
    folder = extract(archive(tmp_path / "a.fmu"))
    assert folder.parent == tmp_path / "scratch" and contents(folder) == ENTRIES
    assert not cache.is_dir() or not [p for p in cache.iterdir() if p.is_dir()]


HOLD = """import fcntl, os, sys, time
fd = os.open(sys.argv[1], os.O_RDWR)
fcntl.flock(fd, fcntl.LOCK_SH)
print("locked", flush=True)
sys.stdin.read()
"""


def _holding(lock):
    """A process that uses the cached folder of ``lock`` (holds its shared lock) until its stdin closes."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(lock)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline() == "locked\n"
    return proc


def test_a_damaged_folder_that_another_run_uses_is_left_to_it(cache, tmp_path):
    fmu = archive(tmp_path / "a.fmu")
    entry = extract(fmu)
    forget()
    (entry / "resources/written_by_an_fmu.log").write_text("x")    # by the other run's FMU
    other = _holding(cache / f"{entry.name}.lock")
    try:
        folder = extract(fmu)
        assert folder.parent == tmp_path / "scratch" and contents(folder) == ENTRIES
        assert (entry / "resources/written_by_an_fmu.log").exists()   # the other run's folder is untouched
    finally:
        other.communicate("")
    assert extract(fmu) == entry and contents(entry) == ENTRIES      # once it has ended: replaced


def test_pruning_keeps_the_recently_used_and_those_in_use(cache, tmp_path, monkeypatch):
    folders = []
    for i in range(3):
        folders.append(extract(archive(tmp_path / f"{i}.fmu", **{"resources/model.py": f"GAIN = {i}\n".encode()})))
        forget()
        os.utime(cache / f"{folders[-1].name}.lock", (i, i))           # used in the order 0, 1, 2
    monkeypatch.setattr(fmu_cache, "KEEP", 2)
    other = _holding(cache / f"{folders[0].name}.lock")                  # the oldest is in use
    try:
        newest = extract(archive(tmp_path / "3.fmu", **{"resources/model.py": b"GAIN = 3\n"}))
    finally:
        other.communicate("")
    kept = {p.name for p in cache.iterdir() if p.is_dir()}
    assert kept == {folders[0].name, folders[2].name, newest.name}
    assert not (cache / f"{folders[1].name}.lock").exists()


EXTRACT = "import sys; from cosim.fmi import loader; print(loader.FmuFile(sys.argv[1]).unzip_dir)"


def test_processes_starting_at_once_share_one_whole_folder(cache, tmp_path):
    fmu = cosimerr_builder.build("cosimerr_gain")
    e = {**env(), "COSIM_CACHE": str(cache.parent)}
    procs = [subprocess.Popen([sys.executable, "-c", EXTRACT, str(fmu)], env=e, stdout=subprocess.PIPE, text=True)
             for _ in range(3)]
    folders = {p.communicate(timeout=120)[0].strip() for p in procs}
    assert [p.returncode for p in procs] == [0] * 3 and len(folders) == 1
    with zipfile.ZipFile(fmu) as zf:
        assert contents(folders.pop()) == {i.filename: zf.read(i) for i in zf.infolist() if not i.is_dir()}
    assert not [p for p in cache.iterdir() if p.name.startswith(".")]


def test_a_run_never_runs_an_edited_copy_of_the_fmus_code(cache, tmp_path):
    """The FMU's Python in the cache edited to double its output: the next run still runs the archive's code."""
    fmu = cosimerr_builder.build("cosimerr_gain")
    entry = extract(fmu)
    forget()
    script = entry / "resources" / "cosimerr_gain.py"
    script.write_text(script.read_text().replace("self.k * self.u + self.c", "2 * (self.k * self.u + self.c)"))
    system = write_system(tmp_path, {"g": {"fmu": str(fmu), "parameters": {"c": 1.5}}}, outputs={"variables": ["g.y"]})
    r = subprocess.run(command(system, "-q", "-o", tmp_path / "out"), env={**env(), "COSIM_CACHE": str(cache.parent)},
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rows = (tmp_path / "out" / "base.csv").read_text().splitlines()
    assert rows[1].split(",")[1] == "1.5"
    assert "2 * (" not in script.read_text()          # the folder is the archive's again


def test_the_lock_of_a_folder_is_held_while_the_process_uses_it(cache, tmp_path):
    entry = extract(archive(tmp_path / "a.fmu"))
    fd = os.open(cache / f"{entry.name}.lock", os.O_RDWR)
    try:
        with pytest.raises(BlockingIOError):
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)   # another reader may share it
    finally:
        os.close(fd)
