"""Our FMUs as fmi-cross-check packages: ``python -m fmus.crosscheck --dest DIR [--stop S]``.

Writes, for every FMU of fmus.build (FMI 2.0 and the FMI 3.0 builds):

    DIR/fmus/2.0/cs/linux64/<tool>/<version>/<Model>/        (FMI 3.0: fmus/3.0/cs/x86_64-linux/...)
        <Model>.fmu  <Model>_ref.csv  <Model>_ref.opt  <Model>_in.csv (FMUs with inputs)  ReadMe.txt

<tool>/<version> is this project's distribution and version; <Model> the FMU's modelName.  The input is
what the block received in the paper loop (paper.json, NDO-NTSMC; the native plant in
examples/native_plant.json, the FMI 3.0 blocks in examples/paper_fmi3.json), recorded by our master; the
reference is our master driving the FMU alone from that input (cosim.simulate, one FMU with an input
table), at the paper's step, with the FMU's own start values.  Columns are the FMU's own names
(``q[1]``, not ``plant.q[1]``); an FMI 3.0 array is one column, its elements separated by spaces, as
fmusim reads and writes it.  Values are written with repr (round-trip); fmusim prints %.16g.
"""
import argparse
import shutil
import sys
from importlib import metadata
from pathlib import Path

from . import build

ROOT = Path(__file__).resolve().parent.parent
VARIANT = "NDO-NTSMC"
STEP = 1e-3
REL_TOL = 1e-6                 # the cross-check's usual RelTol; our co-simulation FMUs step by their own rule
#: FMU -> (the paper loop it runs in, its component there)
LOOPS = {**{n: ("paper.json", n) for n in build.PYTHON_FMUS},
         "native_plant": ("examples/native_plant.json", "plant"),
         **{n + build.FMI3: ("examples/paper_fmi3.json", n) for n in build.PYTHON_FMUS}}
PLATFORM = {2: "linux64", 3: "x86_64-linux"}
TOOL = "ndo-ntsmc-fmus"


def tool_version():
    try:
        return metadata.version(TOOL)
    except metadata.PackageNotFoundError:
        return "0"


def ports(path):
    """(fmi version, model name, inputs, outputs) of an FMU; a port is (name, element names)."""
    from fmpy import read_model_description

    md = read_model_description(str(path))
    version = 3 if md.fmiVersion.startswith("3") else 2

    def elements(v):
        sizes = [int(d.start) for d in getattr(v, "dimensions", None) or []]
        return [v.name] if not sizes else [f"{v.name}[{i}]" for i in range(1, sizes[0] + 1)]

    by = {c: [(v.name, elements(v)) for v in md.modelVariables if v.causality == c] for c in ("input", "output")}
    return version, md.modelName, by["input"], by["output"]


def _cell(values):
    return " ".join(repr(float(x)) for x in values)


def write_table(path, time, columns):
    """A CSV with quoted names, as fmusim writes: columns is [(name, [element arrays])]."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(f'"{n}"' for n in ["time", *(name for name, _ in columns)]) + "\n")
        for k, t in enumerate(time):
            f.write(",".join([repr(float(t)), *(_cell(a[k] for a in arrays) for _, arrays in columns)]) + "\n")


def package(name, dest, stop, loops_cache):
    """Write one FMU's cross-check folder; return it."""
    import cosim

    path = build.ensure_built([name])[name]
    version, model, inputs, outputs = ports(path)
    folder = Path(dest, "fmus", f"{version}.0", "cs", PLATFORM[version], TOOL, tool_version(), model)
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(path, folder / f"{model}.fmu")
    table = None
    if inputs:
        description, component = LOOPS[name]
        key = (description, stop)
        if key not in loops_cache:
            loops_cache[key] = cosim.simulate(ROOT / description, variant=VARIANT, stop=stop,
                                              record=sorted({f"{c}.{p}" for n, (d, c) in LOOPS.items()
                                                             if d == description for p in _input_bases(n)}))
        loop = loops_cache[key]
        table = {"time": loop["time"]}
        table.update({e: loop[f"{component}.{e}"] for _, els in inputs for e in els})
        write_table(folder / f"{model}_in.csv", loop["time"], [(n, [table[e] for e in els]) for n, els in inputs])
    rows = cosim.simulate(path, stop=stop, step=STEP, inputs=_structured(table) if table else None)
    write_table(folder / f"{model}_ref.csv", rows["time"], [(n, [rows[e] for e in els]) for n, els in outputs])
    (folder / f"{model}_ref.opt").write_text(f"StartTime, 0.0\nStopTime, {stop!r}\nStepSize, {STEP!r}\n"
                                            f"RelTol, {REL_TOL!r}\n", encoding="utf-8")
    (folder / "ReadMe.txt").write_text(
        f"{model} (FMI {version}.0 co-simulation, {PLATFORM[version]}), exported by {TOOL} {tool_version()}.\n"
        f"{model}_in.csv: " + ("what the block received in the paper loop (" + LOOPS[name][0] + f", {VARIANT})"
                               if inputs else "none (the FMU has no inputs)") +
        f"; {model}_ref.csv: the FMU run alone from it by our master (python -m cosim.master {model}.fmu "
        f"--input {model}_in.csv), step {STEP!r} s, the FMU's own start values.\n"
        + _needs(path) + "; see docs/fmus.md of the project.\n", encoding="utf-8")
    return folder


def _needs(path):
    """What the FMU ``path`` needs on the importing machine (its model description says the floor)."""
    from .pyloader import runtime

    if Path(path).stem in build.build_native.NATIVE:
        return "The FMU is C only and needs no Python"
    if runtime.bundled(path):
        return ("The FMU carries its Python (CPython " + runtime.VERSION + ", resources/python) and needs none on the "
                "importing machine (needsExecutionTool=\"false\"; the floor, glibc and libstdc++, is in its description)")
    return (f"The FMU needs CPython {runtime.VERSION} with a shared libpython on the importing machine "
            "(needsExecutionTool=\"true\")")


def _input_bases(name):
    _, _, inputs, _ = ports(build.ensure_built([name])[name])
    return [e for _, els in inputs for e in els]


def _structured(table):
    import numpy as np

    names = list(table)
    return np.array(list(zip(*(table[n] for n in names))), dtype=[(n, float) for n in names])


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m fmus.crosscheck", description=__doc__.splitlines()[0])
    parser.add_argument("--dest", required=True, help="the folder to write the packages into")
    parser.add_argument("--stop", type=float, default=10.0, help="stop time [s] (default: the paper's 10 s)")
    parser.add_argument("names", nargs="*", choices=[[], *LOOPS], metavar="NAME", help=f"FMUs {list(LOOPS)}")
    args = parser.parse_args(argv)
    cache = {}
    try:
        for name in args.names or LOOPS:
            print(package(name, args.dest, args.stop, cache))
    except build.BuildError as exc:
        print(f"fmus.crosscheck: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"fmus.crosscheck: cannot write {args.dest}: {exc.strerror or exc} ({exc.filename or args.dest}); "
              f"give --dest a writable folder with free space", file=sys.stderr)
        return 5
    return 0


if __name__ == "__main__":
    sys.exit(main())
