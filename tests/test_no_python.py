"""Self-contained FMUs on a machine with no Python: the C host (tests/fmu_host.c) in a private mount
namespace (``unshare -m``, as root) in which every Python installation is hidden by an empty mount.

Hidden: the building prefix and pyenv's root, the prefix of this interpreter (a venv), the standard
library folders /usr/lib/python3*, /usr/lib/python2*, /usr/local/lib/python3* (empty tmpfs over each),
every libpython* file in the library folders and the dynamic loader's cache (ldconfig -p), and every
python* program on PATH (/dev/null bound over each); the host runs under ``env -i``.  The FMUs then run
on the runtime they carry (fmus/pyloader/runtime.py): the paper loop's first second is our master's CSV
bit for bit, the one libpython mapped into the process is the one inside the first FMU, and an FMU of
another build (an FMI 2.0 block first, the FMI 3.0 blocks, whose code needs more of the standard library,
after it) finds what it needs in its own runtime.  Skipped, with the reason, where the namespace cannot
be made (not root, unshare not allowed).  Slow: the PUMA 560 builds, and the blocks in a Debian minbase
root file system (debootstrap, chroot) of the build's release.
"""
import glob
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fmus import arm_build
from fmus.build import FMI3, fmu_path
from fmus.pyloader import runtime
from support import c_host
from test_c_host import PAPER_FMI3, PYTHON_FMUS, assert_bit_for_bit, host, mapped, master_rows, plan  # noqa: F401

ROOT = Path(__file__).resolve().parent.parent
LIBRARY_FOLDERS = ["/lib", "/lib64", "/usr/lib", "/usr/lib64", "/usr/local/lib", "/lib/x86_64-linux-gnu",
                   "/usr/lib/x86_64-linux-gnu", "/usr/local/lib/x86_64-linux-gnu"]


def hidden():
    """(folders, files) that hold a Python on this machine: what the namespace hides."""
    pyenv = Path(os.environ.get("PYENV_ROOT") or Path.home() / ".pyenv")
    folders = {Path(p).resolve() for p in [sys.base_prefix, sys.prefix, *glob.glob("/usr/lib/python[23]*"),
                                           *glob.glob("/usr/local/lib/python3*")] if Path(p).is_dir()}
    folders |= {pyenv.resolve()} if pyenv.is_dir() else set()
    folders = {f for f in folders if str(f) not in ("/", "/usr", "/usr/local")}   # a Python in /usr: its files
    folders = {f for f in folders if not any(g in f.parents for g in folders)}    # the outermost only
    cache = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True).stdout if shutil.which("ldconfig") else ""
    files = [*(line.rsplit("=> ", 1)[-1] for line in cache.splitlines() if "libpython" in line),
             *(p for folder in LIBRARY_FOLDERS for p in glob.glob(f"{folder}/libpython*")),
             *(p for folder in os.environ.get("PATH", "").split(":") + ["/usr/bin", "/usr/local/bin"]
               for p in glob.glob(f"{folder}/python*"))]
    files = {Path(p).resolve() for p in files if Path(p).exists()}
    return sorted(folders), sorted(p for p in files if p.is_file() and not any(f in p.parents for f in folders))


def script(command):
    """The shell script that hides every Python, checks that it is hidden, and runs ``command`` under env -i."""
    folders, files = hidden()
    lines = ["set -e", *(f"mount -t tmpfs -o size=1m,mode=755 empty {shlex.quote(str(f))}" for f in folders),
             *(f"mount --bind /dev/null {shlex.quote(str(f))}" for f in files),
             *(f"[ -z \"$(ls -A {shlex.quote(str(f))})\" ]" for f in folders),
             *(f"[ ! -s {shlex.quote(str(f))} ]" for f in files),
             "! command -v python3 >/dev/null && ! command -v python >/dev/null",
             f"exec env -i {' '.join(map(shlex.quote, map(str, command)))}"]
    return "\n".join(lines)


