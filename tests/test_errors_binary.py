"""Tool-exported FMUs (issue 27): the tolerance a co-simulation FMU is given, and a binary that cannot load.

The C test FMU cosimerr_binary reports the tolerance fmi2SetupExperiment received as its output ``tol``
(-1: toleranceDefined false), so the master's choice is read from the FMU itself and compared with
what fmpy.simulate_fmu gives the same FMU.  Compiled with one flag each, the same source makes the
binaries that cannot be loaded: one needing a library that is not there, one without fmi2DoStep, one
whose constructor crashes; a binary for another machine is the same library with another ELF
e_machine.  Each must be an FMU error (exit 3) in the loader's own words, in-process and isolated.
"""
import csv
import struct
import zipfile
from pathlib import Path

import fmpy
import pytest

from errorfmus.cosimerr_harness import main, run_cli, write_system
from fmus import toolchain

HERE = Path(__file__).resolve().parent / "errorfmus"
IDENTIFIER = "CosimErrBinary"
EM_AARCH64 = 183
pytestmark = pytest.mark.skipif(toolchain.compiler() is None, reason="no C compiler for the C test FMUs")


def build(folder, flags=(), libs=(), xml=None):
    text = (HERE / "cosimerr_binary.xml").read_text(encoding="utf-8")
    return toolchain.build_c_fmu(Path(folder) / f"binary{'_'.join(flags)}.fmu", IDENTIFIER, xml(text) if xml else text,
                                 {"cosimerr_binary.c": HERE / "cosimerr_binary.c"}, include=[HERE.parent],
                                 flags=["-O1", *flags], libs=list(libs))


def other_machine(src, dest, fmi=2):
    """The FMU ``src`` with its binary's ELF e_machine set to aarch64: a binary of another platform."""
    platform = fmpy.platform if fmi == 2 else fmpy.platform_tuple

    def patch(name, data):
        if name.startswith(f"binaries/{platform}/"):
            return data[:18] + struct.pack("<H", EM_AARCH64) + data[20:]
        return data

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for info in zin.infolist():
            zout.writestr(info.filename, patch(info.filename, zin.read(info)))
    return dest


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("binary_fmus")
    lib = folder / "lib"
    lib.mkdir()
    (lib / "dep.c").write_text("int cosimerr_dep_value(void) { return 42; }\n")
    toolchain.shared_library([lib / "dep.c"], lib / "libcosimerr_dep.so", (), (), ())
    made = {"plain": build(folder),
            "no_default": build(folder, ["-DCOSIMERR_NO_DEFAULT"],
                                xml=lambda t: t.replace(' tolerance="1e-5"', "")),
            "dependency": build(folder, ["-DCOSIMERR_DEPENDENCY"], [f"-L{lib}", "-lcosimerr_dep"]),
            "no_dostep": build(folder, ["-DCOSIMERR_NO_DOSTEP"]),
            "constructor": build(folder, ["-DCOSIMERR_CONSTRUCTOR"])}
    (lib / "libcosimerr_dep.so").unlink()     # the library the binary was linked against is gone
    made["other_machine"] = other_machine(made["plain"], folder / "other_machine.fmu")
    return made


def tolerance_received(folder, fmu, capsys, **component):
    path = write_system(folder, {"b": {"fmu": str(fmu), **component}}, outputs={"variables": ["b.tol"]})
    code, out, err = main(capsys, path, "-o", folder / "out", "-q", "--no-figures")
    assert code == 0, err
    with open(folder / "out" / "base.csv") as fh:
        return float(list(csv.DictReader(fh))[-1]["b.tol"]), out


def fmpy_tolerance(fmu):
    result = fmpy.simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.1, output=["tol"])
    return float(result["tol"][-1])


def test_a_co_simulation_fmu_gets_its_default_experiment_tolerance_as_in_fmpy(fmus, tmp_path, capsys):
    received, out = tolerance_received(tmp_path, fmus["plain"], capsys)
    assert received == 1e-5 == fmpy_tolerance(fmus["plain"])
    assert "tolerance: b 1e-05 (the FMU's DefaultExperiment)" in out


