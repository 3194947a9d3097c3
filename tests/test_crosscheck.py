"""fmus.crosscheck: the fmi-cross-check packages of our FMUs, checked by the two importers that are not ours.

Every FMU of the package runs in fmusim from its _in.csv and matches its _ref.csv (made by our master): at
fmusim's %.16g where the result does not depend on time (the controller), else within 1e-12, the rounding
of fmusim's time grid (it adds the step, 0.009000000000000001 where ours is 0.009, and interpolates the
input there).  Every FMI 2.0 FMU gives 0 warnings and 0 errors in the Compliance Checker with its input.
"""
import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fmus import crosscheck
from support.fmi_tools import CHECKER, FMUSIM

STOP = 0.2


@pytest.fixture(scope="module")
def packages(tmp_path_factory):
    dest = tmp_path_factory.mktemp("crosscheck")
    assert crosscheck.main(["--dest", str(dest), "--stop", str(STOP)]) == 0
    return {d.name + "/" + d.parts[-6]: d for d in sorted(dest.glob("fmus/*/cs/*/*/*/*"))}


def rows(path):
    with open(path, encoding="utf-8") as f:
        table = list(csv.reader(f))
    return table[0], table[1:]


def options(folder):
    lines = (folder / f"{folder.name}_ref.opt").read_text(encoding="utf-8").splitlines()
    return dict(line.split(", ") for line in lines)


def test_the_layout_has_every_fmu(packages):
    assert sorted(packages) == sorted(f"{crosscheck.ports(crosscheck.build.ensure_built([n])[n])[1]}/"
                                      f"{'3.0' if n.endswith('_fmi3') else '2.0'}" for n in crosscheck.LOOPS)
    for key, folder in packages.items():
        model = folder.name
        assert folder.parts[-4:-2] == (crosscheck.PLATFORM[int(key[-3])], crosscheck.TOOL)
        assert {p.name for p in folder.iterdir()} >= {f"{model}.fmu", f"{model}_ref.csv", f"{model}_ref.opt",
                                                       "ReadMe.txt"}
        assert options(folder) == {"StartTime": "0.0", "StopTime": repr(STOP), "StepSize": "0.001", "RelTol": "1e-06"}
        _, inputs, _outputs = crosscheck.ports(folder / f"{model}.fmu")[1:]
        if inputs:       # the FMU's own names, in its order
            assert rows(folder / f"{model}_in.csv")[0] == ["time", *(n for n, _ in inputs)], key
        else:
            assert not (folder / f"{model}_in.csv").exists()


@pytest.mark.skipif(not FMUSIM.exists(), reason=f"no fmusim ({FMUSIM}, see its README)")
def test_fmusim_matches_every_reference(packages, tmp_path):
    for key, folder in packages.items():
        model, opt = folder.name, options(folder)
        out = tmp_path / f"{model}{key[-3]}.csv"
        given = folder / f"{model}_in.csv"
        done = subprocess.run([str(FMUSIM), "--interface-type", "cs", "--stop-time", opt["StopTime"], "--output-interval",
                               opt["StepSize"], *(["--input-file", str(given)] if given.exists() else []),
                               "--output-file", str(out), str(folder / f"{model}.fmu")],
                              capture_output=True, text=True, timeout=120)
        if "error while loading shared libraries" in done.stderr:
            pytest.skip(f"fmusim lacks its runtime packages: {done.stderr.strip()[:200]}")
        assert done.returncode == 0, (key, done.stderr[-2000:])
        (got_header, got), (ref_header, ref) = rows(out), rows(folder / f"{model}_ref.csv")
        assert got_header == ref_header and len(got) == len(ref), key
        mine = np.array([[float(x) for cell in r for x in cell.split()] for r in ref])
        theirs = np.array([[float(x) for cell in r for x in cell.split()] for r in got])
        if model == "ArmController":
            assert [[format(x, ".16g") for x in r] for r in mine] == [[format(x, ".16g") for x in r] for r in theirs]
        np.testing.assert_allclose(theirs, mine, rtol=1e-12, atol=1e-13, err_msg=key)


@pytest.mark.skipif(not CHECKER.exists(), reason=f"no Compliance Checker ({CHECKER}, see its README)")
def test_the_compliance_checker_passes_every_fmi2_fmu(packages, tmp_path):
    for key, folder in ((k, f) for k, f in packages.items() if k.endswith("2.0")):
        model, opt = folder.name, options(folder)
        given = folder / f"{model}_in.csv"
        done = subprocess.run([str(CHECKER), "-h", opt["StepSize"], "-s", opt["StopTime"], "-o", str(tmp_path / "o.csv"),
                               *(["-i", str(given)] if given.exists() else []), str(folder / f"{model}.fmu")],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, (key, done.stderr[-2000:])
        summary = " ".join((done.stdout + done.stderr).split("FMU check summary:")[-1].split())
        assert summary == "FMU reported: 0 warning(s) and error(s) Checker reported: 0 Warning(s) 0 Error(s)", \
            (key, summary)
        assert "Simulation finished successfully" in done.stderr + done.stdout, key


def test_an_unwritable_destination_is_one_message(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    done = subprocess.run([sys.executable, "-m", "fmus.crosscheck", "--dest", str(blocker / "x"), "--stop", "0.01",
                           "trajectory"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 5 and "Traceback" not in done.stderr, done.stderr
    assert done.stderr.startswith("fmus.crosscheck: cannot write") and "writable folder" in done.stderr, done.stderr
