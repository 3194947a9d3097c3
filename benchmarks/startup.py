"""Section "start-up": what a run costs before and around its steps (issues 22 and 26).

fresh processes  each a fresh process on the pinned core, timed from outside, best of --repeat, interleaved:
                 the bare interpreter, ``import fmpy``, fmpy's FMI modules alone (a copy of fmpy whose
                 ``__init__`` stops before its tail imports model_description, simulation and util, with
                 attrs and numpy: what a master built on fmpy would need of it), ``import cosim.master``
                 (our modules, no run), our start-up (``python -m cosim.master paper.json
                 -v NDO-NTSMC --algorithm jacobi --no-figures --stop 0.001``: load, one step, CSV, metrics)
                 against libcosim's (the variant's SSP export, one step), and a one-FMU run
                 (``python -m cosim.master build/native_plant.fmu``) against ``fmpy simulate`` on the same
                 FMU and settings, both writing their CSV; every child runs without
                 PYTHONDONTWRITEBYTECODE (a user's default writes bytecode) and once, unmeasured, before
                 the repeats (process.child_env, process.warm_up)
imports          ``python -X importtime`` of our start-up, each module's own time given to the part it
                 belongs to (the nearest module above it in the import tree that names a part): the
                 interpreter's site (.pth files), numpy, fmpy (with lxml and attrs), jsonschema,
                 importlib.metadata, cosim, the paper's analysis, the FMU provider (fmus), the FMUs' own
                 Python (pythonfmu and their resources), the rest
the rest         in this process, on the four paper FMUs: extraction into a temporary folder and from the
                 cache of extracted FMUs (cosim.fmi.fmu_cache), the reading of their model descriptions with and
                 without the remembered result (cosim.fmi.model_checks), the schema check of paper.json with and
                 without its remembered result (cosim.description.valid_cache), one scan of the installed entry
                 points
"""
import contextlib
import os
import shutil
import subprocess
import sys
import time
from importlib import metadata

from cosim.description import config, ssp_export
from cosim.fmi import loader, model_checks

from . import process
from .timing import ROOT, Section, best_of

PAPER = ["-m", "cosim.master", "paper.json", "-v", "NDO-NTSMC", "--algorithm", "jacobi", "--no-figures", "-q",
         "--stop", "0.001"]
ONE_FMU = "native_plant"          # built here if missing (a fresh clone has only the paper's FMUs)
ONE_FMU_STOP, ONE_FMU_STEP = 0.01, 0.001
TARGET = 0.30      # [s] issue 26


def fresh_processes(args, tmp, summary):
    from fmus.build import ensure_built

    one_fmu_file = ensure_built([ONE_FMU])[ONE_FMU]
    archive = None
    try:
        import libcosimpy  # noqa: F401
        archive = ssp_export.export(str(ROOT / "paper.json"), "NDO-NTSMC", str(tmp / "startup.ssp"), {"stop": 0.001})
    except ImportError:
        pass
    one_fmu = ["--stop", ONE_FMU_STOP, "--step", ONE_FMU_STEP]
    bare = _fmpy_without_its_tail(tmp)
    cases = {
        "python -c pass": ["-c", "pass"],
        "python -c 'import fmpy'": ["-c", "import fmpy"],
        "fmpy.fmi1/2/3 without its tail": ["-c", f"import sys; sys.path.insert(0, {str(bare)!r}); "
                                                 "import fmpy.fmi1, fmpy.fmi2, fmpy.fmi3"] if bare else None,
        "import cosim.master, no run": ["-c", "import cosim.master"],
        "ours: paper, --stop 0.001": [*PAPER, "-o", tmp / "startup"],
        "libcosim: its SSP, 1 step": ["-m", "benchmarks.timed_run", "libcosim", archive, 1_000_000, 1] if archive else None,
        "ours: one FMU": ["-m", "cosim.master", one_fmu_file, *one_fmu, "-q", "-o", tmp / "one_fmu"],
        "fmpy simulate: one FMU": ["-c", "import sys; from fmpy.cli import main; sys.argv[0] = 'fmpy'; main()", "simulate",
                                   one_fmu_file, "--stop-time", ONE_FMU_STOP, "--step-size", ONE_FMU_STEP,
                                   "--output-interval", ONE_FMU_STEP, "--output-file", tmp / "fmpy.csv"],
    }
    cases = {k: v for k, v in cases.items() if v is not None}
    s = Section("start-up: fresh processes, timed from outside")
    runs = [process._process(argv) for argv in cases.values()]
    process.warm_up(*runs)
    times = dict(zip(cases, best_of(args.repeat, *runs)))
    s.line(f"{'':30s} {'wall [s]':>9s} {'CPU [s]':>8s}")
    for name, t in times.items():
        s.line(f"{name:30s} {t.wall:9.3f} {t.cpu:8.3f}")
    ratios = {"ours / libcosim": ("ours: paper, --stop 0.001", "libcosim: its SSP, 1 step"),
              "ours / fmpy simulate, one FMU": ("ours: one FMU", "fmpy simulate: one FMU")}
    for label, (a, b) in ratios.items():
        if a in times and b in times:
            r = times[a] / times[b]
            s.line(f"{label:30s} {r.wall:9.2f} {r.cpu:8.2f}")
    s.line(f"ours: {' '.join(map(str, PAPER[2:]))} (target: <= {TARGET} s, issue 26); one FMU: "
           f"build/{ONE_FMU}.fmu, --stop {ONE_FMU_STOP} --step {ONE_FMU_STEP} (and fmpy's --output-interval),")
    s.line("both writing a CSV (issue 22: no slower than fmpy simulate); best of the repeats, interleaved;")
    s.line("fmpy's FMI modules alone: fmpy/__init__ without its last lines (model_description, simulation, util:")
    s.line("attrs, numpy), which every import of fmpy.fmi2 runs; a master on fmpy starts no faster than 'import fmpy'")
    summary["startup"] = times["ours: paper, --stop 0.001"]
    summary["one_fmu"] = times["ours: one FMU"] / times["fmpy simulate: one FMU"]


