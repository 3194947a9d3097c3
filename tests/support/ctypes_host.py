"""A host that already runs Python, in any CPython 3 (standard library only): ``python ctypes_host.py UNZIPDIR``.

Loads the FMI 2.0 binary of the extracted co-simulation FMU with ctypes, instantiates it with a logger-less
callback structure (so a refusal is printed on stderr, the message whole) and prints ``instantiated`` or
``refused``; exit 0 either way, 2 for bad arguments.  tests/test_python_hosts.py runs it under other CPython
minor versions than the one the FMUs were built for.
"""
import ctypes
import re
import sys
from pathlib import Path


class Callbacks(ctypes.Structure):
    _fields_ = [(name, ctypes.c_void_p) for name in
                ("logger", "allocateMemory", "freeMemory", "stepFinished", "componentEnvironment")]


def main(argv):
    if len(argv) != 1:
        print(__doc__.splitlines()[0], file=sys.stderr)
        return 2
    folder = Path(argv[0]).resolve()
    description = (folder / "modelDescription.xml").read_text()
    identifier = re.search(r'<CoSimulation[^>]*modelIdentifier="([^"]+)"', description).group(1)
    guid = re.search(r'guid="([^"]+)"', description).group(1)
    library = ctypes.CDLL(str(folder / "binaries" / "linux64" / f"{identifier}.so"))
    library.fmi2Instantiate.restype = ctypes.c_void_p
    library.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                        ctypes.POINTER(Callbacks), ctypes.c_int, ctypes.c_int]
    callbacks = Callbacks()
    instance = library.fmi2Instantiate(identifier.encode(), 1, guid.encode(),
                                       (folder / "resources").as_uri().encode(), ctypes.byref(callbacks), 0, 0)
    sys.stderr.flush()
    print("instantiated" if instance else "refused", sys.version.split()[0], flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
