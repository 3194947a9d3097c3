"""The C host (tests/fmu_host.c): compile it, write its plan for the paper loop, run it.

The plan is written from paper.json (read by cosim.description.config, which merges an extending
description such as examples/paper_fmi3.json over it) and the FMUs' model descriptions (read with fmpy)
alone: vector names are expanded to their elements and the host does its own Gauss-Seidel stepping, so
nothing of our master's run takes part.  Used by tests/test_c_host.py and benchmarks/c_host.py.
"""
import itertools
import subprocess
from pathlib import Path

from fmpy import extract, read_model_description

from cosim.description import config
from fmus import toolchain
from fmus.build import ensure_built

ROOT = Path(__file__).resolve().parent.parent.parent
SOURCE = ROOT / "tests" / "fmu_host.c"
#: The paper loop's Gauss-Seidel order (docs/fmus.md, "Wiring"): the plant has no feedthrough.
ORDER = ["plant", "observer", "trajectory", "controller"]


def build_host(folder):
    """Compile the C host into ``folder``; its path, or None without a C compiler."""
    if toolchain.compiler() is None:
        return None
    exe = Path(folder) / "fmu_host"
    subprocess.run([toolchain.compiler(), "-std=c99", "-O2", "-Wall", "-I", str(toolchain.fmi_headers()),
                    str(SOURCE), "-o", str(exe), "-ldl", "-lpthread"], check=True)
    return exe


def extract_fmus(names, folder):
    """{name: (unzip dir, model description)} of our FMUs ``names`` (built if stale), extracted into ``folder``."""
    paths = ensure_built(names)
    return {n: (Path(extract(str(paths[n]), unzipdir=str(Path(folder) / n))), read_model_description(str(paths[n])))
            for n in names}


def paper_variant(variant, study="paper.json"):
    """The ``study``'s variant as (components, {component: {parameter: value}}, connections, order)."""
    data = config.load(ROOT / study).data
    change = data["variants"][variant]
    components = [c for c in data["components"] if c not in change.get("remove", [])]
    parameters = {c: {**data["components"][c]["parameters"], **change.get("parameters", {}).get(c, {})}
                  for c in components}
    connections = [(c["from"], c["to"]) for c in data["connections"]
                   if c["from"].split(".")[0] in components and c["to"].split(".")[0] in components]
    return components, parameters, connections, [c for c in ORDER if c in components]


def _elements(md, name):
    """The scalars that ``name`` stands for, as (variable, element name, element's place in the variable)
    in order: itself, or name[1], name[2], ... (FMI 2.0 variables, or the elements of an FMI 3.0 array,
    which share its variable, row-major), or the one element ``name`` of an FMI 3.0 array."""
    variables = {v.name: v for v in md.modelVariables}
    array = variables.get(name.split("[")[0])
    if array is not None and array.dimensions:
        shape = [range(1, int(d.start) + 1) for d in array.dimensions]
        every = [(array, f"{array.name}[{','.join(map(str, i))}]", k) for k, i in enumerate(itertools.product(*shape))]
        return every if name == array.name else [e for e in every if e[1] == name.replace(" ", "")]
    if name in variables:
        return [(variables[name], name, 0)]
    found = [v for v in md.modelVariables if v.name.startswith(name + "[")]
    return [(v, v.name, 0) for v in sorted(found, key=lambda v: [int(i) for i in v.name[len(name) + 1:-1].split(",")])]


def _flat(name, value):
    if not isinstance(value, list):
        return [(name, value)]
    if value and isinstance(value[0], list):
        return [(f"{name}[{i + 1},{j + 1}]", x) for i, row in enumerate(value) for j, x in enumerate(row)]
    return [(f"{name}[{i + 1}]", x) for i, x in enumerate(value)]


def platform(md):
    """The binaries/ folder of the FMU's Linux binary (FMI 2.0 or 3.0)."""
    return "x86_64-linux" if md.fmiVersion.startswith("3") else "linux64"


def write_plan(path, variant, extracted, stop, step=1e-3, binary=None, study="paper.json"):
    """The plan of the ``study``'s ``variant`` for 0..``stop``: ``extracted`` maps each component to the
    (unzip dir, model description) of its FMU (FMI 2.0 or 3.0); ``binary(unzip dir, model description)``
    picks the library to load (default: the FMU's binaries/<platform>/<modelIdentifier>.so)."""
    components, parameters, connections, order = paper_variant(variant, study)
    binary = binary or (lambda d, md: d / "binaries" / platform(md) / f"{md.coSimulation.modelIdentifier}.so")
    lines = []
    for c in components:
        d, md = extracted[c]
        lines.append(f"fmu {c} {d} {binary(d, md)} {md.guid}{' 3' if md.fmiVersion.startswith('3') else ''}")
        for name, value in (p for k, v in parameters[c].items() for p in _flat(k, v)):
            ((v, _, _),) = _elements(md, name)
            kind = "int" if v.type in ("Integer", "Int32") else "real"
            lines.append(f"set {c} {kind} {v.valueReference} {float(value)!r}")
        lines += [f"out {c} {v.valueReference} {c}.{element}" for output in md.modelVariables
                  if output.causality == "output" for v, element, _ in _elements(md, output.name)]
    for source, target in connections:
        (a, x), (b, y) = source.split(".", 1), target.split(".", 1)
        for (s, _, k), (t, _, _) in zip(_elements(extracted[a][1], x), _elements(extracted[b][1], y), strict=True):
            lines.append(f"in {b} {t.valueReference} {a} {s.valueReference} {k}")
    lines += [f"order {' '.join(order)}", f"run 0.0 {stop!r} {step!r}"]
    Path(path).write_text("\n".join(lines) + "\n")
    return path


def run(host, plan, *options, env=None, timeout=120):
    """Run the C host on ``plan``; ``env`` is the whole environment (default: an empty one, as ``env -i``)."""
    return subprocess.run([str(host), str(plan), *options], capture_output=True, text=True,
                          env={} if env is None else env, timeout=timeout)


def rows(stdout):
    """The host's CSV output as (columns, rows of floats)."""
    lines = stdout.splitlines()
    return lines[0].split(","), [[float(x) for x in line.split(",")] for line in lines[1:]]
