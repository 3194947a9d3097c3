"""The paper study end to end through the command line, in a subprocess, shortened to 3 s (the
session's shared run, conftest.paper_study).

Checks what a user gets: exit code 0, one CSV per variant with the expected columns on the exact
time grid and no NaN, a metrics table with finite RMS for every variant and joint, and the
figures as valid PNG images; plus --validate and --help.
"""
import csv
import math
import re
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import PAPER_STOP

ROOT = Path(__file__).resolve().parents[1]
STOP, STEP = PAPER_STOP, 1e-3
N = 3000
VARIANTS = ("NDO-NTSMC", "NTSMC", "NDO-PD")
FIGURES = ("fig3_observer.png", "fig4_torque.png", "fig5_tracking.png", "fig6_error.png")


def cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "cosim.master", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def columns(*names):
    return [f"{name}[{j}]" for name in names for j in (1, 2)]


EXPECTED = {
    "NDO-NTSMC": columns("trajectory.qd", "trajectory.dqd", "trajectory.ddqd", "plant.q", "plant.dq",
                         "plant.tau_f", "observer.f_hat", "controller.tau"),
    "NTSMC": columns("trajectory.qd", "trajectory.dqd", "trajectory.ddqd", "plant.q", "plant.dq",
                     "plant.tau_f", "controller.tau"),
}
EXPECTED["NDO-PD"] = EXPECTED["NDO-NTSMC"]


@pytest.fixture(scope="module")
def paper_run(paper_study):
    """The session's shared run of the paper study (conftest.paper_study, 3 s)."""
    return paper_study


def test_paper_study_exits_cleanly(paper_run):
    done, out = paper_run
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert "is not connected" not in done.stderr   # NTSMC's observer is removed on purpose: no warning
    assert not (out / ".cosim.lock").exists()      # the output folder's lock goes with the run
    for variant in VARIANTS:
        assert re.search(rf"^\s+{variant}\s+ok\s+{N} steps$", done.stdout, re.MULTILINE), done.stdout


@pytest.mark.parametrize("variant", VARIANTS)
def test_result_csv_columns_grid_and_values(paper_run, variant):
    _, out = paper_run
    with open(out / f"{variant}.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header, values = rows[0], [[float(x) for x in row] for row in rows[1:]]
    assert header[0] == "time"
    assert sorted(header[1:]) == sorted(EXPECTED[variant])
    assert len(header) == len(set(header))
    assert len(values) == N + 1
    assert all(row[0] == k * STEP for k, row in enumerate(values))     # t_k = t0 + k h, bitwise
    assert all(math.isfinite(x) for row in values for x in row)
    assert not (out / f"{variant}.csv.part").exists()


def test_metrics_table(paper_run):
    _, out = paper_run
    with open(out / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted((r["variant"], r["joint"]) for r in rows) == sorted((v, j) for v in VARIANTS for j in "12")
    for r in rows:
        rms = float(r["rms"])
        assert math.isfinite(rms) and 0.0 < rms < 1.0, r
        assert float(r["max_error"]) >= rms


def png_size(path):
    """(width, height) from the IHDR chunk of a PNG file; fails on anything else."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    assert data[12:16] == b"IHDR"
    assert data[-8:-4] == b"IEND"
    return struct.unpack(">II", data[16:24])


@pytest.mark.parametrize("name", FIGURES)
def test_figures_are_valid_png(paper_run, name):
    _, out = paper_run
    path = out / name
    width, height = png_size(path)
    assert 400 <= width <= 4000 and 300 <= height <= 6000, (width, height)
    assert 10_000 < path.stat().st_size < 5_000_000
    import matplotlib.image

    image = matplotlib.image.imread(path)               # decodes the whole image
    assert image.shape[:2] == (height, width)
    assert image.std() > 0.01                           # not a blank canvas


def test_validate_prints_valid(tmp_path):
    copy = tmp_path / "paper.json"                 # a copy elsewhere: builtin FMUs still resolve
    copy.write_text((ROOT / "paper.json").read_text())
    done = cli(str(copy), "--validate")
    assert done.returncode == 0, done.stderr
    assert "paper.json: valid" in done.stdout
    assert not (tmp_path / "results").exists()     # nothing was run or written


def test_help():
    done = cli("--help", timeout=60)
    assert done.returncode == 0
    assert done.stdout.startswith("usage: python -m cosim.master")
    assert "--validate" in done.stdout and "\nexit codes:\n  0    success" in done.stdout   # from cosim.errors


def test_the_boundary_layer_study_is_paper_json_with_its_two_values():
    """paper_boundary_layer.json extends paper.json: every variant is paper.json's, with only the boundary layer of
    u2 changed, and it says in its name that the paper has no such thing."""
    from cosim.description import config

    literal, practical = config.load(ROOT / "paper.json"), config.load(ROOT / "paper_boundary_layer.json")
    assert practical.variant_names == literal.variant_names
    assert practical.data["name"].startswith("NOT IN THE PAPER")
    for variant in literal.variant_names:
        a, b = literal.system(variant), practical.system(variant)
        changed = {k: v for k, v in b.components["controller"].parameters.items()
                   if a.components["controller"].parameters.get(k) != v}
        assert changed == {"u2_phi": 0.5, "u2_eps": 0.1}
        b.components["controller"].parameters.update(a.components["controller"].parameters)
        assert (b.components, b.connections, b.experiment) == (a.components, a.connections, a.experiment)