#: The first line of the tail of fmpy/__init__.py that imports its reader, simulation and utilities (and with
#: them attrs and numpy): the copy of fmpy that measures its FMI modules alone stops before it.
FMPY_TAIL = "from .model_description import read_model_description"


def _fmpy_without_its_tail(tmp):
    """A folder holding a copy of the installed fmpy (its files linked) whose ``__init__`` stops before FMPY_TAIL (None when
    fmpy's ``__init__`` has no such line: a version this measurement does not know)."""
    import fmpy

    source = os.path.dirname(fmpy.__file__)
    with open(os.path.join(source, "__init__.py"), encoding="utf-8") as f:
        text = f.read()
    if FMPY_TAIL not in text:
        return None
    folder = tmp / "fmpy_without_its_tail"
    (folder / "fmpy").mkdir(parents=True)
    for name in os.listdir(source):     # the rest of the package as it is installed (links)
        if name not in ("__init__.py", "__pycache__"):
            os.symlink(os.path.join(source, name), folder / "fmpy" / name)
    (folder / "fmpy" / "__init__.py").write_text(text[:text.index(FMPY_TAIL)], encoding="utf-8")
    return folder


def imports(args, tmp):
    """The import time of each part of our start-up (one run with -X importtime, after one warm-up run)."""
    def run():
        return subprocess.run([sys.executable, "-X", "importtime", *PAPER, "-o", tmp / "importtime"], cwd=ROOT,
                              capture_output=True, text=True, timeout=600,
                              env=process.child_env({"PYTHONPATH": str(ROOT)}))

    process.warm_up(run)    # it writes the bytecode
    done = run()
    if done.returncode != 0:
        raise SystemExit(f"benchmarks: the start-up run with -X importtime failed:\n{done.stderr[-2000:]}")
    parts = {}
    fmu_modules = _fmu_modules()
    for name, own in _own_times(done.stderr, lambda module: _part(module, fmu_modules)):
        parts[name] = parts.get(name, 0.0) + own
    s = Section("start-up: import time of each part (python -X importtime, one run)")
    total = sum(parts.values())
    for name, seconds in sorted(parts.items(), key=lambda kv: -kv[1]):
        s.line(f"{name:46s} {1e3 * seconds:7.1f} ms {100 * seconds / total:5.1f} %")
    s.line(f"{'all imports':46s} {1e3 * total:7.1f} ms")
    s.line("each module's own time, given to the nearest module above it that names a part (numpy imported by")
    s.line("fmpy counts as numpy, lxml as fmpy); both processes of a run (the supervisor and the run's own)")


PARTS = (("site", "the interpreter's site (.pth files)"), ("numpy", "numpy"), ("fmpy", "fmpy (lxml, attrs)"),
         ("jsonschema", "jsonschema (referencing)"), ("importlib.metadata", "importlib.metadata"),
         ("cosim", "cosim (the standard library it imports)"), ("paper_analysis", "the paper's analysis"),
         ("fmus", "the FMU provider (fmus: is each FMU built?)"))


