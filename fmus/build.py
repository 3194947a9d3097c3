"""Build every FMU of this project into ``build/``: ``python -m fmus.build [--force]``.

Each FMU script ``fmus/<block>/<script>.py`` imports the shared model code as the package
``<script>_lib``: the build stages a copy of ``fmus/shared`` under that name next to the script,
so every FMU carries its own copy and no two FMUs share a module name in one interpreter.
An FMU is rebuilt when it is missing or older than any of its sources.

The native plant FMUs (C, no Python inside; fmus/build_native.py) are built with the system C
compiler; without one, building "everything" skips them with a message, naming one fails.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from . import build_native
from .build_native import BuildError

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BUILD_DIR = ROOT / "build"
SHARED = HERE / "shared"

#: FMU name (as used in system descriptions) -> script.  The FMU file is build/<name>.fmu.
FMUS = {
    "plant": HERE / "plant" / "manipulator_plant.py",
    "observer": HERE / "observer" / "disturbance_observer.py",
    "controller": HERE / "controller" / "arm_controller.py",
    "trajectory": HERE / "trajectory" / "sine_trajectory.py",
    **{name: build_native.SOURCE_DIR for name in build_native.NATIVE},
}


def fmu_path(name, build_dir=BUILD_DIR):
    return Path(build_dir) / f"{name}.fmu"


def sources(name):
    if name in build_native.NATIVE:
        return build_native.sources()
    return [FMUS[name]] + sorted(SHARED.glob("*.py"))


def is_stale(name, build_dir=BUILD_DIR):
    target = fmu_path(name, build_dir)
    if not target.exists():
        return True
    built = target.stat().st_mtime
    return any(src.stat().st_mtime > built for src in sources(name))


def build(name, build_dir=BUILD_DIR):
    """Build one FMU and return its path."""
    if name in build_native.NATIVE:
        return build_native.build(name, fmu_path(name, build_dir))
    from pythonfmu.builder import FmuBuilder

    script = FMUS[name]
    lib = f"{script.stem}_lib"
    Path(build_dir).mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"build_{name}_") as stage:
        stage = Path(stage)
        shutil.copy2(script, stage / script.name)
        shutil.copytree(SHARED, stage / lib, ignore=shutil.ignore_patterns("__pycache__"))
        target = fmu_path(name, build_dir)
        try:
            built = FmuBuilder.build_FMU(stage / script.name, dest=stage / target.name, project_files=[stage / lib],
                                         canGetAndSetFMUstate=True, canSerializeFMUstate=True)
            partial = target.with_suffix(".fmu.part")  # never a half-written FMU under the final name
            shutil.copyfile(built, partial)
            os.replace(partial, target)
        finally:
            for module in [m for m in sys.modules if m == script.stem or m.split(".")[0] == lib]:
                del sys.modules[module]
            if str(stage) in sys.path:
                sys.path.remove(str(stage))
    return target


def ensure_built(names=None, build_dir=BUILD_DIR, force=False, in_process=False):
    """Build the named FMUs (default: all) that are missing or stale; return their paths.

    With the default, native FMUs are left out (with a message on stderr) where there is no C
    compiler; a native FMU named explicitly raises BuildError instead.
    """
    paths = {}
    if names is None and build_native.compiler() is None:
        print("fmus.build: no C compiler found (tried $CC, cc, gcc, clang): skipping the native FMUs "
              f"{', '.join(build_native.NATIVE)}", file=sys.stderr)
        names = [n for n in FMUS if n not in build_native.NATIVE]
    names = list(names or FMUS)
    todo = [n for n in names if force or is_stale(n, build_dir)]
    python_fmus = [n for n in todo if n not in build_native.NATIVE]
    if python_fmus and not in_process:
        # A fresh interpreter: once a pythonfmu FMU has run in this process, its bundled copy of
        # pythonfmu (without the binaries) can shadow the installed one and break the builder.
        done = subprocess.run([sys.executable, "-m", "fmus.build", "--force", "--dest", str(build_dir),
                               *python_fmus], cwd=ROOT, capture_output=True, text=True)
        if done.returncode != 0:
            raise BuildError(f"building {', '.join(python_fmus)} failed:\n{done.stderr.strip()}")
        todo = [n for n in todo if n not in python_fmus]
    for name in todo:
        build(name, build_dir)
    for name in names:
        paths[name] = fmu_path(name, build_dir)
    return paths


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m fmus.build", description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", choices=[[], *FMUS], metavar="NAME", help=f"FMUs to build {list(FMUS)}")
    parser.add_argument("--force", action="store_true", help="rebuild even when up to date")
    parser.add_argument("--dest", default=str(BUILD_DIR), help="output folder (default: build/)")
    args = parser.parse_args(argv)
    try:
        built = ensure_built(args.names or None, args.dest, args.force, in_process=True)
    except BuildError as exc:
        print(f"fmus.build: {exc}", file=sys.stderr)
        return 1
    for name, path in built.items():
        print(f"{name:16s} {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
