"""Build the native plant FMUs: C code compiled with the system C compiler, no Python inside.

The model (fmus/native_plant/arm_plant.c) and its FMI 2.0 glue (fmi2_glue.c) are compiled
against the FMI 2.0 headers that fmpy ships (fmpy/c-code) into one shared library that serves
both co-simulation and model exchange, as OpenModelica and Dymola exports do.  The
modelDescription.xml is generated here from one variable table; the archive also carries the
C sources under sources/, as exporters do.

Two FMUs come from the same code:
  native_plant      the Python plant's variables, value references, units and parameters
  native_plant_deg  the same model "exported by another tool": other variable names and the
                    angles in degrees (compiled with ANGLE_SCALE = 180/pi), to show the
                    name mapping and unit conversion of a system description
"""
import hashlib
import math
import uuid
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from . import toolchain
from .shared import fmi_xml

SOURCE_DIR = Path(__file__).resolve().parent / "native_plant"
C_SOURCES = ["arm_plant.c", "fmi2_glue.c"]
HEADERS = ["arm_plant.h"]
CFLAGS = ["-O2", "-std=c99", "-ffp-contract=off", "-Wall", "-Wextra"]


#: name -> (modelIdentifier, degrees?, variable renaming)
NATIVE = {
    "native_plant": ("NativeArmPlant", False, {}),
    "native_plant_deg": ("ExportedArmPlant", True, {"tau": "torque", "q": "phi", "dq": "w", "tau_f": "frictionTorque",
                                                    "q0": "phi_start", "dq0": "w_start"}),
}

DEG = {"rad": "deg", "rad/s": "deg/s", "rad/s2": "deg/s2"}
DEG_FACTOR = math.pi / 180.0
#: Our units, and the degree units of native_plant_deg: deg = (pi/180) rad.
UNITS = {**fmi_xml.UNITS, **{deg: {**fmi_xml.UNITS[rad], "factor": DEG_FACTOR} for rad, deg in DEG.items()}}


def _variables():
    """(name, vr, type, causality, variability, start, unit, description) in value-reference order.

    Names, value references, units and start values are those of the Python plant; the
    model-exchange derivatives der(q[i]), der(dq[i]) are added as local variables.
    """
    rows = []
    vec = lambda base, vr, caus, var, start, unit, text: [
        (f"{base}[{i + 1}]", vr + i, "Real", caus, var, start[i] if start else None, unit, f"{text}, joint {i + 1}")
        for i in range(2)]
    rows += vec("tau", 0, "input", "continuous", [0.0, 0.0], "N.m", "applied joint torque")
    rows += vec("q", 2, "output", "continuous", None, "rad", "joint angle")
    rows += vec("dq", 4, "output", "continuous", None, "rad/s", "joint angular velocity")
    rows += vec("tau_f", 6, "output", "continuous", None, "N.m",
                "friction torque acting on the joint at the end of the last step (f of eq. 2; -rho of eq. 31)")
    for k, (name, value, unit, text) in enumerate([
            ("m1", 0.5, "kg", "mass of link 1"), ("m2", 1.5, "kg", "mass of link 2"),
            ("l1", 1.0, "m", "length of link 1"), ("l2", 0.8, "m", "length of link 2"),
            ("J1", 5.0, "kg.m2", "moment of inertia of link 1"), ("J2", 5.0, "kg.m2", "moment of inertia of link 2"),
            ("g", 9.81, "m/s2", "acceleration due to gravity")]):
        rows.append((name, 8 + k, "Real", "parameter", "fixed", value, unit, text))
    rows += vec("eta_v", 15, "parameter", "fixed", [0.5, 0.5], "N.m.s/rad", "viscous friction coefficient (31)")
    rows += vec("mu_c", 17, "parameter", "fixed", [10.0, 10.0], "N.m",
                "Coulomb friction torque (31), also the break-away torque")
    rows += vec("q0", 19, "parameter", "fixed", [0.5, 0.5], "rad", "initial joint angle")
    rows += vec("dq0", 21, "parameter", "fixed", [0.0, 0.0], "rad/s", "initial joint angular velocity")
    rows.append(("n_substeps", 23, "Integer", "parameter", "fixed", 1, None, "RK4 sub-steps per communication step"))
    rows += vec("der(q)", 24, "local", "continuous", None, "rad/s", "joint angular velocity (state derivative)")
    rows += vec("der(dq)", 26, "local", "continuous", None, "rad/s2", "joint angular acceleration (state derivative)")
    return rows


def _renamed(name, renaming):
    """q[1] -> phi[1], der(q)[1] -> der(phi[1]) under the renaming {"q": "phi"}."""
    base, _, index = name.partition("[")
    index = "[" + index if index else ""
    if base.startswith("der("):
        inner = base[4:-1]
        return f"der({renaming.get(inner, inner)}{index})"
    return renaming.get(base, base) + index


