"""Build the test FMUs of this folder and derive broken archives from them.

Every script here has a globally unique module name (``cosimerr_*``): pythonfmu imports an
FMU's script by module name into the host interpreter.  The pythonfmu scripts are built in a
child process: once an FMU has run in this process, ``import pythonfmu`` may find the copy
inside that FMU's resources, whose builder has no binaries to put in a new FMU.
"""
import atexit
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPTS = ("cosimerr_failing_step", "cosimerr_nan_output", "cosimerr_gain")
_BUILT = {}


def _folder(prefix):
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    atexit.register(shutil.rmtree, folder, True)
    return folder


def build(stem):
    """The FMU of script ``<stem>.py`` (one of SCRIPTS); all of them are built on the first call."""
    if stem not in _BUILT:
        folder = _folder("cosimerr_fmus_")
        subprocess.run([sys.executable, str(Path(__file__).resolve()), str(folder), *SCRIPTS], check=True,
                       capture_output=True, cwd=folder)
        _BUILT.update({s: folder / f"{s}.fmu" for s in SCRIPTS})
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
    folder = _folder(f"{stem}_")
    library = folder / f"{model_identifier}.so"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([compiler, "-shared", "-fPIC", "-O1", "-I", str(headers), "-I", str(HERE.parent), "-o", str(library),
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


if __name__ == "__main__":  # python cosimerr_builder.py DEST SCRIPT...: build in a fresh interpreter
    from pythonfmu.builder import FmuBuilder

    for script in sys.argv[2:]:
        FmuBuilder.build_FMU(HERE / f"{script}.py", dest=Path(sys.argv[1]) / f"{script}.fmu",
                             canGetAndSetFMUstate=True, canSerializeFMUstate=True)
