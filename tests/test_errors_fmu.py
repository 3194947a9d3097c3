"""Bad FMU files: refused with one message naming the component and the file, exit code 3.

The broken archives are derived from a small test FMU (tests/errorfmus/cosimerr_nan_output.py)
or written from scratch with zipfile.  Unsafe archives must be refused before anything is
extracted, so those tests point the temporary folder at an empty folder of their own and check
it stays empty.
"""
import re
import shutil
import struct
import tempfile
import zipfile
from pathlib import Path

import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import main, write_system

from cosim.errors import FmuError
from cosim.fmi import loader
from cosim.fmi.loader import FmuFile

FMU = 3


@pytest.fixture(scope="module")
def good():
    return cosimerr_builder.build("cosimerr_nan_output")


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    """An empty folder used as the temporary folder: extraction happens here, if at all."""
    folder = tmp_path / "scratch"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def validate(capsys, tmp_path, fmu, expected=FMU, args=()):
    """--validate a one-component system using ``fmu``; return stderr after checking the exit code."""
    path = write_system(tmp_path, {"x": {"fmu": str(fmu)}}, outputs={"variables": ["x.y"]})
    code, out, err = main(capsys, path, "--validate", *args)
    assert code == expected, out + err
    if expected == FMU:
        assert err.startswith(f"FMU error: component 'x': {fmu}: "), err
    return err


