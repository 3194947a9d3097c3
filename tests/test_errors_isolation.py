"""FMUs that crash or hang: in a process of their own the master names the component, the FMI
call, the signal and the time, exits 4 and keeps every completed step; in the master's process
a hang or an exit() still ends with the documented code and the rows so far, and a crash loses
at most the last 0.1 s of rows.

The misbehaving FMUs: tests/errorfmus/cosimerr_crash.c (C, built with the system compiler) and
cosimerr_crash_py.py (pythonfmu).  Each run is 1 s of a clock with step 0.1 s that misbehaves
at t = 0.5 s.  Where the FMU misbehaves in the master's process, or the test is about signals, the
master is a child process (the command line, as a user runs it); where the FMU is isolated, its own
process is the one that misbehaves and the master runs in this process (``main``: the same command
line, its exit code and output).
"""
import os
import signal
import subprocess
import time

import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import ROOT, command, env, interrupt_twice, main, run_cli, write_system
from test_errors_runtime import CLOCK, assert_on_grid, read_csv

from cosim.fmi.fmi2_cs import FMI2CoSimulation
from cosim.fmi.loader import FmuFile
from cosim.run import execution

FMU, SIMULATION = 3, 4
C = cosimerr_builder.Crash
SEGFAULT, ABORT, EXIT, BUSY, SLEEP, TERMINATE_HANGS, BAD_FORMAT, SLOW_THEN_SEGFAULT = (
    C.SEGFAULT, C.ABORT, C.EXIT, C.BUSY, C.SLEEP, C.TERMINATE_HANGS, C.BAD_FORMAT, C.SLOW_THEN_SEGFAULT)


@pytest.fixture(scope="module")
def crash_fmus():
    c = cosimerr_builder.crash_fmu()
    return {"c": c, "py": cosimerr_builder.build("cosimerr_crash_py")}


def system(tmp_path, fmu, mode, isolated=True, **experiment):
    spec = {"fmu": str(fmu), "parameters": {"mode": mode, "at": 0.5}}
    if isolated:
        spec["isolated"] = True
    return write_system(tmp_path, {"f": spec}, experiment={**CLOCK, **experiment},
                        outputs={"variables": ["f.y"]})


def rows_until(tmp_path, t_last):
    header, rows = read_csv(tmp_path / "out" / "base.csv")
    assert header == ["time", "f.y"]
    assert_on_grid(rows, 0.0, 0.1)
    assert rows[-1][0] == pytest.approx(t_last) and not (tmp_path / "out" / "base.csv.part").exists()
    return rows


@pytest.mark.parametrize("kind, mode, what", [
    ("c", SEGFAULT, "died of SIGSEGV (segmentation fault)"), ("c", ABORT, "died of SIGABRT (aborted)"),
    ("c", EXIT, "exited with code 0"), ("py", SEGFAULT, "died of SIGSEGV (segmentation fault)"),
    ("py", ABORT, "died of SIGABRT (aborted)"), ("py", EXIT, "exited with code 0"),
    ("c", BAD_FORMAT, "died of SIGSEGV (segmentation fault)")])
def test_isolated_fmu_that_crashes(crash_fmus, tmp_path, capsys, kind, mode, what):
    """A segfault, abort() or exit(0) in fmi2DoStep, in C or in Python, or a C FMU whose log format
    lacks its arguments: the run fails with exit 4, every completed step is in the CSV."""
    code, out, err = main(capsys, system(tmp_path, crash_fmus[kind], mode), "-q", "-o", tmp_path / "out")
    assert code == SIMULATION, err
    assert f"simulation error: component 'f': its process {what} in fmi2DoStep at t = 0.5 s; the FMU's log:" in err
    assert "base         failed       5 steps" in out
    rows_until(tmp_path, 0.5)



@pytest.mark.parametrize("mode, what", [(SEGFAULT, "died of SIGSEGV (segmentation fault)"),
                                        pytest.param(EXIT, "exited with code 0", marks=pytest.mark.slow)])
