"""SSP files the importer cannot honour: one message naming the element, exit code 2, nothing run.

Each case edits the hand-written SSP of tests/data/ssp_handwritten (which runs: tests/test_ssp_import.py)."""
import shutil
import zipfile
from pathlib import Path

import pytest

from conformance.build import fmu
from errorfmus.cosimerr_harness import main

HANDWRITTEN = Path(__file__).resolve().parent / "data" / "ssp_handwritten"
CONFIG = 2


@pytest.fixture
def ssp(tmp_path):
    """edit(old, new) -> the folder of the hand-written SSP with one text replacement in its SSD."""
    folder = tmp_path / "ssp"
    shutil.copytree(HANDWRITTEN, folder)
    shutil.copy(fmu("cs"), folder / "resources" / "conf_cs.fmu")

    def edit(old, new, count=1):
        ssd = folder / "SystemStructure.ssd"
        text = ssd.read_text()
        assert old in text, old
        ssd.write_text(text.replace(old, new, count))
        return folder
    return edit


def refused(capsys, source, *args):
    code, out, err = main(capsys, source, "--validate", *args)
    assert code == CONFIG, out + err
    assert err.startswith("config error: "), err
    return err


def test_ssp_without_a_step_asks_for_one(capsys, ssp):
    folder = ssp('<osp:FixedStepAlgorithm baseStepSize="0.1"/>', "")
    err = refused(capsys, folder)
    assert "the SSP gives no step (ssd:DefaultExperiment stopTime; osp:FixedStepAlgorithm baseStepSize); give --step" in err
    assert main(capsys, folder, "--validate", "--step", "0.1")[0] == 0


def test_ssp_with_a_doctype_is_refused(capsys, ssp):
    folder = ssp('<ssd:SystemStructureDescription', '<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>\n'
                 '<ssd:SystemStructureDescription')
    assert "SystemStructure.ssd: declares a DTD (<!DOCTYPE>) or entities, which are refused: remove them" in \
        refused(capsys, folder)


def test_ssp_not_well_formed(capsys, ssp):
    folder = ssp("</ssd:Elements>", "</ssd:Elementz>")
    assert "SystemStructure.ssd: not well-formed XML: mismatched tag" in refused(capsys, folder)


def test_ssp_archive_without_a_system_structure(capsys, tmp_path):
    path = tmp_path / "empty.ssp"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("resources/readme.txt", "nothing")
    assert f"{path}: not an SSP (no SystemStructure.ssd at the archive root)" in refused(capsys, path)


def test_ssp_mapping_transformation_is_refused(capsys, ssp):
    folder = ssp('<ssc:LinearTransformation factor="-2.0" offset="1.0"/>',
                 '<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/>'
                 '</ssc:BooleanMappingTransformation>')
    assert ("SystemStructure.ssd: <Connection> with BooleanMappingTransformation is not supported; map the values "
            "in an FMU") in refused(capsys, folder)


def test_ssp_component_that_is_not_an_fmu(capsys, ssp):
    folder = ssp('<ssd:Component name="sink" type="application/x-fmu-sharedlibrary"',
                 '<ssd:Component name="sink" type="application/x-ssp-package"')
    assert ("<Component 'sink'> has type 'application/x-ssp-package'; only FMUs (application/x-fmu-sharedlibrary) "
            "are supported") in refused(capsys, folder)


def test_ssp_unit_without_a_definition(capsys, ssp):
    folder = ssp('<ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>', "")
    assert "<Connection> converts 'm' to 'mm', but the SSD's Units do not define 'mm'" in refused(capsys, folder)


def test_ssp_missing_resource(capsys, ssp):
    folder = ssp('source="resources/scale.ssv"', 'source="resources/missing.ssv"')
    assert "<ParameterBinding> has source 'resources/missing.ssv', which is not in the SSP" in refused(capsys, folder)


def test_ssp_value_of_an_unsupported_type(capsys, ssp):
    folder = ssp('<ssv:Integer value="3"/>', '<ssv:Enumeration value="three"/>')
    assert ("<Parameter 'count_step'> has a Enumeration value; Real, Integer, Boolean and String values are "
            "supported") in refused(capsys, folder)


def test_ssp_connection_checked_against_the_fmus(capsys, ssp):
    """Problems only the FMUs show (here: an unknown variable) name the SSD connection."""
    folder = ssp('endElement="lin" endConnector="ui"', 'endElement="lin" endConnector="uj"')
    err = refused(capsys, folder)
    assert ("SystemStructure.ssd: <Connection src.n -> lin.uj>.to: component 'lin' has no variable 'uj' (did you "
            "mean 'u'?)") in err