def _part(module, fmu_modules):
    """The part of the start-up that ``module`` names, or None."""
    if module.split(".")[0] in fmu_modules:
        return "the FMUs' Python (pythonfmu, their resources)"
    for prefix, name in PARTS:
        if module == prefix or module.startswith(prefix + "."):
            return name
    return None


def _fmu_modules():
    """The top-level module names of the paper FMUs' Python (their resources folders) and pythonfmu."""
    names = {"pythonfmu"}
    for path in _paper_fmus():
        resources = loader.safe_extract(path, cached=True) / "resources"
        names |= {p.stem if p.suffix == ".py" else p.name for p in resources.iterdir() if p.name != "__pycache__"}
    return names


REST = "the rest (runpy, argparse, ...)"


def _own_times(stderr, part_of):
    """(part, own time [s]) of every module in ``-X importtime`` output, each given to the part of the
    nearest module above it (itself included) that has one (``part_of(name)``, None for none).  A module
    is printed after the modules it imported, which are one level deeper."""
    found, pending = [], []      # pending: (depth, own times not given to a part yet) of modules read
    for line in stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        own_cell, _, name_cell = line.split("|", 2)
        depth = (len(name_cell) - len(name_cell.lstrip(" ")) - 1) // 2
        children = [p for p in pending if p[0] > depth]
        pending = [p for p in pending if p[0] <= depth]
        unresolved = [int(own_cell.split(":")[1]) * 1e-6] + [t for c in children for t in c[1]]
        part = part_of(name_cell.strip())
        if part is None:
            pending.append((depth, unresolved))
        else:
            found += [(part, t) for t in unresolved]
            pending.append((depth, []))
    return found + [(REST, t) for p in pending for t in p[1]]


def the_rest(args, tmp):
    """Extraction with and without the cache, the schema check with and without its remembered result,
    one entry-point scan: in this process, best of --repeat."""
    s = Section("start-up: the rest, in this process (best of the repeats)")
    fmus = _paper_fmus()
    xmls = {p: loader.safe_extract(p, cached=True) / "modelDescription.xml" for p in fmus}
    rows = {"extract the 4 paper FMUs into a temporary folder": lambda: [shutil.rmtree(loader.safe_extract(p))
                                                                        for p in fmus],
            "the same from the cache of extracted FMUs": lambda: [loader.safe_extract(p, cached=True) for p in fmus],
            "read their model descriptions (fmpy, its XML Schema)": lambda: _read_models(xmls, False),
            "the same, read before": lambda: _read_models(xmls, True),
            "check paper.json against its schema": lambda: _check(False),
            "the same, found valid before": lambda: _check(True),
            "scan the installed entry points": lambda: metadata.entry_points()}
    for name, work in rows.items():
        best = min(_seconds(work) for _ in range(max(args.repeat, 3)))
        s.line(f"{name:52s} {1e3 * best:7.1f} ms")
    s.line("a run does the second of each pair, and the scan only where the installed plug-ins changed")
    s.line("(cosim.fmi.entry_points); removing the temporary folders at exit is part of the first; the first")
    s.line("reading of model descriptions in a process also imports lxml (in this one: imported before)")


def _check(remembered):
    data = config.read_json(ROOT / "paper.json", "system description")[0]
    with _remembered(remembered):
        assert config.schema_problems(data, config.system_schema()) == []


def _read_models(xmls, remembered):
    with _remembered(remembered):
        for path, xml in xmls.items():
            assert model_checks.read(path, xml)[1] == []


@contextlib.contextmanager
def _remembered(on):
    """The remembered results of checks (COSIM_VALID_CACHE) used or not."""
    env = os.environ.get("COSIM_VALID_CACHE")
    os.environ["COSIM_VALID_CACHE"] = "on" if on else "off"
    try:
        yield
    finally:
        if env is None:
            del os.environ["COSIM_VALID_CACHE"]
        else:
            os.environ["COSIM_VALID_CACHE"] = env


def _seconds(work):
    t0 = time.perf_counter()
    work()
    return time.perf_counter() - t0


def _paper_fmus():
    """The paths of the paper's FMUs (built if needed)."""
    system = config.load(ROOT / "paper.json").system("NDO-NTSMC")
    return sorted({f.path for f in loader.load_fmus(system).values()})


def measure(args, tmp, summary):
    if "startup" in args.skip:
        return
    fresh_processes(args, tmp, summary)
    imports(args, tmp)
    the_rest(args, tmp)
