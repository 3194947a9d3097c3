"""How FMUs are built: one recipe per job, for fmus.build, the test FMUs and the benchmark's FMUs.

  build_pythonfmus  pythonfmu (FMI 2.0) and pythonfmu3 (FMI 3.0) FMUs, always in a child interpreter:
                    once an FMU has run in a process, ``import pythonfmu`` can resolve to the copy
                    inside that FMU's resources, which has no binaries to put into a new FMU; then
                    each gets fmus/pyloader (with the FMI layer of its version) as its Linux binary,
                    so that it runs in any FMI host (docs/interop.md); given a runtime folder, each
                    also carries the building Python (fmus/pyloader/runtime.py: self-contained)
  build_c_fmu       a C FMU: one shared library built by the C compiler that ``compiler()`` finds,
                    the modelDescription.xml and, optionally, the sources, in one zip archive
  (cosim.results.output.atomic_path: an FMU is written to ``<name>.part`` and renamed when complete, so a
   failed build never leaves a half-written FMU under the final name)
  build_lock        one build at a time per build folder, across processes
  stale             a build output that is missing or older than one of its sources

Only the standard library at import: fmpy and pythonfmu are imported where they are used.
"""
import json
import py_compile
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections import namedtuple
from contextlib import contextmanager
from pathlib import Path, PurePosixPath

from cosim.results.output import atomic_path
from cosim.run.compiler import NO_COMPILER, CompileError, compiler, shared_library  # noqa: F401 (the one lookup)

from . import lazy_builder

#: The folder that holds this package: the child interpreter imports this module from there.
ROOT = Path(__file__).resolve().parent.parent
#: The headers of each FMI version that fmpy ships (in fmpy/c-code).
FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
#: The Linux binary of every pythonfmu FMU we build: the shared part, the header, the FMI 2.0 and 3.0
#: layers and the writer of their forwarded functions; pythonfmu's own binary goes beside it, unchanged.
PYLOADER = ROOT / "fmus" / "pyloader"
#: The FMI layer of each version (FMI 2.0's with the fast path of fmi2GetReal/fmi2SetReal, fastcalls.c).
PYLOADER_LAYERS = {2: ("fmi2.c", "fastcalls.c", "fastcalls.h"), 3: ("fmi3.c",)}
PYLOADER_SOURCES = tuple(PYLOADER / name for name in ("pyloader.c", "pyloader.h", "forwarding.py",
                                                      *(f for layer in PYLOADER_LAYERS.values() for f in layer)))
PYTHONFMU_BINARY = "libpythonfmu-export.so"
#: The package that builds the FMUs of each FMI version, and where it keeps its Linux binary.
PYTHONFMU = {2: ("pythonfmu", "linux64"), 3: ("pythonfmu3", "x86_64-linux")}
#: What every pythonfmu FMU is built from besides its own files (a change makes it stale).
PYTHONFMU_SOURCES = (*PYLOADER_SOURCES, ROOT / "fmus" / "lazy_builder.py")


class BuildError(Exception):
    """An FMU cannot be built here: no C compiler, a compiler error, or a failed pythonfmu build."""


#: A pythonfmu FMU to build.  ``script``: its Python script, whose module name must be globally
#: unique (pythonfmu imports it by that name into the host's interpreter).  ``bundle``: {name: file
#: or folder} copied beside the script into the FMU's resources, importable under that name.
#: ``state``: canGetAndSetFMUstate and canSerializeFMUstate.  ``fmi``: 2 (pythonfmu) or 3 (pythonfmu3).
#: ``module``: the module name the script runs under in the FMU (default: its own), for one script
#: built twice (our scripts import their package as ``<module>_lib``).
PythonFmu = namedtuple("PythonFmu", "script target bundle state fmi module", defaults=(None, True, 2, None))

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
def fmi_headers(fmi=2):
    """The folder of the FMI 2.0 (or 3.0) headers that fmpy ships."""
    import fmpy

    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    missing = [h for h in FMI_HEADERS[fmi] if not (folder / h).exists()]
    if missing:
        raise BuildError(f"fmpy at {folder.parent} ships no FMI {fmi}.0 headers ({', '.join(missing)} missing in "
                         f"{folder}); reinstall fmpy")
    return folder