@pytest.fixture(scope="module")
def namespace(tmp_path_factory):
    """Runs a command with no Python visible: (command) -> CompletedProcess; skips where it cannot."""
    if shutil.which("unshare") is None or os.geteuid() != 0:
        pytest.skip("no Python-free namespace here: needs unshare (util-linux) and root, as CI has")
    probe = tmp_path_factory.mktemp("mountpoint")
    tried = subprocess.run(["unshare", "-m", "sh", "-c", f"mount -t tmpfs empty {probe}"], capture_output=True,
                           text=True)
    if tried.returncode != 0:
        pytest.skip(f"unshare -m with a tmpfs mount is not allowed here: {tried.stderr.strip()}")
    return lambda command: subprocess.run(["unshare", "-m", "sh", "-c", script(command)], capture_output=True,
                                          text=True, timeout=300, env={"PATH": os.environ.get("PATH", "")})


def extracted(names, folder, paths=None):
    """{component: (unzip dir, model description)} of the FMUs ``names`` (component -> FMU name)."""
    from fmpy import extract, read_model_description

    found = {}
    for component, name in names.items():
        path = (paths or {}).get(name) or fmu_path(name)
        if not runtime.bundled(path):
            pytest.skip(f"{path} carries no Python runtime (built with --no-runtime, or this Python cannot be bundled)")
        found[component] = (Path(extract(str(path), unzipdir=str(Path(folder) / name))), read_model_description(str(path)))
    return found


@pytest.fixture(scope="module")
def fmus2(tmp_path_factory):
    c_host.extract_fmus(PYTHON_FMUS, tmp_path_factory.mktemp("build"))       # built if stale
    return extracted({n: n for n in PYTHON_FMUS}, tmp_path_factory.mktemp("fmus2"))


@pytest.fixture(scope="module")
def fmus3(tmp_path_factory):
    c_host.extract_fmus([n + FMI3 for n in PYTHON_FMUS], tmp_path_factory.mktemp("build3"))
    return extracted({n: n + FMI3 for n in PYTHON_FMUS}, tmp_path_factory.mktemp("fmus3"))


def run_without_python(namespace, host, path, fmus):
    done = namespace([host, path, "--maps"])
    assert done.returncode == 0, done.stderr[-3000:]
    first = fmus["trajectory"][0]           # the first FMU of the plan starts its runtime; the others join it
    assert mapped(done.stderr) == [str((first / runtime.FOLDER / "lib" / runtime.SONAME).resolve())]
    return done


def test_the_fmi2_blocks_run_with_no_python_installed(namespace, host, fmus2, paper_study, tmp_path):
    done = run_without_python(namespace, host, plan(tmp_path, fmus2, "NDO-NTSMC"), fmus2)
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NDO-NTSMC", 1001))


def test_the_fmi3_blocks_run_with_no_python_installed(namespace, host, fmus3, paper_study, tmp_path):
    done = run_without_python(namespace, host, plan(tmp_path, fmus3, "NDO-PD", study=PAPER_FMI3), fmus3)
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NDO-PD", 1001))


def test_fmus_of_two_builds_share_the_first_ones_interpreter(namespace, host, fmus2, fmus3, paper_study, tmp_path):
    """The FMI 2.0 trajectory starts its runtime, which lacks what pythonfmu3 imports (ctypes): the FMI 3.0
    blocks find it in their own runtimes, added to sys.path when they join the running interpreter."""
    fmi2_runtime = fmus2["trajectory"][0] / runtime.FOLDER / runtime.DYNLOAD
    assert not list(fmi2_runtime.glob("_ctypes*")), "the test needs an FMI 2.0 runtime without ctypes"
    mixed = {**fmus3, "trajectory": fmus2["trajectory"]}
    done = run_without_python(namespace, host, plan(tmp_path, mixed, "NTSMC", study=PAPER_FMI3), mixed)
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NTSMC", 1001))


