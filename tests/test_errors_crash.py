"""FMUs that kill the master's own process (no isolation): the supervising parent (cosim.supervisor)
outlives the process doing the run, names the component, the FMI call, the signal and the time, exits 4
and writes every completed step under the final name; no process and no temporary folder are left.

The FMUs: tests/errorfmus/cosimerr_crash.c (FMI 2.0, C: the compiled step loop calls it, or the Python
loop where a step timeout is set), cosimerr_crash_py.py (pythonfmu) and tests/fmi3_fmus' FMI 3.0 FMU
built to crash.  Each run is 1 s of a clock with step 0.1 s that misbehaves at t = 0.5 s.
"""
import os
import signal
import subprocess
import time

import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import ROOT, command, env, interrupt_twice, write_system
from fmi3_fmus import build as fmi3_build
from test_errors_runtime import CLOCK, assert_on_grid, read_csv

SIMULATION = 4
C = cosimerr_builder.Crash
SEGFAULT, ABORT, EXIT, SLEEP, TERMINATE_HANGS, UNDERSCORE_EXIT, FREE_HANGS = (
    C.SEGFAULT, C.ABORT, C.EXIT, C.SLEEP, C.TERMINATE_HANGS, C.UNDERSCORE_EXIT, C.FREE_HANGS)
DIED = {SEGFAULT: "died of SIGSEGV (segmentation fault)", ABORT: "died of SIGABRT (aborted)",
        UNDERSCORE_EXIT: "exited with code 0", EXIT: "exited with code 0"}


@pytest.fixture(scope="module")
def crash_fmus():
    c = cosimerr_builder.crash_fmu()
    return {"c": c, "py": cosimerr_builder.build("cosimerr_crash_py")}


def system(tmp_path, fmu, mode=None, variable="f.y", at=0.5, **experiment):
    spec = {"fmu": str(fmu)}
    if mode is not None:
        spec["parameters"] = {"mode": mode, "at": at}
    return write_system(tmp_path, {"f": spec}, experiment={**CLOCK, **experiment}, outputs={"variables": [variable]})


