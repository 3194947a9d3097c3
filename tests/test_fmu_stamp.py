"""fmus/stamp.py: the remembered decision that the builtin FMUs are fresh, and every way it must not be trusted.

Each case writes a stamp into a temporary build folder for a stand-in FMU file and source (no build):
the stamp is believed only while the interpreter, the compiler, the recipe (this package's Python
files) and every recorded file are what they were; anything else, a damaged stamp included, is no
answer (None: the run asks fmus.build), never an exception.
"""
import json
import os
import time

import pytest

from fmus import stamp

NAMES = ["plant", "observer"]


@pytest.fixture
def stamped(tmp_path):
    """(build folder, FMU file, its source) with a stamp saying the FMU is fresh."""
    fmu, source = tmp_path / "plant.fmu", tmp_path / "src" / "plant.py"
    source.parent.mkdir()
    source.write_text("x = 1\n")
    fmu.write_bytes(b"PK")
    stamp.write(tmp_path, NAMES, stamp.identities(stamp.recipe()), {"plant": (fmu, stamp.identities([source]))})
    time.sleep(0.03)     # past the file system clock's tick: a change below moves a change time
    return tmp_path, fmu, source


def test_fresh_while_nothing_changed(stamped):
    folder, fmu, _ = stamped
    assert stamp.fresh(["plant"], folder) == {"plant": fmu}
    assert stamp.names(folder) == NAMES
    assert stamp.fresh(["observer"], folder) is None     # never decided


@pytest.mark.parametrize("change", ["touch source", "edit source", "add source", "replace fmu", "remove fmu"])
def test_a_changed_file_is_not_fresh(stamped, change):
    folder, fmu, source = stamped
    if change == "touch source":
        os.utime(source, ns=(source.stat().st_atime_ns, source.stat().st_mtime_ns))   # the same times: ctime moves
    elif change == "edit source":
        source.write_text("x = 2\n")
    elif change == "add source":
        (source.parent / "new.py").write_text("")
    elif change == "replace fmu":
        other = folder / "other.fmu"
        other.write_bytes(b"PK")
        os.replace(other, fmu)
    else:
        fmu.unlink()
    assert stamp.fresh(["plant"], folder) is None


def test_another_interpreter_or_compiler_is_not_fresh(stamped, monkeypatch):
    folder, _, _ = stamped
    monkeypatch.setattr(stamp, "compiler", lambda: None)
    assert stamp.fresh(["plant"], folder) is None and stamp.names(folder) is None


def test_a_changed_recipe_is_not_fresh(stamped):
    folder, _, _ = stamped
    data = json.loads((folder / stamp.STAMP).read_text())
    path = next(iter(data["recipe"]))
    data["recipe"][path] = [0, 0, 0, 0, 0]
    (folder / stamp.STAMP).write_text(json.dumps(data))
    assert stamp.fresh(["plant"], folder) is None and stamp.names(folder) is None


@pytest.mark.parametrize("damage", [
    b"", b"{", b"[]", b"null", b'"x"', b"\xff\xfe", {"recipe": []}, {"recipe": None}, {"deciders": None},
    {"fmus": []}, {"fmus": {"plant": []}}, {"fmus": {"plant": {"inputs": [], "target": {}}}},
    {"fmus": {"plant": {"target": {}}}}, {"fmus": {"plant": {"target": []}}}, {"fmus": {"plant": {"target": "x"}}},
    {"names": "plant"}, {"names": [1]}])
def test_a_damaged_stamp_is_no_answer(stamped, damage):
    folder, fmu, _ = stamped
    names_only = isinstance(damage, dict) and "names" in damage
    fmus_only = isinstance(damage, dict) and "fmus" in damage
    if isinstance(damage, dict):
        data = json.loads((folder / stamp.STAMP).read_text())
        data.update(damage)
        damage = json.dumps(data).encode()
    (folder / stamp.STAMP).write_bytes(damage)
    assert stamp.fresh(["plant"], folder) == ({"plant": fmu} if names_only else None)
    assert stamp.names(folder) == (NAMES if fmus_only else None)


def test_no_stamp_and_an_unwritable_folder(tmp_path):
    assert stamp.fresh(["plant"], tmp_path) is None and stamp.names(tmp_path) is None
    stamp.write(tmp_path / "missing", NAMES, {}, {})      # best effort: no exception, no stamp
    assert not (tmp_path / "missing").exists()


def test_ensure_built_writes_the_stamp_the_registry_reads(tmp_path, monkeypatch):
    """The decision of fmus.build.ensure_built is what fmus.registry finds next time (the worktree's build/)."""
    from fmus import build, registry

    built = build.ensure_built(["native_plant"])
    assert stamp.fresh(["native_plant"]) == built
    monkeypatch.setattr(build, "ensure_built", lambda names: pytest.fail("asked fmus.build"))
    assert registry.BUILTINS.paths([("native_plant", {})]) == [built["native_plant"]]
    assert registry.BUILTINS.names() == list(build.FMUS)