def _compile(folder, sources, binary, include=(), flags=(), libs=(), what=None, fmi=2):
    """Write ``sources`` ({file name: Path or text}) into ``folder`` and compile its .c files into the
    shared library ``binary``; warnings are printed on stderr, errors raise BuildError."""
    what = what or Path(binary).name
    if compiler() is None:
        raise BuildError(f"cannot build {what}: {NO_COMPILER}; install one, e.g. `apt-get install gcc`")
    for name, content in sources.items():
        if isinstance(content, Path):
            shutil.copy2(content, folder / name)
        else:
            (folder / name).write_text(content, encoding="utf-8")
    try:
        warnings = shared_library([folder / name for name in sources if name.endswith(".c")], binary,
                                  (folder, *include, fmi_headers(fmi)), flags, libs)
    except CompileError as exc:
        raise BuildError(f"compiling {what} failed ({exc})") from None
    if warnings:
        print(f"{what}: compiler warnings:\n{warnings}", file=sys.stderr)
    return binary


def build_c_fmu(target, model_identifier, model_description, sources, include=(), flags=(), libs=(),
                ship_sources=False, fmi=2, steps=()):
    """Compile a C FMU into the file ``target`` and return ``target``.

    ``sources`` maps file names to a Path or to text: they are written to one folder and every .c
    file among them is compiled into one shared library, with that folder, ``include`` and fmpy's
    FMI 2.0 (``fmi=3``: 3.0) headers on the include path.  ``flags`` come after ``-shared -fPIC``, ``libs`` after the
    sources.  The archive holds modelDescription.xml (the text ``model_description``), the library
    as binaries/<platform>/<model_identifier> (FMI 3.0: binaries/<platform tuple>/), and with ``ship_sources`` the sources under sources/,
    as exporting tools ship them.  ``steps``: callables ``step(sources folder, FMU folder)`` run after the
    compile, each of which may add files to the FMU (fmus/build_native.py: its win64 binary).  Compiler
    warnings are printed on stderr, errors raise BuildError.
    """
    import fmpy

    target = Path(target)
    with tempfile.TemporaryDirectory(prefix=f"build_{target.stem}_") as stage:
        stage = Path(stage)
        src = stage / "sources"
        src.mkdir()
        platform = fmpy.platform if fmi == 2 else fmpy.platform_tuple
        binary = stage / "binaries" / platform / (model_identifier + fmpy.sharedLibraryExtension)
        binary.parent.mkdir(parents=True)
        _compile(src, sources, binary, include, flags, libs, what=target.name, fmi=fmi)
        for step in steps:
            step(src, stage)
        (stage / "modelDescription.xml").write_text(model_description, encoding="utf-8")
        if not ship_sources:
            shutil.rmtree(src)
        with atomic_path(target) as partial, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(p for p in stage.rglob("*") if p.is_file()):
                zf.write(path, path.relative_to(stage).as_posix())
    return target


