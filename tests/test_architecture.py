"""The architecture as facts that can be checked: who imports whom, who owns which fact.

The import graph is read from the source with ``ast`` (imports inside functions count too): the
master (cosim) never imports our FMUs (fmus) nor the paper's analysis (paper_analysis, a plug-in
it reaches by name only), and no two modules (of cosim, fmus, paper_analysis and studies) import each other,
directly or through others.  Facts with one owner: the algorithm names (the registry, which the schema file
lists for editors), the experiment settings (the system schema's definition, which the sweep
schema refers to).  The parsed description is never rewritten by the structure built from it.
"""
import ast
import copy
import functools
import json
from pathlib import Path

import pytest

from cosim.description import config
from cosim.errors import ConfigError
from cosim.fmi import loader
from cosim.run import execution
from cosim.run.algorithms import ALGORITHMS, DEFAULT_ALGORITHM, Algorithm
from cosim.sweep import cli as sweep_cli

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("cosim", "fmus", "paper_analysis", "studies")
MAX_LINES = 400


def modules():
    """{module name: path} of every Python module of the installed packages."""
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


def imports(name, path, known=None):
    """Project modules imported anywhere in one module (absolute and relative imports); ``known``: modules()."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            found.add(base)
            found |= {f"{base}.{a.name}" for a in node.names}
    known = modules() if known is None else known
    return {m for m in found if m in known and m != name}


def graph():
    """{module: the project modules it imports}: read once per process (half a second), a copy to each test."""
    return {name: set(deps) for name, deps in _graph().items()}


@functools.cache
def _graph():
    known = modules()
    return {name: imports(name, path, known) for name, path in known.items()}


def test_the_master_never_imports_our_fmus():
    offending = {name: sorted(m for m in deps if m.split(".")[0] == "fmus")
                 for name, deps in graph().items() if name.split(".")[0] == "cosim"}
    assert not {k: v for k, v in offending.items() if v}


def test_the_master_never_imports_the_papers_analysis():
    """The paper's analysis reaches cosim through the entry point group cosim.analyses only."""
    edges = graph()
    assert any(m.startswith("cosim.") for m in edges["paper_analysis.plugin"])    # the check sees that package
    offending = {name: sorted(m for m in deps if m.split(".")[0] == "paper_analysis")
                 for name, deps in edges.items() if name.split(".")[0] == "cosim"}
    assert not {k: v for k, v in offending.items() if v}


def test_the_system_schema_leaves_the_analysis_settings_to_the_plugin():
    """The system schema knows one analysis key, the plug-in's name; the paper's settings (and Table 2)
    are in the plug-in's schema."""
    settings = config.system_schema()["$defs"]["analysis_settings"]
    assert set(settings["properties"]) == {"plugin"} and settings["additionalProperties"] is True
    from paper_analysis import plugin

    assert {"position", "paper_rms", "paper_observer"} <= set(plugin.ANALYSIS.schema()["properties"])


def test_the_import_graph_has_no_cycles():
    edges = graph()
    # a package's __init__ re-exporting its submodules is not a cycle of the code
    edges = {n: {m for m in deps if not n.startswith(m + ".")} for n, deps in edges.items()}
    state, cycles = {}, []

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == "open":
                cycles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    assert not cycles


def test_the_import_check_sees_an_import_inside_a_function(tmp_path):
    source = tmp_path / "x.py"
    source.write_text("def f():\n    from fmus import build\n    from .fmi import loader\n")
    assert imports("cosim.x", source) >= {"fmus", "fmus.build", "cosim.fmi.loader"}


