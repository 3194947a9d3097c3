"""Analyses as plug-ins (cosim.results.analysis): the master and the sweep call an analysis only by
the name a description gives, in the order its docstring documents; without one a run gets the
generic summary; a wrong name or wrong settings are config errors with their JSON path.

The plug-in of these tests is registered at run time, as a notebook would: the mean of one
recorded signal, checked against its closed form (the clock FMU's y = t on a uniform grid from 0
to T has the mean T / 2).
"""
import csv
import json

import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import ROOT, main, write_system

from cosim.results import analysis as analyses
from cosim.sweep import cli as sweep_cli

CLOCK = {"start": 0.0, "stop": 2.0, "step": 0.25}      # y = t at 9 samples: mean 1.0
PAPER = ROOT / "paper.json"


class MeanAnalysis:
    """The mean of one recorded signal; ``calls`` records every call (method name) in order."""

    outputs = ("mean",)

    def __init__(self):
        self.calls = []

    def schema(self):
        self.calls.append("schema")
        return {"type": "object", "required": ["plugin", "signal"], "additionalProperties": False,
                "properties": {"plugin": {"const": "mean"}, "signal": {"type": "string"}}}

    def check(self, settings, runs):
        self.calls.append("check")
        self.checked = [r.system.variant for r in runs]
        return [f"$.analysis.signal: the mean of {settings['signal']}"]

    def report(self, settings, finished, out, figures):
        self.calls.append("report")
        self.finished = [(r.variant, r.status, r.steps) for r in finished]
        means = {}
        for r in finished:
            with open(r.path, newline="") as fh:
                values = [float(row[settings["signal"]]) for row in csv.DictReader(fh)]
            means[r.variant] = sum(values) / len(values)
        (out / "mean.csv").write_text("".join(f"{v},{m!r}\n" for v, m in means.items()))
        print("means: " + ", ".join(f"{v} {m:g}" for v, m in means.items()))
        return [], ["  (a note of the mean analysis)"]

    def columns(self, settings, runs):
        self.calls.append("columns")
        return ["mean"]

    def values(self, settings, frame):
        self.calls.append("values")
        y = frame[settings["signal"]]
        return {"mean": float(sum(y) / len(y))}

    def summary_columns(self, settings, columns):
        self.calls.append("summary_columns")
        return {"mean": "mean min/median/max"}

    def sweep_figures(self, settings, plan, frame, out):
        self.calls.append("sweep_figures")
        path = out / "means.txt"
        path.write_text(" ".join(repr(v) for v in frame["mean"]))
        return [path]


@pytest.fixture(scope="module")
def fmus():
    return cosimerr_builder.build("cosimerr_crash_py").parent


@pytest.fixture
def mean():
    plugin = MeanAnalysis()
    analyses.register_analysis("mean", plugin)
    yield plugin
    analyses.unregister_analysis("mean")


def clock(folder, fmus, **extra):
    return write_system(folder, {"f": {"fmu": str(fmus / "cosimerr_failing_step.fmu"),
                                       "parameters": {"fail_time": 5.0}}},
                        experiment=CLOCK, outputs={"variables": ["f.y"]}, **extra)


def files(folder):
    """The files a command wrote into its output folder (its lock left out)."""
    return sorted(p.name for p in folder.iterdir() if p.name != ".cosim.lock")


def test_without_an_analysis_a_run_gets_the_generic_summary(tmp_path, capsys, fmus):
    code, out, err = main(capsys, clock(tmp_path, fmus), "-q", "-o", tmp_path / "out")
    assert code == 0, err
    assert "system.json: 1 run(s) in " in out and f"results in {tmp_path / 'out'}" in out
    assert "  base         ok           8 steps\n" in out and "  files: base.csv\n" in out
    assert "paper" not in (out + err).lower() and "rms" not in out.lower()
    assert files(tmp_path / "out") == ["base.csv"]


