"""Build the benchmark FMUs into a folder (default build/bench/), when missing or stale.

``ensure_built(folder) -> {name: path}``: "noop" and "lag" are pythonfmu FMUs, built in a fresh
interpreter (once an FMU has run in a process, ``import pythonfmu`` can resolve to the copy
inside that FMU, which has no binaries); "noop_c" is compiled with the system C compiler and is
left out (None) where there is none.  Also a command: ``python build_bench_fmus.py FOLDER``.
"""
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
DEFAULT_FOLDER = ROOT / "build" / "bench"
BASE = HERE / "benchfmu_base.py"
PYTHON_FMUS = {"noop": HERE / "benchfmu_noop.py", "lag": HERE / "benchfmu_lag.py"}
C_SOURCE = HERE / "benchfmu_noop_c.c"
C_IDENTIFIER = "BenchNoopC"
C_XML = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{C_IDENTIFIER}" guid="{{b3c40000-0000-4000-8000-000000000001}}"
                     description="no-op FMU in C for the benchmark: the FMI call floor"
                     generationTool="tests/bench_support/build_bench_fmus.py" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="{C_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def _stale(target, sources):
    return not target.exists() or any(s.stat().st_mtime > target.stat().st_mtime for s in sources)


def build_python(name, folder):
    """Build one pythonfmu benchmark FMU (call in a process where no FMU has run)."""
    from pythonfmu.builder import FmuBuilder

    script = PYTHON_FMUS[name]
    target = Path(folder) / f"{name}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"bench_{name}_") as stage:
        stage = Path(stage)
        shutil.copy2(script, stage / script.name)
        shutil.copy2(BASE, stage / BASE.name)
        built = FmuBuilder.build_FMU(stage / script.name, dest=stage / target.name, project_files=[stage / BASE.name])
        shutil.copyfile(built, target)
    for module in (script.stem, BASE.stem):
        sys.modules.pop(module, None)
    return target


def build_c(folder):
    """Compile the C no-op FMU; None without a C compiler."""
    import fmpy

    compiler = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if compiler is None or fmpy.platform != "linux64":
        return None
    target = Path(folder) / "noop_c.fmu"
    with tempfile.TemporaryDirectory(prefix="bench_noop_c_") as stage:
        library = Path(stage) / f"{C_IDENTIFIER}.so"
        subprocess.run([compiler, "-shared", "-fPIC", "-O2", "-I", str(Path(fmpy.__file__).parent / "c-code"),
                        "-I", str(HERE.parent), "-o", str(library), str(C_SOURCE)], check=True, capture_output=True)
        with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", C_XML)
            zf.write(library, f"binaries/{fmpy.platform}/{library.name}")
    return target


def ensure_built(folder=DEFAULT_FOLDER):
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {name: folder / f"{name}.fmu" for name in PYTHON_FMUS}
    todo = [n for n, script in PYTHON_FMUS.items() if _stale(paths[n], [script, BASE])]
    if todo:
        done = subprocess.run([sys.executable, str(Path(__file__).resolve()), str(folder), *todo],
                              capture_output=True, text=True, timeout=300)
        if done.returncode != 0:
            raise RuntimeError(f"building the benchmark FMUs {todo} failed:\n{done.stderr.strip()}")
    target = folder / "noop_c.fmu"
    paths["noop_c"] = build_c(folder) if _stale(target, [C_SOURCE, Path(__file__).resolve()]) else target
    return paths


if __name__ == "__main__":
    for fmu_name in sys.argv[2:] or PYTHON_FMUS:
        print(build_python(fmu_name, sys.argv[1]))
