"""A system description that extends another: the other's system with new parameter values.

``{"extends": "paper.json", "name": ..., "parameters": {"controller": {"u2_phi": 0.05}}}`` is
paper.json with those values in its base system, so every variant inherits them; ``analysis``
settings are laid over the extended file's.  The format is ``schema/extension.schema.json``; the
merged description is then checked as any other (cosim.config).
"""
import copy
import json
from pathlib import Path

from .config import BUILTIN_PREFIX, _parameter_hint, did_you_mean, read_json, schema_problems

SCHEMA_PATH = Path(__file__).with_name("schema") / "extension.schema.json"


def extended(path, data, chain=()):
    """The description an extension names, with the extension's values over it (the FMU paths of the
    extended file made absolute, so that they stay relative to it)."""
    chain = list(chain)
    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    problems = schema_problems(data, schema, _parameter_hint)
    if problems:
        return data, problems
    base_path = (path.parent / data["extends"]).resolve()
    if base_path in chain + [path.resolve()]:
        cycle = " -> ".join(p.name for p in chain + [path.resolve(), base_path])
        return data, [f"$.extends: the descriptions extend each other: {cycle}"]
    if not base_path.exists():
        return data, [f"$.extends: no system description {base_path}; the path is relative to {path.name}"]
    base, problems = read_json(base_path, "system description")
    if isinstance(base, dict) and "extends" in base and not problems:
        base, problems = extended(base_path, base, chain + [path.resolve()])
    if problems or not isinstance(base, dict) or not isinstance(base.get("components"), dict):
        return base, [f"{base_path.name} (extended by {path.name}): {p}" for p in problems] or [
            f"$.extends: {base_path.name} is not a system description with components"]
    merged = copy.deepcopy(base)
    for spec in merged["components"].values():
        fmu = spec.get("fmu") if isinstance(spec, dict) else None
        if isinstance(fmu, str) and not fmu.startswith(BUILTIN_PREFIX) and not Path(fmu).is_absolute():
            spec["fmu"] = str(base_path.parent / fmu)
    for comp, values in (data.get("parameters") or {}).items():
        if comp not in merged["components"]:
            problems.append(f"$.parameters.{comp}: {base_path.name} has no component '{comp}'"
                            f"{did_you_mean(comp, merged['components'])}")
        else:
            merged["components"][comp].setdefault("parameters", {}).update(values)
    for key in ("name", "description"):
        if key in data:
            merged[key] = data[key]
    if "analysis" in data:
        merged["analysis"] = {**(merged.get("analysis") or {}), **data["analysis"]}
    return merged, problems
