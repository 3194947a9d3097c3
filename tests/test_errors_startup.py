"""The supervised command's start-up (cosim.supervisor forks before the command's modules are imported):
a child that crashes, exits or fails while it imports fmpy and numpy, signals while it imports, its
parent killed then.  The parent never imports fmpy or numpy: here they are stand-ins that crash (or
wait, then hand over to the real ones) in whichever process imports them, put first on the path; a
parent that imported one would die itself instead of reporting.  (Crashes in FMUs: test_errors_crash.py.)
"""
import os
import signal
import subprocess
import sys
import time

import pytest
from errorfmus.cosimerr_harness import ROOT, command, env

INTERNAL = 1
STANDIN = '''"""A stand-in for {name} (tests/test_errors_startup.py): COSIM_TEST_STARTUP says what its import does."""
import ctypes, importlib, os, sys, time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
mode = os.environ.get("COSIM_TEST_STARTUP", "")
with open(os.environ["COSIM_TEST_MARKER"], "a") as fh:
    fh.write(f"{{os.getpid()}}\\n")
if mode == "segfault":
    ctypes.string_at(0)
elif mode == "abort":
    os.abort()
elif mode == "_exit(0)":
    os._exit(0)
elif mode == "raise":
    raise ImportError("a broken installation")
elif mode.startswith("sleep "):
    time.sleep(float(mode.split()[1]))
elif mode == "until a signal":     # the command's signal, passed on, recorded in this process (cosim.cli)
    end = time.monotonic() + 60
    while not sys.modules["cosim.cli"].held_signals() and time.monotonic() < end:
        time.sleep(0.01)
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]      # the real one in its place
del sys.modules[__name__]
sys.modules[__name__] = importlib.import_module(__name__)
'''


@pytest.fixture
def startup(tmp_path):
    """(tmp_path, start(mode) -> Popen of the command with the stand-ins, marker file)."""
    fake = tmp_path / "standins"
    for name in ("fmpy", "numpy"):
        (fake / name).mkdir(parents=True)
        (fake / name / "__init__.py").write_text(STANDIN.format(name=name))
    marker, tmp = tmp_path / "imported", tmp_path / "tmp"
    tmp.mkdir()

    def start(mode, args=None):
        e = env()
        e.update(PYTHONPATH=os.pathsep.join([str(fake), e["PYTHONPATH"]]), COSIM_TEST_STARTUP=mode,
                 COSIM_TEST_MARKER=str(marker), TMPDIR=str(tmp))
        args = args or command("paper.json", "-v", "NDO-NTSMC", "--stop", "0.01", "-q", "--no-figures")
        return subprocess.Popen([*args, "-o", tmp_path / "out"], cwd=ROOT, env=e, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
    return tmp_path, start, marker


def importing(proc, marker):
    """The pid of the process importing a stand-in, once it does."""
    deadline = time.monotonic() + 60
    while not (marker.exists() and marker.read_text().endswith("\n")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.02)
    return int(marker.read_text().split()[0])


def assert_nothing_ran(tmp_path, stderr):
    assert "Traceback" not in stderr
    assert not (tmp_path / "out").exists()
    assert list((tmp_path / "tmp").iterdir()) == []


@pytest.mark.parametrize("mode, died", [("segfault", "died of SIGSEGV (segmentation fault)"),
                                        ("abort", "died of SIGABRT (aborted)"), ("_exit(0)", "exited with code 0")])
def test_a_child_that_dies_while_it_imports_is_an_internal_error(startup, mode, died):
    tmp_path, start, marker = startup
    proc = start(mode)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == INTERNAL, err
    assert err == (f"internal error: the run's process {died} while it was starting (importing the master's "
                   f"modules, before it read the description); nothing was run; check the Python environment "
                   f"(python -c \"import cosim.command\")\n")
    assert int(marker.read_text().split()[0]) != proc.pid        # the child imported it, not the parent
    assert_nothing_ran(tmp_path, err)


def test_a_supervised_sweep_forks_before_its_imports_too(startup):
    """python -m cosim.sweep --serial --in-process (supervised as the master is)."""
    tmp_path, start, marker = startup
    proc = start("segfault", [sys.executable, "-m", "cosim.sweep", "sweeps/friction.json", "--serial", "--in-process",
                              "-q", "--no-figures"])
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == INTERNAL, err
    assert err.startswith("internal error: the run's process died of SIGSEGV (segmentation fault) while it was "
                          "starting"), err
    assert int(marker.read_text().split()[0]) != proc.pid
    assert_nothing_ran(tmp_path, err)


def test_an_import_that_fails_is_one_message(startup):
    tmp_path, start, _ = startup
    proc = start("raise")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == INTERNAL, err
    assert err == ("internal error: ImportError: a broken installation (run again with --debug for the "
                   "traceback)\n")
    assert_nothing_ran(tmp_path, err)


@pytest.mark.parametrize("signum, code, name", [(signal.SIGINT, 130, "SIGINT (Ctrl-C)"),
                                                (signal.SIGTERM, 143, "SIGTERM")])
def test_a_signal_while_the_child_imports_ends_the_command(startup, signum, code, name):
    """Sent to the command (the parent) between the fork and the end of the child's imports: passed on,
    held by the child until its imports end (the stand-in's import ends once the child holds it), then the
    command ends with its code before any run."""
    tmp_path, start, marker = startup
    proc = start("until a signal")
    child = importing(proc, marker)
    assert child != proc.pid
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert err.startswith(f"interrupted: stopped by {name}") and err.count("\n") == 1, err
    assert_nothing_ran(tmp_path, err)


def test_a_second_signal_ends_a_child_stuck_in_its_imports(startup):
    tmp_path, start, marker = startup
    proc = start("sleep 600")
    importing(proc, marker)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.3)
    assert proc.poll() is None                     # the first waits for the imports
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err == ("interrupted: stopped by SIGINT (Ctrl-C); the run's process did not end while it was starting "
                   "(importing the master's modules) and was killed; nothing was run\n")
    assert_nothing_ran(tmp_path, err)


def test_the_parent_killed_while_the_child_imports_ends_the_child(startup):
    """SIGKILL of the parent: the child gets SIGTERM (PR_SET_PDEATHSIG), holds it through its imports and
    ends as after SIGTERM (143, its own message), nothing run (the stand-in's import ends once the child holds
    it); the pipes close when it has ended."""
    tmp_path, start, marker = startup
    proc = start("until a signal")
    importing(proc, marker)
    proc.kill()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert err.startswith("interrupted: stopped by SIGTERM") and err.count("\n") == 1, err
    assert_nothing_ran(tmp_path, err)


def test_the_parent_maps_no_numpy_or_fmpy(tmp_path):
    """During a run, from /proc: the child has numpy's and fmpy's libraries mapped, the parent none."""
    from test_errors_runtime import start_long_run

    proc = start_long_run(tmp_path / "out")
    try:
        children = open(f"/proc/{proc.pid}/task/{proc.pid}/children").read().split()
        assert len(children) == 1

        def mapped(pid):
            return {line.split()[-1] for line in open(f"/proc/{pid}/maps") if "/" in line}

        parent, child = mapped(proc.pid), mapped(children[0])
        assert any("_multiarray_umath" in p for p in child) and any("/fmpy/" in p for p in child)
        assert not [p for p in parent if "numpy" in p or "/fmpy/" in p]
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert proc.returncode == 130