def test_the_master_calls_a_registered_analysis_in_the_documented_order(tmp_path, capsys, fmus, mean):
    path = clock(tmp_path, fmus, analysis={"plugin": "mean", "signal": "f.y"}, variants={"a": {}, "b": {}})
    code, out, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == 0, err
    assert mean.calls == ["schema", "check", "report"]
    assert mean.checked == ["a", "b"] and mean.finished == [("a", "ok", 8), ("b", "ok", 8)]
    assert "warning: $.analysis.signal: the mean of f.y" in err
    rows = dict(line.split(",") for line in (tmp_path / "out" / "mean.csv").read_text().splitlines())
    assert {v: float(m) for v, m in rows.items()} == pytest.approx({"a": 1.0, "b": 1.0}, rel=1e-15)
    # its table before the summary of the runs, its note after it
    assert out.index("means: a 1, b 1") < out.index("system.json: 2 run(s)") < out.index("(a note of the mean")


def test_a_variant_may_not_take_the_name_of_an_analysis_output(tmp_path, capsys, fmus, mean):
    path = clock(tmp_path, fmus, analysis={"plugin": "mean", "signal": "f.y"}, variants={"mean": {}})
    code, _, err = main(capsys, path, "-q", "-o", tmp_path / "out")
    assert code == 2 and "the name 'mean' is taken by an output of its own (mean.csv)" in err


