"""SSP import (cosim.description.ssp_import): our own exports run bit-identically to the JSON they came from, an
SSP written by hand from the SSP 1.0 documentation runs as the same system written as JSON and as its
closed form, and the command line's options work on an SSP as on JSON."""
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conformance.build import fmu
from errorfmus.cosimerr_harness import main

from cosim.description import ssp_export
from fmus import toolchain

ROOT = Path(__file__).resolve().parent.parent
HANDWRITTEN = ROOT / "tests" / "data" / "ssp_handwritten"


def export(capsys, tmp_path, config, variant, *args, child=False):
    """python -m cosim.description.ssp_export, in this process or (``child``) as a process of its own."""
    out = tmp_path / f"{variant}.ssp"
    argv = [str(config), "-v", variant, "-o", str(out), *args]
    if child:
        done = subprocess.run([sys.executable, "-m", "cosim.description.ssp_export", *argv], capture_output=True,
                              text=True, cwd=ROOT)
        code, printed, err = done.returncode, done.stdout, done.stderr
    else:
        code = ssp_export.main(argv)
        printed, err = capsys.readouterr()
    assert code == 0 and printed.strip() == str(out), err
    return out


def csv_of(capsys, tmp_path, source, name, *args):
    out = tmp_path / name
    code, _, err = main(capsys, source, "-q", "--no-figures", "-o", out, *args)
    assert code == 0, err
    return {p.name: p.read_bytes() for p in out.glob("*.csv") if p.name not in ("metrics.csv", "observer_steps.csv")}


@pytest.mark.parametrize("config, variant", [("paper.json", "NDO-PD"), ("paper.json", "NDO-NTSMC"),
                                             ("examples/native_plant.json", "NDO-PD-ME"),
                                             ("examples/mixed_fmi2_fmi3.json", "NDO-PD")])
def test_round_trip_export_import_is_bit_identical(capsys, tmp_path, config, variant):
    """Export, import, run: the CSV is byte for byte the JSON run's (parameters, connections, the
    interface and tolerance of a model-exchange plant, the algorithm and the recorded variables)."""
    if "native" in config and toolchain.compiler() is None:
        pytest.skip("no C compiler: the native plant cannot be built")
    ssp = export(capsys, tmp_path, ROOT / config, variant, "--stop", "0.5")
    ours = csv_of(capsys, tmp_path, ROOT / config, "json", "-v", variant, "--stop", "0.5")
    imported = csv_of(capsys, tmp_path, ssp, "ssp")
    assert list(imported) == [f"{variant}.csv"] and imported == ours


def test_round_trip_of_fmi3_arrays_types_and_structural_parameters(capsys, tmp_path):
    """FMI 3.0 components in an SSP: a structural parameter, array elements as connectors (u[2]), Int32 into
    Int64, Float32 into Real, FMI 2.0 beside them, one FMU through model exchange: bit-identical round trip."""
    from fmi3_fmus.build import fmu as fmu3

    types, cs = str(fmu3()), str(fmu("cs"))
    data = {"components": {"a": {"fmu": types, "parameters": {"n": 4, "u": [1, 2, 3, 4], "label": "a"}},
                           "b": {"fmu": types, "interface": "model-exchange", "tolerance": 1e-9},
                           "c": {"fmu": cs, "parameters": {"gain": 2.0}}},
            "connections": [{"from": "a.y[4]", "to": "b.u[2]"}, {"from": "a.count", "to": "b.in_Int64"},
                            {"from": "a.f32_out", "to": "c.u"}, {"from": "c.y", "to": "b.u[1]", "factor": 0.5}],
            "experiment": {"start": 0.0, "stop": 1.0, "step": 0.1},
            "outputs": {"variables": ["a.y", "a.M", "b.y", "b.out_Int64", "a.text"]}}
    config = tmp_path / "fmi3.json"
    config.write_text(json.dumps(data), encoding="utf-8")
    ssp = export(capsys, tmp_path, config, "base")
    ours = csv_of(capsys, tmp_path, config, "json")
    assert csv_of(capsys, tmp_path, ssp, "ssp") == ours and "a.y[4]" in ours["base.csv"].decode().splitlines()[0]


