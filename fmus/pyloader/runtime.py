"""The Python runtime of a self-contained FMU: what fmus/pyloader (pyloader.c) loads from the FMU's
``resources/python/`` when the process that loads the FMU has no Python of its own.

    resources/python/lib/libpython3.11.so.1.0     the libpython of the building Python, stripped
    resources/python/lib/python311.zip            bytecode of the standard library modules the FMU imports
    resources/python/lib/python3.11/lib-dynload/  the extension modules among them
    resources/python/lib/deps/                    the libraries those need besides glibc (libffi, libz, ...)

The modules are found by running, in a clean child of the building Python (``-I -S -X utf8``, as the
FMU's interpreter starts), the imports of the FMUs' code: every script named by its slavemodule.txt
with its resources on sys.path, plus MORE (what an error report may import); sys.modules then holds what
Python's own start needs too (encodings, codecs, ...).  Every FMU of one build gets the same runtime,
made once and kept in a folder named by its content's hash (``cached``).  ``floor`` is the oldest glibc
(and libstdc++) that every binary of the FMU asks for: written into the FMU's description.

Only the standard library at import.
"""
import hashlib
import json
import os
import platform
import py_compile
import re
import shutil
import struct
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

VERSION = f"{sys.version_info.major}.{sys.version_info.minor}"
#: Where the runtime lies inside the FMU (pyloader.c: RUNTIME, relative to binaries/<platform>/).
FOLDER = "resources/python"
SONAME = sysconfig.get_config_var("INSTSONAME") or ""
ZIP = f"lib/python{sys.version_info.major}{sys.version_info.minor}.zip"
DYNLOAD = f"lib/python{VERSION}/lib-dynload"
DEPENDENCIES = "lib/deps"
#: Modules an error report may import that a run without errors does not.
MORE = ("traceback", "linecache", "tokenize", "encodings.latin_1", "encodings.ascii")
#: The libraries every glibc system has: never copied into the runtime.
GLIBC = re.compile(r"^(linux-vdso|ld-linux[-\w]*|libc|libm|libdl|libpthread|librt|libutil|libresolv)\.so")
#: What the building Python imports at start and for the FMUs' code (argv: [resources folder, module]...).
PROBE = """
import importlib, json, sys
pairs = sys.argv[1:]
for folder, module in zip(pairs[::2], pairs[1::2]):
    sys.path.insert(0, folder)
    importlib.import_module(module)
for name in json.loads(sys.stdin.read()):
    importlib.import_module(name)
print(json.dumps(sorted(sys.modules)))
"""


class CannotBundle(Exception):
    """This Python cannot be put into an FMU (no shared libpython)."""


def why_not():
    """None where this interpreter can be bundled, else the reason."""
    if sys.platform != "linux":
        return f"a bundled Python runtime is for Linux, not {sys.platform}"
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not libpython().exists():
        return f"this Python ({sys.executable}) has no shared libpython (built without --enable-shared)"
    return None


def libpython():
    return Path(sysconfig.get_config_var("LIBDIR")) / SONAME


def imported(resources_and_modules):
    """The module names the building Python has in sys.modules after starting as the FMU's interpreter does
    and importing each (resources folder, module) pair's module, then MORE."""
    argv = [str(x) for pair in resources_and_modules for x in pair]
    done = subprocess.run([sys.executable, "-I", "-S", "-X", "utf8", "-c", PROBE, *argv], input=json.dumps(MORE),
                          capture_output=True, text=True, cwd=tempfile.gettempdir())
    if done.returncode != 0:
        raise CannotBundle(f"importing the FMUs' code to find its standard library modules failed:\n{done.stderr}")
    return json.loads(done.stdout)


