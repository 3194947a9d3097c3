"""Build the test FMUs of this folder and derive broken archives from them.

Every script here has a globally unique module name (``cosimerr_*``): pythonfmu imports an
FMU's script by module name into the host interpreter.  fmus.toolchain builds them (the
pythonfmu scripts in a child interpreter, the C FMU with the system C compiler).
"""
import atexit
import shutil
import tempfile
import zipfile
from pathlib import Path

from fmus import toolchain

HERE = Path(__file__).resolve().parent
SCRIPTS = ("cosimerr_failing_step", "cosimerr_nan_output", "cosimerr_gain", "cosimerr_crash_py")
_BUILT = {}


def _folder(prefix):
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    atexit.register(shutil.rmtree, folder, True)
    return folder


def _built_once(name, make):
    """The folder ``make(folder)`` built into: once per test run for all the pytest-xdist workers
    (support.once_per_run) under pytest, else once per process."""
    from support import once_per_run

    folder = once_per_run.shared(name, make)
    if folder is None:
        folder = _folder(f"{name}_")
        make(folder)
    return folder


def build(stem):
    """The FMU of script ``<stem>.py`` (one of SCRIPTS); all of them are built on the first call."""
    if stem not in _BUILT:
        folder = _built_once("cosimerr_fmus", lambda folder: toolchain.build_pythonfmus(
            [toolchain.PythonFmu(HERE / f"{s}.py", folder / f"{s}.fmu") for s in SCRIPTS]))
        _BUILT.update({s: folder / f"{s}.fmu" for s in SCRIPTS})
    return _BUILT[stem]


def build_c(stem, model_identifier, source_dir=HERE):
    """The FMU of ``<stem>.c`` and ``<stem>.xml`` in ``source_dir``, compiled once per process (once per test
    run under pytest; with tests/fmi2_stubs.h); None when there is no C compiler."""
    if stem not in _BUILT:
        if toolchain.compiler() is None:
            return None
        source_dir = Path(source_dir)
        folder = _built_once(stem, lambda folder: toolchain.build_c_fmu(
            folder / f"{stem}.fmu", model_identifier, (source_dir / f"{stem}.xml").read_text(encoding="utf-8"),
            {f"{stem}.c": source_dir / f"{stem}.c"}, include=[HERE.parent], flags=["-O1"], libs=["-lm"]))
        _BUILT[stem] = folder / f"{stem}.fmu"
    return _BUILT[stem]


def rewrite(src, dest, xml=None, drop=(), add=None):
    """Copy the archive ``src`` to ``dest``: ``xml(text) -> text`` edits modelDescription.xml,
    entries starting with a prefix in ``drop`` are left out, ``add`` maps names to bytes."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if any(info.filename.startswith(p) for p in drop):
                continue
            data = zin.read(info)
            if info.filename == "modelDescription.xml" and xml is not None:
                data = xml(data.decode("utf-8")).encode("utf-8")
            zout.writestr(info.filename, data)
        for name, data in (add or {}).items():
            zout.writestr(name, data)
    return Path(dest)


class Crash:
    """The modes of cosimerr_crash.c's parameter ``mode`` (what it does from t >= at on; see the C source)."""
    NONE, SEGFAULT, ABORT, EXIT, BUSY, SLEEP, TERMINATE_HANGS, BAD_FORMAT, SLOW_THEN_SEGFAULT = range(9)
    UNDERSCORE_EXIT, FREE_HANGS = 9, 10


def crash_fmu():
    """The C test FMU cosimerr_crash (built once per process); the test is skipped without a C compiler."""
    import pytest

    fmu = build_c("cosimerr_crash", "CosimErrCrash")
    if fmu is None:
        pytest.skip("no C compiler: the C test FMU cosimerr_crash cannot be built")
    return fmu