def run(tmp_path, path, *args, supervisor="on"):
    """The command with its own TMPDIR (checked empty afterwards) -> (exit code, stdout, stderr)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    e = {**env(), "TMPDIR": str(tmp), "COSIM_SUPERVISOR": supervisor}
    r = subprocess.run(command(path, "-q", "-o", tmp_path / "out", *args), cwd=ROOT, env=e, capture_output=True,
                       text=True, timeout=60)
    assert "Traceback" not in r.stderr, r.stderr
    return r.returncode, r.stdout, r.stderr


def assert_clean(tmp_path):
    """No temporary folder and no lock or partial file left."""
    assert list((tmp_path / "tmp").iterdir()) == []
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["base.csv"]


def rows_until(tmp_path, t_last, column="f.y"):
    header, rows = read_csv(tmp_path / "out" / "base.csv")
    assert header == ["time", column]
    assert_on_grid(rows, 0.0, 0.1)
    assert rows[-1][0] == pytest.approx(t_last)
    return rows


@pytest.mark.parametrize("kind, mode, loop", [
    ("c", SEGFAULT, "compiled"), ("c", ABORT, "compiled"), ("c", UNDERSCORE_EXIT, "compiled"),
    ("c", SEGFAULT, "python"), ("c", UNDERSCORE_EXIT, "python"),
    ("py", SEGFAULT, "compiled"), ("py", ABORT, "compiled"), ("py", EXIT, "compiled")])
def test_in_process_crash_is_contained(crash_fmus, tmp_path, kind, mode, loop):
    """A segfault, abort() or _exit(0) in fmi2DoStep, in C or Python, in the compiled or the Python step
    loop (a step timeout makes the watchdog time the steps): exit 4 naming it, every completed step kept
    (the clock's y = t: the rows are the grid's), under the final name."""
    timeout = {"step_timeout": 100.0} if loop == "python" else {}
    code, _, err = run(tmp_path, system(tmp_path, crash_fmus[kind], mode, **timeout))
    assert code == SIMULATION, err
    assert (f"simulation error: component 'f' ended the master's run: its process {DIED[mode]} in fmi2DoStep "
            f"at t = 0.5 s; the completed steps are written (base.csv)") in err
    if kind == "c":                   # its last words, as an isolated FMU's are in its error
        assert err.rstrip().endswith(f"; its last log messages:\n  - [OK] cosimerr_crash: mode {mode} at t = 0.5")
    rows = rows_until(tmp_path, 0.5)
    assert [y for _, y in rows] == [t for t, _ in rows]
    assert_clean(tmp_path)


@pytest.mark.parametrize("mode", [1, pytest.param(2, marks=pytest.mark.slow), pytest.param(9, marks=pytest.mark.slow)])
def test_in_process_crash_of_an_fmi3_fmu(tmp_path, mode):
    """FMI 3.0: the call is named in FMI 3.0 terms.  The abort and the _exit(0) are slow (an FMU build and
    a process each): the supervisor names how the process ended whatever the FMI version
    (test_in_process_crash_is_contained[c-2-compiled], [c-9-compiled] in the default run) and the FMI 3.0
    call by the same record as for a segfault (mode 1 here)."""
    code, _, err = run(tmp_path, system(tmp_path, fmi3_build.fmu(f"crash{mode}"), variable="f.time"))
    assert code == SIMULATION, err
    assert (f"simulation error: component 'f' ended the master's run: its process {DIED[mode]} in fmi3DoStep "
            f"at t = 0.5 s") in err
    rows_until(tmp_path, 0.5, "f.time")
    assert_clean(tmp_path)


def test_many_rows_before_a_crash_are_all_written(crash_fmus, tmp_path):
    """2000 rows, past the compiled loop's blocks and the recorder's flushes: none is lost."""
    code, _, err = run(tmp_path, system(tmp_path, crash_fmus["c"], SEGFAULT, at=2.0, stop=4.0, step=1e-3))
    assert code == SIMULATION and "at t = 2 s" in err, err
    _, rows = read_csv(tmp_path / "out" / "base.csv")
    assert len(rows) == 2001
    assert_on_grid(rows, 0.0, 1e-3)
    assert [r[1] for r in rows] == pytest.approx([r[0] for r in rows], rel=1e-12, abs=1e-15)


def test_hang_in_terminate_and_free_times_out(crash_fmus, tmp_path):
    """Every step is written before fmi2Terminate; a hang there, or in fmi2FreeInstance, ends at the
    step timeout (exit 4), the CSV whole."""
    for mode in (TERMINATE_HANGS, FREE_HANGS):
        code, _, err = run(tmp_path, system(tmp_path, crash_fmus["c"], mode, step_timeout=0.3))
        assert code == SIMULATION, err
        assert "did not return within 0.3 s (step_timeout)" in err
        assert len(rows_until(tmp_path, 1.0)) == 11
        assert_clean(tmp_path)


@pytest.mark.parametrize("mode", [SLEEP, TERMINATE_HANGS])
def test_second_signal_ends_a_hang_in_the_masters_process(crash_fmus, tmp_path, mode):
    """A hang in fmi2DoStep, or in fmi2Terminate (the CSV complete before it), without a step timeout:
    the second SIGINT ends it (130)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.Popen(command(system(tmp_path, crash_fmus["c"], mode), "-q", "-o", tmp_path / "out"),
                            cwd=ROOT, env={**env(), "TMPDIR": str(tmp)}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    part = tmp_path / "out" / "base.csv.part"     # rows flushed: in the step; the CSV whole: fmi2Terminate is next
    err = interrupt_twice(proc, lambda: part.exists() and part.stat().st_size > 30 if mode == SLEEP
                          else part.with_suffix("").exists(), settle=0.0 if mode == SLEEP else 0.2, timeout=30)
    assert proc.returncode == 130, err
    assert "interrupted: stopped by SIGINT (Ctrl-C)" in err and "Traceback" not in err
    rows_until(tmp_path, 0.5 if mode == SLEEP else 1.0)
    assert_clean(tmp_path)


def test_a_run_that_succeeds_is_unchanged(crash_fmus, tmp_path):
    """The supervisor passes the child's exit code and output on: the same bytes with or without it."""
    path = system(tmp_path, crash_fmus["c"], 0)
    code, out, err = run(tmp_path, path)
    assert code == 0, err
    first = (tmp_path / "out" / "base.csv").read_bytes()
    code, _, err = run(tmp_path, path, supervisor="off")
    assert code == 0 and (tmp_path / "out" / "base.csv").read_bytes() == first and len(first.splitlines()) == 12
    assert "base         ok           10 steps" in out
    assert os.listdir(tmp_path / "tmp") == []


def test_supervisor_killed_ends_the_run_as_sigterm(tmp_path):
    """SIGKILL of the supervising parent (an OOM killer, a CI timeout): the run's process gets SIGTERM
    (PR_SET_PDEATHSIG) and ends as after it, its CSV whole under the final name, on the grid."""
    from test_errors_runtime import start_long_run

    out = tmp_path / "out"
    proc = start_long_run(out)
    proc.kill()
    proc.communicate(timeout=60)        # the pipes close when the run's process has ended too
    assert proc.returncode == -signal.SIGKILL
    deadline = time.monotonic() + 30
    while (out / "NDO-NTSMC.csv.part").exists() or (out / ".cosim.lock").exists():
        assert time.monotonic() < deadline, "the run's process did not end"
        time.sleep(0.05)
    header, rows = read_csv(out / "NDO-NTSMC.csv")
    assert header[0] == "time" and len(rows) > 100
    assert_on_grid(rows, 0.0, 0.001)


# --- the flight recorder's rows, in this process: the parent's completion at any moment of a write ------
@pytest.fixture
def arena():
    from cosim.fmi import blackbox

    blackbox.open_arena()
    yield blackbox
    blackbox.close_arena()


def _spill(blackbox, tmp_path):
    from cosim.results.output import AtomicFile

    path = tmp_path / "x.csv"
    file = AtomicFile(path, "w", newline="", encoding="utf-8")
    return path, file, blackbox.Spill.open(file.file, path)


def _lines(first, count, width=40):
    return "".join(f"{k},{'é' * width}\n" for k in range(first, first + count))   # two UTF-8 bytes a character


@pytest.mark.parametrize("moment", ["buffered", "written, not counted", "counted, base old"])
def test_the_parent_completes_a_spilled_file_whatever_the_moment(arena, tmp_path, moment):
    """A text longer than the shared buffer goes in parts (its flushes cut rows and characters); a process
    that dies with rows in the buffer, after handing them to the OS but before emptying the buffer, or
    between emptying it and recording the file's new length: the parent writes every row once."""
    from cosim.supervisor import complete_files

    path, file, spill = _spill(arena, tmp_path)
    text = "time,y\n" + _lines(0, 30000) + _lines(30000, 5)     # 2.5 MiB, then a few rows in the buffer
    spill.write(text[:-400])
    spill.write(text[-400:])
    s = spill.s
    assert 0 < s.used < arena.SLOT_BYTES and s.base == file.file.buffer.tell() > arena.SLOT_BYTES
    if moment != "buffered":          # the flush's steps, stopped where the process died
        raw, base = file.file.buffer, s.base
        raw.write(spill.buffer[:s.used])
        raw.flush()
        if moment == "counted, base old":
            s.used = 0
        assert s.base == base
    assert complete_files() == ["x.csv"]
    assert path.read_text(encoding="utf-8") == text
    file.file.close()


def test_a_block_of_rows_is_the_csv_of_its_rows(arena, tmp_path):
    """CsvRecorder.samples (a block of the compiled loop) writes what a row at a time writes, into the
    shared buffer and without it, with a paced run's lateness column; floats round-trip exactly."""
    from cosim.results.recorder import CsvRecorder

    class Pacer:
        def lateness_of_sample(self, k):
            return k * 1e-3

    rows = [[k * 0.1, 1 / (k + 3), -k * 1e300, float("inf"), float("nan"), -0.0] for k in range(700)]
    texts = []
    for shared, block, pacer in [(s, b, p) for s in (True, False) for b in (True, False) for p in (None, Pacer())]:
        arena.HEADER = arena.Header.from_buffer(arena.ARENA) if shared else None
        out = tmp_path / f"{shared}{block}{pacer is not None}.csv"
        rec = CsvRecorder(out, lateness=pacer is not None)
        if pacer is not None:
            rec.paced(pacer)
        rec.start(["a", "b", "c", "d", "e"], len(rows))
        assert (rec._spill is not None) == shared
        if block:
            rec.samples(1, rows[:300])
            rec.samples(301, rows[300:])
        else:
            for k, row in enumerate(rows, 1):
                rec.sample(k, row)
        rec.end("ok")
        texts.append((pacer is not None, out.read_text()))
    for paced in (False, True):
        same = {t for p, t in texts if p == paced}
        assert len(same) == 1
    plain = next(t for p, t in texts if not p).splitlines()
    assert len(plain) == 701 and [float(v) for v in plain[5].split(",")] == pytest.approx(rows[4], nan_ok=True)
