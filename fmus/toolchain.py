"""How FMUs are built: one recipe per job, for fmus.build, the test FMUs and the benchmark's FMUs.

  build_pythonfmus  pythonfmu FMUs, always in a child interpreter: once an FMU has run in a process,
                    ``import pythonfmu`` can resolve to the copy inside that FMU's resources, which
                    has no binaries to put into a new FMU
  build_c_fmu       a C FMU: one shared library built by the C compiler that ``compiler()`` finds,
                    the modelDescription.xml and, optionally, the sources, in one zip archive
  (cosim.output.atomic_path: an FMU is written to ``<name>.part`` and renamed when complete, so a
   failed build never leaves a half-written FMU under the final name)
  build_lock        one build at a time per build folder, across processes
  stale             a build output that is missing or older than one of its sources

Only the standard library at import: fmpy and pythonfmu are imported where they are used.
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections import namedtuple
from contextlib import contextmanager
from pathlib import Path

from cosim.output import atomic_path

#: The folder that holds this package: the child interpreter imports this module from there.
ROOT = Path(__file__).resolve().parent.parent
NO_COMPILER = "no C compiler found (tried $CC, cc, gcc, clang)"
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")


class BuildError(Exception):
    """An FMU cannot be built here: no C compiler, a compiler error, or a failed pythonfmu build."""


#: A pythonfmu FMU to build.  ``script``: its Python script, whose module name must be globally
#: unique (pythonfmu imports it by that name into the host's interpreter).  ``bundle``: {name: file
#: or folder} copied beside the script into the FMU's resources, importable under that name.
#: ``state``: canGetAndSetFMUstate and canSerializeFMUstate.
PythonFmu = namedtuple("PythonFmu", "script target bundle state", defaults=(None, True))


@contextmanager
def build_lock(folder):
    """Hold the build folder's lock: two processes that build at once (two runs started together on
    a fresh checkout, parallel test workers) build one after the other instead of writing the same
    files.  POSIX only; elsewhere (Windows) builds are not serialized."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    with open(folder / ".build.lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def stale(target, sources):
    """True when ``target`` is missing or older than any of ``sources``."""
    target = Path(target)
    if not target.exists():
        return True
    built = target.stat().st_mtime
    return any(Path(src).stat().st_mtime > built for src in sources)


# --- C ---------------------------------------------------------------------------------------------
def compiler():
    """The C compiler to use ($CC, else cc, gcc or clang on the PATH), or None."""
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        found = candidate and shutil.which(candidate)
        if found:
            return found
    return None


def fmi_headers():
    """The folder of the FMI 2.0 headers that fmpy ships."""
    import fmpy

    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    missing = [h for h in FMI_HEADERS if not (folder / h).exists()]
    if missing:
        raise BuildError(f"fmpy at {folder.parent} ships no FMI 2.0 headers ({', '.join(missing)} missing in "
                         f"{folder}); reinstall fmpy")
    return folder


def build_c_fmu(target, model_identifier, model_description, sources, include=(), flags=(), libs=(),
                ship_sources=False):
    """Compile a C FMU into the file ``target`` and return ``target``.

    ``sources`` maps file names to a Path or to text: they are written to one folder and every .c
    file among them is compiled into one shared library, with that folder, ``include`` and fmpy's
    FMI 2.0 headers on the include path.  ``flags`` come after ``-shared -fPIC``, ``libs`` after the
    sources.  The archive holds modelDescription.xml (the text ``model_description``), the library
    as binaries/<platform>/<model_identifier>, and with ``ship_sources`` the sources under sources/,
    as exporting tools ship them.  Compiler warnings are printed on stderr, errors raise BuildError.
    """
    import fmpy

    target = Path(target)
    cc = compiler()
    if cc is None:
        raise BuildError(f"cannot build {target.name}: {NO_COMPILER}; install one, e.g. `apt-get install gcc`")
    with tempfile.TemporaryDirectory(prefix=f"build_{target.stem}_") as stage:
        stage = Path(stage)
        src = stage / "sources"
        src.mkdir()
        for name, content in sources.items():
            if isinstance(content, Path):
                shutil.copy2(content, src / name)
            else:
                (src / name).write_text(content, encoding="utf-8")
        binary = stage / "binaries" / fmpy.platform / (model_identifier + fmpy.sharedLibraryExtension)
        binary.parent.mkdir(parents=True)
        command = [cc, "-shared", "-fPIC", *flags, *[f"-I{d}" for d in (src, *include, fmi_headers())],
                   *[str(src / name) for name in sources if name.endswith(".c")], "-o", str(binary), *libs]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise BuildError(f"compiling {target.name} failed ({' '.join(command)}):\n{done.stderr}")
        if done.stderr.strip():
            print(f"{target.name}: compiler warnings:\n{done.stderr}", file=sys.stderr)
        (stage / "modelDescription.xml").write_text(model_description, encoding="utf-8")
        if not ship_sources:
            shutil.rmtree(src)
        with atomic_path(target) as partial, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(p for p in stage.rglob("*") if p.is_file()):
                zf.write(path, path.relative_to(stage).as_posix())
    return target


# --- pythonfmu -------------------------------------------------------------------------------------
def build_pythonfmus(fmus):
    """Build the PythonFmu list ``fmus``, in one child interpreter; BuildError with its stderr on failure."""
    jobs = [{"script": str(f.script), "target": str(f.target), "state": f.state,
             "bundle": {name: str(path) for name, path in (f.bundle or {}).items()}} for f in fmus]
    if not jobs:
        return
    done = subprocess.run([sys.executable, "-m", "fmus.toolchain"], input=json.dumps(jobs), cwd=ROOT,
                          capture_output=True, text=True)
    if done.returncode != 0:
        names = ", ".join(Path(f.target).name for f in fmus)
        raise BuildError(f"building {names} failed:\n{done.stderr.strip()}")


def _build_pythonfmu(script, target, bundle, state):
    """Build one pythonfmu FMU in this interpreter (the child of build_pythonfmus)."""
    from pythonfmu.builder import FmuBuilder

    script, target = Path(script), Path(target)
    with tempfile.TemporaryDirectory(prefix=f"build_{target.stem}_") as stage:
        stage = Path(stage)
        shutil.copy2(script, stage / script.name)
        for name, source in bundle.items():
            if Path(source).is_dir():
                shutil.copytree(source, stage / name, ignore=shutil.ignore_patterns("__pycache__"))
            else:
                shutil.copy2(source, stage / name)
        try:
            built = FmuBuilder.build_FMU(stage / script.name, dest=stage / target.name,
                                         project_files=[stage / name for name in bundle],
                                         canGetAndSetFMUstate=state, canSerializeFMUstate=state)
            with atomic_path(target) as partial:
                shutil.copyfile(built, partial)
        finally:   # the next FMU may bundle other modules under the same names: it imports them afresh
            for name, module in list(sys.modules.items()):
                if str(getattr(module, "__file__", None) or "").startswith(str(stage)):
                    del sys.modules[name]
            while str(stage) in sys.path:
                sys.path.remove(str(stage))


if __name__ == "__main__":
    for job in json.load(sys.stdin):
        _build_pythonfmu(**job)