# --- pythonfmu -------------------------------------------------------------------------------------
def build_pythonfmus(fmus, runtime=None):
    """Build the PythonFmu list ``fmus`` (in one child interpreter), each with fmus/pyloader as its Linux
    binary; BuildError with the child's stderr on failure.  Where the loader cannot be compiled (no C
    compiler, no Python headers), the FMUs keep pythonfmu's binary and a note says so.  With ``runtime``
    (a folder, where it is kept), each also carries this Python as its runtime (self-contained:
    fmus/pyloader/runtime.py), where this Python can be bundled (else a note says why not)."""
    if not fmus:
        return
    with tempfile.TemporaryDirectory(prefix="pythonfmus_") as stage:
        stage = Path(stage)
        built = [stage / str(i) / Path(f.target).name for i, f in enumerate(fmus)]
        jobs = [{"script": str(f.script), "target": str(b), "state": f.state, "fmi": f.fmi, "module": f.module,
                 "bundle": {name: str(path) for name, path in (f.bundle or {}).items()}} for f, b in zip(fmus, built)]
        done = subprocess.run([sys.executable, "-m", "fmus.toolchain"], input=json.dumps(jobs), cwd=ROOT,
                              capture_output=True, text=True)
        if done.returncode != 0:
            names = ", ".join(Path(f.target).name for f in fmus)
            raise BuildError(f"building {names} failed:\n{done.stderr.strip()}")
        loaders = {fmi: build_pyloader(stage / f"pyloader{fmi}.so", fmi=fmi) for fmi in sorted({f.fmi for f in fmus})}
        for fmi, (loader, why_not) in loaders.items():
            if loader is None:
                print(f"fmus.toolchain: {why_not}: the FMI {fmi}.0 pythonfmu FMUs keep pythonfmu's own Linux "
                      f"binary, which runs only in Python hosts (docs/interop.md)", file=sys.stderr)
        bundle = runtime and all(loader for loader, _ in loaders.values()) and _runtime(runtime, built, stage)
        for f, b in zip(fmus, built):
            with atomic_path(f.target) as partial:
                if loaders[f.fmi][0] is None:
                    shutil.copyfile(b, partial)
                else:
                    embed_pyloader(b, partial, loaders[f.fmi][0], f.fmi, bundle or None)


def _runtime(folder, fmus, stage):
    """The runtime (fmus/pyloader/runtime.py) for the built FMU files ``fmus``, or None with a note why not."""
    from .pyloader import runtime

    pairs = []
    for i, fmu in enumerate(fmus):
        with zipfile.ZipFile(fmu) as zf:
            resources = stage / f"resources{i}"
            zf.extractall(resources, [n for n in zf.namelist() if n.startswith("resources/")])
        pairs.append((resources / "resources", (resources / "resources" / "slavemodule.txt").read_text().strip()))
    try:
        return runtime.cached(folder, pairs)
    except runtime.CannotBundle as exc:
        print(f"fmus.toolchain: {exc}: the FMUs carry no Python runtime and need one on the importing machine "
              f"(docs/fmus.md)", file=sys.stderr)
        return None


def pyloader_config(home=None):
    """The C header that tells fmus/pyloader which Python built it: the prefix ``home`` (default: this
    interpreter's base prefix), the libpython file name and the multiarch folder."""
    values = {"PYLOADER_HOME": home or sys.base_prefix,
              "PYLOADER_SONAME": sysconfig.get_config_var("INSTSONAME") or "",
              "PYLOADER_MULTIARCH": sysconfig.get_config_var("MULTIARCH") or "x86_64-linux-gnu"}
    return "".join(f"#define {k} {json.dumps(v)}\n" for k, v in values.items())


def pythonfmu_binary(fmi=2):
    """The Linux binary that pythonfmu (``fmi=3``: pythonfmu3) puts into the FMUs it builds."""
    from importlib.metadata import (
        distribution,  # not ``import pythonfmu``: an FMU's copy may be on sys.path
    )

    package, platform = PYTHONFMU[fmi]
    return Path(distribution(package).locate_file(f"{package}/resources/binaries/{platform}/{PYTHONFMU_BINARY}"))


