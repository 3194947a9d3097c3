"""Build the small test FMUs of this folder once per test run (pythonfmu, shared by the xdist workers), into a temporary folder.

``fmu(name)`` -> path of one built FMU; all of them are built on first use, by fmus.toolchain (in
a child interpreter).  Each script has a globally unique module name (``cosimtest_*``) because
pythonfmu imports it into the interpreter that runs the FMU; they all share the helper module
``cosimtest_fmi``.
"""
import atexit
import shutil
import tempfile
from pathlib import Path

from fmus import toolchain
from fmus.shared import fmi_xml

HERE = Path(__file__).resolve().parent
#: Bundled into every test FMU beside its script: module name -> file.
BUNDLE = {"cosimtest_fmi.py": HERE / "cosimtest_fmi.py",
          "cosimtest_fmi_xml.py": Path(fmi_xml.__file__)}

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
        from support import once_per_run

        def make(folder):
            toolchain.build_pythonfmus([toolchain.PythonFmu(HERE / script, folder / f"{n}.fmu", BUNDLE, state)
                                        for n, (script, state) in FMUS.items()])

        folder = once_per_run.shared("cosim_test_fmus", make)     # once per test run under pytest
        if folder is None:
            folder = Path(tempfile.mkdtemp(prefix="cosim_test_fmus_"))
            atexit.register(shutil.rmtree, folder, True)
            make(folder)
        _folder = folder
    return _folder / f"{name}.fmu"
