"""Build the conformance test FMUs of this folder (C, with the FMI 2.0 headers that fmpy ships)."""
from pathlib import Path

import pytest

from errorfmus.cosimerr_builder import build_c

HERE = Path(__file__).resolve().parent
#: name -> (source stem, model identifier)
FMUS = {"cs": ("conf_cs", "CosimConfCs"), "me": ("conf_me", "CosimConfMe")}


def fmu(name):
    """Path of conformance FMU ``name`` (built once per process); the test is skipped without a C compiler."""
    stem, identifier = FMUS[name]
    path = build_c(stem, identifier, HERE)
    if path is None:
        pytest.skip("no C compiler for the conformance test FMUs")
    return path
