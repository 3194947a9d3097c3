"""State that outlives a run: the watchdog that must not die, a disk that is full from the start,
the cache of the compiled step loop (stale, damaged, rebuilt by two processes at once)."""
import shutil
import subprocess
import sys
import threading

import pytest
from errorfmus.cosimerr_harness import ROOT, command, env

from cosim.errors import SimulationError
from cosim.run import compiler, kernel_cache, step_loop, watchdog

OUTPUT = 5
needs_cc = pytest.mark.skipif(compiler.compiler() is None, reason="no C compiler")


# --- the watchdog ----------------------------------------------------------------------------------
def test_watchdog_sees_a_compiled_loop_being_made():
    """A thread in CompiledLoop.__init__ before ``where`` exists (the watchdog of a sweep worker met
    one: AttributeError, and the run lost its step timeouts): no call in progress, nothing to drain."""
    inside, leave = threading.Event(), threading.Event()

    def making():
        self = step_loop.CompiledLoop.__new__(step_loop.CompiledLoop)   # noqa: F841 - what the watchdog finds
        inside.set()
        leave.wait(10)

    thread = threading.Thread(target=making)
    thread.start()
    try:
        inside.wait(10)
        assert watchdog._in_process_call(thread.ident) == (None, None)
        watchdog._compiled_loop(thread.ident).drain(progress=True)
    finally:
        leave.set()
        thread.join()


def test_watchdog_goes_on_after_an_error_of_its_own(monkeypatch, capsys):
    """An error in one look of the watchdog is one warning; the step timeout still ends the run."""
    class Comp:
        name, time, messages = "c", 0.5, []

    looks = []

    def call(thread_id):
        looks.append(1)
        if len(looks) == 1:
            raise AttributeError("simulated bug")
        return Comp(), "fmi2DoStep"

    ended = threading.Event()
    errors = []
    monkeypatch.setattr(watchdog, "_in_process_call", call)
    dog = watchdog.Watchdog("base", {}, ["step", 3], [], {"c": 0.05})
    monkeypatch.setattr(dog, "emergency", lambda error: errors.append(error) or ended.set() or dog.done.set())
    dog.start()
    try:
        assert ended.wait(10), "the watchdog died"
    finally:
        dog.stop()
    assert isinstance(errors[0], SimulationError) and "fmi2DoStep did not return within 0.05 s" in str(errors[0])
    assert "warning: the watchdog of run base met AttributeError: simulated bug; it goes on" in capsys.readouterr().err


# --- a full disk -----------------------------------------------------------------------------------
def test_a_disk_full_from_the_start_leaves_no_empty_csv(tmp_path):
    """A tmpfs of 8 KiB (``unshare -rm``, as test_errors_output does): the first CSV fills it, the
    others cannot even write their header.  Was: empty NTSMC.csv and NDO-PD.csv under their final
    names, then `internal error: KeyError: 'time'` (exit 1) from the analysis reading them."""
    if shutil.which("unshare") is None or subprocess.run(["unshare", "-rm", "true"], capture_output=True).returncode:
        pytest.skip("no unprivileged mount namespaces here (unshare -rm)")
    disk, kept = tmp_path / "disk", tmp_path / "kept"
    disk.mkdir()
    script = 'd=$0 k=$1; shift; mount -t tmpfs -o size=8k tmpfs "$d" || exit 99; "$@"; s=$?; cp -a "$d/out" "$k"; exit $s'
    run = command(ROOT / "paper.json", "--stop", "2", "-q", "--no-figures", "-o", disk / "out")
    proc = subprocess.run(["unshare", "-rm", "sh", "-c", script, str(disk), str(kept), *run], cwd=ROOT, env=env(),
                          capture_output=True, text=True, timeout=120)
    if proc.returncode == 99:
        pytest.skip(f"tmpfs cannot be mounted in a user namespace here: {proc.stderr.strip()}")
    assert proc.returncode == OUTPUT, proc.stderr
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr, proc.stderr
    assert "failed before its header line was whole: No space left on device; no NDO-PD.csv is left" in proc.stderr
    assert not (kept / "NDO-PD.csv").exists() and not list(kept.glob("*.part"))
    csvs = list(kept.glob("*.csv"))
    assert csvs, proc.stderr
    for path in csvs:              # what is there is whole: a header and whole rows
        lines = path.read_text().splitlines(keepends=True)
        assert lines[0].startswith("time,") and all(line.endswith("\n") for line in lines)
        assert len({line.count(",") for line in lines}) == 1