def test_no_module_is_over_400_lines():
    long = {name: n for name, path in modules().items()
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long


def test_the_schema_file_lists_the_registered_algorithms():
    on_disk = json.loads(config.SCHEMA_PATH.read_text(encoding="utf-8"))
    assert on_disk["$defs"]["experiment_settings"]["properties"]["algorithm"]["enum"] == list(ALGORITHMS)
    assert on_disk["$defs"]["experiment_settings"]["properties"]["algorithm"]["default"] == DEFAULT_ALGORITHM
    assert config.Experiment(stop=1.0, step=0.1).algorithm == DEFAULT_ALGORITHM
    assert sum(cls.default for cls in ALGORITHMS.values()) == 1
    assert all(issubclass(cls, Algorithm) and cls.name == name for name, cls in ALGORITHMS.items())


def write(path, data):
    path.write_text(json.dumps(data))
    return path


def test_a_sweep_checks_its_experiment_as_the_system_description_does(tmp_path, capsys):
    """The drift bug: the sweep kept its own copy of the experiment schema and accepted
    loop_tolerance = -1 (exit 0) where the system description refused it (exit 2)."""
    system = json.loads((ROOT / "paper.json").read_text())
    system["experiment"]["loop_tolerance"] = -1
    assert execution_exit(tmp_path, system) == 2
    sweep = write(tmp_path / "sweep.json", {"system": str(ROOT / "paper.json"), "experiment": {"loop_tolerance": -1},
                                            "parameters": {"plant.mu_c": {"grid": [1.0]}}})
    assert sweep_cli.main([str(sweep), "--validate"]) == 2
    err = capsys.readouterr().err
    assert "$.experiment.loop_tolerance: -1 is less than or equal to the minimum of 0" in err
    bad_key = write(tmp_path / "sweep2.json", {"system": str(ROOT / "paper.json"), "experiment": {"stpo": 1},
                                               "parameters": {"plant.mu_c": {"grid": [1.0]}}})
    assert sweep_cli.main([str(bad_key), "--validate"]) == 2
    assert "$.experiment: unknown key 'stpo' (did you mean 'stop'?)" in capsys.readouterr().err


def execution_exit(tmp_path, data):
    try:
        config.load(write(tmp_path / "system.json", data))
    except ConfigError as exc:
        return exc.exit_code
    return 0


def test_the_structure_leaves_the_description_as_written(tmp_path):
    data = json.loads((ROOT / "paper.json").read_text())
    data["components"]["plant"]["variables"] = {"start_angle": "q0"}
    data["components"]["plant"]["parameters"] = {"start_angle": [0.3, 0.4], "m2": 1.5}
    system = config.load(write(tmp_path / "aliased.json", data)).system("NDO-PD")
    before = copy.deepcopy(system)
    run = execution.Run(system)
    assert system == before
    assert system.components["plant"].parameters == {"start_angle[1]": 0.3, "start_angle[2]": 0.4, "m2": 1.5}
    assert run.structure.start_values["plant"] == {"q0[1]": 0.3, "q0[2]": 0.4, "m2": 1.5}


class _Provider:
    """A provider of builtin FMUs registered at run time (as a notebook or another package would)."""

    def __init__(self, path):
        self.path, self.asked = path, []

    def names(self):
        return ["gain_block"]

    def paths(self, requests):
        self.asked.append(list(requests))
        return [self.path for _ in requests]


def test_a_registered_provider_offers_builtin_names(tmp_path, fmu_paths):
    provider = _Provider(fmu_paths["trajectory"])
    loader.register_provider(provider)
    try:
        data = json.loads((ROOT / "paper.json").read_text())
        data["components"]["trajectory"]["fmu"] = "builtin:gain_block"
        system = config.load(write(tmp_path / "system.json", data)).system("NDO-PD")
        files = loader.load_fmus(system)
        assert provider.asked == [[("gain_block", {})]]    # asked once, for all of its requests
        assert files["trajectory"].path == Path(fmu_paths["trajectory"])
        assert "gain_block" in loader.builtin_names() and "plant" in loader.builtin_names()
    finally:
        loader._PROVIDERS.remove(provider)


def test_one_experiment_definition_for_descriptions_sweeps_and_the_experiment_type():
    """A new experiment setting is one schema property and one field of config.Experiment: the
    sweep schema refers to the system schema's definition, and run ids hash every field."""
    from dataclasses import fields

    from cosim.sweep import spec

    settings = config.system_schema()["$defs"]["experiment_settings"]["properties"]
    assert set(settings) == {f.name for f in fields(config.Experiment)}
    sweep_schema = spec.schema()
    assert sweep_schema["properties"]["experiment"]["$ref"] == "system.schema.json#/$defs/experiment_settings"
    assert sweep_schema["properties"]["analysis"]["$ref"] == "system.schema.json#/$defs/analysis_settings"


#: The floors of cosim, from the ground up (cosim/__init__.py): a module imports its own floor and those below.
FLOORS = {"cosim.errors": 0, "cosim.fmi": 1, "cosim.description": 2, "cosim.run": 3, "cosim.results": 4}
TOP = 5   # the commands: cosim.cli, cosim.master, cosim.sweep
#: The documented upward arrows (cosim/__init__.py): SSP export resolves connections with the system structure,
#: writes its archive atomically and is a command of its own.
UPWARD = {("cosim.description.ssp_export", "cosim.run.system"), ("cosim.description.ssp_export", "cosim.results.output"),
          ("cosim.description.ssp_export", "cosim.cli")}


def floor(module):
    return next((level for prefix, level in FLOORS.items() if module == prefix or module.startswith(prefix + ".")), TOP)


def test_cosim_reads_in_four_floors_with_no_upward_arrow_but_the_documented_ones():
    edges = {(n, m) for n, deps in graph().items() if n.startswith("cosim.") for m in deps
             if m.startswith("cosim.") and not n.startswith(m + ".") and floor(m) > floor(n)}
    assert edges == UPWARD
    assert {floor(n) for n in modules() if n.startswith("cosim.")} == set(range(TOP + 1))


def test_every_module_of_cosim_is_in_its_floors_map():
    """The module map of each floor's __init__ lists every module of that floor, and nothing that is not there."""
    for package in ("cosim.fmi", "cosim.description", "cosim.run", "cosim.results"):
        folder = ROOT / package.replace(".", "/")
        doc = ast.get_docstring(ast.parse((folder / "__init__.py").read_text(encoding="utf-8")), clean=False)
        listed = {line.split()[0].rstrip("/") for line in doc.splitlines()[1:] if line.startswith("  ") and
                  not line.startswith("   ")}
        present = {p.stem for p in folder.glob("*.py") if p.stem != "__init__"} | {
            p.name for p in folder.iterdir() if p.is_dir() and p.name != "__pycache__"}
        assert listed == present, package
