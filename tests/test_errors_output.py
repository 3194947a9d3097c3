"""Results that survive any failure, and inputs a hostile user gives: no file under a final name
ends in a cut row, analysis reads only what this command wrote, output names stay in the output
folder, FMU archives and paths of every odd kind are refused with their reason.
"""
import json
import os
import resource
import shutil
import struct
import subprocess
import tempfile
import time
import zipfile

import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import ROOT, command, env, main, run_cli, write_system
from test_errors_runtime import CLOCK, read_csv

from cosim import supervisor
from cosim.results.output import lock_folder
from cosim.run import step_loop
from paper_analysis import figures

CONFIG, FMU, OUTPUT = 2, 3, 5
PAPER = ROOT / "paper.json"


@pytest.fixture(scope="module")
def fmus():
    """The folder of the built pythonfmu test FMUs (cosimerr_builder builds them all at once)."""
    return cosimerr_builder.build("cosimerr_crash_py").parent


def clock(folder, fmus, stem="cosimerr_failing_step", parameters=None, experiment=CLOCK, **extra):
    return write_system(folder, {"f": {"fmu": str(fmus / f"{stem}.fmu"), "parameters": parameters or {}}},
                        experiment=experiment, outputs={"variables": ["f.y"]}, **extra)


def paper_with(tmp_path, change):
    data = json.loads(PAPER.read_text())
    change(data)
    path = tmp_path / "paper.json"
    path.write_text(json.dumps(data))
    return path


def limited(max_bytes):
    """A child process whose files may not grow beyond ``max_bytes`` (RLIMIT_FSIZE: a full disk)."""
    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (max_bytes, max_bytes))


# --- results ---------------------------------------------------------------------------------------
def test_file_size_limit_or_full_disk_keeps_whole_rows(tmp_path):
    """The FMUs without their runtime (whose libpython, 5.7 MB, the limit would stop at extraction)."""
    from fmus.build import ensure_built
    from fmus.pyloader import runtime

    blocks = ["trajectory", "plant", "observer", "controller"]
    paths = {n: runtime.without(p, tmp_path / f"{n}.fmu") for n, p in ensure_built(blocks).items()}
    study = tmp_path / "paper.json"
    study.write_text(json.dumps({"extends": str(PAPER), "components": {n: {"fmu": str(p)} for n, p in paths.items()}}))
    out = tmp_path / "out"
    proc = subprocess.run(command(study, "-v", "NDO-PD", "--stop", "6", "-q", "--no-figures", "-o", out), cwd=ROOT,
                          env=env(), capture_output=True, text=True, timeout=120, preexec_fn=limited(1_500_000))
    assert proc.returncode == OUTPUT, proc.stderr
    assert "output error: writing " in proc.stderr and "File too large" in proc.stderr
    assert "NDO-PD       failed" in proc.stdout and "(unfinished)" in proc.stdout
    text = (out / "NDO-PD.csv").read_text()
    assert text.endswith("\n") and len({line.count(",") for line in text.splitlines()}) == 1   # whole rows only


def test_a_full_disk_is_an_output_error_and_keeps_whole_rows(tmp_path):
    """A real ENOSPC: the output folder is a tmpfs of 1 MiB, mounted in a private mount namespace
    (``unshare -rm``, no root needed), where the run cannot finish its CSV; the folder is copied out
    before the namespace ends."""
    if shutil.which("unshare") is None or subprocess.run(["unshare", "-rm", "true"], capture_output=True).returncode:
        pytest.skip("no unprivileged mount namespaces here (unshare -rm)")
    disk, kept = tmp_path / "disk", tmp_path / "kept"
    disk.mkdir()
    script = 'd=$0 k=$1; shift; mount -t tmpfs -o size=1m tmpfs "$d" || exit 99; "$@"; s=$?; cp -a "$d/out" "$k"; exit $s'
    run = command(PAPER, "-v", "NDO-PD", "--stop", "6", "-q", "--no-figures", "-o", disk / "out")
    proc = subprocess.run(["unshare", "-rm", "sh", "-c", script, str(disk), str(kept), *run], cwd=ROOT, env=env(),
                          capture_output=True, text=True, timeout=120)
    if proc.returncode == 99:
        pytest.skip(f"tmpfs cannot be mounted in a user namespace here: {proc.stderr.strip()}")
    assert proc.returncode == OUTPUT, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "output error: writing " in proc.stderr and "No space left on device" in proc.stderr, proc.stderr
    assert "NDO-PD       failed" in proc.stdout and "(unfinished)" in proc.stdout
    text = (kept / "NDO-PD.csv").read_text()
    assert 1000 < len(text.splitlines()) < 6000
    assert text.endswith("\n") and len({line.count(",") for line in text.splitlines()}) == 1   # whole rows only
    assert not list(kept.glob("*.part"))


