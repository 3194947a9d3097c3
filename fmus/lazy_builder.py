"""The FMUs' copy of pythonfmu (pythonfmu3) without its builder at import (fmus.toolchain.with_bytecode).

pythonfmu's ``__init__`` imports its builder (argparse, logging, xml.dom.minidom, ...), which an FMU
never uses, into every process that instantiates one of our FMUs; in the copy an FMU carries, the
builder is imported on first use (PEP 562).  Everything else the package offers is unchanged.
"""


#: The line of pythonfmu's and pythonfmu3's ``__init__`` that imports their builder (argparse, logging,
#: xml.dom.minidom, ...), which an FMU never uses: in the FMUs' copy it is imported on first use instead.
BUILDER_IMPORT = "from .builder import FmuBuilder\n"
LAZY_BUILDER = '''

def __getattr__(name):  # added by fmus.toolchain: the builder only on first use (PEP 562)
    if name == "FmuBuilder":
        from .builder import FmuBuilder
        return FmuBuilder
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
'''


def entry(name, data):
    """The bytes of the archive entry ``name`` as the FMU carries them: pythonfmu's (pythonfmu3's)
    ``__init__`` with its builder imported on first use (BUILDER_IMPORT); any other entry unchanged."""
    if name not in ("resources/pythonfmu/__init__.py", "resources/pythonfmu3/__init__.py"):
        return data
    text = data.decode("utf-8")
    if text.endswith(LAZY_BUILDER):     # made lazy before (an FMU built here, copied again)
        return data
    lines = text.splitlines(keepends=True)
    if BUILDER_IMPORT not in lines:
        raise ValueError(f"{name}: pythonfmu's __init__ no longer has the line {BUILDER_IMPORT.strip()!r} that "
                         f"fmus.toolchain makes lazy; update fmus.lazy_builder.BUILDER_IMPORT")
    return ("".join(line for line in lines if line != BUILDER_IMPORT) + LAZY_BUILDER).encode("utf-8")