def stdlib_files(names):
    """({module: source file} of the pure-Python standard library modules among ``names``, {module: extension
    module file}); builtin and frozen-only modules, and those outside the standard library, are left out."""
    stdlib = Path(sysconfig.get_paths()["stdlib"])
    dynload = Path(sysconfig.get_config_var("DESTSHARED"))
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    sources, extensions = {}, {}
    for name in names:
        base = stdlib.joinpath(*name.split("."))
        for candidate in (base.with_suffix(".py"), base / "__init__.py"):
            if candidate.is_file() and "site-packages" not in candidate.parts:
                sources[name] = candidate
                break
        else:
            if "." not in name and (dynload / f"{name}{suffix}").is_file():
                extensions[name] = dynload / f"{name}{suffix}"
    return sources, extensions


def dependencies(binaries):
    """{soname: file} of the libraries ``binaries`` load (ldd) that are not glibc's."""
    found = {}
    for binary in binaries:
        listing = subprocess.run(["ldd", str(binary)], capture_output=True, text=True).stdout
        for line in listing.splitlines():
            match = re.match(r"\s*(\S+) => (/\S+)", line)
            if match and not GLIBC.match(match.group(1)):
                found[match.group(1)] = Path(match.group(2))
    return found


def cached(folder, resources_and_modules):
    """The runtime for FMUs whose code is the (resources folder, module) pairs, in ``folder``/<hash of its
    content>: made where it is missing.  CannotBundle where this Python has no shared libpython."""
    reason = why_not()
    if reason:
        raise CannotBundle(reason)
    sources, extensions = stdlib_files(imported(resources_and_modules))
    libs = dependencies([libpython(), *extensions.values()])
    content = [sys.version, *(f"{p}:{p.stat().st_size}:{p.stat().st_mtime_ns}" for p in
                              (libpython(), *sorted(sources.values()), *sorted(extensions.values()),
                               *sorted(libs.values())))]
    target = Path(folder) / hashlib.sha256("\n".join(content).encode()).hexdigest()[:16]
    if target.is_dir():
        return target
    Path(folder).mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=folder))
    stage.chmod(0o755)
    try:
        (stage / DYNLOAD).mkdir(parents=True)
        (stage / DEPENDENCIES).mkdir(parents=True)
        _stripped(libpython(), stage / "lib" / SONAME)
        for name, path in extensions.items():
            _stripped(path, stage / DYNLOAD / path.name)
        for soname, path in libs.items():
            _stripped(path, stage / DEPENDENCIES / soname)
        with tempfile.TemporaryDirectory(prefix="runtime_") as scratch, \
                zipfile.ZipFile(stage / ZIP, "w", zipfile.ZIP_STORED) as zf:   # stored: zipimport needs no zlib
            for name, source in sorted(sources.items()):
                inside = Path(*name.split(".")) / ("__init__.pyc" if source.name == "__init__.py" else "")
                inside = inside if source.name == "__init__.py" else inside.with_suffix(".pyc")
                compiled = Path(scratch) / "module.pyc"
                py_compile.compile(str(source), str(compiled), dfile=inside.with_suffix(".py").as_posix(),
                                   doraise=True, optimize=0)   # not the building interpreter's -O level
                zf.writestr(zipfile.ZipInfo(inside.as_posix(), (1980, 1, 1, 0, 0, 0)), compiled.read_bytes())
        try:
            os.rename(stage, target)   # complete, or not there: a failed build leaves no runtime behind
        except OSError:
            if not target.is_dir():    # else made meanwhile by another build
                raise
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return target


def _stripped(source, target):
    """Copy the shared library ``source`` to ``target`` without its symbol tables for debugging, and with
    no search path of the building machine (its RUNPATH, e.g. pyenv's lib folder: ``no_search_path``)."""
    shutil.copyfile(source, target)
    if shutil.which("strip"):
        subprocess.run(["strip", "--strip-unneeded", str(target)], check=True)
    no_search_path(target)
    target.chmod(0o755)