def test_two_runs_into_one_output_folder(tmp_path, capsys, fmus):
    out = tmp_path / "out"
    out.mkdir()
    with lock_folder(out):                   # a run in progress
        code, _, err = main(capsys, clock(tmp_path, fmus, parameters={"fail_time": 5.0}), "-q", "-o", out)
    assert code == OUTPUT
    assert f"output error: {out} is being written by another run (process {os.getpid()})" in err


def test_variant_named_like_an_output_is_refused(tmp_path, capsys, fmus):
    """The analysis's files (the paper's metrics.csv) are outputs no variant may take; without an
    analysis the name is free."""
    path = paper_with(tmp_path, lambda d: d["variants"].update(metrics=d["variants"].pop("NDO-PD")))
    code, _, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == CONFIG
    assert "config error: the name 'metrics' is taken by an output of its own (metrics.csv)" in err
    free = clock(tmp_path, fmus, parameters={"fail_time": 5.0}, variants={"metrics": {}})
    code, _, err = main(capsys, free, "-q", "-o", tmp_path / "out2")
    assert code == 0 and (tmp_path / "out2" / "metrics.csv").exists(), err


@pytest.mark.parametrize("name", ["typo", "../../escaped"])
def test_variant_option_of_a_description_without_variants(tmp_path, capsys, fmus, name):
    code, _, err = main(capsys, clock(tmp_path, fmus), "-v", name, "-q", "-o", tmp_path / "a" / "b")
    assert code == CONFIG
    assert f"no variant '{name}': this description has no variants (its one run is 'base'); leave out -v" in err
    assert not list(tmp_path.rglob("*.csv"))


def test_same_variant_twice_runs_once(capsys):
    code, out, err = main(capsys, PAPER, "-v", "NDO-PD", "-v", "NDO-PD", "--validate")
    assert code == 0 and "warning: variant 'NDO-PD' is given twice with -v; it runs once" in err
    assert out.count("NDO-PD:") == 1


def test_analysis_reads_only_what_this_run_wrote(tmp_path, capsys):
    """A run that fails at initialization, into a folder with an earlier run's CSV: no metrics of it."""
    out = tmp_path / "out"
    assert main(capsys, PAPER, "-v", "NDO-PD", "--stop", "0.05", "-q", "--no-figures", "-o", out)[0] == 0
    (out / "metrics.csv").unlink()
    bad = paper_with(tmp_path, lambda d: d["components"]["plant"]["parameters"].update({"m1": -1.0}))
    code, out_text, err = main(capsys, bad, "-v", "NDO-PD", "--stop", "0.05", "-q", "-o", out)
    assert code == FMU, err
    assert not (out / "metrics.csv").exists() and not list(out.glob("*.png"))


def test_unfinished_run_is_marked_in_the_summary_and_the_metrics(tmp_path, capsys):
    """A run stopped by its run_timeout: its rows and metrics are kept and marked as unfinished."""
    path = paper_with(tmp_path, lambda d: d["experiment"].update({"run_timeout": 0.3}))
    code, out, err = main(capsys, path, "-v", "NDO-PD", "-q", "--no-figures", "-o", tmp_path / "out")
    assert code == 4, err
    assert "simulation error: the run took longer than its run_timeout of 0.3 s and was stopped" in err
    assert "NDO-PD       failed" in out and "of 10000 (unfinished)" in out
    header, *rows = (tmp_path / "out" / "metrics.csv").read_text().splitlines()
    assert header.split(",")[-1] == "unfinished" and all(",failed after " in r for r in rows)


