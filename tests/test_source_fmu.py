"""The native plant as a source-code FMU: built again from nothing but the FMU's own sources/.

The binaries are removed from a copy of build/native_plant.fmu and compiled again as an importer
would, knowing only what the FMU says: the C compiler with the files that <SourceFiles> names and
sources/ as the only include path (no flags of ours, no header from elsewhere); and, slow, fmpy's
build_platform_binary (CMake, -O3, fmpy's own FMI 2.0 headers in front of ours).  The rebuilt FMU must
give the normally built FMU's results bit for bit, in fmusim (co-simulation, and model exchange under
its CVODE) and in our master (the paper loop).  Bit for bit and not within a tolerance: the same
compiler family on the same machine, and no flag used changes floating-point results on x86-64 (no
-ffast-math; without -march there is no FMA instruction to contract into, so -ffp-contract=off is moot).
The win64 binary, cross-compiled from the same sources, is tests/test_win64.py's.
"""
import json
import shutil
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest
from test_native_plant import ROOT, run

from fmus import build_native, toolchain
from fmus.build import ensure_built
from support.fmi_tools import FMUSIM

NAME = "native_plant"
#: The open-loop run in fmusim: constant torques and a start speed, 10 s at 1 ms, three RK4
#: substeps: joint 2 swings under gravity, sticking and slipping again dozens of times.
FMUSIM_RUN = ["--stop-time", "10", "--output-interval", "1e-3", "--start-value", "tau[1]", "40", "--start-value", "tau[2]", "-15",
              "--start-value", "dq0[1]", "3", "--start-value", "n_substeps", "3"]


@pytest.fixture(scope="module")
def built():
    if toolchain.compiler() is None:
        pytest.skip("no C compiler: the native plant FMU cannot be built")
    return ensure_built([NAME])[NAME]


def unpacked_without_binaries(fmu, folder):
    """``fmu`` extracted into ``folder`` with its binaries/ removed: (folder, the <SourceFiles> of each interface)."""
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    shutil.rmtree(folder / "binaries")
    root = ElementTree.parse(folder / "modelDescription.xml").getroot()
    listed = {kind: [f.get("name") for f in root.find(kind).find("SourceFiles")]
              for kind in ("CoSimulation", "ModelExchange")}
    return folder, listed


def packed(folder, target):
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            zf.write(path, path.relative_to(folder).as_posix())
    return target


@pytest.fixture(scope="module")
def from_sources(built, tmp_path_factory):
    """The native plant compiled again by the C compiler from its sources/ alone: the path of that FMU."""
    folder, listed = unpacked_without_binaries(built, tmp_path_factory.mktemp("from_sources") / "fmu")
    model_id = ElementTree.parse(folder / "modelDescription.xml").getroot().find("CoSimulation").get("modelIdentifier")
    binary = folder / "binaries" / "linux64" / f"{model_id}.so"
    binary.parent.mkdir(parents=True)
    sources = folder / "sources"
    subprocess.run([toolchain.compiler(), "-shared", "-fPIC", "-O2", f"-I{sources}",
                    *[str(sources / f) for f in listed["CoSimulation"]], "-o", str(binary), "-lm"], check=True)
    same = binary.read_bytes() == zipfile.ZipFile(built).read(f"binaries/linux64/{model_id}.so")
    print(f"compiled from sources/ alone: the binary is {'' if same else 'not '}byte-identical to the build's")
    return packed(folder, folder.parent / f"{NAME}.fmu")


def test_source_files_name_every_c_file_for_both_interfaces(built, tmp_path):
    """Both interfaces list the same C files, exactly the .c files under sources/, whose every #include
    is shipped beside them or is a standard header."""
    folder, listed = unpacked_without_binaries(built, tmp_path)
    c_files = sorted(p.name for p in (folder / "sources").glob("*.c"))
    assert sorted(listed["CoSimulation"]) == sorted(listed["ModelExchange"]) == c_files == sorted(build_native.C_SOURCES)
    shipped = {p.name for p in (folder / "sources").iterdir()}
    for path in (folder / "sources").iterdir():
        for line in path.read_text().splitlines():
            if line.startswith('#include "'):
                assert line.split('"')[1] in shipped, (path.name, line)


def fmusim(fmu, interface, out):
    done = subprocess.run([str(FMUSIM), "--interface-type", interface, *FMUSIM_RUN, "--output-file", str(out),
                           str(fmu)], capture_output=True, text=True, timeout=120)
    if done.returncode != 0 and "error while loading shared libraries" in done.stderr:
        pytest.skip(f"fmusim lacks its runtime packages: {done.stderr.strip()[:200]}")
    assert done.returncode == 0, done.stderr
    return out.read_text()


def assert_same_in_fmusim(built, rebuilt, folder):
    for interface in ("cs", "me"):
        ours, theirs = fmusim(built, interface, folder / f"built_{interface}.csv"), \
            fmusim(rebuilt, interface, folder / f"rebuilt_{interface}.csv")
        lines = ours.splitlines()
        dq2 = [float(line.split(",")[4]) for line in lines[1:]]
        changes = sum(1 for a, b in zip(dq2, dq2[1:]) if a * b < 0.0 or (a != 0.0) != (b != 0.0))
        print(f"fmusim --interface-type {interface}: {len(lines) - 1} rows, {changes} friction mode changes of joint 2")
        assert lines[-1].startswith("10,") and changes >= 3    # the comparison covers stick-slip, to the end
        assert theirs == ours, interface


@pytest.mark.skipif(not FMUSIM.exists(), reason=f"no fmusim ({FMUSIM}, see shared/tools/README.md)")
def test_compiled_from_its_sources_matches_in_fmusim(built, from_sources, tmp_path):
    assert_same_in_fmusim(built, from_sources, tmp_path)


def test_compiled_from_its_sources_matches_in_the_master(built, from_sources, tmp_path):
    """The paper loop over 1 s with the rebuilt plant: every recorded signal bit for bit as with the
    normally built plant (its model exchange interface is fmusim's to check, above)."""
    variant = "NDO-NTSMC"
    description = tmp_path / "from_sources.json"
    description.write_text(json.dumps({"extends": str(ROOT / "examples" / "native_plant.json"),
                                       "components": {"plant": {"fmu": str(from_sources)}}}))
    ours = run(ROOT / "examples" / "native_plant.json", variant, 1.0)
    theirs = run(description, variant, 1.0)
    assert theirs.columns == ours.columns and len(ours.rows) == 1001
    assert theirs.rows == ours.rows


@pytest.mark.slow
@pytest.mark.skipif(not FMUSIM.exists(), reason=f"no fmusim ({FMUSIM}, see shared/tools/README.md)")
def test_fmpy_compiles_it_from_its_sources(built, tmp_path):
    """fmpy's build_platform_binary (another importer's reading of <SourceFiles>: CMake, its own FMI
    headers first on the include path, Release -O3): the same results in fmusim, bit for bit."""
    from fmpy.build import build_platform_binary

    if shutil.which("cmake") is None:
        pytest.skip("no cmake: fmpy cannot compile a source-code FMU")
    folder, _ = unpacked_without_binaries(built, tmp_path / "fmu")
    (tmp_path / "cmake").mkdir()
    build_platform_binary(str(folder), build_dir=tmp_path / "cmake")
    assert_same_in_fmusim(built, packed(folder, tmp_path / f"{NAME}.fmu"), tmp_path)