def test_the_sweep_calls_a_registered_analysis_in_the_documented_order(tmp_path, capsys, fmus, mean):
    system = clock(tmp_path, fmus, analysis={"plugin": "mean", "signal": "f.y"})
    sweep = tmp_path / "sweep.json"
    sweep.write_text(json.dumps({"system": str(system), "parameters": {"f.fail_time": {"grid": [5.0, 6.0, 7.0]}}}))
    code = sweep_cli.main([str(sweep), "-o", str(tmp_path / "out"), "--serial", "--in-process", "-q"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert mean.calls == ["schema", "columns", "values", "values", "values", "summary_columns", "sweep_figures"]
    with open(tmp_path / "out" / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["mean"]) for r in rows] == pytest.approx([1.0] * 3, rel=1e-15)
    assert "mean min/median/max" in out
    assert (tmp_path / "out" / "means.txt").read_text().split() == [r["mean"] for r in rows]


def test_a_sweep_whose_recorded_signal_is_text_says_why_its_rows_have_no_values(tmp_path, capsys, mean):
    """The sweep keeps a run's values as numbers (cosim.results.recorder.SeriesRecorder): a Boolean is 0/1 and
    has its mean; a String recorded beside it leaves nothing to compute on, which the row's error says."""
    from conformance.build import fmu as conformance_fmu

    rows = {}
    for recorded in (["c.b"], ["c.b", "c.s"]):
        folder = tmp_path / str(len(recorded))
        folder.mkdir()
        system = write_system(folder, {"c": {"fmu": str(conformance_fmu("cs"))}}, experiment=CLOCK,
                              outputs={"variables": recorded}, analysis={"plugin": "mean", "signal": "c.b"})
        sweep = folder / "sweep.json"
        sweep.write_text(json.dumps({"system": str(system), "parameters": {"c.gain": {"grid": [1.0]}}}))
        assert sweep_cli.main([str(sweep), "-o", str(folder / "out"), "--serial", "--in-process", "-q"]) == 0, \
            capsys.readouterr().err
        with open(folder / "out" / "runs.csv", newline="") as fh:
            rows[len(recorded)] = next(csv.DictReader(fh))
    assert rows[1]["status"] == "ok" and rows[1]["error"] == "" and 0.0 <= float(rows[1]["mean"]) <= 1.0
    assert rows[2]["status"] == "ok" and rows[2]["mean"] in ("", "nan")
    assert rows[2]["error"] == "no analysis values: a recorded signal is not a number (a String or Binary)"


def test_a_sweep_of_a_system_without_an_analysis_has_rows_without_metrics(tmp_path, capsys, fmus):
    sweep = tmp_path / "sweep.json"
    sweep.write_text(json.dumps({"system": str(clock(tmp_path, fmus)), "parameters": {"f.fail_time": {"grid": [5.0]}}}))
    assert sweep_cli.main([str(sweep), "-o", str(tmp_path / "out"), "--serial", "--in-process", "-q"]) == 0
    with open(tmp_path / "out" / "runs.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert header == ["run_id", "variant", "f.fail_time", "status", "error", "steps", "wall_s"]
    assert files(tmp_path / "out") == ["fmus.json", "runs.csv"]


def test_an_unknown_analysis_is_a_config_error_naming_the_installed_ones(tmp_path, capsys, fmus, mean):
    code, _, err = main(capsys, clock(tmp_path, fmus, analysis={"plugin": "maen"}), "--validate")
    assert code == 2
    assert "$.analysis.plugin: no analysis 'maen' (did you mean 'mean'?); installed analyses: mean" in err


def test_settings_the_analysis_schema_refuses_are_config_errors_with_their_json_path(tmp_path, capsys, fmus, mean):
    code, _, err = main(capsys, clock(tmp_path, fmus, analysis={"plugin": "mean", "signl": "f.y"}), "--validate")
    assert code == 2
    assert "problem(s) in the settings of the analysis 'mean'" in err
    assert "$.analysis: 'signal' is a required property" in err
    assert "$.analysis: unknown key 'signl' (did you mean 'signal'?)" in err


def test_the_papers_settings_are_checked_by_its_schema(tmp_path, capsys):
    data = json.loads(PAPER.read_text())
    data["analysis"]["from_tme"] = data["analysis"].pop("from_time")
    data["analysis"]["ensemble"]["relative"] = "2e-9"
    (tmp_path / "paper.json").write_text(json.dumps(data))
    code, _, err = main(capsys, tmp_path / "paper.json", "--validate")
    assert code == 2
    assert "$.analysis: unknown key 'from_tme' (did you mean 'from_time'?)" in err
    assert "$.analysis.ensemble.relative: '2e-9' is not of type 'number'" in err


def test_a_sweeps_analysis_settings_are_checked_over_the_systems(tmp_path, capsys):
    sweep = tmp_path / "sweep.json"
    sweep.write_text(json.dumps({"system": str(PAPER), "analysis": {"from_tme": 1.0},
                                 "parameters": {"plant.mu_c": {"grid": [1.0]}}}))
    assert sweep_cli.main([str(sweep), "--validate"]) == 2
    err = capsys.readouterr().err
    assert f"{sweep} (over the $.analysis of paper.json)" in err
    assert "$.analysis: unknown key 'from_tme' (did you mean 'from_time'?)" in err


@pytest.mark.parametrize("analysis, why", [(None, "the description names none ($.analysis.plugin)"),
                                           ({"plugin": "mean", "signal": "f.y"}, "the analysis 'mean' does not")])
def test_ensemble_without_an_analysis_that_runs_ensembles_is_a_config_error(tmp_path, capsys, fmus, mean,
                                                                            analysis, why):
    path = clock(tmp_path, fmus, **({"analysis": analysis} if analysis else {}))
    code, _, err = main(capsys, path, "--ensemble", "4", "--serial", "-o", tmp_path / "out")
    assert code == 2
    assert f"--ensemble needs an analysis that runs ensembles; {why}; leave out --ensemble" in err
    assert not (tmp_path / "out").exists()


def test_an_extension_that_names_another_analysis_replaces_the_bases_settings(tmp_path, capsys, fmus, mean):
    from cosim.description import config, merge

    base = clock(tmp_path, fmus, analysis={"plugin": "mean", "signal": "f.y"})
    assert merge.analysis({"plugin": "a", "x": 1}, {"y": 2}) == {"plugin": "a", "x": 1, "y": 2}
    assert merge.analysis({"plugin": "a", "x": 1}, {"plugin": "b", "y": 2}) == {"plugin": "b", "y": 2}
    extension = tmp_path / "extension.json"
    extension.write_text(json.dumps({"extends": base.name, "analysis": {"signal": "f.u"}}))
    assert config.load(extension).data["analysis"] == {"plugin": "mean", "signal": "f.u"}
