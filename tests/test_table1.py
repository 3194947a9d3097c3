"""Table 1 (and the friction of Section 5) is stated once for the study, in paper.json, and once for the
FMUs, as their declared start values (fmus/shared/plant_interface.py): these tests keep the two equal.
The examples that repeated Table 1 now extend paper.json; examples/native_plant_renamed.json, which
cannot, leaves it to its FMU's start values."""
import json
from pathlib import Path

import pytest
from fmpy import read_model_description

from cosim.description import config
from fmus import build
from fmus.build_native import NATIVE
from fmus.toolchain import compiler
from studies import reference

ROOT = Path(__file__).resolve().parent.parent

PAPER = json.loads((ROOT / "paper.json").read_text(encoding="utf-8"))
PLANT = {k: v for name, value in PAPER["components"]["plant"]["parameters"].items()
         for k, v in config.expand_value(name, value).items()}


def declared_starts(path):
    """{scalar name: start value} of an FMU's parameters; an FMI 3.0 array's start "a b" is name[1], name[2]."""
    starts = {}
    for v in read_model_description(str(path)).modelVariables:
        if v.causality == "parameter" and v.start is not None:
            values = [float(x) for x in str(v.start).split()]
            starts.update(config.expand_value(v.name, values) if v.dimensions else {v.name: values[0]})
    return starts


@pytest.mark.parametrize("name", ["plant", "plant_fmi3", "native_plant", "native_plant_deg"])
def test_paper_json_plant_parameters_are_the_plant_fmus_start_values(name):
    if name in NATIVE and compiler() is None:
        pytest.skip("no C compiler: the native plants cannot be built")
    starts = declared_starts(build.ensure_built([name])[name])
    renamed = json.loads((ROOT / "examples" / "native_plant_renamed.json").read_text())["components"]["plant"]
    skip = {f"{n}[{i}]" for n in renamed["variables"] for i in (1, 2)} if name == "native_plant_deg" else set()
    expected = {k: v for k, v in PLANT.items() if k not in skip}
    assert {k: starts.get(k) for k in expected} == expected
    assert {"m1", "J1", "g", "eta_v[2]", "mu_c[1]"} <= set(expected)    # Table 1 and the friction are compared


def test_the_reference_loop_reads_table1_from_paper_json():
    """studies/reference.py states no values of its own: its arm is paper.json's plant."""
    assert reference.PARAMS == {k: PLANT[k] for k in ("m1", "m2", "l1", "l2", "J1", "J2", "g")}
    assert reference.FRICTION == {"eta_v": (PLANT["eta_v[1]"], PLANT["eta_v[2]"]),
                                  "mu_c": (PLANT["mu_c[1]"], PLANT["mu_c[2]"])}
