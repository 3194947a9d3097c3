"""Our pythonfmu FMUs in a host that already runs Python (fmus/pyloader/pyloader.c, ``host_version``).

The host's interpreter is used only at the minor version the FMUs were built for (their .pyc files and
pythonfmu's binary are that version's); under any other CPython the FMU refuses to instantiate, with one
message naming both versions, instead of running 3.11-built code on another libpython.  The host is
tests/support/ctypes_host.py, run by every other CPython found on the machine (pyenv's versions beside this
one, Debian's /usr/bin/python3.X); a minor version with no interpreter here is skipped with its reason.
"""
import re
import subprocess
import sys
from pathlib import Path

import pytest

HOST = Path(__file__).resolve().parent / "support" / "ctypes_host.py"
BUILT_FOR = f"{sys.version_info.major}.{sys.version_info.minor}"  # fmus.build uses this interpreter


def interpreters():
    """{"3.X": [paths]} of the CPython 3 interpreters on this machine."""
    found = {}
    candidates = [*Path(sys.base_prefix).parent.glob("*/bin/python3.*"), *Path("/usr/bin").glob("python3.*")]
    for path in sorted(candidates):
        match = re.fullmatch(r"python(3\.\d+)", path.name)
        if match and path.is_file():
            found.setdefault(match.group(1), []).append(path)
    return found


FOUND = interpreters()


def run_host(python, folder):
    done = subprocess.run([str(python), str(HOST), str(folder)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    return done


@pytest.mark.parametrize("minor", ["3.8", "3.9", "3.10", "3.12", "3.13", "3.14"])
@pytest.mark.parametrize("name", ["plant", "trajectory"])
def test_another_minor_version_is_refused_naming_both(fmu_dirs, name, minor):
    if minor not in FOUND:
        pytest.skip(f"no CPython {minor} on this machine (looked in {Path(sys.base_prefix).parent} and /usr/bin)")
    for python in FOUND[minor]:
        done = run_host(python, fmu_dirs[name][0])
        assert done.stdout.startswith("refused " + minor), (python, done.stdout, done.stderr)
        message = done.stderr.strip().splitlines()[-1]
        assert f"already runs Python {minor}." in message, message
        assert f"for CPython {BUILT_FOR} only" in message and "Traceback" not in done.stderr, message


@pytest.mark.parametrize("name", ["plant", "trajectory"])
def test_the_same_minor_version_is_used(fmu_dirs, name):
    """Every interpreter of the building minor version (this one, and Debian's of another patch release) runs them."""
    pythons = [sys.executable, *(p for p in FOUND.get(BUILT_FOR, []) if p.resolve() != Path(sys.executable).resolve())]
    for python in pythons:
        done = run_host(python, fmu_dirs[name][0])
        assert done.stdout.startswith("instantiated " + BUILT_FOR), (python, done.stdout, done.stderr)
