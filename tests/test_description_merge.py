"""The merge rules of a description (cosim.description.merge): a variant's component over the base
system's, an extension's components, variants and experiment over the extended description's; and the
examples that extend paper.json describe paper.json's systems with only what they change."""
import dataclasses
import json
from pathlib import Path

import pytest

from cosim.description import config

ROOT = Path(__file__).resolve().parent.parent

BASE = {
    "components": {
        "trajectory": {"fmu": "builtin:trajectory"},
        "plant": {"fmu": "builtin:plant", "parameters": {"m1": 0.5, "q0": [0.5, 0.5]}},
    },
    "connections": [{"from": "plant.q", "to": "plant.tau"}],
    "experiment": {"stop": 1.0, "step": 0.01, "algorithm": "jacobi"},
    "variants": {
        "cs": {"description": "as it is", "parameters": {"plant": {"m1": 0.6}}},
        "me": {"description": "model exchange", "components": {"plant": {"interface": "model-exchange",
                                                                         "parameters": {"q0": [0.1, 0.2]}}},
               "parameters": {"plant": {"m1": 0.7}}, "experiment": {"step": 0.02}},
    },
}


def write(folder, data, name="system.json"):
    path = folder / name
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_a_variant_component_merges_over_the_base_component(tmp_path):
    """Keys over keys, parameters value by value, the variant's parameters last; a new name adds a component."""
    data = json.loads(json.dumps(BASE))
    data["variants"]["me"]["components"]["extra"] = {"fmu": "builtin:trajectory", "parameters": {"phase": 1.0}}
    study = config.load(write(tmp_path, data))
    me = study.system("me")
    plant = me.components["plant"]
    assert (plant.fmu, plant.interface) == ("builtin:plant", "model-exchange")
    assert plant.parameters == {"m1": 0.7, "q0[1]": 0.1, "q0[2]": 0.2}
    assert me.components["extra"].parameters == {"phase": 1.0} and me.experiment.step == 0.02
    assert study.system("cs").components["plant"].parameters == {"m1": 0.6, "q0[1]": 0.5, "q0[2]": 0.5}
    assert study.system("cs").components["plant"].interface is None


def test_an_extension_merges_components_variants_and_experiment(tmp_path):
    write(tmp_path, BASE, "base.json")
    ext = write(tmp_path, {
        "extends": "base.json",
        "components": {"plant": {"fmu": "builtin:native_plant", "tolerance": 1e-6, "parameters": {"m1": 0.8}}},
        "parameters": {"plant": {"q0": [0.3, 0.4]}},
        "experiment": {"stop": 2.0},
        "variants": {"me": {"description": "changed", "parameters": {"plant": {"q0": [0.0, 0.0]}},
                            "experiment": {"algorithm": "gauss-seidel"}},
                     "new": {"parameters": {"trajectory": {"phase": 2.0}}}},
    })
    study = config.load(ext)
    assert study.variant_names == ["cs", "me", "new"]
    assert study.data["variants"]["me"]["description"] == "changed"
    cs, me, new = (study.system(v) for v in study.variant_names)
    assert (cs.components["plant"].fmu, cs.components["plant"].tolerance) == ("builtin:native_plant", 1e-6)
    assert cs.components["plant"].parameters == {"m1": 0.6, "q0[1]": 0.3, "q0[2]": 0.4}
    assert (cs.experiment.stop, cs.experiment.step, cs.experiment.algorithm) == (2.0, 0.01, "jacobi")
    plant = me.components["plant"]
    assert (plant.fmu, plant.interface, plant.tolerance) == ("builtin:native_plant", "model-exchange", 1e-6)
    assert plant.parameters == {"m1": 0.7, "q0[1]": 0.0, "q0[2]": 0.0}   # the variant's m1 stays
    assert (me.experiment.stop, me.experiment.step, me.experiment.algorithm) == (2.0, 0.02, "gauss-seidel")
    assert new.components["trajectory"].parameters == {"phase": 2.0}
    assert new.components["plant"].parameters == {"m1": 0.8, "q0[1]": 0.3, "q0[2]": 0.4}


#: example -> (the paper.json variant each of its variants is, {component: what the example changes})
EXAMPLES = {
    "native_plant.json": ({"NDO-NTSMC-ME": "NDO-NTSMC", "NDO-PD-ME": "NDO-PD"},
                          {"plant": {"fmu": "builtin:native_plant"}}),
    "paper_fmi3.json": ({}, {c: {"fmu": f"builtin:{c}_fmi3"} for c in ("trajectory", "plant", "observer",
                                                                       "controller")}),
    "mixed_fmi2_fmi3.json": ({}, {c: {"fmu": f"builtin:{c}_fmi3"} for c in ("trajectory", "observer")}),
}


@pytest.mark.parametrize("example", list(EXAMPLES))
def test_an_example_is_paper_json_with_what_it_changes(example):
    """Every variant's system is paper.json's with only the changed keys of the changed components: no Table 1
    value lost or added (the CSV files are compared byte for byte in test_fmi3_blocks.py, test_native_plant.py)."""
    paper = config.load(ROOT / "paper.json")
    study = config.load(ROOT / "examples" / example)
    like, changes = EXAMPLES[example]
    assert study.variant_names == paper.variant_names + list(like)
    for variant in study.variant_names:
        ours, theirs = study.system(variant), paper.system(like.get(variant, variant))
        me = {"interface": "model-exchange", "tolerance": 1e-10} if variant.endswith("-ME") else {}
        expected = {n: dataclasses.replace(c, **changes.get(n, {}), **(me if n == "plant" else {}))
                    for n, c in theirs.components.items()}
        assert ours.components == expected, variant
        assert (ours.connections, ours.experiment, ours.record) == (theirs.connections, theirs.experiment,
                                                                    theirs.record)


def test_an_extension_replaces_connections_removes_a_variant_and_the_analysis(tmp_path):
    """What a system that differs in its wiring needs (examples/native_plant_renamed.json): connections
    replaced whole, a variant removed with null, the analysis removed with null, outputs key by key."""
    data = json.loads(json.dumps(BASE))
    data["analysis"] = {"plugin": "ndo-ntsmc", "position": "plant.q"}
    data["outputs"] = {"variables": ["plant.tau_f"], "decimation": 2}
    write(tmp_path, data, "base.json")
    wiring = [{"from": "plant.q", "to": "plant.tau", "factor": 2.0}]
    study = config.load(write(tmp_path, {"extends": "base.json", "connections": wiring, "variants": {"me": None},
                                         "outputs": {"decimation": 1}, "analysis": None}))
    assert study.variant_names == ["cs"] and "analysis" not in study.data
    assert study.data["connections"] == wiring
    assert study.data["outputs"] == {"variables": ["plant.tau_f"], "decimation": 1}
    assert [c.factor for c in study.system("cs").connections] == [2.0]