def build_pyloader(binary, home=None, fmi=2):
    """Compile fmus/pyloader with its FMI ``fmi`` layer into ``binary`` for this interpreter's Python (or
    the prefix ``home``), forwarding every FMI function of pythonfmu's binary: (binary, None), or (None,
    why) where this machine cannot compile it (no C compiler, no Python.h, no nm).
    ``-z defs`` makes any direct use of the Python C API a link error: it is looked up at run time."""
    from .pyloader import forwarding

    include = Path(sysconfig.get_paths()["include"])
    if compiler() is None:
        return None, NO_COMPILER
    if not (include / "Python.h").exists():
        return None, f"no Python.h in {include} (Debian: apt-get install python3-dev)"
    if sys.platform != "linux":
        return None, f"fmus/pyloader is for Linux, not {sys.platform}"
    try:
        functions = forwarding.exported(pythonfmu_binary(fmi), f"fmi{fmi}")
    except (OSError, subprocess.CalledProcessError) as exc:
        return None, f"cannot list the functions of {pythonfmu_binary(fmi)} with nm (binutils): {exc}"
    layer = {name: PYLOADER / name for name in PYLOADER_LAYERS[fmi]}
    forwarded = forwarding.forwarded_header(fmi_headers(fmi) / f"fmi{fmi}FunctionTypes.h", functions, fmi)
    with tempfile.TemporaryDirectory(prefix="pyloader_") as folder:
        _compile(Path(folder), {"pyloader.c": PYLOADER / "pyloader.c", "pyloader.h": PYLOADER / "pyloader.h",
                                **layer, "forwarded.h": forwarded,
                                "pyloader_config.h": pyloader_config(home)}, binary,
                 include=[include], flags=["-O2", "-std=gnu11", "-fvisibility=hidden", "-Wall", "-Wextra",
                                           "-Wl,-z,defs",
                                           # __FILE__ in the Python C API's macros: not the temporary folder
                                           f"-ffile-prefix-map={folder}=fmus/pyloader"],
                 libs=["-ldl", "-lpthread"], what="fmus/pyloader",
                 fmi=fmi)
    return binary, None


def embed_pyloader(fmu, target, loader, fmi=2, runtime=None):
    """Write the pythonfmu (``fmi=3``: pythonfmu3) FMU ``fmu`` to ``target`` with ``loader`` as its Linux
    binary and pythonfmu's binary beside it as PYTHONFMU_BINARY; every other entry is copied as it is,
    but with the folder ``runtime``, which goes under resources/python uncompressed (10 MB instead of 4,
    but extracted without inflating 10 MB at every run), the model description says
    needsExecutionTool="false" and the floor (fmus/pyloader/runtime.py)."""
    from .pyloader import runtime as bundled

    platform = PYTHONFMU[fmi][1]
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        model = ET.fromstring(zin.read("modelDescription.xml")).find("CoSimulation").get("modelIdentifier")
        binary = f"binaries/{platform}/{model}.so"
        for entry in zin.infolist():
            if entry.filename == binary:
                zout.writestr(_renamed(entry, f"binaries/{platform}/{PYTHONFMU_BINARY}"), zin.read(entry))
                zout.writestr(_renamed(entry, binary), Path(loader).read_bytes())
            elif entry.filename == "modelDescription.xml" and runtime:
                note = bundled.note(runtime, [loader, pythonfmu_binary(fmi)])
                zout.writestr(entry, bundled.model_description(zin.read(entry).decode("utf-8"), note))
            else:
                zout.writestr(entry, zin.read(entry))
        for name, path in bundled.entries(runtime) if runtime else ():   # stored: no inflating at each extraction
            zout.write(path, name, zipfile.ZIP_STORED)


def _renamed(entry, name):
    info = zipfile.ZipInfo(name, entry.date_time)
    info.external_attr, info.compress_type = entry.external_attr, zipfile.ZIP_DEFLATED
    return info


def staged_script(script, fmi):
    """The text of ``script`` as it is built (its package is ``<module>_lib`` whatever its module name:
    our scripts import it by their own name); for FMI 3.0 with the package's fmi3_support in place of
    fmi_support, and the line by which pythonfmu3 finds the slave class (it searches the script for
    ``class X(...Fmi3Slave...)``)."""
    text = Path(script).read_text(encoding="utf-8")
    if fmi == 3:
        text = re.sub(r"\bfmi_support\b", "fmi3_support", text)
        name = re.search(r"^class (\w+)\(", text, re.M).group(1)
        text += (f"\n\nfrom pythonfmu3 import Fmi3Slave  # noqa: E402 - added by fmus.toolchain for pythonfmu3\n\n\n"
                 f"class {name}({name}, Fmi3Slave):\n    \"\"\"{name} as an FMI 3.0 FMU.\"\"\"\n")
    return text


