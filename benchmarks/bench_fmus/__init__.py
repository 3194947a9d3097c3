"""The benchmark's own FMUs: a no-op FMU (pythonfmu and C) and a small lag, built into a folder
(default build/bench/) when missing or stale.

``ensure_built(folder) -> {name: path}``: "noop" and "lag" are pythonfmu FMUs, "noop_c" is
compiled with the system C compiler and is left out (None) where there is none; fmus.toolchain
builds them.  The C FMU takes its unsupported FMI functions from tests/fmi2_stubs.h.
"""
from pathlib import Path

from fmus import toolchain
from fmus.shared import fmi_xml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
DEFAULT_FOLDER = ROOT / "build" / "bench"
#: Bundled into every pythonfmu benchmark FMU beside its script: module name -> file.
BUNDLE = {"benchfmu_base.py": HERE / "benchfmu_base.py",
          "benchfmu_fmi_xml.py": Path(fmi_xml.__file__)}
PYTHON_FMUS = {"noop": HERE / "benchfmu_noop.py", "lag": HERE / "benchfmu_lag.py"}
C_SOURCE = HERE / "benchfmu_noop_c.c"
C_IDENTIFIER = "BenchNoopC"
C_XML = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{C_IDENTIFIER}" guid="{{b3c40000-0000-4000-8000-000000000001}}"
                     description="no-op FMU in C for the benchmark: the FMI call floor"
                     generationTool="benchmarks/bench_fmus" variableNamingConvention="flat">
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


def ensure_built(folder=DEFAULT_FOLDER):
    """{name: path} of the benchmark FMUs in ``folder``, each built when missing or stale."""
    folder = Path(folder)
    paths = {name: folder / f"{name}.fmu" for name in [*PYTHON_FMUS, "noop_c"]}
    toolchain.build_pythonfmus([toolchain.PythonFmu(script, paths[name], BUNDLE, state=False)
                                for name, script in PYTHON_FMUS.items()
                                if toolchain.stale(paths[name], [script, *BUNDLE.values(), *toolchain.PYTHONFMU_SOURCES])])
    if toolchain.compiler() is None:
        paths["noop_c"] = None
    elif toolchain.stale(paths["noop_c"], [C_SOURCE, ROOT / "tests" / "fmi2_stubs.h", Path(__file__).resolve()]):
        toolchain.build_c_fmu(paths["noop_c"], C_IDENTIFIER, C_XML, {C_SOURCE.name: C_SOURCE}, include=[ROOT / "tests"],
                              flags=["-O2"])
    return paths
