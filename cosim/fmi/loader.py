"""Where a system's FMUs come from, and the checks every FMU file passes before it is used.

A component's ``fmu`` is a path (relative to the system description) or ``builtin:NAME``.
Builtin names are not known to the master: installed packages offer them under the entry-point
group ``cosim.builtin_fmus`` (this project's ``fmus`` package does, see pyproject.toml), each
entry point naming a provider with ``names()`` and ``paths(requests)``, which may build the FMUs
on demand.  A request is a pair (name, options): the component's build options (its ``build`` object), which
the master passes on without knowing them.  ``paths`` returns one result per request, in order: a
path, or the exception that says why there is none (a ValueError or a ConfigError: the request is
wrong, exit 2; anything else: the FMU cannot be made, exit 3).  ``register_provider`` adds a
provider at run time (tests, notebooks).

``load_fmus`` resolves and checks every component's FMU and reports every missing or unusable
one together, each with its JSON path.  ``FmuFile`` checks and extracts one archive.
"""
import copy
import errno
import json
import os
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path
from xml.parsers import expat

import fmpy

from ..errors import ConfigError, CosimError, FmuError, did_you_mean
from . import binaries, entry_points, fmu_cache, model_checks
from .scratch import scratch_folder

ENTRY_POINT_GROUP = "cosim.builtin_fmus"
BUILTIN_PREFIX = "builtin:"   # "fmu": "builtin:NAME" names an FMU of a provider
#: Bounds on what an FMU archive may unpack to (a zip bomb is refused, not extracted).
MAX_UNPACKED_BYTES = 2 * 1024 ** 3
MAX_ENTRIES = 20_000
UNPACKABLE = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED, zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA)
_PROVIDERS = []      # registered at run time, searched before the entry points


def register_provider(provider):
    """Offer the builtin FMUs of ``provider`` (``names()``, ``paths(names)``) to every system loaded later."""
    _PROVIDERS.insert(0, provider)


def providers():
    """Every provider of builtin FMUs: the registered ones, then the installed entry points."""
    found = list(_PROVIDERS)
    for entry in entry_points.group(ENTRY_POINT_GROUP):
        try:
            found.append(entry.load())
        except Exception as exc:  # noqa: BLE001 - a broken plug-in must not hide the others
            raise FmuError(f"the builtin FMU provider '{entry.name}' ({entry.value}) cannot be loaded: "
                           f"{type(exc).__name__}: {exc}; reinstall the package that provides it") from None
    return found


def builtin_names():
    """name -> provider of every builtin FMU (the first provider of a name wins)."""
    names = {}
    for provider in providers():
        for name in provider.names():
            names.setdefault(name, provider)
    return names


def load_fmus(system, by_path=None):
    """{component: FmuFile} of a system; one extraction per distinct file (``by_path``: {path: FmuFile}
    of the files read before, shared by the variants of a command, and added to).

    Every component is tried before anything is raised: the error lists, in component order,
    each FMU that is missing (ConfigError, exit 2) or cannot be used (FmuError, exit 3); a
    single problem is raised as it is."""
    problems = {}                     # component -> its error
    builtins = {name: (spec.builtin, spec.options) for name, spec in system.components.items()
                if spec.builtin is not None}
    paths = _builtin_paths(builtins, problems) if builtins else {}
    files, tried, by_path = {}, {}, ({} if by_path is None else by_path)
    for name, spec in system.components.items():
        if spec.fmu is None:
            continue                  # an input table (cosim.run.table_source), not an FMU
        if spec.builtin is None:
            kind = _kind_of(spec.fmu)
            if kind == "file":
                paths[name] = spec.fmu
            elif kind is None:
                problems[name] = ConfigError(f"$.components.{name}.fmu: FMU file not found: {spec.fmu} (a relative "
                                             f"path is taken from the folder of the system description, "
                                             f"{system.base_dir})")
            else:
                problems[name] = ConfigError(f"$.components.{name}.fmu: {spec.fmu} is {kind}, not an FMU file")
        if name not in paths:
            continue
        if paths[name] not in tried:
            try:
                tried[paths[name]] = by_path.get(paths[name]) or FmuFile(paths[name])
                by_path[paths[name]] = tried[paths[name]]
            except FmuError as exc:
                problems[name] = tried[paths[name]] = FmuError(f"component '{name}': {exc}", exc.problems)
                continue
        if isinstance(tried[paths[name]], FmuError):
            continue                  # the same unusable file for another component: reported once
        files[name] = tried[paths[name]]
        if spec.strict and model_checks.strict_failure(name, files[name]):
            problems[name] = model_checks.strict_failure(name, files.pop(name))
    errors = [problems[name] for name in system.components if name in problems]
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise type(errors[0])(f"{len(errors)} of the system's FMUs cannot be used",
                              ["\n".join([f"{e.kind}: {e}"] + [f"  - {line}" for line in e.problems]) for e in errors])
    return files


