"""Run the command line as a user would and check the three promises of every failure:
one clear message, the documented exit code, no Python traceback."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def write_system(folder, components, connections=(), experiment=None, outputs=None, name="system.json", **extra):
    """A system description in ``folder``: components {name: {"fmu": ..., ...}}; returns its path."""
    data = {"components": components, "connections": list(connections),
            "experiment": experiment or {"start": 0.0, "stop": 1.0, "step": 0.1}}
    if outputs is not None:
        data["outputs"] = outputs
    data.update(extra)
    path = Path(folder) / name
    path.write_text(json.dumps(data, indent=2), encoding="utf-8")
    return path


def env():
    """The environment of a child process that imports this checkout's cosim and fmus."""
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([e["PYTHONPATH"]] if e.get("PYTHONPATH") else []))
    return e


def command(*args):
    return [sys.executable, "-m", "cosim.master", *map(str, args)]


def run_cli(*args, cwd=None, timeout=120):
    """``python -m cosim.master ARGS`` in a child process -> (exit code, stdout, stderr)."""
    r = subprocess.run(command(*args), capture_output=True, text=True, cwd=cwd or ROOT, env=env(), timeout=timeout)
    assert "Traceback" not in r.stderr + r.stdout, r.stderr
    return r.returncode, r.stdout, r.stderr


def main(capsys, *args):
    """The command line in this process (cheaper), with the same checks -> (exit code, stdout, stderr)."""
    from cosim import master

    code = master.main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert "Traceback" not in err + out, err
    return code, out, err


def interrupt_twice(proc, ready, settle=0.0, timeout=60):
    """Ctrl-C twice on a run stuck in an FMU call, as a user would: once ``ready()`` (its rows are flushed) and
    ``settle`` seconds more, SIGINT; the first waits for the call to return (the process must still run 0.3 s
    later), the second ends it.  -> the process's stderr; the process is killed whatever happens."""
    try:
        deadline = time.monotonic() + 60
        while not ready():
            assert proc.poll() is None and time.monotonic() < deadline, "no rows"
            time.sleep(0.05)
        time.sleep(settle)
        proc.send_signal(signal.SIGINT)
        time.sleep(0.3)
        assert proc.poll() is None                     # the first signal waits for the call
        proc.send_signal(signal.SIGINT)
        return proc.communicate(timeout=timeout)[1]
    finally:
        proc.kill()
