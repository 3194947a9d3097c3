"""Reading untrusted files within bounds, for every importer (SSP, and the XML files of FMU providers):
regular files only, their size checked before a byte is read and at most the limit read; XML refused when it declares a DTD
or entities, in whatever encoding the document declares (the check is expat's, not a byte search)."""
import os
import stat
from xml.parsers import expat

#: Largest XML file an importer reads (an SSD, an .ssv, an .ssm, a provider's XML build option).
MAX_XML_BYTES = 64 * 2 ** 20
#: Most system descriptions that may extend one another ("extends": a.json -> b.json -> ...).
MAX_EXTENDS = 32


def read_bytes(path, limit):
    """The bytes of a regular file of at most ``limit`` bytes; ValueError otherwise (a FIFO, a device such
    as /dev/zero, a folder or a larger file is refused from its stat, before it is opened); OSError
    when it cannot be read."""
    check_file(path, limit)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)     # replaced by a FIFO since the stat: no wait for a writer
    with os.fdopen(fd, "rb") as fh:
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"the file grew beyond the limit of {limit} bytes while it was read")
    return data


def check_file(path, limit):
    """ValueError unless ``path`` is a regular file of at most ``limit`` bytes (from its stat; nothing is opened)."""
    info = os.stat(path)
    if not stat.S_ISREG(info.st_mode):
        kind = ("a FIFO" if stat.S_ISFIFO(info.st_mode) else "a folder" if stat.S_ISDIR(info.st_mode)
                else "a device" if stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else "a special file")
        raise ValueError(f"the file is {kind}, not a regular file")
    if info.st_size > limit:
        raise ValueError(f"the file has {info.st_size} bytes, more than the limit of {limit} ({limit // 2 ** 20} MiB)")


class _Refused(Exception):
    pass


def parse_xml(data):
    """The root element of an XML document (bytes); ValueError for one that is malformed or declares a
    DTD or entities.  A first pass with expat stops at a DOCTYPE or entity declaration, before any
    expansion, in the document's own encoding (UTF-16 included); only then is the tree built."""
    from xml.etree import ElementTree      # for the importers only, not for a run: start-up (issue 26)

    scanner = expat.ParserCreate()

    def refuse(*_):
        raise _Refused()

    scanner.StartDoctypeDeclHandler = refuse
    scanner.EntityDeclHandler = refuse
    scanner.ExternalEntityRefHandler = refuse
    try:
        scanner.Parse(data, True)
        return ElementTree.fromstring(data)
    except _Refused:
        raise ValueError("declares a DTD (<!DOCTYPE>) or entities, which are refused: remove them") from None
    except (expat.ExpatError, ElementTree.ParseError) as exc:
        raise ValueError(f"not well-formed XML: {exc}") from None
    except RecursionError:
        raise ValueError("nested too deeply to be read") from None


#: Longest name (in UTF-8 bytes) that becomes part of a file name (a variant's <name>.csv.part, its figures):
#: file systems take 255, and the files an analysis names after a variant add to it.
MAX_NAME_BYTES = 128


def file_name_problem(name, what):
    """Why ``name`` cannot name files (too long, a '/' or NUL, '.' or '..'), or None; ``what`` says where it is."""
    if len(name.encode()) > MAX_NAME_BYTES:
        return f"{what} '{name[:24]}...' has {len(name.encode())} bytes; a name that names files has at most " \
               f"{MAX_NAME_BYTES}: use a shorter one"
    if "/" in name or "\0" in name or name in (".", ".."):
        return f"{what} {name!r} cannot name a file; use letters, digits and _ . + -"
    return None
