"""Descriptions found valid, remembered between runs (cosim.description.valid_cache): the same data is not
checked again, and nothing else escapes the check: other data, another schema, another checker, an invalid
description (checked and reported every time), a file of the cache that does not hold its key, a cache that
cannot be written.  The same for the model descriptions of FMUs (cosim.fmi.model_checks): one without a
flaw is read once, as fmpy reads it; one with a flaw, another XML or another reader is read again."""
import json
import os
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import attrs
import fmpy
import jsonschema
import pytest
from fmpy import read_model_description

from cosim.description import config, valid_cache
from cosim.errors import ConfigError
from cosim.fmi import model_checks

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def checks(tmp_path, monkeypatch):
    """An empty cache of this test's; the number of schema checks that jsonschema made."""
    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("COSIM_VALID_CACHE", raising=False)
    made = []
    real = jsonschema.Draft202012Validator

    def counting(*args, **kwargs):
        made.append(args[0].get("$id"))
        return real(*args, **kwargs)

    monkeypatch.setattr(jsonschema, "Draft202012Validator", counting)
    return made


def description(tmp_path, name="system.json", **changes):
    data = json.loads((ROOT / "paper.json").read_text())
    data["experiment"].update(changes)
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


PROBE = "import sys; from cosim.description import config; config.load(sys.argv[1]); print('jsonschema' in sys.modules)"


def test_a_valid_description_is_checked_once(checks, tmp_path):
    path = description(tmp_path)
    first = config.load(path)
    assert config.load(path).data == first.data and len(checks) == 1
    assert len(list((tmp_path / "cache" / "valid").iterdir())) == 1
    e = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", PROBE, str(path)], env=e, capture_output=True, text=True, check=True)
    assert out.stdout == "False\n"                           # the next process does not even import jsonschema


def test_other_data_is_checked(checks, tmp_path):
    config.load(description(tmp_path))
    config.load(description(tmp_path, "other.json", stop=3.0))
    config.load(description(tmp_path, "int.json", stop=10))     # 10 and 10.0: not the same data
    assert len(checks) == 3


def test_an_invalid_description_is_checked_and_reported_every_time(checks, tmp_path):
    path = description(tmp_path, step="0.001")
    for _ in range(2):
        with pytest.raises(ConfigError) as exc:
            config.load(path)
        assert "$.experiment.step: '0.001' is not of type 'number'" in exc.value.problems
    assert len(checks) == 2 and not list((tmp_path / "cache" / "valid").iterdir())


def test_another_schema_or_checker_is_another_key(checks, tmp_path, monkeypatch):
    data = json.loads((ROOT / "paper.json").read_text())
    schema = config.system_schema()
    keys = {valid_cache.key(data, schema, schema)}
    schema["$defs"]["experiment_settings"]["properties"]["stop"]["minimum"] = 100
    keys.add(valid_cache.key(data, schema, config.system_schema()))
    monkeypatch.setattr(valid_cache, "CHECKERS", ("jsonschema", "json"))
    keys.add(valid_cache.key(data, config.system_schema(), config.system_schema()))
    assert len(keys) == 3 and None not in keys


@pytest.mark.parametrize("content", ["", "garbage", "0" * 64])
def test_a_file_that_does_not_hold_its_key_is_not_believed(checks, tmp_path, content):
    path = description(tmp_path)
    config.load(path)
    (entry,) = (tmp_path / "cache" / "valid").iterdir()
    entry.write_text(content)
    config.load(path)
    assert len(checks) == 2 and entry.read_text() == entry.name


@pytest.mark.parametrize("how", ["not a folder", "others may write", "off"])
def test_a_cache_that_cannot_be_used_only_costs_the_check(checks, tmp_path, monkeypatch, how):
    cache = tmp_path / "cache"
    if how == "not a folder":
        cache.write_text("")
    elif how == "others may write":
        (cache / "valid").mkdir(parents=True)
        (cache / "valid").chmod(0o777)
    else:
        monkeypatch.setenv("COSIM_VALID_CACHE", "off")
    path = description(tmp_path)
    config.load(path)
    config.load(path)
    assert len(checks) == 2