def test_figures_are_written_atomically(tmp_path):
    """An interruption while a figure is written leaves no PNG under its name."""
    import matplotlib.pyplot as plt

    fig = plt.figure()

    def interrupted(fh, format):
        fh.write(b"\x89PNG partial")
        raise KeyboardInterrupt

    fig.savefig = interrupted
    with pytest.raises(KeyboardInterrupt):
        figures._save(fig, tmp_path / "fig.png")
    assert not list(tmp_path.iterdir())


def test_fmu_warnings_are_shown(tmp_path, capsys, fmus):
    path = clock(tmp_path, fmus, "cosimerr_crash_py", {"mode": 7, "at": 0.8})
    code, _, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == 0
    assert "warning: component 'f' logged: [warning] cosimerr: careful at t = 0.8" in err


@pytest.mark.parametrize("how", ["compiled loop", "python loop", "isolated"])
def test_warning_statuses_without_a_message_are_shown(tmp_path, capsys, monkeypatch, how):
    """fmi2Warning from fmi2DoStep (t >= 0.5) and then from every fmi2GetReal, the FMU logging nothing:
    the run goes on (exit 0, every row) and says which calls warned, from when, and how often."""
    fmu = cosimerr_builder.build_c("cosimerr_warning", "CosimErrWarning")
    if fmu is None:
        pytest.skip("no C compiler")
    if how == "python loop":
        monkeypatch.setenv("COSIM_STEP_LOOP", "python")
        monkeypatch.setattr(step_loop, "_LIBRARY", {})
    system = write_system(tmp_path, {"f": {"fmu": str(fmu), **({"isolated": True} if how == "isolated" else {})}},
                          experiment=CLOCK, outputs={"variables": ["f.y"]})
    code, _, err = main(capsys, system, "-q", "-o", tmp_path / "out")
    assert code == 0, err
    assert len(read_csv(tmp_path / "out" / "base.csv")[1]) == 11
    assert "warning: component 'f': fmi2DoStep returned warning at t = 0.5 s" in err, err
    assert "warning: component 'f': fmi2GetReal returned warning at t = 0.6 s" in err, err
    # steps from 0.5 to 0.9 warn (5) and so do the reads after them (5)
    assert "warning: component 'f': 10 FMI calls returned warning in all" in err, err


def test_fmu_that_changes_directory_keeps_a_relative_output(tmp_path, fmus):
    path = clock(tmp_path, fmus, "cosimerr_crash_py", {"mode": 8, "at": 0.0})
    code, _, err = run_cli(path, "-q", "-o", "out", cwd=tmp_path)
    assert code == 0, err
    assert len(read_csv(tmp_path / "out" / "base.csv")[1]) == 11


# --- the experiment --------------------------------------------------------------------------------
@pytest.mark.parametrize("experiment, phrase", [
    ({"start": 0, "stop": 1e6, "step": 1e-4}, "has 1e+10 steps, more than max_steps = 10000000: its CSV would have "
                                              "1e+10 rows of 2 or more values, about 4e+11 bytes"),
    ({"start": 0, "stop": 1e9, "step": 1e-9}, "step = 1e-09 is below the resolution of a double at t = 1e+09"),
    ({"start": 1e15, "stop": 1e15 + 1, "step": 0.1}, "step = 0.1 is below the resolution of a double at t = 1e+15"),
    ({"start": 0, "stop": 1e300, "step": 1}, "is below the resolution of a double"),
])
def test_runs_too_long_or_below_double_resolution_are_refused(tmp_path, capsys, fmus, experiment, phrase):
    code, _, err = main(capsys, clock(tmp_path, fmus, experiment=experiment), "--validate")
    assert code == CONFIG and phrase in err, err


