"""FMUs for a given arm: plant, observer, controller and trajectory with n joints, FMI 2.0 or (NAME_fmi3)
FMI 3.0, built from an arm description or a URDF (fmus/arms.py) and cached by the arm's content.

The FMUs are those of fmus/build.py (the same four scripts, fmus/shared and build jobs), plus the
normalized arm bundled as resources/arm.json, which makes each script run chain.Chain with the arm's
n joints (FMI 3.0: Float64 arrays of n).  They go to ``build/arms/<digest>/<name>.fmu``, where the
digest is the hash of the normalized arm and the name says the FMI version (``plant.fmu``,
``plant_fmi3.fmu``): an edited arm file gets new FMUs, an unchanged one (or a copy, or a URDF of the
same chain) reuses them; they are rebuilt, as all FMUs, when a source is newer.  Each script is built
under a module name of its own, ``<module>_<digest>`` (``manipulator_plant_<digest>``,
``manipulator_plant_fmi3_<digest>``; pythonfmu imports every script by its module name into the
host's interpreter: FMUs of two arms in one process must not share one), with its shared code as
``<module>_<digest>_lib``.
"""
import json

from . import arms, build, build_native, toolchain
from .shared import chain

#: The builtin FMUs that take an arm (the four blocks, FMI 2.0 and 3.0), and the only build option they take.
ARM_FMUS = tuple(name for name in build.FMUS if name not in build_native.NATIVE)
OPTION = "arm"
DIGEST_CHARS = 16


def refusal(name):
    """Why the builtin FMU ``name`` cannot be built for an arm."""
    blocks = ", ".join(f"builtin:{n}" for n in build.PYTHON_FMUS)
    return (f"builtin:{name} takes no '{OPTION}' build option: only {blocks} and their FMI 3.0 builds "
            f"(builtin:plant{build.FMI3}, ...) are built for an arm"
            + ("; the native plant is the paper's 2-DOF arm only" if "native" in name else ""))


def folder(normalized, build_dir=build.BUILD_DIR):
    return build.Path(build_dir) / "arms" / arms.digest(normalized)[:DIGEST_CHARS]


def ensure_built(names, arm_path, build_dir=build.BUILD_DIR, force=False, runtime=True):
    """{name: path} of the named FMUs for the arm file ``arm_path``, built where missing or stale
    (``runtime``: self-contained, as fmus/build.py builds them; they share build/.runtime).

    Raises cosim's ConfigError (every problem of the arm file at once) or BuildError."""
    for name in names:
        if name not in ARM_FMUS:
            raise ValueError(refusal(name))
    normalized = arms.load(arm_path)
    target_dir = folder(normalized, build_dir)
    with toolchain.build_lock(target_dir):
        arm_file = target_dir / chain.ARM_FILE
        text = json.dumps(normalized, indent=1, sort_keys=True)
        if not arm_file.exists() or arm_file.read_text(encoding="utf-8") != text:
            arm_file.write_text(text, encoding="utf-8")
        paths = {name: target_dir / f"{name}.fmu" for name in names}
        toolchain.build_pythonfmus([
            build.pythonfmu_job(name, target, f"_{target_dir.name}", {chain.ARM_FILE: arm_file})
            for name, target in paths.items() if force or build.stale(name, target, runtime)],
            build.runtime_folder(build_dir, runtime))
    return paths
