"""docs/interop.md's one-FMU comparison with fmpy (studies/single_fmu_check.py) measures what the tests compare.

The study runs tests/support/single_fmu_cases.py's CASES (tests/test_single_fmu.py asserts their bounds) and
the input-table and flawed-FMU runs of tests/test_input_tables.py and tests/test_errors_model_checks.py; its
committed data (docs/data/single-fmu.json) must hold exactly the current cases with their current settings,
and every comparison with fmpy in tests/test_single_fmu.py must go through a case, so that a case added,
changed or written inline fails here until ``python -m studies.report --only single-fmu`` is run.  No run,
no child process: the measurement itself is the report's.
"""
import ast
import json
from pathlib import Path

from support.single_fmu_cases import CASES

from studies import report, single_fmu_check

HERE = Path(__file__).resolve().parent


def test_the_committed_data_is_the_current_case_list():
    data = report.load_data(["single-fmu"])["single-fmu"]
    cases = single_fmu_check.cases()
    assert list(data) == list(cases), "the case list changed: run python -m studies.report --only single-fmu"
    for name, case in cases.items():
        assert data[name]["settings"] == json.loads(json.dumps(single_fmu_check.settings(case))), \
            f"{name}: its settings changed: run python -m studies.report --only single-fmu"
        assert data[name]["bound"] == [case.rtol, case.atol], name


def test_every_case_is_asserted_and_every_fmpy_comparison_is_a_case():
    """Each CASES name is run by a test of test_single_fmu.py (a string it names), and a test there that calls
    fmpy.simulate_fmu runs a case (``case(...)``) too: no comparison the study leaves out."""
    tree = ast.parse((HERE / "test_single_fmu.py").read_text(encoding="utf-8"))
    named = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert set(CASES) <= named, f"cases no test runs: {sorted(set(CASES) - named)}"
    for test in (n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")):
        calls = [c.func for c in ast.walk(test) if isinstance(c, ast.Call)]
        by_fmpy = any(isinstance(f, ast.Attribute) and f.attr == "simulate_fmu" for f in calls)
        by_case = any(isinstance(f, ast.Name) and f.id == "case" for f in calls)
        assert by_case or not by_fmpy, f"{test.name} compares with fmpy outside single_fmu_cases.CASES"


def test_the_table_says_which_runs_differ():
    """The renderer on a made-up result: a run whose times differ and an fmusim that refused are said so."""
    data = report.load_data(["single-fmu"])["single-fmu"]
    name, one = next(iter(data.items()))
    made = {name: dict(one, times_equal=False, max_time_difference=1e-9,
                       fmusim={"exit": 3, "message": "Variable \"n\" is bad."})}
    text = single_fmu_check.render(made)
    assert "differ by 1e-09" in text and "exit 3 [1]" in text and '[1] fmusim exits with 3: Variable "n" is bad.' \
        in text
