"""step_loop.c and step_loop.py declare the ports twice: the library exports its layout (cosim_layout)
and step_loop.py refuses one whose structs or enums differ from its ctypes declarations, with the
reason, and runs the Python loop instead of crashing.  The wrong layouts here are edits of the real
source, compiled into a folder of the test (a changed source is a new cache entry)."""
import json
from pathlib import Path

import pytest

from cosim.description import config
from cosim.results.recorder import MemoryRecorder
from cosim.run import compiler, execution, step_loop

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.skipif(compiler.compiler() is None, reason="no C compiler")


def edited(tmp_path, old, new):
    """A copy of step_loop.c with ``old`` replaced by ``new``, compiled into tmp_path/cache."""
    source = step_loop.SOURCE.read_text(encoding="utf-8")
    assert source.count(old) == 1
    path = tmp_path / "step_loop.c"
    path.write_text(source.replace(old, new), encoding="utf-8")
    return step_loop.build(tmp_path / "cache", path)


def test_the_real_library_matches_the_declarations(tmp_path):
    lib, why = step_loop.load(step_loop.build(tmp_path / "cache"))
    assert lib is not None and why is None
    c = step_loop.c_layout(lib)
    assert c == step_loop.python_layout()
    assert c["sizeof(Port)"] > c["offsetof(Port, warned_at)"] and c["FAILED_PYTHON"] == 5   # a table, not empty


def test_a_changed_source_is_a_new_cache_entry(tmp_path):
    real = step_loop.build(tmp_path / "cache")
    other = edited(tmp_path, "int warned;  ", "long warned; ")
    assert real != other and real.exists() and other.exists()
    assert step_loop.build(tmp_path / "cache") == real      # the same source: the same file, not built again


@pytest.mark.parametrize("old, new, named", [
    ("    int warned;  ", "    long warned; ", ["offsetof(Port, warned_in): C ", "sizeof(Port.warned): C 8, Python 4"]),
    ("enum { NONE, FAILED_PUSH, FAILED_STEP,", "enum { NONE, FAILED_STEP, FAILED_PUSH,",
     ["FAILED_PUSH: C 2, Python 1", "FAILED_STEP: C 1, Python 2"]),
    ("    volatile int phase; ", "    volatile long phase;", ["offsetof(Where, failed)", "sizeof(Where.phase)"]),
    ("int cosim_layout(", "int cosim_layout_gone(", ["has no layout table (cosim_layout)"]),
])
def test_a_library_of_another_layout_is_refused_with_the_reason(tmp_path, old, new, named):
    lib, why = step_loop.load(edited(tmp_path, old, new))
    assert lib is None
    assert why.startswith("the compiled step loop is not used: cosim_kernel_") and why.endswith("the Python loop runs")
    for words in named:
        assert words in why


def test_a_refused_library_leaves_the_run_to_the_python_loop(monkeypatch, tmp_path):
    """The same run gives the same numbers with the Python loop, and ``why`` says why."""
    wrong = edited(tmp_path, "    int warned;  ", "    long warned; ")
    system = config.load(ROOT / "paper.json").system("NDO-PD", {"stop": 0.05})
    runs, original = {}, step_loop.CompiledLoop.make.__func__
    for name, path in (("refused", wrong), ("compiled", step_loop.build(tmp_path / "cache"))):
        monkeypatch.setattr(step_loop, "_LIBRARY", {})
        monkeypatch.setattr(step_loop, "build", lambda folder=None, source_file=None, force=False, path=path: path)
        made = []
        monkeypatch.setattr(step_loop.CompiledLoop, "make",
                            classmethod(lambda cls, *args: made.append(original(cls, *args)) or made[-1]))
        recorder = MemoryRecorder()
        assert execution.Run(system).execute([recorder]).status == "ok"
        runs[name] = (json.dumps(recorder.frame().to_dict("list")), made[-1] is not None, step_loop.why())
    assert runs["refused"][1] is False and "sizeof(Port.warned): C 8, Python 4" in runs["refused"][2]
    assert runs["compiled"][1:] == (True, None)
    assert runs["refused"][0] == runs["compiled"][0]