def bytecode_name(source):
    """Where this interpreter's import looks for the bytecode of the archive entry ``source``: the
    __pycache__ folder beside it (PEP 3147), whatever the builder's PYTHONPYCACHEPREFIX (which would make
    the name an absolute path of the build machine) or PYTHONOPTIMIZE (an .opt-N name) say."""
    source = PurePosixPath(source)
    return str(source.parent / "__pycache__" / f"{source.stem}.{sys.implementation.cache_tag}.pyc")


def with_bytecode(fmu, target):
    """Copy the FMU ``fmu`` to ``target`` with the bytecode of each Python file in its resources beside it,
    as checked-hash .pyc files (PEP 552) (pythonfmu's __init__ first made lazy: fmus.lazy_builder): this
    interpreter then imports them without compiling the sources again after every extraction, and only
    while each source is the one it was compiled from (another Python version looks for its own file
    name and compiles, as without them).  The bytecode is
    unoptimized (optimize=0) and named by ``bytecode_name``: the same FMU whatever the builder's
    PYTHONPYCACHEPREFIX, PYTHONOPTIMIZE or PYTHONDONTWRITEBYTECODE."""
    with tempfile.TemporaryDirectory(prefix="bytecode_") as folder, zipfile.ZipFile(fmu) as zin, \
            zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        source, compiled = Path(folder) / "source.py", Path(folder) / "compiled.pyc"
        for entry in zin.infolist():
            data = lazy_builder.entry(entry.filename, zin.read(entry))
            zout.writestr(entry, data)
            if entry.filename.startswith("resources/") and entry.filename.endswith(".py"):
                source.write_bytes(data)
                py_compile.compile(str(source), str(compiled), entry.filename, doraise=True, optimize=0,
                                   invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
                zout.writestr(_renamed(entry, bytecode_name(entry.filename)), compiled.read_bytes())


def _build_pythonfmu(script, target, bundle, state, fmi=2, module=None):
    """Build one pythonfmu (or pythonfmu3) FMU in this interpreter (the child of build_pythonfmus)."""
    if fmi == 3:
        from pythonfmu3.builder import FmuBuilder
        options = {"canGetAndSetFMUState": state, "canSerializeFMUState": state,   # pythonfmu3 writes false here:
                   "canHandleVariableCommunicationStepSize": True}                  # our FMUs take any step
    else:
        from pythonfmu.builder import FmuBuilder
        options = {"canGetAndSetFMUstate": state, "canSerializeFMUstate": state}

    script, target = Path(script), Path(target)
    module = module or script.stem
    with tempfile.TemporaryDirectory(prefix=f"build_{target.stem}_") as stage:
        stage = Path(stage)
        staged = stage / f"{module}.py"
        if fmi == 2:
            shutil.copy2(script, staged)
        else:
            staged.write_text(staged_script(script, fmi), encoding="utf-8")
        for name, source in bundle.items():
            if Path(source).is_dir():
                shutil.copytree(source, stage / name, ignore=shutil.ignore_patterns("__pycache__"))
            else:
                shutil.copy2(source, stage / name)
        try:
            built = FmuBuilder.build_FMU(staged, dest=stage / target.name, project_files=[stage / name for name in bundle],
                                         **options)
            with atomic_path(target) as partial:
                with_bytecode(built, partial)
        finally:   # the next FMU may bundle other modules under the same names: it imports them afresh
            for name, loaded in list(sys.modules.items()):
                if str(getattr(loaded, "__file__", None) or "").startswith(str(stage)):
                    del sys.modules[name]
            while str(stage) in sys.path:
                sys.path.remove(str(stage))


if __name__ == "__main__":
    for job in json.load(sys.stdin):
        _build_pythonfmu(**job)