def test_a_grid_that_divides_exactly_in_doubles_is_accepted(tmp_path, capsys, fmus):
    """start 1e9, stop start + 0.1, step 1e-3: start + 100 step == stop in doubles."""
    path = clock(tmp_path, fmus, experiment={"start": 1e9, "stop": 1e9 + 0.1, "step": 1e-3})
    code, out, err = main(capsys, path, "--validate")
    assert code == 0 and "100 steps" in out, err


def test_huge_decimation_is_refused_at_once(tmp_path, capsys, fmus):
    path = clock(tmp_path, fmus, experiment=CLOCK)
    data = json.loads(path.read_text())
    data["outputs"]["decimation"] = 10 ** 12
    path.write_text(json.dumps(data))
    code, _, err = main(capsys, path, "--validate")
    assert code == CONFIG and "$.outputs.decimation: 1000000000000 does not divide the 10 steps" in err
    assert "use e.g. 10" in err


# --- values and variants ---------------------------------------------------------------------------
@pytest.mark.parametrize("component, parameters, phrase", [
    ("plant", {"m1": [1.0, 2.0]}, "$.components.plant.parameters.m1[1]: m1 is a scalar; give one number"),
    ("plant", {"mu_c": 5.0}, "$.components.plant.parameters.mu_c: mu_c is a vector of 2; give a list of 2 numbers"),
    ("plant", {"mu_c": [1.0, 2.0, 3.0]}, "mu_c is a vector of 2 (mu_c[1] .. mu_c[2]); mu_c[3] is not one of them"),
    ("controller", {"Kff": [[1, 0], [0]]}, "$.components.controller.parameters.Kff: the rows of a matrix must have "
                                           "the same length (got [2, 1])"),
])
def test_parameter_values_of_the_wrong_shape(tmp_path, capsys, component, parameters, phrase):
    path = paper_with(tmp_path, lambda d: d["components"][component].setdefault("parameters", {}).update(parameters))
    code, _, err = main(capsys, path, "--validate")
    assert code == CONFIG and phrase in err, err


@pytest.mark.parametrize("variant, phrase", [
    ({"disconnect": ["plant.tauu"]}, "$.variants.odd.disconnect[0]: no connection of the base system goes to "
                                     "'plant.tauu'"),
    ({"remove": ["observer"], "components": {"observer": {"fmu": "builtin:observer"}}},
     "$.variants.odd: component 'observer' is both removed and added by this variant"),
])
def test_variants_that_change_nothing_they_name(tmp_path, capsys, variant, phrase):
    path = paper_with(tmp_path, lambda d: d["variants"].update({"odd": variant}))
    code, _, err = main(capsys, path, "--validate")
    assert code == CONFIG and phrase in err, err


def test_analysis_signal_that_no_run_records(tmp_path, capsys):
    path = paper_with(tmp_path, lambda d: d["analysis"].update({"position": "plant.qq"}))
    code, _, err = main(capsys, path, "--validate")
    assert code == CONFIG
    assert "$.analysis.position: 'plant.qq' is not a signal of variant(s) NDO-NTSMC, NTSMC, NDO-PD" in err


def test_metrics_window_after_the_stop_time_warns(capsys):
    code, _, err = main(capsys, PAPER, "-v", "NDO-PD", "--stop", "1", "--validate")
    assert code == 0
    assert "warning: $.analysis.from_time = 2 s is after the stop time 1 s of variant 'NDO-PD': its metrics are NaN" in err



def test_a_run_shorter_than_the_figures_windows_still_draws_them(tmp_path, capsys):
    """--stop 0.1 ends before Figure 4's y-range window (t > 0.5 s) and both zooms: exit 0 and every
    figure (it was exit 1, internal error: IndexError, after the CSVs were written)."""
    out = tmp_path / "out"
    code, _, err = main(capsys, PAPER, "-v", "NDO-PD", "--stop", "0.1", "-q", "-o", out)
    assert code == 0, err
    assert sorted(p.name for p in out.glob("fig*.png")) == ["fig3_observer.png", "fig4_torque.png",
                                                            "fig5_tracking.png", "fig6_error.png"]