def test_options_on_an_ssp_and_on_its_folder(capsys, tmp_path):
    """The export through a process of its own (elsewhere in this process): exit 0, the .ssp's path printed."""
    ssp = export(capsys, tmp_path, ROOT / "paper.json", "NDO-PD", "--stop", "0.5", child=True)
    code, out, err = main(capsys, ssp, "--validate", "-v", "NDO-PD")
    assert code == 0 and "NDO-PD: 20 connections" in out and f"{ssp.name}: valid" in out, err
    folder = tmp_path / "unpacked"
    zipfile.ZipFile(ssp).extractall(folder)
    shorter = csv_of(capsys, tmp_path, folder, "folder", "--stop", "0.2", "--step", "0.002")
    json_run = csv_of(capsys, tmp_path, ROOT / "paper.json", "json", "-v", "NDO-PD", "--stop", "0.2", "--step", "0.002")
    assert shorter == json_run
    assert main(capsys, ssp, "-v", "NDO-PDX", "--validate")[0] == 2


@pytest.fixture
def handwritten(tmp_path):
    folder = tmp_path / "handwritten"
    shutil.copytree(HANDWRITTEN, folder)
    shutil.copy(fmu("cs"), folder / "resources" / "conf_cs.fmu")
    return folder


def test_handwritten_ssp_runs_as_its_json_twin_and_closed_form(capsys, tmp_path, handwritten):
    """Nested system flattened (sensors.scale -> sensors_scale), m -> mm by the Units and back, a linear
    transformation, an .ssv with an .ssm mapping (k -> gain, times 2), a prefixed system-level set, a
    value bound to a system connector, Integer, Boolean and String values."""
    fmu_path = str(handwritten / "resources" / "conf_cs.fmu")
    twin = {"components": {
        "src": {"fmu": fmu_path, "interface": "co-simulation", "parameters": {"slope": 1.0, "count_step": 3}},
        "lin": {"fmu": fmu_path, "parameters": {"label": "counter", "enabled": False}},
        "sensors_scale": {"fmu": fmu_path, "parameters": {"gain": 0.5, "label": "scale", "bias": 3.0}},
        "sink": {"fmu": fmu_path}},
        "connections": [{"from": "src.y", "to": "lin.u", "factor": -2.0, "offset": 1.0},
                        {"from": "src.n", "to": "lin.ui"},
                        {"from": "src.y", "to": "sensors_scale.u", "factor": 1.0 / 0.001},
                        {"from": "sensors_scale.y", "to": "sink.u", "factor": 0.001}],
        "experiment": {"start": 0.0, "stop": 1.0, "step": 0.1},
        "outputs": {"variables": ["src.y", "src.n", "lin.y", "lin.ni", "lin.s", "sensors_scale.y", "sink.y"]}}
    (tmp_path / "twin.json").write_text(json.dumps(twin))
    theirs = csv_of(capsys, tmp_path, handwritten, "ssp")
    ours = csv_of(capsys, tmp_path, tmp_path / "twin.json", "json")
    assert list(theirs) == ["handwritten.csv"] and theirs["handwritten.csv"] == ours["base.csv"]
    header, *rows = [line.split(",") for line in theirs["handwritten.csv"].decode().splitlines()]
    assert header == ["time", "src.y", "src.n", "lin.y", "lin.ni", "lin.s", "sensors_scale.y", "sink.y"]
    for row in rows:
        t = float(row[0])
        values = dict(zip(header, row))
        assert float(values["lin.y"]) == pytest.approx(1.0 - 2.0 * t, abs=1e-12)
        assert values["lin.ni"] == values["src.n"] == str(round(3 * t / 0.1)) and values["lin.s"] == "counter:off"
        assert float(values["sensors_scale.y"]) == pytest.approx(500.0 * t + 3.0, abs=1e-9)
        assert float(values["sink.y"]) == pytest.approx(0.5 * t + 0.003, abs=1e-12)
