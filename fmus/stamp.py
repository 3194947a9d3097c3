"""The builtin FMUs found fresh without importing the build machinery: ``build/.fresh.json``.

Every run asks the provider (fmus.registry) for the FMUs' names and paths; deciding whether each is
stale needs fmus.build, its sources and the build recipe (fmus.toolchain, fmus.build_native, ...).
After it has decided (and built what was stale), fmus.build.ensure_built writes this stamp: the names,
the identity of each FMU file and of every file and folder it depends on (its sources, every Python
file of this package and of fmus/pyloader, and the folders that hold them, so that an added or removed
source shows), taken before the decision, with the interpreter and the C compiler that decided.  A
later run whose interpreter, compiler and every one of those identities are the same needs no new
decision; any difference, or no stamp, and the run asks fmus.build again.

An identity is (size, modification and change time, inode, device): a write, a replacement or a
change of times changes the change time (ctime), which no program can set.  Only the standard library
here, and cosim.run.compiler (which a run has imported already).
"""
import json
import os
import sys
from pathlib import Path

from cosim.run.compiler import compiler

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BUILD_DIR = ROOT / "build"
STAMP = ".fresh.json"


def identity(path):
    """The identity of the file or folder ``path`` (None: there is none)."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, st.st_dev]


def deciders():
    """What decided: this interpreter and the C compiler it finds (which decides whether FMUs carry a runtime)."""
    return [sys.executable, sys.version, compiler()]


def recipe():
    """The files of the build recipe: every Python file of this package and of fmus/pyloader."""
    return sorted(str(p) for folder in (HERE, HERE / "pyloader") for p in folder.glob("*.py"))


def identities(paths):
    """{path: identity} of ``paths`` and of the folders that hold them."""
    paths = {str(p) for p in paths}
    return {p: identity(p) for p in sorted(paths | {os.path.dirname(p) for p in paths})}


def _read(build_dir):
    try:
        with open(os.path.join(build_dir, STAMP), encoding="utf-8") as f:
            stamp = json.load(f)
        return stamp if isinstance(stamp, dict) and stamp.get("deciders") == deciders() else None
    except (OSError, ValueError):
        return None


def _same(recorded):
    return isinstance(recorded, dict) and all(identity(p) == i for p, i in recorded.items())


def names(build_dir=BUILD_DIR):
    """The FMU names the stamp gives, while the recipe is the one it was written with (else None)."""
    stamp = _read(build_dir)
    known = stamp.get("names") if stamp and _same(stamp.get("recipe")) else None
    return known if isinstance(known, list) and all(isinstance(n, str) for n in known) else None


def fresh(wanted, build_dir=BUILD_DIR):
    """{name: path} of the FMUs ``wanted`` when the stamp says each is fresh, else None."""
    stamp = _read(build_dir)
    if not stamp or not _same(stamp.get("recipe")):
        return None
    found = {}
    for name in wanted:
        entry = stamp["fmus"].get(name) if isinstance(stamp.get("fmus"), dict) else None
        if not (isinstance(entry, dict) and _same(entry.get("inputs")) and isinstance(entry.get("target"), dict)
                and len(entry["target"]) == 1 and _same(entry["target"])):
            return None
        found[name] = Path(next(iter(entry["target"])))
    return found


def write(build_dir, all_names, recipe_ids, checked):
    """Record ``checked`` ({name: (FMU path, {path: identity} of its inputs, taken before its decision)})
    into the stamp of ``build_dir`` with the recipe's identities ``recipe_ids`` (taken before as well):
    the entries of other names are kept where the recipe is unchanged.  Best effort (a folder that
    cannot be written: no stamp, every run decides)."""
    old = _read(build_dir)
    kept = old["fmus"] if old and old.get("recipe") == recipe_ids and isinstance(old.get("fmus"), dict) else {}
    fmus = {**kept, **{name: {"target": {str(path): identity(path)}, "inputs": inputs}
                       for name, (path, inputs) in checked.items()}}
    stamp = {"deciders": deciders(), "recipe": recipe_ids, "names": list(all_names), "fmus": fmus}
    path = os.path.join(build_dir, STAMP)
    partial = f"{path}.{os.getpid()}"
    try:
        with open(partial, "w", encoding="utf-8") as f:
            json.dump(stamp, f)
        os.replace(partial, path)
    except OSError:
        try:
            os.unlink(partial)
        except OSError:
            pass
