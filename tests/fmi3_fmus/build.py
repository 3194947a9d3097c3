"""Build the FMI 3.0 test FMUs of this folder (C, with the FMI 3.0 headers that fmpy ships)."""
import atexit
import shutil
import tempfile
from pathlib import Path

import pytest

from fmus import toolchain

HERE = Path(__file__).resolve().parent
MODEL_IDENTIFIER = "Cosim3Types"
_BUILT = {}


def fmu(name="types"):
    """Path of test FMU ``name`` (built once per process, once per test run under pytest): ``types``, or ``clock``, the same binary with a
    Clock output declared, or ``crash1``, ``crash2``, ``crash9``: fmi3DoStep segfaults, aborts or calls _exit(0)
    from t = 0.5 s on; the test is skipped without a C compiler."""
    if name not in _BUILT:
        if toolchain.compiler() is None:
            pytest.skip("no C compiler for the FMI 3.0 test FMUs")
        from support import once_per_run

        xml = (HERE / "cosim3_types.xml").read_text(encoding="utf-8")
        if name == "clock":
            xml = xml.replace('  </ModelVariables>', '    <Clock name="tick" valueReference="40" causality="output" '
                                                      'intervalVariability="constant" intervalDecimal="0.1"/>\n'
                                                      '  </ModelVariables>')

        def make(folder):
            toolchain.build_c_fmu(folder / f"cosim3_{name}.fmu", MODEL_IDENTIFIER, xml,
                                  {"cosim3_types.c": HERE / "cosim3_types.c"},
                                  flags=["-O1"] + ([f"-DCOSIM3_CRASH={name[5:]}"] if name.startswith("crash") else []),
                                  libs=["-lm"], fmi=3)

        folder = once_per_run.shared(f"cosim3_{name}", make)      # once per test run under pytest
        if folder is None:
            folder = Path(tempfile.mkdtemp(prefix=f"cosim3_{name}_"))
            atexit.register(shutil.rmtree, folder, True)
            make(folder)
        _BUILT[name] = folder / f"cosim3_{name}.fmu"
    return _BUILT[name]