@pytest.mark.slow    # builds the PUMA 560's eight FMUs where they are stale and runs the master once more
@pytest.mark.parametrize("fmi", [2, 3])
def test_a_puma560_build_runs_with_no_python_installed(namespace, host, tmp_path, fmi):
    from conftest import read_rows

    study = ROOT / "examples" / "puma560.json"
    suffix = "" if fmi == 2 else FMI3
    names = {n: n + suffix for n in PYTHON_FMUS}
    paths = arm_build.ensure_built(list(names.values()), ROOT / "examples" / "arms" / "puma560.json")
    fmus = extracted(names, tmp_path / "fmus", paths)
    out = tmp_path / "master"
    variant = "NDO-NTSMC"
    master = subprocess.run([sys.executable, "-m", "cosim.master", str(study), "-v", variant, "--stop", "1", "-q",
                             "-o", str(out), "--no-figures"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert master.returncode == 0, master.stderr[-3000:]
    columns, rows = read_rows(out / f"{variant}.csv")
    done = run_without_python(namespace, host, c_host.write_plan(tmp_path / "plan.txt", variant, fmus, 1.0,
                                                                  study=str(study.relative_to(ROOT))), fmus)
    assert_bit_for_bit(done.stdout, columns, rows)


# --- a minimal root file system with no Python at all -------------------------------------------------
def release():
    """This machine's Debian release (VERSION_CODENAME), or None: the minimal root file system's."""
    text = Path("/etc/os-release").read_text() if Path("/etc/os-release").exists() else ""
    found = dict(line.split("=", 1) for line in text.splitlines() if "=" in line)
    return found.get("VERSION_CODENAME", "").strip('"') if found.get("ID") == "debian" else None


MINBASE = Path.home() / ".cache" / "ndo-ntsmc-fmus" / f"minbase-{release()}"


@pytest.fixture(scope="module")
def minbase():
    """``debootstrap --variant=minbase`` of this machine's Debian release (made once, kept in ~/.cache)."""
    if os.geteuid() != 0 or not shutil.which("debootstrap") or not shutil.which("chroot") or not release():
        pytest.skip("no minimal root file system here: needs Debian, root, debootstrap and chroot")
    if not (MINBASE / "etc" / "debian_version").exists():
        partial = MINBASE.with_name(MINBASE.name + ".part")
        shutil.rmtree(partial, ignore_errors=True)
        partial.parent.mkdir(parents=True, exist_ok=True)
        try:      # CI's time budget: a mirror slower than 10 min is a machine without one
            done = subprocess.run(["debootstrap", "--variant=minbase", release(), str(partial)], capture_output=True,
                                  text=True, timeout=600)
        except subprocess.TimeoutExpired:
            shutil.rmtree(partial, ignore_errors=True)
            pytest.skip(f"debootstrap --variant=minbase {release()} took more than 10 min (a slow mirror)")
        if done.returncode != 0:
            pytest.skip(f"debootstrap --variant=minbase {release()} failed: {done.stderr.strip()[-500:]}")
        partial.rename(MINBASE)
    assert not list(MINBASE.glob("usr/bin/python*")) and not list(MINBASE.glob("usr/lib/*/libpython*"))
    return MINBASE


@pytest.mark.slow    # the first run makes the root file system (debootstrap, a few minutes)
@pytest.mark.parametrize("fmi", [2, 3])
def test_the_blocks_run_in_a_minimal_root_file_system(minbase, host, paper_study, fmi):
    """A Debian minbase of the build's release (no Python installed), chroot, env -i: the paper loop's 1 s."""
    inside = Path("/tmp") / f"ndo-ntsmc-{os.getpid()}-{fmi}"
    folder = minbase / inside.relative_to("/")
    shutil.rmtree(folder, ignore_errors=True)
    try:
        suffix, study = ("", "paper.json") if fmi == 2 else (FMI3, PAPER_FMI3)
        fmus = extracted({n: n + suffix for n in PYTHON_FMUS}, folder)
        shutil.copy2(host, folder / "fmu_host")
        c_host.write_plan(folder / "plan.txt", "NDO-NTSMC", {n: (inside / (n + suffix), md) for n, (_, md) in fmus.items()},
                          1.0, study=study)
        done = subprocess.run(["chroot", str(minbase), "/usr/bin/env", "-i", str(inside / "fmu_host"),
                               str(inside / "plan.txt")], capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-3000:]
        assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NDO-NTSMC", 1001))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