def test_the_description_s_tolerance_wins(fmus, tmp_path, capsys):
    received, out = tolerance_received(tmp_path, fmus["plain"], capsys, tolerance=1e-9)
    assert received == 1e-9
    assert "tolerance: b 1e-09 (description)" in out


def test_an_fmu_without_a_default_tolerance_gets_none_as_in_fmpy(fmus, tmp_path, capsys):
    received, out = tolerance_received(tmp_path, fmus["no_default"], capsys)
    assert received == -1 == fmpy_tolerance(fmus["no_default"])
    assert "tolerance:" not in out      # the summary names tolerances only where one is given


def test_validate_prints_the_tolerance_of_each_component(fmus, tmp_path, capsys):
    path = write_system(tmp_path, {"a": {"fmu": str(fmus["plain"])}, "b": {"fmu": str(fmus["no_default"])}})
    code, out, _ = main(capsys, path, "--validate")
    assert code == 0 and "tolerance: a 1e-05 (the FMU's DefaultExperiment), b none" in out


@pytest.mark.parametrize("isolated", [False, True], ids=["in-process", "isolated"])
@pytest.mark.parametrize("case, words", [
    ("dependency", ["libcosimerr_dep.so: cannot open shared object file", "install the library it names"]),
    ("other_machine", ["is built for AArch64 (64 bit), not for this machine"]),   # the loader reads the ELF header
    ("no_dostep", ["lacks the FMI function fmi2DoStep"]),
])
def test_a_binary_that_cannot_be_loaded_is_an_fmu_error_in_the_loader_s_words(fmus, tmp_path, capsys, case, words,
                                                                           isolated):
    """The master in this process: nothing crashes, the loader (here or in the FMU's process) refuses the binary."""
    path = write_system(tmp_path, {"b": {"fmu": str(fmus[case]), "isolated": isolated}})
    code, out, err = main(capsys, path, "-o", tmp_path / "out", "-q", "--no-figures")
    assert code == 3, err
    assert err.startswith("FMU error: component 'b': ") and "internal error" not in err
    assert any(w in err for w in words), err
    assert len(err.strip().splitlines()) <= 3, err


def test_a_constructor_that_crashes_while_the_binary_loads_is_an_fmu_error_when_isolated(fmus, tmp_path):
    """Isolated, the FMU's process dies while loading: an FMU error.  In the master's own process the crash
    kills the run's process; the supervising parent (cosim.supervisor) makes that one message, exit 4."""
    path = write_system(tmp_path, {"b": {"fmu": str(fmus["constructor"]), "isolated": True}})
    code, out, err = run_cli(path, "-o", tmp_path / "out", "-q", "--no-figures")
    assert code == 3, err
    assert "component 'b'" in err and "SIGSEGV" in err, err
    path = write_system(tmp_path, {"b": {"fmu": str(fmus["constructor"])}}, name="in_process.json")
    code, out, err = run_cli(path, "-o", tmp_path / "out2", "-q", "--no-figures")
    assert code == 4 and err.startswith("simulation error: ") and "died of SIGSEGV" in err, err
    assert len(err.strip().splitlines()) == 1, err


def test_an_fmi3_binary_for_another_machine_is_an_fmu_error(tmp_path, capsys):
    from fmi3_fmus import build as fmi3_build

    fmu = other_machine(fmi3_build.fmu(), tmp_path / "other3.fmu", fmi=3)
    for isolated in (False, True):
        path = write_system(tmp_path, {"t": {"fmu": str(fmu), "isolated": isolated}}, name=f"s{isolated}.json")
        code, out, err = main(capsys, path, "-o", tmp_path / f"out{isolated}", "-q", "--no-figures")
        assert code == 3 and "FMU error: component 't': " in err, err
        assert "is built for AArch64 (64 bit), not for this machine" in err, err
