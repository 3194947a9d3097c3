"""The exit codes have one owner, cosim.errors.EXIT_CODES: the error classes, the signals, the
commands' --help and the tables of README.md and docs/errors.md (tests/test_report.py checks
those regions) take them from it, and no module of cosim writes a code as a number of its own."""
import re
from pathlib import Path

import pytest

from cosim import errors, master
from cosim.description import ssp_export
from cosim.errors import EXIT_CODES, CosimError, Interrupted
from cosim.sweep import cli as sweep_cli
from cosim.sweep.executors import ClusterError

ROOT = Path(__file__).resolve().parent.parent


def subclasses(cls):
    return {cls} | {s for c in cls.__subclasses__() for s in subclasses(c)}


def test_every_error_class_has_the_code_of_its_kind():
    named = {(e.name, e.code) for e in EXIT_CODES}
    classes = subclasses(CosimError)
    assert ClusterError in classes
    assert CosimError.exit_code == errors.code_of("internal error")   # the base class: an error of no kind
    for cls in classes - {CosimError}:
        name = "success" if cls is errors.Terminated else cls.kind   # an FMU ending the run is not a failure
        assert (name, cls.exit_code) in named, cls
    assert {code for _, code in Interrupted.SIGNALS.values()} == {e.code for e in EXIT_CODES if e.name == "interrupted"}
    assert all(code == 128 + signum for signum, (_, code) in Interrupted.SIGNALS.items())   # what a shell shows


def test_codes_and_names_are_unique():
    assert len({e.code for e in EXIT_CODES}) == len(EXIT_CODES)
    assert errors.code_of("config error") == 2 and errors.code_of("interrupted", "SIGTERM") == 143
    with pytest.raises(KeyError):
        errors.code_of("interrupted")


@pytest.mark.parametrize("main, absent", [(master.main, []), (sweep_cli.main, [4]), (ssp_export.main, [4, 6])])
def test_the_help_lists_the_codes_of_the_table(main, absent, capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    listed = [int(m) for m in re.findall(r"^  (\d+) ", text.split("exit codes:\n")[1], re.M)]
    assert listed == [e.code for e in EXIT_CODES if e.code not in absent]
    assert "  2    config error: the system description" in text


def test_no_module_of_cosim_writes_an_exit_code_of_its_own():
    literal = re.compile(r"^\s*exit_code\s*=\s*\d|\b(130|143)\b|Exit codes: \d")
    found = [f"{p.relative_to(ROOT)}:{i}" for p in sorted((ROOT / "cosim").rglob("*.py")) if p.name != "errors.py"
             for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if literal.search(line)]
    assert not found