def write_zip(path, entries):
    """A zip of {name or ZipInfo: bytes}."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
    return path


def test_good_fmu_is_valid(capsys, tmp_path, good):
    validate(capsys, tmp_path, good, expected=0)


def test_every_unusable_fmu_at_once(capsys, tmp_path):
    """The loader tries every component before it reports: missing files, unknown builtin names and
    unusable archives together, each with its JSON path or component (the first one's exit code)."""
    broken = tmp_path / "text.fmu"
    broken.write_text("this is not an FMU\n")
    path = write_system(tmp_path, {"a": {"fmu": "missing.fmu"}, "b": {"fmu": "builtin:plnt"}, "c": {"fmu": str(broken)}})
    code, out, err = main(capsys, path, "--validate")
    assert code == 2, out + err
    lines = err.splitlines()
    assert lines[0] == "config error: 3 of the system's FMUs cannot be used"
    assert lines[1].startswith("  - config error: $.components.a.fmu: FMU file not found: ")
    assert lines[2].startswith("  - config error: $.components.b.fmu: no builtin FMU 'plnt' (did you mean 'plant'?)")
    assert lines[3] == f"  - FMU error: component 'c': {broken}: not an FMU (not a zip archive)"


def test_not_a_zip(capsys, tmp_path):
    fmu = tmp_path / "text.fmu"
    fmu.write_text("this is not an FMU\n")
    assert "not an FMU (not a zip archive)" in validate(capsys, tmp_path, fmu)


def test_no_model_description(capsys, tmp_path, scratch):
    fmu = write_zip(tmp_path / "empty.fmu", {"resources/readme.txt": b"hello"})
    assert "not an FMU (no modelDescription.xml at the archive root)" in validate(capsys, tmp_path, fmu)
    assert not any(scratch.iterdir())


def test_model_description_not_well_formed(capsys, tmp_path, good):
    fmu = cosimerr_builder.rewrite(good, tmp_path / "broken.fmu", xml=lambda x: x.replace("</ModelVariables>", ""))
    err = validate(capsys, tmp_path, fmu)
    assert "modelDescription.xml is not well-formed XML: mismatched tag: line" in err


def test_model_description_against_the_schema(capsys, tmp_path, good):
    """fmpy's XML Schema check: every problem is listed."""
    fmu = cosimerr_builder.rewrite(good, tmp_path / "noguid.fmu",
                                   xml=lambda x: re.sub(r' guid="[^"]*"', "", x).replace('causality="output"',
                                                                                          'causality="outlet"'))
    err = validate(capsys, tmp_path, fmu)
    assert "the model description is invalid (fmpy validation)" in err
    assert "The attribute 'guid' is required but missing" in err
    assert "'outlet' is not an element of the set" in err


def test_model_description_semantics(capsys, tmp_path, good):
    """fmpy's validation beyond the schema: here a unit that is not defined, a warning unless --strict
    (cosim.fmi.model_checks; tests/test_errors_model_checks.py has the others)."""
    fmu = cosimerr_builder.rewrite(good, tmp_path / "unit.fmu", xml=lambda x: x.replace("<Real", '<Real unit="furlong"', 1))
    err = validate(capsys, tmp_path, fmu, expected=0)
    assert 'warning: component \'x\': The unit "furlong" of variable "y" (line' in err and "section 2.2.2" in err
    err = validate(capsys, tmp_path, fmu, args=["--strict"])
    assert "the model description is invalid (fmpy validation); the component is strict" in err
    assert 'The unit "furlong" of variable "y" (line' in err and "is not defined" in err


#: model descriptions that the FMI version check reads (expat, no tree: start-up, issue 26), each checked
#: against what ElementTree, which it replaced, reads of them: the same root tag, version and error text
DOCUMENTS = {
    "fine": b'<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0"><a/></fmiModelDescription>',
    "utf-16": '<?xml version="1.0" encoding="UTF-16"?><fmiModelDescription fmiVersion="3.0"/>'.encode("utf-16"),
    "latin-1": '<?xml version="1.0" encoding="ISO-8859-1"?><fmiModelDescription fmiVersion="2.0" d="\xe9"/>'
               .encode("latin-1"),
    "no version": b'<fmiModelDescription><a/></fmiModelDescription>',
    "other root": b'<model fmiVersion="2.0"/>',
    "in a namespace": b'<fmiModelDescription xmlns="urn:x" fmiVersion="2.0"/>',
    "prefixed": b'<m:fmiModelDescription xmlns:m="urn:x" fmiVersion="2.0"/>',
    "mismatched tag": b'<fmiModelDescription fmiVersion="2.0">\n  <a>\n</fmiModelDescription>',
    "after the root": b'<fmiModelDescription fmiVersion="2.0"/><second/>',
    "unbound prefix": b'<fmiModelDescription fmiVersion="2.0"><x:a/></fmiModelDescription>',
    "empty": b"",
    "bad encoding": b'<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="\xff\xfe"/>',
}


@pytest.mark.parametrize("name", DOCUMENTS)
def test_the_fmi_version_check_reads_as_elementtree(tmp_path, name):
    from xml.etree import ElementTree

    xml = tmp_path / "modelDescription.xml"
    xml.write_bytes(DOCUMENTS[name])
    try:
        root = ElementTree.parse(xml).getroot()
        expected = (root.get("fmiVersion", "(none given)") if root.tag == "fmiModelDescription" else
                    f"x.fmu: modelDescription.xml has root element <{root.tag}>, not <fmiModelDescription>")
    except ElementTree.ParseError as exc:
        expected = f"x.fmu: modelDescription.xml is not well-formed XML: {exc}"
    try:
        found = loader._fmi_version("x.fmu", xml)
    except FmuError as exc:
        found = str(exc)
    assert found == expected


@pytest.mark.parametrize("version", ["1.0", "3.1", "4.2"])
def test_fmi_version_not_supported(capsys, tmp_path, good, version):
    fmu = cosimerr_builder.rewrite(good, tmp_path / f"fmi{version}.fmu",
                                   xml=lambda x: x.replace('fmiVersion="2.0"', f'fmiVersion="{version}"'))
    err = validate(capsys, tmp_path, fmu)
    assert (f"FMI version {version} is not supported; this master runs FMI 2.0 and 3.0 co-simulation and "
            f"model-exchange FMUs: export the model as FMI 2.0 or 3.0") in err


def test_no_simulation_interface(capsys, tmp_path, good):
    """Neither CoSimulation nor ModelExchange (a model-exchange-only FMU is integrated by the master)."""
    fmu = cosimerr_builder.rewrite(good, tmp_path / "none.fmu", xml=lambda x: re.sub(r"<CoSimulation [^>]*/>", "", x))
    assert "the FMU has neither a CoSimulation nor a ModelExchange interface" in validate(capsys, tmp_path, fmu)


def test_no_binary_for_this_platform(capsys, tmp_path, good):
    """The platform once, each platform the FMU has once, and the way out when it ships its sources."""
    platform = loader.fmpy.platform
    fmu = cosimerr_builder.rewrite(good, tmp_path / "win.fmu", drop=(f"binaries/{platform}/",),
                                   add={"binaries/win64/helper.dll": b"", "binaries/win64/more.dll": b""})
    err = validate(capsys, tmp_path, fmu)
    assert f"no binary for this platform ({platform}: expected binaries/{platform}/CosimErrNanOutput.so); " in err
    assert err.rstrip().endswith(f"the FMU has binaries for win64 only and no sources; export it for {platform}")
    with_sources = cosimerr_builder.rewrite(fmu, tmp_path / "src.fmu", add={"sources/model.c": b"int x;"})
    err = validate(capsys, tmp_path, with_sources)
    assert (f"the FMU has binaries for win64 only, but it ships its C sources: build the {platform} binary into it "
            f"with fmpy, python -c \"from fmpy.util import compile_platform_binary; "
            f"compile_platform_binary('{with_sources}')\"") in err


@pytest.mark.parametrize("name", ["../escaped.txt", "resources/../../escaped.txt", "/tmp/escaped_abs.txt",
                                  "..\\escaped.txt", "C:/escaped.txt"])
def test_entry_escaping_the_extraction_folder(capsys, tmp_path, good, scratch, name):
    fmu = cosimerr_builder.rewrite(good, tmp_path / "slip.fmu", add={name: b"gotcha"})
    err = validate(capsys, tmp_path, fmu)
    assert f"unsafe entry '{name}' would escape the extraction folder; refused" in err
    assert not any(scratch.iterdir()), "something was extracted before the archive was refused"
    assert not list(tmp_path.rglob("escaped*"))


def test_symbolic_link_entry(capsys, tmp_path, good, scratch):
    link = zipfile.ZipInfo("resources/link")
    link.external_attr = (0o120777 << 16)
    fmu = cosimerr_builder.rewrite(good, tmp_path / "link.fmu")
    with zipfile.ZipFile(fmu, "a") as zf:
        zf.writestr(link, "/etc/passwd")
    assert "entry 'resources/link' is a symbolic link; refused" in validate(capsys, tmp_path, fmu)
    assert not any(scratch.iterdir())


def test_declared_size_over_the_limit(capsys, tmp_path, scratch, monkeypatch):
    """A zip bomb declares its size: refused from the directory alone (the limit is lowered for the test)."""
    monkeypatch.setattr(loader, "MAX_UNPACKED_BYTES", 10_000)
    fmu = write_zip(tmp_path / "bomb.fmu", {"modelDescription.xml": b"<x/>", "resources/zeros": bytes(50_000)})
    assert fmu.stat().st_size < 1000  # it is small on disk
    err = validate(capsys, tmp_path, fmu)
    assert "unpacks to 50004 bytes, over the limit of 10000" in err
    assert not any(scratch.iterdir())


def test_too_many_entries(capsys, tmp_path, good, scratch, monkeypatch):
    monkeypatch.setattr(loader, "MAX_ENTRIES", 5)
    err = validate(capsys, tmp_path, good)
    assert "archive entries exceed the limit of 5" in err
    assert not any(scratch.iterdir())


def _lie_about_size(path, name, size):
    """Rewrite the uncompressed size of entry ``name`` in its local header and central directory."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(name)
    struct.pack_into("<I", data, info.header_offset + 22, size)         # local file header
    central = data.find(b"PK\x01\x02")
    while central >= 0:
        name_length = struct.unpack_from("<H", data, central + 28)[0]
        if data[central + 46:central + 46 + name_length] == name.encode():
            struct.pack_into("<I", data, central + 24, size)           # central directory entry
            break
        central = data.find(b"PK\x01\x02", central + 4)
    path.write_bytes(bytes(data))


def test_entry_lying_about_its_size(tmp_path, scratch, monkeypatch):
    """An entry that declares 100 bytes but inflates to 1 MB: never more than the declared size is
    written, the mismatch is reported as a corrupt archive and the partial extraction is removed."""
    monkeypatch.setattr(loader, "MAX_UNPACKED_BYTES", 10_000)
    fmu = write_zip(tmp_path / "liar.fmu", {"modelDescription.xml": b"<x/>", "resources/zeros": bytes(1 << 20)})
    _lie_about_size(fmu, "resources/zeros", 100)
    with zipfile.ZipFile(fmu) as zf:
        assert zf.getinfo("resources/zeros").file_size == 100  # the lie is what zipfile sees
    sizes = []
    real_rmtree = shutil.rmtree

    def measuring_rmtree(path, *args, **kwargs):  # what was written just before the cleanup
        sizes.extend(p.stat().st_size for p in Path(path).rglob("*") if p.is_file())
        real_rmtree(path, *args, **kwargs)

    monkeypatch.setattr(shutil, "rmtree", measuring_rmtree)
    with pytest.raises(FmuError, match=r"liar.fmu: corrupt archive: Bad CRC-32 for file 'resources/zeros'"):
        FmuFile(fmu)
    monkeypatch.undo()
    assert sizes and max(sizes) <= 100
    assert not any(scratch.iterdir()), "the partial extraction is left behind"


def test_guid_mismatch_is_not_detected_by_pythonfmu(capsys, tmp_path, good):
    """Honest limitation: a pythonfmu binary takes any GUID (it makes a new one per instance), so an
    edited GUID runs.  The master passes the modelDescription's GUID to fmi2Instantiate; an FMU whose
    binary checks it fails there, with 'fmi2Instantiate failed ... (wrong GUID, ...)'."""
    fmu = cosimerr_builder.rewrite(good, tmp_path / "guid.fmu",
                                   xml=lambda x: re.sub(r'guid="[^"]*"', 'guid="{00000000-0000-0000-0000-000000000000}"', x))
    path = write_system(tmp_path, {"x": {"fmu": str(fmu), "parameters": {"bad_time": 10.0}}},
                        outputs={"variables": ["x.y"]})
    code, out, err = main(capsys, path, "-q", "--no-figures", "-o", tmp_path / "out")
    assert code == 0, err
    assert (tmp_path / "out" / "base.csv").read_text().splitlines()[-1] == "1.0,1.0"


@pytest.fixture(scope="module")
def guid_checking_fmu():
    fmu = cosimerr_builder.build_c("cosimerr_guid_check", "CosimErrGuidCheck")
    if fmu is None:
        pytest.skip("no C compiler for the GUID-checking test FMU")
    return fmu


def test_guid_mismatch_is_reported_when_the_fmu_checks_it(capsys, tmp_path, guid_checking_fmu):
    """A C FMU whose fmi2Instantiate checks the GUID: it runs as built, and with an edited GUID the
    run stops at instantiation with the FMU's own message."""
    bad = cosimerr_builder.rewrite(guid_checking_fmu, tmp_path / "bad.fmu",
                                   xml=lambda x: re.sub(r'guid="[^"]*"', 'guid="{00000000-0000-0000-0000-000000000000}"', x))
    for fmu, expected in ((guid_checking_fmu, 0), (bad, FMU)):
        path = write_system(tmp_path, {"x": {"fmu": str(fmu)}}, outputs={"variables": ["x.y"]})
        code, out, err = main(capsys, path, "-q", "--no-figures", "-o", tmp_path / "out")
        assert code == expected, err
    assert f"FMU error: component 'x': fmi2Instantiate failed for {bad} (wrong GUID, missing resources or a " \
           f"library the binary needs)\n  - [error] wrong GUID {{00000000-0000-0000-0000-000000000000}}: this binary " \
           f"is {{c0517e44-0000-4000-8000-c05e44000001}}\n" in err