def test_isolated_fmu_that_crashes_in_a_jacobi_step(crash_fmus, tmp_path, capsys, mode, what):
    """Under Jacobi the compiled loop asks every isolated FMU's step before it waits for any reply
    (shared.c, at_once; without timeouts: with them the Python loop runs): a crash in one is still named
    by its step and time, the other FMU's step in flight is waited for as the run ends, and every
    completed step is written.  The exit(0) is slow (two FMU processes): its process ends as the
    segfault's does here, and is named so in test_isolated_fmu_that_crashes[c-3-...] (default run)."""
    fmu = str(crash_fmus["c"])
    path = write_system(tmp_path, {"f": {"fmu": fmu, "parameters": {"mode": mode, "at": 0.5}, "isolated": True},
                                   "g": {"fmu": fmu, "parameters": {"mode": 0, "at": 1e9}, "isolated": True}},
                        experiment={**CLOCK, "algorithm": "jacobi"}, outputs={"variables": ["f.y", "g.y"]})
    code, out, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == SIMULATION, err
    assert f"simulation error: component 'f': its process {what} in fmi2DoStep at t = 0.5 s; the FMU's log:" in err
    header, rows = read_csv(tmp_path / "out" / "base.csv")
    assert header == ["time", "f.y", "g.y"]
    assert_on_grid(rows, 0.0, 0.1)
    assert rows[-1][0] == pytest.approx(0.5)

@pytest.mark.parametrize("kind, mode", [("c", BUSY), ("c", SLEEP), pytest.param("py", BUSY, marks=pytest.mark.slow),
                                        pytest.param("py", SLEEP, marks=pytest.mark.slow)])
def test_isolated_fmu_that_hangs_times_out(crash_fmus, tmp_path, capsys, kind, mode):
    """A busy loop or a sleep in fmi2DoStep: the process is killed at the step timeout, exit 4, the rows
    kept.  The pythonfmu FMU's hangs are slow: the master waits for a process that does not answer
    as for the C FMU's (this test's c cases in the default run), and the pythonfmu FMU's process is
    covered there by test_isolated_fmu_that_crashes[py-*].  (The step timeout bounds fmi2Instantiate too,
    where a pythonfmu FMU imports its script: 0.5 s for it, 0.3 s for the C FMU, as in
    test_step_timeout_of_a_component_overrides_the_experiments.)"""
    timeout = 0.3 if kind == "c" else 0.5
    path = system(tmp_path, crash_fmus[kind], mode, step_timeout=timeout)
    code, out, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == SIMULATION, err
    assert (f"simulation error: component 'f': fmi2DoStep did not return within {timeout:g} s (step_timeout) at "
            "t = 0.5 s; its process was killed") in err
    if kind == "c":     # what it logged in the call that hung (in the block's log area: no pipe read since)
        assert f"  - [OK] cosimerr_crash: mode {mode} at t = 0.5\n" in err
    rows_until(tmp_path, 0.5)


def test_isolated_log_messages_arrive_with_their_step(crash_fmus):
    """A C FMU that logs in each fmi2DoStep from t = 0.5 on (its time in the text), isolated with the
    values in shared memory: each step's message is in the master's log when the step returns, in
    order, before the outputs of the next step (it used to wait for the next pipe read: the run's end)."""
    from cosim.fmi.isolation import component

    shared = execution.shared_values()
    if shared is None:
        pytest.skip("no shared-values library here (no C compiler, not Linux or COSIM_SHARED_VALUES=off)")
    comp = component("f", FmuFile(crash_fmus["c"]), isolated=True, timeout=30.0, shared=shared)
    try:
        comp.instantiate(0.0, 1.0)
        comp.enter_initialization()
        comp.set_start_values({"mode": 0.0, "at": 0.5})
        comp.exit_initialization(0.0)
        vrs, y, n = comp.real_buffer(["y"])
        logged = []
        for k in range(10):
            comp.do_step(k / 10, 0.1)
            logged.append([m for m in comp.messages if "cosimerr_crash" in m])
            comp.get_real(vrs, y, n)
            assert y[0] == pytest.approx((k + 1) / 10)
        assert logged == [[f"[OK] cosimerr_crash: mode 0 at t = {j / 10:g}" for j in range(5, k + 1)]
                          for k in range(10)]
    finally:
        comp.close()


def test_isolated_fmu_that_hangs_in_terminate(crash_fmus, tmp_path, capsys):
    """Every step is done and written before fmi2Terminate; its hang is an FMU error (exit 3)."""
    path = system(tmp_path, crash_fmus["c"], TERMINATE_HANGS, step_timeout=0.3)
    code, out, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == FMU, err
    assert "FMU error: component 'f': fmi2Terminate did not return within 0.3 s (step_timeout) at t = 1 s" in err
    assert len(rows_until(tmp_path, 1.0)) == 11


def test_step_timeout_of_a_component_overrides_the_experiments(crash_fmus, tmp_path, capsys):
    path = system(tmp_path, crash_fmus["c"], SLEEP, step_timeout=100.0)
    text = path.read_text().replace('"isolated": true', '"isolated": true, "step_timeout": 0.3')
    path.write_text(text)
    code, _, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == SIMULATION and "did not return within 0.3 s (step_timeout)" in err, err


