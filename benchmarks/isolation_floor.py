"""The floor of an isolated FMU-step: the handshake of cosim/fmi/isolation/shared.c alone, between two
processes (benchmarks/isolation_floor.c, built by cosim.run.compiler as the project's C parts are).

``measure()`` gives, per round trip, the wall and CPU time and the futex waits of each side, on one core
(the master and its host pinned to the core this process runs on: every wake is a context switch) and on
two (the host on the other core: the wake crosses cores, a sleeping side is woken by an interrupt), and a
Jacobi-like step of several hosts woken at once, then waited for, against one after the other.  What
an isolated FMU-step costs above this floor is ours (cosim.fmi.isolation's proxy and host, the loop).
"""
import ctypes
import os
import tempfile
from pathlib import Path

from cosim.fmi.isolation import shared
from cosim.run import compiler

SOURCE = Path(__file__).with_name("isolation_floor.c")
_LIB = []


def library():
    if not _LIB:
        folder = tempfile.mkdtemp(prefix="cosim-floor-")
        binary = Path(folder) / "isolation_floor.so"
        compiler.shared_library([SOURCE], binary, include=[shared.SOURCE.parent], flags=("-O2",))
        lib = ctypes.CDLL(str(binary))
        lib.floor_measure.restype = ctypes.c_int
        lib.floor_measure.argtypes = [ctypes.c_long, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                                      ctypes.POINTER(ctypes.c_double)]
        binary.unlink()
        os.rmdir(folder)
        _LIB.append(lib)
    return _LIB[0]


def round_trip(n, hosts=1, at_once=False, master_cpu=-1, host_cpu=-1):
    """{"wall_us", "cpu_us", "master_waits", "host_waits"} per round trip (per host and step)."""
    out = (ctypes.c_double * 4)()
    if library().floor_measure(n, hosts, int(at_once), master_cpu, host_cpu, out) != 0:
        raise OSError("floor_measure: fork or mmap failed, or a host died")
    return {"wall_us": out[0] * 1e6, "cpu_us": out[1] * 1e6, "master_waits": out[2], "host_waits": out[3]}


def placements():
    """{"one core": (master's, host's), "two cores": ...}: this process's core, and another it may use."""
    allowed = sorted(os.sched_getaffinity(0))
    here = os.sched_getcpu() if hasattr(os, "sched_getcpu") else allowed[0]
    here = here if here in allowed else allowed[0]
    out = {"one core": (here, here)}
    others = [c for c in allowed if c != here]
    if others:
        out["two cores"] = (here, others[0])
    return out


if __name__ == "__main__":
    for name, (m, h) in placements().items():
        print(name, round_trip(20000, master_cpu=m, host_cpu=h))
        print(name, "4 hosts in turn", round_trip(5000, 4, False, m, h))
        print(name, "4 hosts at once", round_trip(5000, 4, True, m, h))