def no_search_path(library):
    """Overwrite, in place, the RPATH and RUNPATH of the ELF64 little-endian file ``library`` by ``$ORIGIN``
    (the library's own folder, inside the runtime), so that the dynamic loader looks for its libraries in
    no folder of the building machine (a path shorter than that is left: no Python prefix is)."""
    data = bytearray(Path(library).read_bytes())
    if data[:6] != b"\x7fELF\x02\x01":
        return
    shoff, = struct.unpack_from("<Q", data, 0x28)
    size, count = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * size) for i in range(count)]
    changed = False
    for _, kind, _, _, offset, length, link, _, _, _ in sections:
        if kind != 6:                                                  # SHT_DYNAMIC
            continue
        strings = sections[link][4]
        for entry in range(offset, offset + length, 16):
            tag, value = struct.unpack_from("<qQ", data, entry)
            if tag in (15, 29):                                        # DT_RPATH, DT_RUNPATH
                start = strings + value
                end = data.index(0, start)
                if end - start >= len(b"$ORIGIN"):
                    data[start:end] = b"$ORIGIN".ljust(end - start, b"\0")
                    changed = True
    if changed:
        Path(library).write_bytes(bytes(data))


def floor(binaries):
    """'glibc X.Y' (and ', libstdc++ GLIBCXX_A.B.C') : the newest symbol versions that ``binaries`` ask for."""
    newest = {}
    for binary in binaries:
        listing = subprocess.run(["objdump", "-T", str(binary)], capture_output=True, text=True).stdout
        for kind, version in re.findall(r"\b(GLIBC|GLIBCXX)_(\d+(?:\.\d+)*)\b", listing):
            key = tuple(map(int, version.split(".")))
            newest[kind] = max(newest.get(kind, key), key)
    text = f"glibc {'.'.join(map(str, newest.get('GLIBC', (2,))))}"
    if "GLIBCXX" in newest:
        text += f" and libstdc++ (GLIBCXX_{'.'.join(map(str, newest['GLIBCXX']))})"
    return text


def note(runtime, binaries):
    """What the FMU's description says of its runtime ``runtime`` and floor (with its other ``binaries``)."""
    machine = (sysconfig.get_config_var("MULTIARCH") or "x86_64-linux-gnu").split("-")[0]
    elf = [*binaries, *sorted(Path(runtime).rglob("*.so*"))]
    return (f"Self-contained: carries CPython {sys.version.split()[0]} in {FOLDER} and needs no Python on the "
            f"importing machine: {machine} Linux with {floor(elf)} or newer (built with "
            f"{' '.join(platform.libc_ver())}).")


def entries(runtime):
    """(name inside the FMU, file) of every file of ``runtime``."""
    runtime = Path(runtime)
    return [(f"{FOLDER}/{p.relative_to(runtime).as_posix()}", p) for p in sorted(runtime.rglob("*")) if p.is_file()]


def model_description(xml, note):
    """The model description text ``xml`` of a self-contained FMU: needsExecutionTool="false", and ``note``
    (note(...)) added to the model's description."""
    from xml.sax.saxutils import quoteattr, unescape

    xml = xml.replace('needsExecutionTool="true"', 'needsExecutionTool="false"')
    root = re.search(r"<fmiModelDescription\b[^>]*>", xml)
    tag = root.group(0)
    old = re.search(r'\sdescription="([^"]*)"', tag)
    text = unescape(old.group(1), {"&quot;": '"'}).rstrip(". ") + ". " + note if old else note
    new = (tag.replace(old.group(0), f" description={quoteattr(text)}") if old else
           tag.replace("<fmiModelDescription", f"<fmiModelDescription description={quoteattr(text)}", 1))
    return xml[:root.start()] + new + xml[root.end():]


def without(fmu, target):
    """Write the FMU file ``fmu`` to ``target`` without its runtime: the files of a --no-runtime build (its
    loader then starts the building Python), with the self-contained build's model description."""
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        for entry in zin.infolist():
            if not entry.filename.startswith(FOLDER + "/"):
                zout.writestr(entry, zin.read(entry))
    return target


def bundled(fmu):
    """Whether the FMU file ``fmu`` carries a runtime."""
    with zipfile.ZipFile(fmu) as zf:
        return f"{FOLDER}/lib/{SONAME}" in zf.namelist()