def test_in_process_hang_times_out(crash_fmus, tmp_path):
    """In the master's process the stuck call cannot be stopped: the rows so far are written and the
    master exits 4."""
    path = system(tmp_path, crash_fmus["c"], BUSY, isolated=False, step_timeout=0.3)
    code, out, err = run_cli(path, "-q", "-o", tmp_path / "out")
    assert code == SIMULATION, err
    assert "simulation error: component 'f': fmi2DoStep did not return within 0.3 s (step_timeout) at t = 0.5 s; " \
           "a call into an FMU in the master's process cannot be stopped" in err
    assert "base: failed after 5 steps; the results so far are written" in err
    rows_until(tmp_path, 0.5)


def test_in_process_exit_is_reported(crash_fmus, tmp_path):
    """exit(0) inside fmi2DoStep would end the master with exit code 0 and no message."""
    code, out, err = run_cli(system(tmp_path, crash_fmus["c"], EXIT, isolated=False), "-q", "-o", tmp_path / "out")
    assert code == SIMULATION, err
    assert "simulation error: component 'f' ended the master's process (exit) in fmi2DoStep at t = 0.5 s" in err
    rows_until(tmp_path, 0.5)


@pytest.mark.parametrize("isolated", [pytest.param(False, marks=pytest.mark.slow), True], ids=["in-process", "isolated"])
def test_second_signal_ends_a_hung_run(crash_fmus, tmp_path, isolated):
    """The first SIGINT waits for the step to end, which never comes; the second ends the run (130).
    In the master's process (slow): the same run and checks as the default run's
    tests/test_errors_crash.py::test_second_signal_ends_a_hang_in_the_masters_process[5], which also
    checks that no temporary file is left."""
    path = system(tmp_path, crash_fmus["c"], SLEEP, isolated=isolated)
    proc = subprocess.Popen(command(path, "-q", "-o", tmp_path / "out"), cwd=ROOT, env=env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    part = tmp_path / "out" / "base.csv.part"       # the rows up to t = 0.5 s are flushed: then Ctrl-C twice
    err = interrupt_twice(proc, lambda: part.exists() and part.stat().st_size > 30)
    assert proc.returncode == 130, err
    assert "interrupted: stopped by SIGINT (Ctrl-C)" in err and "Traceback" not in err
    rows_until(tmp_path, 0.5)


def test_in_process_crash_loses_at_most_the_last_tenth_of_a_second(crash_fmus, tmp_path):
    """Without isolation and without the supervisor (COSIM_SUPERVISOR=off; tests/test_errors_crash.py has
    it) a segfault kills the master: the rows older than 0.1 s of wall time are in the .part file (here
    the step before the crash takes 0.3 s: every row up to t = 0.5 s)."""
    path = system(tmp_path, crash_fmus["c"], SLOW_THEN_SEGFAULT, isolated=False)
    proc = subprocess.run(command(path, "-q", "-o", tmp_path / "out"), cwd=ROOT,
                          env={**env(), "COSIM_SUPERVISOR": "off"}, capture_output=True, text=True, timeout=60)
    assert proc.returncode == -signal.SIGSEGV
    text = (tmp_path / "out" / "base.csv.part").read_text()
    lines = text.splitlines()
    assert lines[0] == "time,f.y" and [line.split(",")[0] for line in lines[1:]] == [repr(k * 0.1) for k in range(6)]
    assert not (tmp_path / "out" / "base.csv").exists()


def test_isolated_run_equals_in_process_bit_for_bit(tmp_path, capsys, monkeypatch):
    """The paper loop (FMI 2.0 and, with array ports, FMI 3.0; the values through shared memory), a
    model-exchange plant and an algebraic loop iterated with FMU state rollback: the same bytes (the
    master in this process; --isolate starts the FMUs' own; of the model-exchange variant only the
    plant is isolated, ``"isolated": true`` in a description extending it: its other components are
    the FMI 2.0 loop's, isolated in the first case)."""
    import json
    import shutil

    from test_errors_runtime import loop

    from cosim.fmi.isolation import proxy

    started = []                                 # the components each run starts a process of their own for
    process_component = proxy.ProcessComponent.__init__
    monkeypatch.setattr(proxy.ProcessComponent, "__init__",
                        lambda self, name, *args, **kwargs: started.append(name) or process_component(
                            self, name, *args, **kwargs))

    for stem in ("cosimerr_gain",):
        shutil.copy(cosimerr_builder.build(stem), tmp_path / f"{stem}.fmu")
    native = ROOT / "examples" / "native_plant.json"
    plant_isolated = tmp_path / "native_plant_isolated.json"
    plant_isolated.write_text(json.dumps({"extends": str(native), "components": {"plant": {"isolated": True}}}))
    paper, fmi3, short = ROOT / "paper.json", ROOT / "examples" / "paper_fmi3.json", ["-v", "NDO-PD", "--stop", "0.05"]
    lines = [[paper, *short], [loop(tmp_path, tmp_path, 0.5)], [paper, *short, "--algorithm", "jacobi"],  # at once
             [fmi3, *short]]                                                                   # FMI 3.0 arrays
    cases = [(line, [*line, "--isolate"]) for line in lines]
    cases.append(([native, "-v", "NDO-PD-ME", "--stop", "0.05"], [plant_isolated, "-v", "NDO-PD-ME", "--stop", "0.05"]))
    isolated_components = [{"trajectory", "plant", "observer", "controller"}, {"a", "b"}] + \
        [{"trajectory", "plant", "observer", "controller"}] * 2 + [{"plant"}]
    for case, (in_process, isolated) in enumerate(cases):
        results = []
        for command_line in (in_process, isolated):
            out = tmp_path / f"out{case}-{len(results)}"
            started.clear()
            code, _, err = main(capsys, *command_line, "-q", "--no-figures", "-o", out)
            assert code == 0, err
            assert set(started) == (isolated_components[case] if command_line is isolated else set())
            results.append({p.name: p.read_bytes() for p in sorted(out.glob("*.csv"))})
        assert results[0] == results[1] and results[0]


def test_format_string_in_a_pythonfmu_log_message(crash_fmus):
    """pythonfmu passes the text as a printf format; the master shows it as text (a '%s' read as a
    format made the master read a missing argument and crash)."""
    comp = FMI2CoSimulation("f", FmuFile(crash_fmus["py"]))
    comp.instantiate(0.0, 1.0, logging=True)
    comp.enter_initialization()
    comp.set_start_values({"mode": 6, "at": 0.0})
    comp.exit_initialization(0.0)
    comp.do_step(0.0, 0.1)
    assert "[OK] 100% done %s" in comp.messages
    comp.close()


def test_our_fmus_escape_percent_in_what_they_log():
    from fmus.shared.fmi_support import ArmSlave

    class Logging(ArmSlave):
        def do_step(self, current_time, step_size):
            return True

    slave = Logging(instance_name="x", resources=None)
    slave.log("100% done %s")
    assert slave.log_queue[-1].msg == "100%% done %%s"     # printf shows it as written


# --- isolation as a boundary ---------------------------------------------------------------------
FORK_THEN_SEGFAULT, STRAY_FRAME = 9, 10


def test_isolated_fmu_that_forks_a_helper_then_crashes(crash_fmus, tmp_path, capsys, monkeypatch):
    """The helper holds the pipe open (the master used to wait for end-of-file for ever): the death is
    seen from the process (pidfd), and the helper, in the FMU's process group, is ended with it."""
    pidfile = tmp_path / "helper.pid"
    monkeypatch.setenv("COSIMERR_PIDFILE", str(pidfile))      # the FMU's process inherits it
    code, _, err = main(capsys, system(tmp_path, crash_fmus["py"], FORK_THEN_SEGFAULT), "-q", "-o", tmp_path / "out")
    assert code == SIMULATION, err
    assert "component 'f': its process died of SIGSEGV (segmentation fault) in fmi2DoStep at t = 0.5 s" in err
    rows_until(tmp_path, 0.5)
    helper = int(pidfile.read_text())
    deadline = time.monotonic() + 10
    while os.path.exists(f"/proc/{helper}") and "Z" not in _state(helper):
        assert time.monotonic() < deadline, "the FMU's helper outlived the run"
        time.sleep(0.05)


def _state(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


@pytest.mark.parametrize("values", ["shared memory", "pipe"])
def test_isolated_fmu_that_writes_a_stray_frame(crash_fmus, tmp_path, capsys, monkeypatch, values):
    """A zero-length frame from the FMU's process (it used to shift every later reply and end in
    'internal error: UnpicklingError'): a protocol error, the process killed, the rows kept.  With the
    values in shared memory the pipe is next read at fmi2Terminate: every step is done, and the error
    is the awaited call's, an FMU error (exit 3) as a hang there is (it was 3 or 4, whether the process
    had marked fmi2Terminate yet); on the pipe it is seen in fmi2DoStep (exit 4)."""
    monkeypatch.setenv("COSIM_SHARED_VALUES", "on" if values == "shared memory" else "off")
    monkeypatch.setattr(execution, "_SHARED", {})          # read once per process: read again here
    code, out, err = main(capsys, system(tmp_path, crash_fmus["py"], STRAY_FRAME), "-q", "-o", tmp_path / "out")
    call, t, expected, kind = (("fmi2Terminate", 1.0, FMU, "FMU error") if values == "shared memory" else
                               ("fmi2DoStep", 0.5, SIMULATION, "simulation error"))
    assert code == expected, err
    assert (f"{kind}: component 'f': its process broke the protocol in {call} at t = {t:g} s (a frame "
            "of kind b'' and 0 bytes where a reply was due); it was killed") in err
    rows_until(tmp_path, t)


@pytest.mark.parametrize("experiment", [{"step_timeout": 1e10}, {"run_timeout": 1e300}, {"step_timeout": 1e300}])
def test_isolated_run_with_huge_timeouts(crash_fmus, tmp_path, capsys, experiment):
    """Timeouts the schema accepts but the OS does not (select() took at most about 9.2e9 s: OverflowError,
    exit 1): waited in turns, the run succeeds."""
    code, out, err = main(capsys, system(tmp_path, crash_fmus["c"], 0, **experiment), "-q", "-o", tmp_path / "out")
    assert code == 0, err
    assert len(rows_until(tmp_path, 1.0)) == 11


def test_isolated_fmi3_fmu_is_named_in_fmi3_terms(tmp_path, capsys):
    from fmi3_fmus import build as fmi3_build

    path = write_system(tmp_path, {"f": {"fmu": str(fmi3_build.fmu("crash1")), "isolated": True}},
                        experiment=CLOCK, outputs={"variables": ["f.time"]})
    code, _, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == SIMULATION, err
    assert "component 'f': its process died of SIGSEGV (segmentation fault) in fmi3DoStep at t = 0.5 s" in err


def _frame(payload):
    from cosim.fmi.isolation import protocol as p

    return p.HEADER.pack(len(payload)) + payload


def _host_frames():
    """What the FMU's process may write: replies (well-formed or not) with JSON, pickles or noise, log
    messages, bare bytes, a length beyond the limit."""
    import pickle

    from hypothesis import strategies as st

    from cosim.fmi.isolation import protocol as p

    body = st.one_of(st.binary(max_size=30), st.just(pickle.dumps(("cosim", "SimulationError", "x", []))),
                     st.just(b'["cosim", "SimulationError", "m", ["a"]]'), st.just(b"[" * 5000),
                     st.just(b'{"__bytes__": "zz"}'), st.just(b'["other", 1, 2, 3]'))
    reply = st.builds(lambda rid, status, b: _frame(p.REPLY + p.REPLY_HEAD.pack(rid, status) + b),
                      st.integers(0, 3), st.integers(0, 255), body)
    return st.lists(st.one_of(reply, st.binary(max_size=12).map(_frame), st.binary(max_size=12),
                              st.just(_frame(p.LOG_MESSAGE + b"\xff log")), st.just(p.HEADER.pack(2 ** 32 - 1))),
                    max_size=6)


def test_protocol_fuzz_random_frames_from_the_host_side():
    """Random frames as the FMU's process could write them, read as the master reads them: each is a
    reply, a log message, or a ProtocolError (or the end of the pipe), and nothing is ever unpickled.
    300 streams, 10 to an example (hypothesis' own cost per example is most of the time)."""
    from unittest import mock

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from cosim.fmi.isolation import protocol as p

    def read_all(chunks):
        r, w = os.pipe()
        os.write(w, b"".join(chunks)[:60000])
        os.close(w)
        channel = p.Channel(r, None)
        outcomes = []
        try:
            while True:
                frame = channel.recv(timeout=5)
                if frame[:1] == p.LOG_MESSAGE:
                    outcomes.append("log")
                    continue
                status, body = p.parse_reply(frame, 1)
                if status == p.FAILED:
                    assert isinstance(p.unpack_error(body), Exception)
                elif body:
                    p.loads(body)
                outcomes.append("reply")
        except (p.Closed, p.ProtocolError):
            outcomes.append("end")
        finally:
            channel.close()
        assert outcomes[-1] == "end"

    @settings(max_examples=30, deadline=None)
    @given(st.lists(_host_frames(), min_size=10, max_size=10))
    def read_streams(streams):
        for chunks in streams:
            read_all(chunks)

    with mock.patch("pickle.loads", side_effect=AssertionError("unpickled what the FMU's process sent")), \
            mock.patch("pickle.load", side_effect=AssertionError("unpickled what the FMU's process sent")):
        read_streams()