def _kind_of(path):
    """'file', None when nothing is there, else what is there instead ('a directory', ...)."""
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "a loop of symbolic links"
        return None
    for test, kind in ((stat.S_ISREG, "file"), (stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def _builtin_paths(builtins, problems):
    """{component: path} of the builtin FMUs asked for ({component: (name, options)}), each provider
    asked once for all of its requests; the problems go into ``problems`` by component."""
    known = builtin_names()
    wanted = {}
    for component, (name, options) in builtins.items():
        if name in known:
            wanted.setdefault(known[name], {})[component] = (name, options)
        else:
            problems[component] = ConfigError(f"$.components.{component}.fmu: no builtin FMU '{name}'"
                                              f"{did_you_mean(name, known)}; builtin FMUs are "
                                              f"{', '.join(BUILTIN_PREFIX + n for n in known) or '(none installed)'}")
    paths = {}
    for provider, components in wanted.items():
        keys = {c: (name, json.dumps(options, sort_keys=True)) for c, (name, options) in components.items()}
        requests = sorted(set(keys.values()))
        try:
            provided = dict(zip(requests, provider.paths([(name, json.loads(o)) for name, o in requests])))
        except Exception as exc:  # noqa: BLE001 - a build that failed: its message, for each component
            provided = dict.fromkeys(requests, exc)
        for component, key in keys.items():
            result = provided.get(key, FmuError(f"the provider returned no path for {BUILTIN_PREFIX}{key[0]}"))
            if isinstance(result, BaseException):
                problems[component] = _provider_problem(component, key[0], result)
            else:
                paths[component] = str(result)
    return paths


def _provider_problem(component, name, exc):
    """The error of a request that a provider could not serve, kept as its kind (config or FMU error)."""
    kind = type(exc) if isinstance(exc, CosimError) else ConfigError if isinstance(exc, ValueError) else FmuError
    return kind(f"$.components.{component}: {BUILTIN_PREFIX}{name} cannot be provided: {exc}",
                getattr(exc, "problems", None))


class FmuFile:
    """A checked, extracted FMU archive with its model description."""

    def __init__(self, path):
        self.path = Path(path)
        self.unzip_dir = safe_extract(self.path, cached=True)
        xml = self.unzip_dir / "modelDescription.xml"
        version = _fmi_version(self.path, xml)
        if version not in ("2.0", "3.0"):
            raise FmuError(f"{self.path}: FMI version {version} is not supported; this master runs FMI 2.0 and 3.0 "
                           f"co-simulation and model-exchange FMUs: export the model as FMI 2.0 or 3.0")
        self.fmi = int(version[0])
        #: the flaws of the model description that do not stop a simulation (cosim.fmi.model_checks)
        self.md, self.warnings = model_checks.read(self.path, xml)
        if self.fmi == 3:
            from . import fmi3_description     # the FMI 3.0 code only for an FMI 3.0 FMU: start-up (issue 26)

            fmi3_description.refuse_clocks(self.md, self.path)
        interface = self.md.coSimulation or self.md.modelExchange  # model exchange: cosim.fmi.fmi2_me
        if interface is None:
            raise FmuError(f"{self.path}: the FMU has neither a CoSimulation nor a ModelExchange interface; "
                           f"export it for co-simulation or model exchange")
        platform = fmpy.platform if self.fmi == 2 else fmpy.platform_tuple
        binary = self.unzip_dir / "binaries" / platform / (interface.modelIdentifier + fmpy.sharedLibraryExtension)
        if not binary.exists():
            raise FmuError(f"{self.path}: no binary for this platform ({platform}: expected "
                           f"binaries/{platform}/{binary.name}); {binaries.advice(self, platform)}")
        binaries.check_elf(self.path, binary, platform)
        #: name -> variable (FMI 3.0: arrays as their elements, cosim.fmi.fmi3_description)
        self.variables = {v.name: v for v in self.md.modelVariables} if self.fmi == 2 else fmi3_description.elements(self.md)
        self.structural = {}      # FMI 3.0 structural parameters set in Configuration Mode (configured)

    def configured(self, structural, where=""):
        """This FMU with the FMI 3.0 structural parameters ``structural`` ({name: value}) set: its arrays
        take the dimensions these values give (the same file, extracted once); itself when there are none."""
        if not structural:
            return self
        from . import fmi3_description     # structural parameters are FMI 3.0's

        view = copy.copy(self)
        view.structural = dict(structural)
        view.variables = fmi3_description.elements(self.md, view.structural, where)
        return view

    def feedthrough(self):
        """Names of the inputs that some output depends on directly (all inputs when undeclared)."""
        if self.fmi == 3:
            from . import fmi3_description

            return fmi3_description.feedthrough(self.md, self.variables)
        inputs = {v.name for v in self.md.modelVariables if v.causality == "input"}
        through = set()
        for unknown in self.md.outputs:
            if unknown.dependencies is None:
                return inputs
            through |= {v.name for v in unknown.dependencies if v.name in inputs}
        return through


def _fmi_version(path, xml):
    """The fmiVersion attribute, read before anything else so that other versions get a clear message.
    expat checks the whole document and builds no tree (xml.etree is not imported for a run: start-up,
    issue 26); a name in a namespace reads as ElementTree gives it, '{uri}name'."""
    parser, root = expat.ParserCreate(namespace_separator="}"), []
    parser.StartElementHandler = lambda name, attributes: root or root.append((name, attributes))
    try:
        with open(xml, "rb") as f:
            parser.ParseFile(f)
    except expat.ExpatError as exc:
        raise FmuError(f"{path}: modelDescription.xml is not well-formed XML: {exc}") from None
    tag, attributes = root[0]
    tag = "{" + tag if "}" in tag else tag
    if tag != "fmiModelDescription":
        raise FmuError(f"{path}: modelDescription.xml has root element <{tag}>, not <fmiModelDescription>")
    return attributes.get("fmiVersion", "(none given)")


def safe_extract(path, required="modelDescription.xml", what="an FMU", cached=False):
    """Extract an archive (an FMU, an SSP) into a fresh folder, refusing unsafe names and unbounded
    sizes before writing anything; whatever goes wrong, no partial extraction is left behind.
    ``cached``: into the cache of extracted FMUs (cosim.fmi.fmu_cache) where it serves the archive."""
    path = Path(path)
    if not path.exists():
        raise FmuError(f"{what[3:] if what.startswith('an ') else what} file not found: {path}")
    if not zipfile.is_zipfile(path):
        raise FmuError(f"{path}: not {what} (not a zip archive)")
    target = None
    try:
        with open(path, "rb") as raw, zipfile.ZipFile(raw) as zf:
            infos = zf.infolist()
            _check_entries(path, infos, required, what)
            if cached and (found := fmu_cache.extract(raw, infos, lambda into: _unpack(path, zf, infos, into))):
                return found
            target = scratch_folder(f"{path.stem}_")
            _unpack(path, zf, infos, target)
    except FmuError:
        _remove(target)
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError) as exc:
        _remove(target)
        raise FmuError(f"{path}: corrupt archive: {exc}") from None
    except NotImplementedError as exc:      # e.g. deflate64
        _remove(target)
        raise FmuError(f"{path}: {exc} (an archive entry uses it); repack it with deflate") from None
    except RuntimeError as exc:             # an encrypted entry
        _remove(target)
        raise FmuError(f"{path}: {exc}: an FMU cannot be encrypted; repack it without a password") from None
    except OSError as exc:                  # a full temporary file system, a file size limit
        _remove(target)
        raise FmuError(f"{path}: cannot be extracted to {tempfile.gettempdir()}: {exc.strerror}; free space there "
                       f"or point TMPDIR at a larger file system") from None
    return target


def _unpack(path, zf, infos, target):
    """Write the entries ``infos`` of the open archive ``zf`` into the folder ``target``, at most
    MAX_UNPACKED_BYTES in all (an entry that inflates to more than it declares is a corrupt archive)."""
    written = 0
    for info in infos:
        dest = target / info.filename
        if info.is_dir():
            dest.mkdir(parents=True, exist_ok=True)
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        with zf.open(info) as src, open(dest, "wb") as out:
            while chunk := src.read(1 << 20):
                written += len(chunk)
                if written > MAX_UNPACKED_BYTES:
                    raise FmuError(f"{path}: unpacks to more than {MAX_UNPACKED_BYTES} bytes; refused")
                out.write(chunk)


def _check_entries(path, infos, required, what):
    if len(infos) > MAX_ENTRIES:
        raise FmuError(f"{path}: {len(infos)} archive entries exceed the limit of {MAX_ENTRIES}")
    for info in infos:
        name = info.filename
        parts = [p for p in name.split("/") if p not in ("", ".")]      # as PurePosixPath(name).parts
        if "\\" in name or name.startswith("/") or ":" in name or ".." in parts:
            raise FmuError(f"{path}: unsafe entry '{name}' would escape the extraction folder; refused")
        if not parts or name.strip("/") in ("", "."):
            raise FmuError(f"{path}: entry '{name}' names the extraction folder itself; refused")
        if (info.external_attr >> 16) & 0o170000 == 0o120000:
            raise FmuError(f"{path}: entry '{name}' is a symbolic link; refused")
        if info.flag_bits & 0x1:
            raise FmuError(f"{path}: entry '{name}' is encrypted: an FMU cannot be; repack it without a password")
        if info.compress_type not in UNPACKABLE:
            method = {9: "deflate64", 6: "implode", 98: "PPMd"}.get(info.compress_type, "unknown")
            raise FmuError(f"{path}: entry '{name}' uses compression method {info.compress_type} ({method}), which "
                           f"cannot be unpacked here; repack the FMU with deflate")
        if info.is_dir() and info.file_size:
            raise FmuError(f"{path}: entry '{name}' is named like a folder but holds {info.file_size} bytes; refused")
    if required not in {i.filename for i in infos}:
        raise FmuError(f"{path}: not {what} (no {required} at the archive root)")
    declared = sum(i.file_size for i in infos)
    if declared > MAX_UNPACKED_BYTES:
        raise FmuError(f"{path}: unpacks to {declared} bytes, over the limit of {MAX_UNPACKED_BYTES}")


def _remove(folder):
    if folder is not None:
        shutil.rmtree(folder, True)
