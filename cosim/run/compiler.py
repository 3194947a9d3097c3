"""The system C compiler: the one lookup and the one command that builds a shared library.

The master compiles its step loop with it (cosim.run.step_loop) and fmus.toolchain its C FMUs; both
work without one (the master then runs its Python step loop, the C FMUs are not built).
"""
import os
import shutil
import subprocess

NO_COMPILER = "no C compiler found (tried $CC, cc, gcc, clang)"


class CompileError(Exception):
    """The compiler failed; the message has the command and the compiler's errors."""


def compiler():
    """The C compiler to use ($CC, else cc, gcc or clang on the PATH), or None."""
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        found = candidate and shutil.which(candidate)
        if found:
            return found
    return None


def shared_library(sources, binary, include=(), flags=(), libs=(), cc=None):
    """Compile the C files ``sources`` into the shared library ``binary``; return the compiler's
    warnings (stderr), raise CompileError on failure (or when there is no compiler).  ``flags`` come
    after ``-shared -fPIC``, ``libs`` after the sources; ``cc``: another compiler than ``compiler()``'s
    (a cross compiler)."""
    cc = cc or compiler()
    if cc is None:
        raise CompileError(NO_COMPILER)
    command = [cc, "-shared", "-fPIC", *flags, *[f"-I{d}" for d in include], *map(str, sources), "-o", str(binary),
               *libs]
    try:
        done = subprocess.run(command, capture_output=True, text=True)
    except OSError as exc:
        raise CompileError(f"{' '.join(command)}: {exc}") from None
    if done.returncode != 0:
        raise CompileError(f"{' '.join(command)}:\n{done.stderr}")
    return done.stderr.strip()
