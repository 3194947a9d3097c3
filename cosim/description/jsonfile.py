"""Reading a description file (system, sweep): the JSON text with every problem a parser hides
(keys given twice, numbers that are not finite doubles), JSON paths and did-you-mean hints."""
import json
import math
import os
import stat

from ..errors import ConfigError, did_you_mean

MAX_FILE_BYTES = 16 * 2 ** 20      # a description file is read up to this size


def read_json(path, what):
    """The JSON value of a description file, and the problems found while reading it (keys given
    twice, numbers that are not finite doubles); ConfigError when it cannot be read as JSON."""
    try:
        # not blocking: a FIFO that nothing writes to reads as empty instead of hanging the open for ever
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        os.set_blocking(fd, True)
        with open(fd, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)      # /dev/zero would never end
            if not data and stat.S_ISFIFO(os.fstat(fd).st_mode):
                raise ConfigError(f"{path}: a pipe (FIFO) that nothing writes to: not a {what}; give the file "
                                  f"itself, or start the writer first")
        if len(data) > MAX_FILE_BYTES:
            raise ConfigError(f"{path}: larger than {MAX_FILE_BYTES // 2 ** 20} MiB (or endless): not a {what}")
        text = data.decode("utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read the {what} {path}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason}); save the file as UTF-8") from None
    try:
        data = json.loads(text, object_pairs_hook=_Object)
        return data, _duplicate_keys(data, "$") + _non_finite(data, "$")
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
    except ValueError as exc:  # e.g. an integer literal of thousands of digits
        raise ConfigError(f"{path}: not valid JSON: {str(exc).split(';')[0]}") from None
    except RecursionError:
        raise ConfigError(f"{path}: the JSON is nested too deeply to be a {what}") from None


# --- structural checks ---------------------------------------------------------------------
class _Object(dict):
    """A JSON object that remembers keys given twice (json keeps only the last one)."""

    def __init__(self, pairs):
        super().__init__(pairs)
        seen = set()
        self.duplicates = sorted({k for k, _ in pairs if k in seen or seen.add(k)})


def _duplicate_keys(node, where):
    problems = []
    if isinstance(node, dict):
        problems += [f"{where}: key '{k}' is given twice; names must be unique" for k in getattr(node, "duplicates", [])]
        for k, v in node.items():
            problems += _duplicate_keys(v, f"{where}.{k}")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            problems += _duplicate_keys(v, f"{where}[{i}]")
    return problems


def _non_finite(node, where):
    """NaN, Infinity and numbers too large for a float: Python's json accepts them, JSON does not."""
    if isinstance(node, (int, float)) and not isinstance(node, bool):
        try:
            finite = math.isfinite(node)
        except OverflowError:  # an integer beyond the range of a float
            finite = False
        text = str(node) if len(str(node)) < 20 else str(node)[:16] + "..."
        return [] if finite else [f"{where}: {text} is not a finite number within the range of a double; "
                                  f"write a finite decimal number"]
    if isinstance(node, dict):
        return [p for k, v in node.items() for p in _non_finite(v, f"{where}.{k}")]
    if isinstance(node, list):
        return [p for i, v in enumerate(node) for p in _non_finite(v, f"{where}[{i}]")]
    return []


def json_path(parts):
    out = "$"
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else f".{p}"
    return out


def unknown_keys(error, where):
    """The keys an 'additionalProperties' schema error objects to, each with a did-you-mean hint."""
    allowed = error.schema.get("properties", {})
    return [f"{where}: unknown key '{key}'{did_you_mean(key, allowed)}; allowed: {', '.join(allowed)}"
            for key in error.instance if key not in allowed]
