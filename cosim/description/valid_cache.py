"""Data found valid against a JSON Schema, remembered between runs: the next check of the same data
needs no jsonschema (whose import is about a fifth of a run's start-up).

The key of a check is the SHA-256 of the data and the schemas as canonical JSON (sorted keys; 1 and
1.0 differ) and of the files of the jsonschema and referencing packages that check them (path,
size, modification time: another version is another key).  ``folder()/valid/<key>`` (the user cache,
cosim.fmi.fmu_cache) holds the key itself.  Only a check that found no problem is remembered: invalid
data is checked, and its problems reported, every time.  A file that does not hold its key is not
believed, and a cache that cannot be read or written only costs the check (COSIM_VALID_CACHE=off: no
cache).  The least recently added files beyond ``KEEP`` are removed when one is added.
"""
import importlib.util
import json
import os

from ..fmi import digest, fmu_cache

KEEP = 256
CHECKERS = ("jsonschema", "referencing")


def key(data, *schemas):
    """The key of checking ``data`` against ``schemas`` (the schema, then those it refers to), or None
    when there is none (data that is not plain JSON, a checker package that is not found)."""
    if not fmu_cache.enabled("COSIM_VALID_CACHE"):
        return None
    try:
        text = json.dumps([data, *schemas], sort_keys=True, separators=(",", ":"), allow_nan=True)
        checkers = []
        for name in CHECKERS:
            origin = importlib.util.find_spec(name).origin
            st = os.stat(origin)
            checkers.append(f"{origin}:{st.st_size}:{st.st_mtime_ns}")
    except (TypeError, ValueError, AttributeError, ImportError, OSError, RecursionError):
        return None
    return digest.sha256("\0".join([text, *checkers]).encode())


def known(key):
    """Whether the data of ``key`` was found valid before."""
    return fmu_cache.recall("valid", key, 100) == key.encode()


def remember(key):
    """Record that the data of ``key`` is valid (nothing when the cache cannot be written)."""
    fmu_cache.remember("valid", key, key.encode(), KEEP)
