"""The recorded benchmark (docs/data/benchmarks.json) and the text written from it (benchmarks/record.py).

The renderers on a small record made here, against the text they must give; ``python -m studies.report
--check`` on a copy of docs/performance.md failing when a figure of a benchmark region is edited by hand or the
recorded data changes without the regions written again, and passing once they are.  That
``python -m benchmarks --record`` stores what it prints is tests/test_bench.py's (its one benchmark run).
"""
import copy
import json

import pytest

from benchmarks import record, targets
from studies import report

MACHINE = {"cpu": "Test CPU", "nproc": 2, "affinity": [0], "load": "0.5 0.4 0.3", "python": "3.11.7",
           "platform": "Linux-test"}

RECORD = {"command": "python -m benchmarks --record docs/data/benchmarks.json", "date": "2026-01-02 03:04 UTC",
          "commit": "abc1234", "quick": False, "stop": 10.0, "repeat": 3, "skipped": ["sweep"], "machine": MACHINE,
          "versions": "fmpy 0.3.32", "load_end": "0.9 0.5 0.3", "seconds": 321,
          "targets": [{"figure": "co-simulated study / in-process loop", "wall": 1.234, "cpu": 1.1, "target": "<= 1.2",
                       "met": [False, True]},
                      {"figure": "  (the same, before)", "wall": 0.5, "cpu": 0.25, "target": None, "met": []},
                      {"figure": "flat memory [MiB]", "wall": None, "cpu": 0.004, "target": "~ 0", "met": [True]}],
          "target_notes": ["'~ 0' within 2 MiB.  Wall", "time is what the targets name."],
          "sections": [{"title": "machine", "lines": ["Test CPU"]},
                       {"title": "memory: a run", "lines": ["before 95.8 MiB", "  growth +0.01 MiB"]},
                       {"title": targets.TITLE, "lines": ["the table"]}],
          "figures": {}}

TARGETS = """\
Recorded 2026-01-02 03:04 UTC at commit abc1234 by `python -m benchmarks --record docs/data/benchmarks.json`, \
a full run (stop 10 s, best of 3), sections skipped: sweep; Test CPU, nproc 2, pinned to [0]; load average 0.5 0.4 0.3 \
at the start and 0.9 0.5 0.3 at the end (1, 5 and 15 min); Python 3.11.7 on Linux-test; fmpy 0.3.32; 321 s in all.

| figure | wall | CPU | target | met (wall / CPU) |
| --- | --- | --- | --- | --- |
| co-simulated study / in-process loop | 1.23 | 1.10 | <= 1.2 | **NOT met** / met |
| &nbsp;&nbsp;(the same, before) | 0.50 | 0.25 | | |
| flat memory [MiB] |  | 0.00 | ~ 0 | met |

'~ 0' within 2 MiB.  Wall time is what the targets name.
"""

SECTIONS = """\
**memory: a run**

```
before 95.8 MiB
  growth +0.01 MiB
```
"""

SUMMARY = """\
The recorded run (a full run; 2026-01-02 03:04 UTC, commit abc1234, load average 0.5 0.4 0.3 at the start) meets 1 \
of its 2 targets (in wall and in CPU time, where both are measured); not met:

* co-simulated study / in-process loop: wall 1.23, CPU 1.10 (target <= 1.2; wall / CPU: NOT met / met)
"""


def test_the_regions_of_a_small_record():
    assert record.render_targets(RECORD) == TARGETS
    assert record.render_sections(RECORD) == SECTIONS
    assert record.render_summary(RECORD) == SUMMARY


def test_a_quick_recording_says_so():
    quick = {**RECORD, "quick": True, "skipped": [], "stop": 0.2, "repeat": 1}
    assert "a **quick smoke run** (`--quick`: stop 0.2 s, best of 1," in record.render_targets(quick)
    assert "not the machine's real figures" in record.render_targets(quick)
    assert "(a quick smoke run, not the real figures;" in record.render_summary(quick)
    met = {**RECORD, "targets": [dict(RECORD["targets"][0], met=[True, True])]}
    assert record.render_summary(met).splitlines()[0].endswith("meets 1 of its 1 targets (in wall and in CPU time, "
                                                               "where both are measured).")


@pytest.fixture()
def performance_copy(tmp_path, monkeypatch):
    """studies.report working on a copy of docs/performance.md, with the committed data."""
    (tmp_path / "docs").mkdir()
    doc = tmp_path / "docs" / "performance.md"
    doc.write_text((report.ROOT / "docs" / "performance.md").read_text(encoding="utf-8"), encoding="utf-8")
    data = report.load_data()
    monkeypatch.setattr(report, "ROOT", tmp_path)
    monkeypatch.setattr(report, "DOCUMENTS", [doc])
    monkeypatch.setattr(report, "load_data", lambda names=None: data)
    return doc, data


def test_check_fails_on_a_figure_edited_by_hand_and_on_data_not_rendered(performance_copy, capsys):
    doc, data = performance_copy
    assert report.main(["--check"]) == 0
    text = doc.read_text(encoding="utf-8")
    first = data["benchmarks"]["targets"][0]
    typed = f"| {first['figure']} | {first['wall']:.2f} |"
    assert typed in text
    doc.write_text(text.replace(typed, f"| {first['figure']} | {first['wall'] / 2:.2f} |"), encoding="utf-8")
    capsys.readouterr()
    assert report.main(["--check"]) == 1
    assert capsys.readouterr().out == "differs: docs/performance.md: benchmark-targets\n"

    doc.write_text(text, encoding="utf-8")
    changed = copy.deepcopy(data["benchmarks"])
    changed["sections"][1]["lines"][0] += " (measured again)"
    data["benchmarks"] = changed
    assert report.main(["--check"]) == 1
    assert capsys.readouterr().out == "differs: docs/performance.md: benchmark-sections\n"
    assert report.main(["--render"]) == 0                     # written again: the check passes
    assert report.main(["--check"]) == 0
    assert " (measured again)" in doc.read_text(encoding="utf-8")


def test_the_committed_recording_has_what_the_regions_show():
    result = json.loads((report.DATA / "benchmarks.json").read_text(encoding="utf-8"))["result"]
    titles = [s["title"] for s in result["sections"]]
    assert titles[0] == "machine" and titles[-1] == targets.TITLE and len(titles) > 10
    assert result["targets"] and all(set(r) == {"figure", "wall", "cpu", "target", "met"} for r in result["targets"])
    assert result["commit"] and result["date"] and result["machine"]["load"] and result["load_end"]