# --- paths and files -------------------------------------------------------------------------------
@pytest.mark.parametrize("kind, phrase", [("directory", "is a directory, not an FMU file"),
                                          ("device", "is a character device, not an FMU file"),
                                          ("fifo", "is a FIFO (named pipe), not an FMU file"),
                                          ("loop", "is a loop of symbolic links, not an FMU file")])
def test_fmu_path_that_is_not_a_file(tmp_path, capsys, kind, phrase):
    path = {"directory": tmp_path, "device": "/dev/null", "fifo": tmp_path / "pipe.fmu",
            "loop": tmp_path / "loop.fmu"}[kind]
    if kind == "fifo":
        os.mkfifo(path)
    if kind == "loop":
        os.symlink(tmp_path / "loop.fmu", path)
    system = write_system(tmp_path, {"f": {"fmu": str(path)}})
    code, _, err = main(capsys, system, "--validate")
    assert code == CONFIG and phrase in err, err


def test_description_that_never_ends(capsys):
    code, _, err = main(capsys, "/dev/zero", "--validate")
    assert code == CONFIG and "config error: /dev/zero: larger than 16 MiB (or endless): not a system description" in err


def _with_method(src, dest, method=None, flags=None):
    """A copy of the archive whose every entry claims compression ``method`` or general-purpose ``flags``."""
    data = bytearray(src.read_bytes())
    for signature, offset in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        position = data.find(signature)
        while position >= 0:
            if flags is not None:
                struct.pack_into("<H", data, position + offset, flags)
            if method is not None:
                struct.pack_into("<H", data, position + offset + 2, method)
            position = data.find(signature, position + 4)
    dest.write_bytes(bytes(data))
    return dest


@pytest.mark.parametrize("oddity, phrase", [
    ("folder-named file", "entry 'resources/' is named like a folder but holds 5 bytes; refused"),
    ("dot entry", "entry '.' names the extraction folder itself; refused"),
    ("corrupt central directory", "corrupt archive: "),
    ("encrypted", "entry 'resources/cosimerr_nan_output.py' is encrypted: an FMU cannot be; repack it without a "
                  "password"),
    ("deflate64", "uses compression method 9 (deflate64), which cannot be unpacked here; repack the FMU with deflate"),
])
def test_zip_oddities_are_fmu_errors(tmp_path, capsys, monkeypatch, oddity, phrase):
    good = cosimerr_builder.build("cosimerr_nan_output")
    fmu = tmp_path / "odd.fmu"
    if oddity == "folder-named file":
        cosimerr_builder.rewrite(good, fmu, add={"resources/": b"hello"})
    elif oddity == "dot entry":
        cosimerr_builder.rewrite(good, fmu, add={".": b"hello"})
    elif oddity == "corrupt central directory":
        data = bytearray(good.read_bytes())
        start = data.rfind(b"PK\x01\x02")
        data[start:start + 4] = b"XXXX"
        fmu.write_bytes(bytes(data))
    else:
        _with_method(good, fmu, flags=1 if oddity == "encrypted" else None, method=9 if oddity == "deflate64" else None)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    code, _, err = main(capsys, write_system(tmp_path, {"x": {"fmu": str(fmu)}}), "--validate")
    assert code == FMU and phrase in err, err
    assert not [p for p in scratch.iterdir() if p.is_dir()], "an extraction folder was left behind"


