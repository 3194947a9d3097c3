"""Section "paper study": every variant of the study, co-simulated with CSV recording by the compiled
step loop and by the Python step loop (before issue 16), against the same equations in one Python
loop (inprocess_paper.py); all three must write the same CSV, byte for byte."""
from pathlib import Path

from cosim.description import config
from cosim.run import execution, step_loop

from . import inprocess_paper
from .timing import Section, Timing, best_of, pc, recorded, timed, us


def measure(args, tmp, summary):
    """Time each variant; return {variant: (prepared run, its co-simulation Timing)} for later sections."""
    s = Section(f"paper study: {Path(args.config).name}, every variant, stop {args.stop:g} s, "
                f"default step, CSV recording")
    study = config.load(args.config)
    s.line(f"{'run':12s} {'steps':>6s} {'load':>6s} {'co-sim':>7s} {'us/step':>8s} {'in-process':>10s} "
           f"{'ratio':>6s} {'ratio CPU':>9s} {'Python loop':>11s} {'ratio':>6s}  results")
    total = {"cosim": Timing(0, 0), "inprocess": Timing(0, 0), "python": Timing(0, 0), "load": 0.0, "steps": 0}
    runs = {}
    for variant in study.variant_names:
        system = study.system(variant, {"stop": args.stop})
        t0 = pc()
        run = execution.Run(system)
        load = pc() - t0
        ours_csv, loop_csv = tmp / f"{variant}.csv", tmp / f"{variant}.inprocess.csv"
        python_csv = tmp / f"{variant}.python.csv"

        def in_process():
            with open(loop_csv, "w", newline="", encoding="utf-8") as out:
                return timed(inprocess_paper.run, run, out)

        def python_loop():
            with step_loop.python_loop():
                return recorded(run, python_csv)()

        t_cosim, t_python, t_loop = best_of(args.repeat, recorded(run, ours_csv), python_loop, in_process)
        same = len({ours_csv.read_bytes(), loop_csv.read_bytes(), python_csv.read_bytes()}) == 1
        n = system.experiment.n_steps
        r = t_cosim / t_loop
        s.line(f"{variant:12s} {n:6d} {load:6.3f} {t_cosim.wall:7.3f} {us(t_cosim.wall, n):8.1f} "
               f"{t_loop.wall:10.3f} {r.wall:6.2f} {r.cpu:9.2f} {t_python.wall:11.3f} {(t_python / t_loop).wall:6.2f}"
               f"  {'identical' if same else 'DIFFERENT'}")
        total["cosim"] += t_cosim
        total["python"] += t_python
        total["inprocess"] += t_loop
        total["load"] += load
        total["steps"] += n
        runs[variant] = (run, t_cosim)
    r, rp = total["cosim"] / total["inprocess"], total["python"] / total["inprocess"]
    s.line(f"{'whole study':12s} {total['steps']:6d} {total['load']:6.3f} {total['cosim'].wall:7.3f} "
           f"{us(total['cosim'].wall, total['steps']):8.1f} {total['inprocess'].wall:10.3f} {r.wall:6.2f} "
           f"{r.cpu:9.2f} {total['python'].wall:11.3f} {rp.wall:6.2f}")
    s.line(f"(whole study in CPU time: co-sim {total['cosim'].cpu:.3f} s, Python loop {total['python'].cpu:.3f} s, "
           f"in-process {total['inprocess'].cpu:.3f} s)")
    s.line("times in s, best of the repeats; load: FMU extraction and structure checks; co-sim: Run.execute with the")
    s.line(f"compiled step loop ({step_loop.why() or 'cosim.run.step_loop'}), i.e. instantiate, initialize, step, record;")
    s.line("Python loop: the same with the Python step loop (before issue 16); in-process: the same equations in one")
    s.line("loop writing the same CSV; results: the three CSV files compared byte for byte")
    summary["study"] = total
    return runs
