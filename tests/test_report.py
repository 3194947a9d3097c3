"""Every measured number of README.md and docs/ is written by studies/report.py from docs/data.

The marked regions must be the report's and equal what its renderers make of the committed
measurements; the cheap measurements run again here and must give the committed data: the
closed forms of the observer, the NDO-PD run (its law is Lipschitz, so one run is the
result), the arms' eigenvalues and docs/equations.md's RK4 checks.  A change of the code that
moves those numbers fails here until the report is run.
"""
import json
import math
import re
from pathlib import Path

import pytest

from cosim.description import config
from cosim.results.recorder import MemoryRecorder
from cosim.run import execution
from studies import arm_properties, equation_checks, paper_runs, report

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def data():
    return report.load_data()


def same(a, b, rel=1e-9, where="$"):
    """a == b for JSON values, floats to ``rel`` and NaN equal to NaN; the first difference is named."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert set(a) == set(b), f"{where}: keys {sorted(set(a) ^ set(b))}"
        for k in a:
            same(a[k], b[k], rel, f"{where}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), f"{where}: {len(a)} != {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, rel, f"{where}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=rel, abs=1e-300), f"{where}: {a} != {b}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def roundtrip(value):
    return json.loads(json.dumps(value))


def test_every_marked_region_is_the_reports_and_matches_its_data(data):
    found = {}
    for path in report.DOCUMENTS:
        for name, body in report.regions(path.read_text(encoding="utf-8")).items():
            assert name in report.REGIONS, f"{path.name}: region '{name}' is written by no renderer of studies/report.py"
            assert name not in found, f"region '{name}' is in {found.get(name)} and {path.name}"
            found[name] = path.name
            assert body == report.rendered(name, data), f"{path.name}: '{name}' differs from its data; run " \
                                                        f"python -m studies.report --render"
    assert sorted(found) == sorted(report.REGIONS), "a region of studies/report.py is in no document"


def test_every_measurement_records_how_it_was_made():
    for name in report.MEASUREMENTS:
        record = json.loads((report.DATA / f"{name}.json").read_text(encoding="utf-8"))
        own = record["result"].get("command") if isinstance(record["result"], dict) else None   # --record's command
        made_by = {f"python -m studies.report --only {name}", own}
        assert record["measured_by"] in made_by and record["commit"], f"{name}: {record['measured_by']}"


def test_the_observer_closed_forms_are_measured_again(data):
    same(roundtrip(paper_runs.measure_theory(data["paper"])), data["observer-theory"])


def test_the_arm_properties_are_measured_again(data):
    """The eigenvalues of M(q) over the seeded random poses (no run, under a second)."""
    same(roundtrip(arm_properties.measure()), data["arm-properties"])


def test_the_equation_checks_are_measured_again(data):
    """docs/equations.md's RK4 runs of the 2-DOF arm (naive sgn friction, the printed Coriolis vector; numpy, 7000
    steps)."""
    again, committed = roundtrip(equation_checks.measure()), json.loads(json.dumps(data["equation-checks"]))
    rounding = [d["energy"].pop("derived") for d in (again, committed)]      # rounding-sized: not reproducible
    assert max(map(abs, rounding)) < 1e-9 * committed["energy"]["energy"]
    same(again, committed, rel=1e-6)


def test_the_ndo_pd_numbers_are_what_the_code_computes(data):
    """NDO-PD is deterministic (a Lipschitz law: its ensemble band is 1e-14 wide): one 10 s run must give the
    committed metrics and observer steps."""
    study = config.load(ROOT / "paper.json")
    rec = MemoryRecorder()
    assert execution.Run(study.system("NDO-PD")).execute([rec]).status == "ok"
    same(roundtrip(paper_runs.variant_data(rec.frame(), study.data["analysis"])), data["paper"]["variants"]["NDO-PD"])


def test_the_figures_the_documents_show_exist():
    for path in report.DOCUMENTS:
        for target in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", path.read_text(encoding="utf-8")):
            assert (path.parent / target).is_file(), f"{path.name} shows {target}, which does not exist"


def test_a_region_inside_a_list_item_is_written_back_indented(tmp_path, monkeypatch, data):
    """docs/equations.md's coriolis-energy sits in a list item: its markers keep their indentation when rewritten."""
    doc = tmp_path / "equations.md"
    text = (ROOT / "docs" / "equations.md").read_text(encoding="utf-8")
    body = report.rendered("coriolis-energy", data)
    assert f"  <!-- begin coriolis-energy (written by python -m studies.report) -->\n{body}  <!-- end" in text
    doc.write_text(text.replace(body, "  - typed by hand\n"), encoding="utf-8")
    monkeypatch.setattr(report, "ROOT", tmp_path)
    monkeypatch.setattr(report, "DOCUMENTS", [doc])
    assert report.write(data, check=True) == ["equations.md: coriolis-energy"]
    assert report.write(data) == ["equations.md: coriolis-energy"]
    assert doc.read_text(encoding="utf-8") == text
