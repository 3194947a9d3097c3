"""The output folder's lock (cosim.results.output.lock_folder) between processes: one writer at a
time, a second refused with the owner's pid, and no .cosim.lock left behind, even while other
processes keep trying to take the folder as its owner removes the file."""
import subprocess
import sys
import textwrap

import pytest

from cosim.errors import OutputError
from cosim.results.output import LOCK_FILE, lock_folder

HOLDER = """
import sys
from pathlib import Path
from cosim.results.output import lock_folder
with lock_folder(Path(sys.argv[1])):
    print("locked", flush=True)
    sys.stdin.readline()
"""

# Takes the folder `rounds` times; inside, a file created with O_EXCL proves that no one else is inside.
CONTENDER = textwrap.dedent("""
import os, sys
from pathlib import Path
from cosim.errors import OutputError
from cosim.results.output import lock_folder
folder, rounds = Path(sys.argv[1]), int(sys.argv[2])
done = refused = 0
while done < rounds:
    try:
        with lock_folder(folder):
            fd = os.open(folder / "inside", os.O_CREAT | os.O_EXCL | os.O_WRONLY)   # FileExistsError: two inside
            os.close(fd)
            os.unlink(folder / "inside")
            done += 1
    except OutputError:
        refused += 1
print(done, refused)
""")


def test_a_second_process_is_refused_and_the_lock_file_goes_with_the_first(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "locked\n"
        assert (tmp_path / LOCK_FILE).exists()
        with pytest.raises(OutputError, match=rf"is being written by another run \(process {holder.pid}\)"):
            with lock_folder(tmp_path):
                pass
    finally:
        holder.communicate("\n", timeout=30)
    assert holder.returncode == 0
    assert not (tmp_path / LOCK_FILE).exists()
    with lock_folder(tmp_path):             # free again
        assert (tmp_path / LOCK_FILE).exists()
    assert not (tmp_path / LOCK_FILE).exists()


def test_an_exception_in_the_block_removes_the_lock_file_too(tmp_path):
    with pytest.raises(RuntimeError), lock_folder(tmp_path):
        raise RuntimeError("a failed run")
    assert not list(tmp_path.iterdir())


def test_processes_that_take_the_folder_in_turn_are_never_inside_together(tmp_path):
    """Each removes the file as it leaves while the other tries to take it: a process that locks the
    removed file must not count as the owner (it would be inside with the next one)."""
    rounds = 200
    procs = [subprocess.Popen([sys.executable, "-c", CONTENDER, str(tmp_path), str(rounds)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(3)]
    outputs = [p.communicate(timeout=120) for p in procs]
    for p, (out, err) in zip(procs, outputs):
        assert p.returncode == 0, err[-2000:]
        assert int(out.split()[0]) == rounds
    assert sum(int(out.split()[1]) for out, _ in outputs) > 0     # they did contend
    assert not list(tmp_path.iterdir())
