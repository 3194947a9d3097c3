"""Build the test FMUs of this folder and derive broken archives from them.

Every script here has a globally unique module name (``cosimerr_*``): pythonfmu imports an
FMU's script by module name into the host interpreter, so the builder also forgets the module
after building, as ``fmus.build`` does, so that a loaded FMU imports its own copy.
"""
import atexit
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
_ROOT = None
_BUILT = {}


def build(stem):
    """The FMU of script ``<stem>.py`` (e.g. 'cosimerr_gain'), built once per process."""
    global _ROOT
    if stem in _BUILT:
        return _BUILT[stem]
    from pythonfmu.builder import FmuBuilder

    if _ROOT is None:
        _ROOT = Path(tempfile.mkdtemp(prefix="cosimerr_fmus_"))
        atexit.register(shutil.rmtree, _ROOT, True)
    script = HERE / f"{stem}.py"
    added = str(HERE) not in sys.path
    try:
        path = FmuBuilder.build_FMU(script, dest=_ROOT / f"{stem}.fmu", canGetAndSetFMUstate=True,
                                    canSerializeFMUstate=True)
    finally:
        sys.modules.pop(stem, None)
        if added and str(HERE) in sys.path:
            sys.path.remove(str(HERE))
    _BUILT[stem] = Path(path)
    return _BUILT[stem]


def build_c(stem, model_identifier):
    """The FMU of ``<stem>.c`` and ``<stem>.xml``, compiled for this platform once per process with
    the FMI 2.0 headers that fmpy ships; None when there is no C compiler."""
    if stem in _BUILT:
        return _BUILT[stem]
    import fmpy

    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None or fmpy.platform != "linux64":
        return None
    folder = Path(tempfile.mkdtemp(prefix=f"{stem}_"))
    atexit.register(shutil.rmtree, folder, True)
    library = folder / f"{model_identifier}.so"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([compiler, "-shared", "-fPIC", "-O1", "-I", str(headers), "-o", str(library),
                    str(HERE / f"{stem}.c")], check=True, capture_output=True)
    path = folder / f"{stem}.fmu"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(HERE / f"{stem}.xml", "modelDescription.xml")
        zf.write(library, f"binaries/{fmpy.platform}/{library.name}")
    _BUILT[stem] = path
    return path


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
