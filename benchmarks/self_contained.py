"""Section "self-contained FMUs": what the Python runtime inside each pythonfmu FMU costs
(fmus/pyloader/runtime.py).  The FMUs as fmus.build makes them (self-contained) against the same FMUs
without resources/python, which is what ``--no-runtime`` builds (their loader then starts the building
Python): the FMU file's size and its size unpacked, fmpy's extraction of the four, the time from the
C host's first dlopen to the end of the first FMU's instantiate call (where the interpreter starts) and to
all four instantiated and initialized, each in a fresh C host process in an empty environment, and the
step cost of the C host's loop.  FMI 2.0 and 3.0 blocks."""
import re
import shutil
from pathlib import Path

from fmpy import extract, read_model_description

from fmus.build import FMI3, ensure_built
from fmus.pyloader import runtime
from tests.support import c_host

from .c_host import host_in
from .timing import Section, Timing, timed, us

BLOCKS = ["trajectory", "plant", "observer", "controller"]
START = re.compile(r"dlopen to instantiated: first FMU wall ([\d.]+) s, cpu ([\d.]+) s; all (\d+) FMUs "
                   r"\(and their start values\) wall ([\d.]+) s, cpu ([\d.]+) s")
LOOP = re.compile(r"step loop: (\d+) steps x (\d+) FMUs, wall ([\d.]+) s, cpu ([\d.]+) s")


def unpacked(folder):
    return sum(p.stat().st_size for p in Path(folder).rglob("*") if p.is_file())


def host_times(host, plan):
    """(first FMU instantiated, all instantiated, step loop): Timings of one fresh C host run."""
    def go():
        done = c_host.run(host, plan, "--time", "--print", "none", timeout=3600)
        start, loop = START.search(done.stderr), LOOP.search(done.stderr)
        if done.returncode != 0 or not start or not loop:
            raise SystemExit(f"benchmarks: the C host failed:\n{done.stderr[-2000:]}")
        return [Timing(float(start[1]), float(start[2])), Timing(float(start[4]), float(start[5])),
                Timing(float(loop[3]), float(loop[4]))]
    return go


def measure(args, runs, tmp, summary):
    variant = next(iter(runs))
    host = host_in(tmp)
    if host is None:
        Section("self-contained FMUs").line("skipped: no C compiler to build tests/fmu_host.c")
        return
    for fmi, suffix, study in ((2, "", "paper.json"), (3, FMI3, "examples/paper_fmi3.json")):
        s = Section(f"self-contained FMUs, FMI {fmi}.0 blocks: {variant}, {args.stop:g} s, C host (env -i)")
        paths = ensure_built([b + suffix for b in BLOCKS])
        if not all(runtime.bundled(p) for p in paths.values()):
            s.line("skipped: the FMUs carry no runtime (this Python cannot be bundled)")
            continue
        kinds = {"self-contained": paths,
                 "without runtime": {n: runtime.without(p, tmp / f"bare_{n}.fmu") for n, p in paths.items()}}
        plans, sizes = {}, {}
        for kind, files in kinds.items():
            folder = tmp / f"self_contained_{fmi}_{kind.replace(' ', '_')}"
            extraction = Timing()
            for _ in range(args.repeat):
                shutil.rmtree(folder, ignore_errors=True)
                extraction.keep_best(timed(lambda into, fmus: [extract(str(p), unzipdir=str(into / n))
                                                               for n, p in fmus.items()], folder, files))
            found = {n[:len(n) - len(suffix)]: (folder / n, read_model_description(str(p)))
                     for n, p in files.items()}
            plans[kind] = c_host.write_plan(tmp / f"self_contained_{fmi}_{kind[0]}.plan", variant, found, args.stop,
                                            study=study)
            sizes[kind] = ([p.stat().st_size for p in files.values()], [unpacked(folder / n) for n in files],
                           extraction)
        timings = {kind: [Timing(), Timing(), Timing()] for kind in kinds}
        for _ in range(args.repeat):                     # interleaved, the best of each part kept
            for kind in kinds:
                for best, new in zip(timings[kind], host_times(host, plans[kind])()):
                    best.keep_best(new)
        n_steps = round(args.stop / 1e-3)
        s.line(f"{'':18s} {'FMU file [MB]':>14s} {'unpacked [MB]':>14s} {'extract 4 [ms]':>15s} "
               f"{'1st instantiated [ms]':>22s} {'all 4 [ms]':>11s} {'step [us/FMU]':>14s}   (wall / CPU)")
        for kind in kinds:
            files, folders, extraction = sizes[kind]
            first, every, loop = timings[kind]
            s.line(f"{kind:18s} {min(files) / 1e6:6.2f}-{max(files) / 1e6:5.2f}  {min(folders) / 1e6:6.2f}-"
                   f"{max(folders) / 1e6:5.2f}  {1e3 * extraction.wall:6.1f}/{1e3 * extraction.cpu:6.1f}  "
                   f"{1e3 * first.wall:10.1f}/{1e3 * first.cpu:7.1f}  {1e3 * every.wall:5.1f}/{1e3 * every.cpu:5.1f}  "
                   f"{us(loop.wall, n_steps * 4):6.2f}/{us(loop.cpu, n_steps * 4):6.2f}")
        r = timings["self-contained"][2] / timings["without runtime"][2]
        s.line(f"step cost self-contained / without = {r.wall:.2f} (CPU {r.cpu:.2f}); each row a fresh C host "
               f"process, best of {args.repeat}")
        summary[f"self_contained_fmi{fmi}"] = {k: [max(sizes[k][0]), timings[k]] for k in kinds}
        for kind in kinds:
            shutil.rmtree(tmp / f"self_contained_{fmi}_{kind.replace(' ', '_')}", ignore_errors=True)

