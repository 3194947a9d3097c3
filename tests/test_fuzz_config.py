"""Fuzzing the system-description loader: mutated copies of paper.json never raise anything but
the master's own errors (CosimError subclasses), neither in ``config.load`` nor in
``Study.system``.

Each example applies one to four mutations to paper.json (delete a key or element, replace a
value with random JSON, nest it in a list or object, add or rename a key, duplicate a list
element, and on the text: truncate, insert a character, repeat a key), writes the file, loads
it and, when it loads, builds every variant and one unknown variant with random command-line
overrides.  The values drawn include the names the description uses, so that many mutants get
past the JSON Schema and reach the semantic checks.
"""
import copy
import json
import math
import os
from collections import Counter

import pytest
from errorfmus.cosimerr_harness import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.description import config
from cosim.errors import ConfigError, CosimError
from cosim.run.algorithms import ALGORITHMS

PAPER = json.loads((ROOT / "paper.json").read_text(encoding="utf-8"))
EXAMPLES = int(os.environ.get("COSIM_FUZZ_EXAMPLES", "200"))  # CI: 200; a longer campaign: more
NAMES = ["plant", "controller", "observer", "trajectory", "plant.q", "plant.q[1]", "plant.tau", "controller.tau",
         "observer.f_hat", "trajectory.qd", "builtin:plant", "builtin:nothing", "NDO-PD", "NTSMC", "gauss-seidel",
         "jacobi", "fmu", "parameters", "from", "to", "stop", "step", "start", "remove", "variants", "x.y", "",
         "../../etc/passwd.fmu", "C:\\model.fmu"]
NUMBERS = [0, -1, 1, 0.001, 1e-300, 5e-324, 1e308, -1e308, 2 ** 63, 10 ** 400, math.nan, math.inf, -math.inf]

scalars = (st.none() | st.booleans() | st.integers(-10 ** 6, 10 ** 6) | st.floats() | st.sampled_from(NUMBERS)
           | st.text(max_size=10) | st.sampled_from(NAMES))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3)
                      | st.dictionaries(st.text(max_size=6) | st.sampled_from(NAMES), inner, max_size=3), max_leaves=6)
keys = st.sampled_from(NAMES) | st.text(max_size=8)
OUTCOMES = Counter()


def nodes(node, path=()):
    """Every (path, node) of a JSON tree, root first."""
    yield path, node
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, child in items:
        yield from nodes(child, path + (key,))


def parent_of(doc, path):
    for key in path[:-1]:
        doc = doc[key]
    return doc


def mutate(doc, data):
    """One random structural mutation of ``doc`` (in place); returns the new root."""
    path, node = data.draw(st.sampled_from(list(nodes(doc))), label="node")
    op = data.draw(st.sampled_from(["delete", "replace", "nest", "add_key", "rename_key", "duplicate"]), label="op")
    if op in ("delete", "replace", "nest") and not path:
        op = "replace" if op == "delete" else op
    if op == "delete":
        del parent_of(doc, path)[path[-1]]
        return doc
    if op in ("replace", "nest"):
        new = data.draw(values, label="value") if op == "replace" else data.draw(
            st.sampled_from([[node], {"value": node}, [[node]]]), label="nesting")
        if not path:
            return new
        parent_of(doc, path)[path[-1]] = new
        return doc
    if op == "add_key" and isinstance(node, dict):
        node[data.draw(keys, label="key")] = data.draw(values, label="value")
    elif op == "rename_key" and isinstance(node, dict) and node:
        old = data.draw(st.sampled_from(sorted(node)), label="old key")
        node[data.draw(keys, label="new key")] = node.pop(old)
    elif op == "duplicate" and isinstance(node, list) and node:
        node.append(copy.deepcopy(data.draw(st.sampled_from(node), label="element")))
    return doc


def mutate_text(text, data):
    op = data.draw(st.sampled_from(["none", "none", "truncate", "insert", "repeat_key"]), label="text op")
    if op == "truncate":
        return text[:data.draw(st.integers(0, len(text)), label="cut")]
    if op == "insert":
        at = data.draw(st.integers(0, len(text)), label="at")
        return text[:at] + data.draw(st.sampled_from(list('{}[],:"\\x0\n\x00\ufeff')), label="char") + text[at:]
    if op == "repeat_key":
        return text.replace('"plant": {', '"plant": {"fmu": "builtin:plant"}, "plant": {', 1)
    return text


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@settings(max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_loader_raises_only_its_own_errors(folder, data):
    doc = copy.deepcopy(PAPER)
    for _ in range(data.draw(st.integers(1, 4), label="mutations")):
        doc = mutate(doc, data)
    path = folder / "mutant.json"
    path.write_text(mutate_text(json.dumps(doc, indent=1), data), encoding="utf-8")
    try:
        study = config.load(path)
    except ConfigError as exc:
        assert str(exc) and all(isinstance(p, str) for p in exc.problems)
        OUTCOMES["refused by load"] += 1
        return
    overrides = data.draw(st.fixed_dictionaries({}, optional={
        "stop": st.floats() | st.sampled_from(NUMBERS[:10]), "step": st.floats() | st.sampled_from(NUMBERS[:10]),
        "algorithm": st.sampled_from(list(ALGORITHMS))}), label="overrides")
    for variant in study.variant_names + [data.draw(st.text(max_size=5), label="variant")]:
        try:
            system = study.system(variant, overrides)
        except CosimError:
            OUTCOMES["refused by system"] += 1
            continue
        assert system.experiment.n_steps >= 1
        OUTCOMES["system built"] += 1


def test_fuzzing_reached_every_stage():
    """The fuzzer is only worth its time if mutants reach the semantic checks and the system builder
    (runs after the fuzz test; prints what the examples did)."""
    print(f"\nfuzz outcomes over {EXAMPLES} examples: {dict(OUTCOMES)}")
    if not OUTCOMES:
        pytest.skip("the fuzz test did not run in this session")
    assert OUTCOMES["refused by load"] > 0
    assert OUTCOMES["system built"] > 0
    assert OUTCOMES["refused by system"] > 0
