"""Build the small test FMUs of this folder once per test session (pythonfmu), into a temporary folder.

``fmu(name)`` -> path of one built FMU.  All of them are built on first use, in a child process:
once an FMU has run in this interpreter, ``import pythonfmu`` can resolve to the copy inside that
FMU's resources, which has no binaries to put into a new FMU.  Each script has a globally unique
module name (``cosimtest_*``) because pythonfmu imports it into the interpreter that runs the
FMU; they all share the helper module ``cosimtest_fmi``.

Also a command: ``python tests/support/build_test_fmus.py FOLDER`` builds them all into FOLDER.
"""
import atexit
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
HELPER = HERE / "cosimtest_fmi.py"

#: FMU name -> (script, can get and set its FMU state)
FMUS = {
    "mass_left": ("cosimtest_mass_left.py", True),
    "mass_right": ("cosimtest_mass_right.py", True),
    "affine": ("cosimtest_affine.py", True),
    "affine_nostate": ("cosimtest_affine.py", False),   # the same model, declared without state saving
    "gain": ("cosimtest_gain.py", True),
    "clock": ("cosimtest_clock.py", True),
    "vector": ("cosimtest_vector.py", True),
}

_folder = None


def fmu(name):
    """Path of the built test FMU ``name``."""
    global _folder
    if name not in FMUS:
        raise KeyError(f"no test FMU '{name}'; test FMUs are {', '.join(FMUS)}")
    if _folder is None:
        folder = Path(tempfile.mkdtemp(prefix="cosim_test_fmus_"))
        atexit.register(shutil.rmtree, folder, True)
        done = subprocess.run([sys.executable, str(Path(__file__).resolve()), str(folder)], capture_output=True,
                              text=True, timeout=300)
        if done.returncode != 0:
            raise RuntimeError(f"building the test FMUs failed:\n{done.stdout}\n{done.stderr}")
        _folder = folder
    return _folder / f"{name}.fmu"


def build(name, folder):
    """Build one test FMU into ``folder``; return its path."""
    from pythonfmu.builder import FmuBuilder

    script, state = FMUS[name]
    target = Path(folder) / f"{name}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"stage_{name}_") as stage:
        stage = Path(stage)
        shutil.copy2(HERE / script, stage / script)
        shutil.copy2(HELPER, stage / HELPER.name)
        try:
            FmuBuilder.build_FMU(stage / script, dest=target, project_files=[stage / HELPER.name],
                                 canGetAndSetFMUstate=state, canSerializeFMUstate=state)
        finally:  # the next build of the same script must import it afresh
            for module in (Path(script).stem, HELPER.stem):
                sys.modules.pop(module, None)
            while str(stage) in sys.path:
                sys.path.remove(str(stage))
    return target


if __name__ == "__main__":
    for fmu_name in FMUS:
        print(build(fmu_name, sys.argv[1]))
