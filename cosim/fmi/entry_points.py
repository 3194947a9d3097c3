"""The master's plug-ins as installed: the entry points of its groups (cosim.builtin_fmus: cosim.fmi.loader;
cosim.analyses: cosim.results.analysis), read once per process and remembered between processes.

importlib.metadata reads every installed distribution's entry_points.txt for each query, and its import
brings the email package: together about a tenth of a run's start-up.  Its answer for the groups ``cosim.*``
is kept in the user cache (``folder()/plugins/<fingerprint>.json``, cosim.fmi.fmu_cache; the ``KEEP`` latest
ones, so that interpreters, environments and working folders that alternate each keep theirs) under a
fingerprint of what it read: the interpreter, sys.path, and for each folder on it the names of the
``*.dist-info``, ``*.egg-info`` and ``*.egg`` in it (a distribution installed or removed; not the folder's time,
which every file saved in a checkout on sys.path changes) and the size and time of each one's entry_points.txt
(one changed in place); a zip or egg on sys.path by its size and time.  A process whose
fingerprint differs, or that has a finder of distributions of its own (sys.meta_path; the standard one, or the
importlib_metadata backport's that replaces it, search sys.path), asks importlib.metadata
(and remembers its answer); a file of the cache that does not read as such an answer is not believed.  An
entry point is loaded as importlib.metadata loads it (its module imported, then its attribute).
"""
import importlib
import json
import os
import sys
from functools import reduce

from .digest import sha256
from .fmu_cache import recall, remember

PREFIX = "cosim."          # the groups that are remembered
KEEP = 16                  # answers kept (one per fingerprint); the oldest beyond are removed when one is added
_FOUND = {}                # the one answer of this process: {"entries": [Entry]}


class Entry:
    """An installed entry point: ``name``, ``value`` ('module:attr'), ``group``; ``load()`` its object."""

    def __init__(self, group, name, value, module, attr):
        self.group, self.name, self.value, self.module, self.attr = group, name, value, module, attr

    def load(self):
        return reduce(getattr, filter(None, (self.attr or "").split(".")), importlib.import_module(self.module))


def group(name):
    """The entry points of the group ``name`` (one of ``cosim.*``), in the order importlib.metadata gives them."""
    if "entries" not in _FOUND:
        _FOUND["entries"] = _installed()
    return [e for e in _FOUND["entries"] if e.group == name]


def _installed():
    key = fingerprint()
    if key is not None and (known := _read(key)) is not None:
        return known
    from importlib import metadata

    installed = metadata.entry_points()          # one scan, every group
    found = [Entry(e.group, e.name, e.value, e.module, e.attr) for name in sorted(installed.groups)
             if name.startswith(PREFIX) for e in installed.select(group=name)]
    if key is not None:
        entries = [[e.group, e.name, e.value, e.module, e.attr] for e in found]
        remember("plugins", _file(key), json.dumps({"key": key, "entries": entries}).encode(), KEEP)
    return found


def _file(key):
    """The name of the file that keeps the answer of the fingerprint ``key``."""
    return f"{key[:32]}.json"


def fingerprint():
    """The SHA-256 of what importlib.metadata reads to find the installed entry points (the module
    docstring), or None when a finder of distributions other than the standard one is installed."""
    if any(hasattr(f, "find_distributions") and not _searches_sys_path(f) for f in sys.meta_path):
        return None
    seen = [sys.version, sys.prefix, *map(str, sys.path)]
    for entry in sys.path:
        folder = entry or "."
        try:
            st = os.stat(folder)
        except (OSError, ValueError):
            seen.append("-")
            continue
        if not os.path.isdir(folder):          # a zip or egg: by its size and time
            seen.append(f"{st.st_mode}:{st.st_size}:{st.st_mtime_ns}")
            continue
        seen.append("folder")                  # by the distributions in it, not its time: a file saved in a
        try:                                   # checkout on sys.path would otherwise cost every run a scan
            with os.scandir(folder) as it:
                names = sorted(e.name for e in it if e.name.lower().endswith((".dist-info", ".egg-info", ".egg")))
        except OSError:
            seen.append("unreadable")
            continue
        for name in names:
            try:
                ep = os.stat(os.path.join(folder, name, "entry_points.txt"))
                seen.append(f"{name}:{ep.st_size}:{ep.st_mtime_ns}")
            except OSError:
                seen.append(name)
    return sha256("\0".join(seen).encode("utf-8", "surrogateescape"))


def _searches_sys_path(finder):
    """The standard finder of distributions, or the importlib_metadata backport's, which replaces it (dask
    imports it): both find the distributions on sys.path."""
    from importlib.machinery import PathFinder

    kind = type(finder)
    return finder is PathFinder or (kind.__module__, kind.__name__) == ("importlib_metadata", "MetadataPathFinder")


def _read(key):
    """The remembered entry points of the fingerprint ``key``, else None."""
    try:
        data = json.loads(recall("plugins", _file(key)))
        entries = data["entries"] if data["key"] == key else None
        if not isinstance(entries, list) or not all(
                isinstance(e, list) and len(e) == 5 and all(isinstance(v, str) for v in e[:4])
                and isinstance(e[4], (str, type(None))) for e in entries):
            return None
        return [Entry(*e) for e in entries]
    except (ValueError, KeyError, TypeError):
        return None