def model_description(name, guid="{GUID}"):
    """The modelDescription.xml text of one native FMU."""
    model_id, degrees, renaming = NATIVE[name]
    rows = []
    for (vname, vr, vtype, caus, var, start, unit, text) in _variables():
        if degrees and unit in DEG:
            unit = DEG[unit]
            start = start / DEG_FACTOR if start is not None else None
        rows.append((_renamed(vname, renaming), vr, vtype, caus, var, start, unit, text))
    index = {r[0]: i + 1 for i, r in enumerate(rows)}
    n = lambda base, i: index[_renamed(f"{base}[{i}]", renaming)]
    d = lambda base, i: index[_renamed(f"der({base})[{i}]", renaming)]

    root = Element("fmiModelDescription", fmiVersion="2.0", modelName=model_id, guid=guid,
                   description="2-DOF manipulator with viscous and stick-slip Coulomb joint friction "
                               "(Guo et al., Section 5), native C" + (", angles in degrees" if degrees else ""),
                   author="NDO-NTSMC FMU project", license="MIT", generationTool="fmus/build_native.py",
                   variableNamingConvention="structured", numberOfEventIndicators="2")
    for kind, extra in (("ModelExchange", {"completedIntegratorStepNotNeeded": "true"}),
                        ("CoSimulation", {"canHandleVariableCommunicationStepSize": "true",
                                          "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0"})):
        iface = SubElement(root, kind, modelIdentifier=model_id, canGetAndSetFMUstate="true",
                           canSerializeFMUstate="true", providesDirectionalDerivative="false", **extra)
        files = SubElement(iface, "SourceFiles")
        for src in C_SOURCES:
            SubElement(files, "File", name=src)
    root.append(fmi_xml.unit_definitions({r[6] for r in rows if r[6]}, UNITS))
    SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="10.0", stepSize="0.001")
    variables = SubElement(root, "ModelVariables")
    for (vname, vr, vtype, caus, var, start, unit, text) in rows:
        attrs = {"name": vname, "valueReference": str(vr), "description": text, "causality": caus,
                 "variability": var}
        if caus in ("output", "local"):
            attrs["initial"] = "calculated"
        sv = SubElement(variables, "ScalarVariable", attrs)
        tattrs = {}
        if start is not None:
            tattrs["start"] = repr(float(start)) if vtype == "Real" else str(start)
        if unit:
            tattrs["unit"] = unit
        if vname.startswith("der("):
            state = vname[4:-1]
            tattrs["derivative"] = str(index[state])
        SubElement(sv, vtype, tattrs)
    structure = SubElement(root, "ModelStructure")
    states = [n("q", 1), n("q", 2), n("dq", 1), n("dq", 2)]
    inputs = [n("tau", 1), n("tau", 2)]
    params = [i + 1 for i, r in enumerate(rows) if r[3] == "parameter"]
    dep = lambda xs: " ".join(map(str, sorted(xs)))
    outputs = SubElement(structure, "Outputs")
    for i in (1, 2):
        SubElement(outputs, "Unknown", index=str(n("q", i)), dependencies=dep([n("q", i)]))
    for i in (1, 2):
        SubElement(outputs, "Unknown", index=str(n("dq", i)), dependencies=dep([n("dq", i)]))
    for i in (1, 2):   # no input: friction of the modes and torque sampled at the last event/step
        SubElement(outputs, "Unknown", index=str(n("tau_f", i)), dependencies=dep(states))
    derivatives = SubElement(structure, "Derivatives")
    for i in (1, 2):
        SubElement(derivatives, "Unknown", index=str(d("q", i)), dependencies=dep([n("dq", i)]))
    for i in (1, 2):
        SubElement(derivatives, "Unknown", index=str(d("dq", i)), dependencies=dep(states + inputs))
    initial = SubElement(structure, "InitialUnknowns")
    unknowns = {n("q", i): [n("q0", i)] for i in (1, 2)}
    unknowns.update({n("dq", i): [n("dq0", i)] for i in (1, 2)})
    unknowns.update({n("tau_f", i): [n("dq0", i), n("eta_v", i), n("mu_c", i)] for i in (1, 2)})
    unknowns.update({d("q", i): [n("dq0", i)] for i in (1, 2)})
    unknowns.update({d("dq", i): params + inputs for i in (1, 2)})
    for k in sorted(unknowns):
        SubElement(initial, "Unknown", index=str(k), dependencies=dep(unknowns[k]))
    indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="unicode") + "\n"


def sources():
    """Files whose change makes a native FMU stale."""
    return [SOURCE_DIR / f for f in C_SOURCES + HEADERS] + [Path(__file__).resolve(), Path(fmi_xml.__file__)]


def build(name, target):
    """Compile the native FMU ``name`` into the file ``target``; return ``target``."""
    model_id, degrees, _ = NATIVE[name]
    files = {f: SOURCE_DIR / f for f in C_SOURCES + HEADERS}
    digest = hashlib.sha256(model_description(name).encode())
    for path in files.values():
        digest.update(path.read_bytes())
    guid = "{" + str(uuid.UUID(digest.hexdigest()[:32])) + "}"
    headers = toolchain.fmi_headers()
    files.update({f: headers / f for f in toolchain.FMI_HEADERS})
    files["fmu_config.h"] = ("/* Generated by fmus/build_native.py for this FMU. */\n"
                             f'#define MODEL_GUID "{guid}"\n'
                             f'#define ANGLE_SCALE {repr(180.0 / math.pi) if degrees else "1.0"}\n')
    return toolchain.build_c_fmu(target, model_id, model_description(name, guid), files, flags=CFLAGS, libs=["-lm"],
                                 ship_sources=True)