def test_zip_bomb_on_a_small_file_system(tmp_path):
    """107 kB that unpack to 100 MB, on a file system (here: a file size limit) that cannot hold them."""
    good = cosimerr_builder.build("cosimerr_nan_output")
    bomb = cosimerr_builder.rewrite(good, tmp_path / "bomb.fmu", add={"resources/zeros": bytes(100 * 2 ** 20)})
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    system = write_system(tmp_path, {"x": {"fmu": str(bomb)}}, outputs={"variables": ["x.y"]})
    proc = subprocess.run(command(system, "--validate"), cwd=ROOT, env={**env(), "TMPDIR": str(scratch)},
                          capture_output=True, text=True, timeout=120, preexec_fn=limited(10 * 2 ** 20))
    assert proc.returncode == FMU, proc.stderr
    assert f"cannot be extracted to {scratch}: File too large; free space there" in proc.stderr
    assert not [p for p in scratch.iterdir() if p.is_dir()]


def test_extraction_folders_of_killed_runs_are_removed(tmp_path):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    (scratch / "cosim-dead.lock").write_text("")          # its process was killed: nobody holds the lock
    (scratch / "cosim-dead_plant_x1").mkdir()
    alive = open(scratch / "cosim-alive.lock", "w")        # a run in progress
    import fcntl

    fcntl.flock(alive, fcntl.LOCK_EX)
    (scratch / "cosim-alive_plant_x2").mkdir()
    system = write_system(tmp_path, {"x": {"fmu": str(cosimerr_builder.build("cosimerr_nan_output"))}},
                          outputs={"variables": ["x.y"]})
    # the supervisor leaves lock files made less than ORPHAN_MARGIN before its fork (they may be its child's):
    # the dead run's must be older than that however fast the command starts
    time.sleep(2 * supervisor.ORPHAN_MARGIN)
    proc = subprocess.run(command(system, "--validate"), cwd=ROOT,
                          env={**env(), "TMPDIR": str(scratch)}, capture_output=True, text=True, timeout=120)
    alive.close()
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in scratch.iterdir()) == ["cosim-alive.lock", "cosim-alive_plant_x2"]


def test_orphans_made_since_a_time_are_left_alone(tmp_path, monkeypatch):
    """The supervising parent sweeps while its child runs: a lock file made after the fork may be its
    child's, not yet locked (remove_orphans(before=...) leaves it); once the child has died, it goes."""
    import tempfile
    import time

    from cosim.fmi import scratch

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    (tmp_path / "cosim-new.lock").write_text("")
    (tmp_path / "cosim-new_plant_x1").mkdir()
    scratch.remove_orphans(before=time.time() - 5)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cosim-new.lock", "cosim-new_plant_x1"]
    scratch.remove_orphans()
    assert list(tmp_path.iterdir()) == []


def _c_fmu_with_binary(tmp_path, change):
    fmu = cosimerr_builder.crash_fmu()
    name = "binaries/linux64/CosimErrCrash.so"
    with zipfile.ZipFile(fmu) as zf:
        binary = change(zf.read(name))
    return cosimerr_builder.rewrite(fmu, tmp_path / "other.fmu", drop=(name,), add={name: binary})


def test_binary_for_another_platform(tmp_path, capsys):
    fmu = _c_fmu_with_binary(tmp_path, lambda b: b[:18] + struct.pack("<H", 183) + b[20:])
    code, _, err = main(capsys, write_system(tmp_path, {"x": {"fmu": str(fmu)}}), "--validate")
    assert code == FMU and "is built for AArch64 (64 bit), not for this machine (x86_64); export the FMU for linux64" in err, err


def test_library_without_the_fmi_functions(tmp_path, capsys):
    source = tmp_path / "empty.c"
    source.write_text("int cosimerr_nothing_here;\n")
    library = tmp_path / "empty.so"
    compiler = shutil.which("cc") or shutil.which("gcc")
    subprocess.run([compiler, "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    fmu = _c_fmu_with_binary(tmp_path, lambda b: library.read_bytes())
    system = write_system(tmp_path, {"x": {"fmu": str(fmu)}}, outputs={"variables": ["x.y"]})
    code, _, err = run_cli(system, "-q", "-o", tmp_path / "out")
    assert code == FMU, err
    assert "the binary of" in err and "lacks the FMI function fmi2" in err