def test_a_dead_childs_compiled_loop_call_is_named_in_its_ports_fmi_version():
    """The supervising parent names the FMI call the compiled loop was in from the arena alone
    (cosim.supervisor.where): an FMI 3.0 port (an isolated FMI 3.0 FMU) in FMI 3.0 terms, and the isolated
    host's phases (cosim.fmi.isolation.shared) are the loop's, so that both read one table of names."""
    from cosim import supervisor
    from cosim.fmi import blackbox
    from cosim.fmi.isolation import shared

    assert (shared.PUSH, shared.STEP, shared.PULL) == (blackbox.PUSH, blackbox.STEP, blackbox.PULL)
    blackbox.open_arena()
    try:
        ports = [blackbox.register("fmi2_block"), blackbox.register("fmi3_block")]
        box, where, _ = blackbox.attach_loop(None, 1, 1, config.Experiment(stop=1.0, step=0.125), [], ports, [2, 3])
        box.loop_first = 0
        seen = []
        for port in (0, 1):
            for phase in (blackbox.PUSH, blackbox.STEP, blackbox.PULL):
                where.step, where.port, where.phase = 5, port, phase
                seen.append(supervisor.where()[:3])
        blackbox.loop_release(box)
    finally:
        blackbox.close_arena()
    assert seen == [("fmi2_block", "fmi2SetReal", 0.5), ("fmi2_block", "fmi2DoStep", 0.5),
                    ("fmi2_block", "fmi2GetReal", 0.5), ("fmi3_block", "fmi3SetFloat64", 0.5),
                    ("fmi3_block", "fmi3DoStep", 0.5), ("fmi3_block", "fmi3GetFloat64", 0.5)]


def test_the_kernel_cache_keeps_the_recently_used_and_removes_the_rest(tmp_path):
    """A build removes the least recently used kernels beyond KEEP and hash-less libraries an hour old; a use
    makes a kernel recent; what a build in progress writes (.part) and a young hash-less library stay."""
    import os
    import time

    from cosim.run import kernel_cache

    cache = tmp_path / "cache"
    cache.mkdir()
    now = time.time()
    old = []
    for i in range(kernel_cache.KEEP + 3):          # kernels used 1..11 hours ago, the first the most recently
        lib = cache / f"cosim_kernel_{i:016x}.so"
        lib.write_bytes(b"x")
        kernel_cache.digest_path(lib).write_text("0" * 64)
        for p in (lib, kernel_cache.digest_path(lib)):
            os.utime(p, (now - 3600 * (i + 1),) * 2)
        old.append(lib)
    orphan, young, part = (cache / "cosim_kernel_00000000000000aa.so", cache / "cosim_kernel_00000000000000bb.so",
                           cache / "cosim_kernel_00000000000000cc.so.x1.part")
    for p, age in ((orphan, 2 * 3600), (young, 60), (part, 2 * 3600)):
        p.write_bytes(b"x")
        os.utime(p, (now - age,) * 2)
    source = tmp_path / "tiny.c"
    source.write_text("int cosim_tiny(void) { return 1; }\n")
    built = kernel_cache.build(cache, source, ["-O0"])
    left = {p.name for p in cache.iterdir()}
    kept = [p for p in old[:kernel_cache.KEEP - 1]]      # with the new one, KEEP
    assert left == {built.name, kernel_cache.digest_path(built).name, young.name, part.name,
                    *(p.name for p in kept), *(kernel_cache.digest_path(p).name for p in kept)}
    # a use of the oldest kept kernel makes it the most recent: a second build keeps it, drops the next oldest
    assert kernel_cache.build(cache, source, ["-O0"]) == built          # cached: nothing built, nothing removed
    assert {p.name for p in cache.iterdir()} == left
    os.utime(kernel_cache.digest_path(kept[-1]), (now,) * 2)
    source.write_text("int cosim_tiny(void) { return 2; }\n")
    second = kernel_cache.build(cache, source, ["-O0"])
    names = {p.name for p in cache.iterdir()}
    assert second.name in names and built.name in names and kept[-1].name in names and kept[-2].name not in names
    assert len([n for n in names if n.endswith(".sha256")]) == kernel_cache.KEEP
