"""The installed plug-ins remembered between processes (cosim.fmi.entry_points): the answer is
importlib.metadata's, and a change it would see is seen: a distribution installed on sys.path, an
entry_points.txt changed in place, a finder of distributions of its own; a cache file that is not such an
answer is not believed, and a cache that cannot be written only costs the scan."""
import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from cosim.fmi import entry_points

ROOT = Path(__file__).resolve().parent.parent
GROUP = "cosim.analyses"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """The file that keeps the answer for this test's sys.path."""
    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(entry_points, "_FOUND", {})
    return tmp_path / "cache" / "plugins" / f"{entry_points.fingerprint()[:32]}.json"


@pytest.fixture
def scans(monkeypatch):
    """The scans of importlib.metadata (one entry each)."""
    done, real = [], metadata.entry_points
    monkeypatch.setattr(metadata, "entry_points", lambda *a, **k: done.append(1) or real(*a, **k))
    return done


def names(group=GROUP):
    entry_points._FOUND.clear()            # as a new process
    return [(e.name, e.value) for e in entry_points.group(group)]


def truth(group=GROUP):
    return [(e.name, e.value) for e in metadata.entry_points(group=group)]


def distribution(folder, text):
    """A distribution in ``folder`` whose entry_points.txt is ``text``; ``folder`` put on sys.path."""
    info = folder / "cosim_demo_plugin-1.0.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: cosim-demo-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(text)
    return info


def test_the_answer_is_importlib_metadatas_and_is_remembered(cache):
    assert names() == truth() and names("cosim.builtin_fmus") == truth("cosim.builtin_fmus")
    assert json.loads(cache.read_text())["key"] == entry_points.fingerprint()
    e = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    probe = ("import sys; from cosim.fmi import entry_points; print([(e.name, e.value) for e in "
             f"entry_points.group({GROUP!r})], 'importlib.metadata' in sys.modules)")
    outs = [subprocess.run([sys.executable, "-c", probe], env=e, capture_output=True, text=True, check=True).stdout
            for _ in range(2)]
    assert outs == [f"{truth()} True\n", f"{truth()} False\n"]   # the next process (same sys.path) does not scan


def test_a_distribution_installed_or_changed_is_seen(cache, tmp_path, monkeypatch):
    before = names()
    folder = tmp_path / "site"
    folder.mkdir()
    monkeypatch.syspath_prepend(str(folder))
    assert names() == before                                    # a new folder on sys.path: scanned again, same
    info = distribution(folder, f"[{GROUP}]\ndemo = json:dumps\n")
    assert ("demo", "json:dumps") in names() and names() == truth()
    (info / "entry_points.txt").write_text(f"[{GROUP}]\ndemo = json.decoder:JSONDecoder\n")
    os.utime(info / "entry_points.txt", ns=(1, 1))             # changed in place, even with an old time
    assert ("demo", "json.decoder:JSONDecoder") in names() and names() == truth()
    loaded = [e for e in entry_points.group(GROUP) if e.name == "demo"][0].load()
    assert loaded is json.decoder.JSONDecoder


@pytest.mark.parametrize("content", ["", "not json", '{"key": "x", "entries": []}', "KEY-MALFORMED", "KEY-EMPTY"])
def test_a_cache_file_that_is_not_the_answer_is_not_believed(cache, content):
    names()
    key = entry_points.fingerprint()
    if content == "KEY-MALFORMED":
        content = json.dumps({"key": key, "entries": [["cosim.analyses", "x"]]})
    elif content == "KEY-EMPTY":
        content = json.dumps({"key": key, "entries": {"cosim.analyses": []}})
    cache.write_text(content)
    assert names() == truth()


def test_a_finder_of_distributions_of_its_own_is_not_fingerprinted(cache, monkeypatch):
    class Finder:
        @staticmethod
        def find_distributions(context=None):
            return iter(())

        @staticmethod
        def find_spec(*args):
            return None

    monkeypatch.setattr(sys, "meta_path", sys.meta_path + [Finder])
    assert entry_points.fingerprint() is None
    assert names() == truth() and not cache.exists()


def test_the_backport_that_replaces_the_standard_finder_is_fingerprinted(cache):
    """dask imports importlib_metadata, which takes the standard finder's place: the cache still serves."""
    importlib_metadata = pytest.importorskip("importlib_metadata")

    assert any(type(f) is importlib_metadata.MetadataPathFinder for f in sys.meta_path)
    assert entry_points.fingerprint() is not None
    assert names() == truth() and cache.exists()


def test_a_cache_that_cannot_be_written_only_costs_the_scan(cache):
    cache.parent.parent.mkdir(parents=True)
    (cache.parent.parent / "plugins").write_text("")           # a file where the folder would be
    assert names() == truth()


def test_each_sys_path_keeps_its_answer(cache, tmp_path, monkeypatch, scans):
    """Processes with other sys.paths (another environment, another working folder) alternate without
    a scan each, and only the KEEP latest answers are kept."""
    first = names()
    folder = tmp_path / "site"
    folder.mkdir()
    distribution(folder, f"[{GROUP}]\ndemo = json:dumps\n")
    sys.path.insert(0, str(folder))
    try:
        assert ("demo", "json:dumps") in names() and len(scans) == 2
    finally:
        sys.path.remove(str(folder))
    assert names() == first and len(scans) == 2                    # the first sys.path again: not scanned
    monkeypatch.setattr(entry_points, "KEEP", 3)
    for i in range(4):
        monkeypatch.syspath_prepend(str(tmp_path / f"other{i}"))
        names()
    assert len(list(cache.parent.iterdir())) == 3 and not cache.exists()   # the oldest answers removed


def test_a_file_saved_in_a_folder_on_sys_path_costs_no_scan(cache, tmp_path, monkeypatch, scans):
    """A checkout on sys.path changes with every file saved in it: the fingerprint follows the
    distributions in a folder, not the folder's time (a test ran -X importtime between two commands
    and saw importlib.metadata whenever another test had written a file at the checkout's root)."""
    folder = tmp_path / "checkout"
    folder.mkdir()
    monkeypatch.syspath_prepend(str(folder))
    first = names()
    (folder / "notes.txt").write_text("saved")
    os.utime(folder, ns=(10**18, 10**18))
    assert names() == first and len(scans) == 1
    info = distribution(folder, f"[{GROUP}]\ndemo = json:dumps\n")     # a distribution installed there: seen
    assert ("demo", "json:dumps") in names() and len(scans) == 2
    upper = info.rename(folder / "COSIM_DEMO_PLUGIN-1.0.DIST-INFO")    # importlib.metadata ignores the case
    found = names()
    assert len(scans) == 3 and ("demo", "json:dumps") in found and found == truth()    # truth(): scan 4
    for child in upper.iterdir():
        child.unlink()
    upper.rmdir()                                    # and removed: the first state again, its answer remembered
    assert names() == first and len(scans) == 4 and first == truth()
