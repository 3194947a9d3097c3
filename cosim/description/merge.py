"""How a change merges over what it changes: a variant's component over the base system's, and an
extending description's components, variants and experiment over the extended one's.

One rule everywhere: keys over keys, ``parameters`` value by value (a component's, and a variant's by
component).  A value that is not an object where an object is expected is replaced, not merged: the
schema check of the merged description then names it.
"""
from pathlib import Path

from ..fmi.loader import BUILTIN_PREFIX


def _over(base, change):
    """``change``'s keys over ``base``'s (both objects), or ``change`` itself."""
    return {**base, **change} if isinstance(base, dict) and isinstance(change, dict) else change


def component(base, change):
    """A component with ``change`` over ``base``: keys over keys, ``parameters`` value by value."""
    merged = _over(base, change)
    if isinstance(merged, dict) and isinstance(base, dict) and "parameters" in base and "parameters" in change:
        merged["parameters"] = _over(base["parameters"], change["parameters"])
    return merged


def components(base, changes):
    """Components by name with ``changes`` merged over those ``base`` has; the others are added."""
    merged = dict(base)
    for name, change in changes.items():
        merged[name] = component(base[name], change) if name in base else change
    return merged


def variant(base, change):
    """A variant with ``change`` over ``base``: ``components`` by component (component()), ``parameters`` by
    component and value by value, ``experiment`` key by key; ``description``, ``remove``, ``connections`` and
    ``disconnect`` replaced."""
    merged = _over(base, change)
    if not (isinstance(merged, dict) and isinstance(base, dict)):
        return merged
    if isinstance(base.get("components"), dict) and isinstance(change.get("components"), dict):
        merged["components"] = components(base["components"], change["components"])
    if isinstance(base.get("parameters"), dict) and isinstance(change.get("parameters"), dict):
        merged["parameters"] = {**base["parameters"], **{
            comp: _over(base["parameters"].get(comp, {}), values) for comp, values in change["parameters"].items()}}
    if "experiment" in change:
        merged["experiment"] = _over(base.get("experiment", {}), change["experiment"])
    return merged


def analysis(base, over):
    """Analysis settings ``over`` given on top of ``base`` (an extension's, a sweep's): merged key by
    key when both name the same plug-in (or ``over`` names none), replaced when it names another."""
    base, over = dict(base or {}), dict(over or {})
    if over.get("plugin", base.get("plugin")) != base.get("plugin"):
        return over
    return {**base, **over}


def absolute_paths(data, folder):
    """The relative FMU, table and build-option paths of a description's components and of its variants'
    components, taken from ``folder``: what an extension inherits keeps pointing where its own file said."""
    variants = data.get("variants") if isinstance(data.get("variants"), dict) else {}
    specs = list(data["components"].values()) + [
        spec for v in variants.values() if isinstance(v, dict) and isinstance(v.get("components"), dict)
        for spec in v["components"].values()]
    for spec in (s for s in specs if isinstance(s, dict)):
        for key in ("fmu", "table"):
            path = spec.get(key)
            if isinstance(path, str) and not path.startswith(BUILTIN_PREFIX) and not Path(path).is_absolute():
                spec[key] = str(folder / path)
        build = spec.get("build")
        if isinstance(build, dict):
            spec["build"] = {k: str(folder / v) if isinstance(v, str) and not Path(v).is_absolute() else v
                             for k, v in build.items()}
