"""Build every FMU of this project into ``build/``: ``python -m fmus.build [--force] [--fmi 3]``.

Each FMU script ``fmus/<block>/<script>.py`` imports the shared model code as the package
``<script>_lib``: the build bundles a copy of ``fmus/shared`` under that name beside the script,
so every FMU carries its own copy and no two FMUs share a module name in one interpreter.
The same scripts build as FMI 3.0 FMUs with array ports (pythonfmu3): ``NAME_fmi3``, run under the
module name ``<script>_fmi3`` with the package ``<script>_fmi3_lib`` (fmus/toolchain.py stages the
script so).  An FMU is rebuilt when it is missing or older than any of its sources (fmus/stamp.py remembers the decision for the next run).  fmus/toolchain.py does
the building (pythonfmu FMUs in a child interpreter, C FMUs with the system C compiler).

The native plant FMUs (C, no Python inside; fmus/build_native.py) need a C compiler; without one,
building "everything" skips them with a message, naming one fails.

The pythonfmu FMUs are self-contained by default: each carries the building Python's libpython and the
standard library its code imports (fmus/pyloader/runtime.py, made once per content into
``build/.runtime/``), so that it runs where no Python is installed; ``--no-runtime`` builds them without
(they then need a CPython of the building version with a shared libpython where they run, and say
needsExecutionTool="true").  An FMU built the other way is rebuilt.
"""
import argparse
import sys
from pathlib import Path

from . import build_native, stamp, toolchain
from .pyloader import runtime as python_runtime
from .stamp import BUILD_DIR, HERE, ROOT  # noqa: F401 (ROOT: for importers)
from .toolchain import BuildError

SHARED = HERE / "shared"

#: FMU name (as used in system descriptions) -> script.  The FMU file is build/<name>.fmu.
PYTHON_FMUS = {
    "plant": HERE / "plant" / "manipulator_plant.py",
    "observer": HERE / "observer" / "disturbance_observer.py",
    "controller": HERE / "controller" / "arm_controller.py",
    "trajectory": HERE / "trajectory" / "sine_trajectory.py",
}
#: The FMI 3.0 builds of the same scripts: NAME + FMI3 (builtin:plant_fmi3, build/plant_fmi3.fmu).
FMI3 = "_fmi3"
FMUS = {**PYTHON_FMUS, **{name + FMI3: script for name, script in PYTHON_FMUS.items()},
        **{name: build_native.SOURCE_DIR for name in build_native.NATIVE}}
#: What ``python -m fmus.build`` builds by FMI version (2: with the native plants where a C compiler is).
BY_VERSION = {2: [n for n in FMUS if not n.endswith(FMI3)], 3: [n for n in FMUS if n.endswith(FMI3)]}

__all__ = ["FMUS", "BuildError", "ensure_built", "fmu_path", "main", "pythonfmu_job"]


def fmu_path(name, build_dir=BUILD_DIR):
    return Path(build_dir) / f"{name}.fmu"


def sources(name):
    if name in build_native.NATIVE:
        return build_native.sources()
    return [FMUS[name], *sorted(SHARED.glob("*.py")), *toolchain.PYTHONFMU_SOURCES]


def bundles_runtime(runtime=True):
    """Whether pythonfmu FMUs built here with the option ``runtime`` carry a Python runtime: it is asked for,
    this Python can be bundled and fmus/pyloader (which loads it) can be compiled."""
    return bool(runtime) and python_runtime.why_not() is None and toolchain.compiler() is not None


def stale(name, target, runtime=True):
    """A missing FMU, one older than a source, or a pythonfmu FMU with(out) a runtime that should not (should)."""
    return toolchain.stale(target, sources(name)) or (
        name not in build_native.NATIVE and python_runtime.bundled(target) != bundles_runtime(runtime))


def ensure_built(names=None, build_dir=BUILD_DIR, force=False, runtime=True):
    """Build the named FMUs (default: the FMI 2.0 ones) that are missing or stale; return {name: path}.

    With the default, native FMUs are left out (with a message on stderr) where there is no C
    compiler; a native FMU named explicitly raises BuildError instead.  ``runtime``: the pythonfmu FMUs
    are self-contained (False: they need a Python where they run).
    """
    if names is None and toolchain.compiler() is None:
        print(f"fmus.build: {toolchain.NO_COMPILER}: skipping the native FMUs "
              f"{', '.join(build_native.NATIVE)}", file=sys.stderr)
        names = [n for n in BY_VERSION[2] if n not in build_native.NATIVE]
    names = list(names or BY_VERSION[2])
    with toolchain.build_lock(build_dir):
        recipe = stamp.identities(stamp.recipe())     # taken before deciding: a later change shows
        inputs = {n: stamp.identities(sources(n)) for n in names}
        todo = [n for n in names if force or stale(n, fmu_path(n, build_dir), runtime)]
        toolchain.build_pythonfmus([pythonfmu_job(n, fmu_path(n, build_dir))
                                    for n in todo if n not in build_native.NATIVE], runtime_folder(build_dir, runtime))
        for name in todo:
            if name in build_native.NATIVE:
                build_native.build(name, fmu_path(name, build_dir))
        if runtime:     # the stamp describes the default build (fmus.registry)
            stamp.write(build_dir, FMUS, recipe, {n: (fmu_path(n, build_dir), inputs[n]) for n in names})
    return {name: fmu_path(name, build_dir) for name in names}


def runtime_folder(build_dir, runtime=True):
    """Where the runtimes of the FMUs built into ``build_dir`` are kept (None: ``runtime`` is False)."""
    return Path(build_dir) / ".runtime" if runtime else None


def pythonfmu_job(name, target, suffix="", bundle=None):
    """The build job of the pythonfmu FMU ``name`` into ``target``: NAME_fmi3 builds the same script with
    pythonfmu3 under its own names; ``suffix`` is added to the module names, ``bundle`` to the resources
    (fmus/arm_build.py: an arm's digest and its arm file)."""
    script = FMUS[name]
    fmi = 3 if name.endswith(FMI3) else 2
    module = script.stem + (FMI3 if fmi == 3 else "") + suffix
    return toolchain.PythonFmu(script, target, {f"{module}_lib": SHARED, **(bundle or {})}, fmi=fmi, module=module)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m fmus.build", description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", choices=[[], *FMUS], metavar="NAME", help=f"FMUs to build {list(FMUS)}")
    parser.add_argument("--force", action="store_true", help="rebuild even when up to date")
    parser.add_argument("--fmi", type=int, choices=sorted(BY_VERSION),
                        help="build this FMI version's FMUs (default 2; 3: the pythonfmu3 builds NAME_fmi3)")
    parser.add_argument("--dest", default=str(BUILD_DIR), help="output folder (default: build/)")
    parser.add_argument("--no-runtime", dest="runtime", action="store_false",
                        help="no Python inside the pythonfmu FMUs: they then need a CPython "
                             f"{python_runtime.VERSION} with a shared libpython where they run (needsExecutionTool)")
    args = parser.parse_args(argv)
    try:
        built = ensure_built(args.names or (BY_VERSION[args.fmi] if args.fmi else None), args.dest, args.force,
                             args.runtime)
    except BuildError as exc:
        print(f"fmus.build: {exc}", file=sys.stderr)
        return 1
    for name, path in built.items():
        print(f"{name:16s} {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