# --- the kernel cache ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def kernels(tmp_path_factory):
    """(a cache with the kernel built in it, a library of the kernel's source without cosim_steps: an old
    build), each compiled once for the tests below, which copy them."""
    if compiler.compiler() is None:
        pytest.skip("no C compiler")
    folder = tmp_path_factory.mktemp("kernels")
    cache = step_loop.build(folder / "cache").parent
    source, stale = folder / "old.c", folder / "old.so"
    source.write_text(step_loop.SOURCE.read_text().replace("cosim_steps(", "cosim_steps_old("))
    compiler.shared_library([source], stale, flags=step_loop.FLAGS)
    return cache, stale


def _cache(kernels, tmp_path, monkeypatch):
    """A copy of the cache with the kernel built, this process's cache ($COSIM_CACHE) -> the kernel's path."""
    shutil.copytree(kernels[0], tmp_path / "cache")
    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("COSIM_STEP_LOOP", raising=False)
    target = step_loop.build()           # found whole: not built again
    assert target.parent == tmp_path / "cache" and kernel_cache.intact(target)
    return target


def _stale(kernels, target):
    """The old build in place of ``target``, with a matching hash."""
    shutil.copy(kernels[1], target)
    kernel_cache.digest_path(target).write_text(kernel_cache._digest(target))


@needs_cc
@pytest.mark.parametrize("how", ["stale", "cut", "changed", "no hash"])
def test_a_bad_cached_kernel_is_built_again(kernels, tmp_path, monkeypatch, how):
    """Was: a stale library (no cosim_steps) failed every run (exit 1); a cut one gave the Python loop
    for good.  Each is found (its hash, then its symbols) and built again."""
    target = _cache(kernels, tmp_path, monkeypatch)
    good = target.read_bytes()
    if how == "stale":
        _stale(kernels, target)
    elif how == "cut":
        target.write_bytes(good[:len(good) // 3])
    elif how == "changed":
        target.write_bytes(good[:1000] + bytes(64) + good[1064:])
    else:
        kernel_cache.digest_path(target).unlink()
        target.write_bytes(b"not a library")
    monkeypatch.setattr(step_loop, "_LIBRARY", {})
    lib = step_loop.library()
    assert lib is not None and step_loop.why() is None
    assert hasattr(lib, "cosim_steps") and kernel_cache.intact(target)
    assert step_loop.c_layout(lib) == step_loop.python_layout()


@needs_cc
def test_two_processes_rebuild_a_bad_cache_at_once(kernels, tmp_path, monkeypatch):
    """Two processes find the same stale library and build it again at the same time: both run compiled,
    and the cache holds one whole library (no partial files)."""
    target = _cache(kernels, tmp_path, monkeypatch)     # their cache: they inherit the environment
    cache = target.parent
    _stale(kernels, target)
    probe = "from cosim.run import step_loop; print(step_loop.library() is not None, step_loop.why())"
    procs = [subprocess.Popen([sys.executable, "-c", probe], env=env(), stdout=subprocess.PIPE, text=True)
             for _ in range(2)]
    assert [p.communicate(timeout=120)[0] for p in procs] == ["True None\n"] * 2
    assert kernel_cache.intact(target)
    assert sorted(p.name for p in cache.iterdir()) == sorted([target.name, kernel_cache.digest_path(target).name])