def test_data_that_is_not_plain_json_has_no_key():
    assert valid_cache.key({"x": object()}, {}) is None
    assert valid_cache.key({1: "a", "b": 2}, {}) is None        # keys that cannot be sorted


def test_the_oldest_files_beyond_the_limit_are_removed(checks, tmp_path, monkeypatch):
    monkeypatch.setattr(valid_cache, "KEEP", 2)
    for stop in (1.0, 2.0, 3.0):
        config.load(description(tmp_path, stop=stop))
    assert len(list((tmp_path / "cache" / "valid").iterdir())) == 2


# --- model descriptions found without a flaw (cosim.fmi.model_checks) ----------------------------------
@pytest.fixture
def reads(tmp_path, monkeypatch):
    """An empty cache of this test's; the model descriptions fmpy read (their XML files)."""
    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("COSIM_VALID_CACHE", raising=False)
    made, real = [], model_checks.read_model_description
    monkeypatch.setattr(model_checks, "read_model_description",
                        lambda xml, **kwargs: made.append(Path(xml).name) or real(xml, **kwargs))
    return made


def model(tmp_path, name="modelDescription.xml", fmu="plant", change=lambda xml: xml):
    """The model description of a paper FMU (build/), ``change``d, as a file of its own."""
    from fmus import build

    with zipfile.ZipFile(build.ensure_built([fmu])[fmu]) as zf:
        xml = zf.read("modelDescription.xml").decode()
    path = tmp_path / name
    path.write_text(change(xml))
    return path


def test_a_model_description_without_a_flaw_is_read_once(reads, tmp_path):
    xml = model(tmp_path)
    first, second = model_checks.read("plant.fmu", xml), model_checks.read("plant.fmu", xml)
    assert len(reads) == 1 and first[1] == second[1] == []
    assert attrs.asdict(second[0]) == attrs.asdict(read_model_description(str(xml)))   # what fmpy reads
    assert model_checks.read("plant.fmu", model(tmp_path, "other.xml", change=lambda x: x.replace(
        'description="', 'description="changed: ', 1)))[0].description.startswith("changed: ")
    assert reads == ["modelDescription.xml", "other.xml"]                  # another XML: read


def test_a_model_description_with_a_flaw_is_read_and_warned_of_every_time(reads, tmp_path):
    xml = model(tmp_path, change=lambda x: x.replace('unit="rad"', 'unit="furlong"', 1))
    warnings = [model_checks.read("plant.fmu", xml)[1] for _ in range(2)]
    assert warnings[0] == warnings[1] and "furlong" in warnings[0][0] and len(reads) == 4   # checked, then read
    assert not list((tmp_path / "cache" / "models").iterdir())             # nothing remembered


@pytest.mark.parametrize("content", ["", "garbage", "another key", "not a model description"])
def test_a_file_that_does_not_hold_its_model_description_is_not_believed(reads, tmp_path, content):
    xml = model(tmp_path)
    model_checks.read("plant.fmu", xml)
    (entry,) = (tmp_path / "cache" / "models").iterdir()
    md = pickle.loads(entry.read_bytes())[1]
    entry.write_bytes({"": b"", "garbage": b"garbage", "another key": pickle.dumps(("0" * 64, md)),
                       "not a model description": pickle.dumps((entry.name, "md"))}[content])
    assert attrs.asdict(model_checks.read("plant.fmu", xml)[0]) == attrs.asdict(md) and len(reads) == 2
    assert pickle.loads(entry.read_bytes())[0] == entry.name                # remembered again


def test_another_reader_is_another_key(reads, tmp_path, monkeypatch):
    xml = model(tmp_path)
    model_checks.read("plant.fmu", xml)
    monkeypatch.setattr(fmpy, "__version__", "0.0.0")
    model_checks.read("plant.fmu", xml)
    monkeypatch.setenv("COSIM_VALID_CACHE", "off")
    model_checks.read("plant.fmu", xml)
    assert len(reads) == 3 and len(list((tmp_path / "cache" / "models").iterdir())) == 2
