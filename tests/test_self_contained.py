"""What a self-contained FMU (fmus/pyloader/runtime.py) says and carries, ``python -m fmus.build
--no-runtime``, and a damaged runtime in a host without Python (one message, a NULL instance).
Running them with no Python installed: tests/test_no_python.py."""
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmus import build
from fmus.pyloader import runtime
from support import c_host
from test_c_host import PYTHON_FMUS, expect_no_python, host, plan  # noqa: F401

ROOT = Path(__file__).resolve().parent.parent


def model_description(path):
    with zipfile.ZipFile(path) as zf:
        return zf.read("modelDescription.xml").decode("utf-8")


@pytest.fixture(scope="module")
def built():
    paths = build.ensure_built([*PYTHON_FMUS, *(n + build.FMI3 for n in PYTHON_FMUS)])
    if not all(runtime.bundled(p) for p in paths.values()):
        pytest.skip(f"the FMUs carry no runtime here: {runtime.why_not() or 'fmus/pyloader cannot be compiled'}")
    return paths


def test_a_self_contained_fmu_says_so_and_states_its_floor(built):
    for name, path in built.items():
        xml = model_description(path)
        assert 'needsExecutionTool="false"' in xml and 'needsExecutionTool="true"' not in xml, name
        description = re.search(r'<fmiModelDescription\b[^>]*\sdescription="([^"]*)"', xml).group(1)
        floor = re.search(r"needs no Python on the importing machine: x86_64 Linux with glibc (\d+\.\d+) and "
                          r"libstdc\+\+ \(GLIBCXX_[\d.]+\) or newer \(built with glibc (\d+\.\d+)\)", description)
        assert floor, description
        assert tuple(map(int, floor[1].split("."))) <= tuple(map(int, floor[2].split("."))), description
        model, note = description.split(". Self-contained: ")       # the model's own description, then the note
        assert model and note.startswith(f"carries CPython {sys.version.split()[0]} in resources/python"), description


def test_the_runtime_names_no_folder_of_the_building_machine(built):
    """Stripped, its libraries' RUNPATH is $ORIGIN (pyenv's libpython has its lib folder there), and every
    library an extension module needs besides glibc is inside (ldd on the extracted runtime finds all)."""
    with zipfile.ZipFile(built["plant"]) as zf:
        libpython = zf.read(f"{runtime.FOLDER}/lib/{runtime.SONAME}")
        names = zf.namelist()
    assert (Path(sys.base_prefix) / "lib").as_posix().encode() + b"\0" not in libpython
    assert len(libpython) < 0.5 * runtime.libpython().stat().st_size           # stripped
    assert f"{runtime.FOLDER}/{runtime.ZIP}" in names
    assert any(n.startswith(f"{runtime.FOLDER}/{runtime.DYNLOAD}/math.") for n in names)


def test_no_runtime_builds_the_fmus_as_before(tmp_path):
    done = subprocess.run([sys.executable, "-m", "fmus.build", "trajectory", "--no-runtime", "--dest", str(tmp_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    path = tmp_path / "trajectory.fmu"
    assert not runtime.bundled(path)
    assert not any(n.startswith("resources/python/") for n in zipfile.ZipFile(path).namelist())
    xml = model_description(path)
    assert 'needsExecutionTool="true"' in xml and "Self-contained" not in xml
    assert not build.stale("trajectory", path, runtime=False)
    assert build.stale("trajectory", path, runtime=True) == build.bundles_runtime()   # rebuilt when it should have one


@pytest.fixture(scope="module")
def extracted(built, tmp_path_factory):
    return c_host.extract_fmus(PYTHON_FMUS, tmp_path_factory.mktemp("fmus"))


def damaged(extracted, folder, damage):
    """The FMUs with the first one's (trajectory's) runtime damaged by ``damage(runtime folder)``."""
    d, md = extracted["trajectory"]
    shutil.copytree(d, folder / "trajectory")
    damage(folder / "trajectory" / runtime.FOLDER)
    return {**extracted, "trajectory": (folder / "trajectory", md)}


def test_a_runtime_without_its_standard_library_is_one_message(host, extracted, tmp_path):
    fmus = damaged(extracted, tmp_path, lambda r: (r / runtime.ZIP).unlink())
    done = c_host.run(host, plan(tmp_path, fmus, stop=0.01))
    expect_no_python(done, "this FMU's own Python runtime is", str((tmp_path / "trajectory" / runtime.FOLDER).resolve()),
                     "but no standard library", runtime.ZIP.split("/")[-1])


def test_a_runtime_whose_libpython_is_not_a_library_is_one_message(host, extracted, tmp_path):
    fmus = damaged(extracted, tmp_path, lambda r: (r / "lib" / runtime.SONAME).write_bytes(b"not an ELF file"))
    done = c_host.run(host, plan(tmp_path, fmus, stop=0.01))
    expect_no_python(done, "cannot load", runtime.SONAME, "this FMU's own Python runtime")
