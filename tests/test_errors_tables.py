"""Bad input tables (cosim.description.table): one message naming the file, line and column, exit 2.

Each test writes a table for a small valid system (the C test FMU cosimerr_inputs fed by the table
``rec``), changes one thing, and checks the exit code and the key phrase; a valid table is checked
first.  The catalogue is docs/errors.md.
"""
import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import main, run_cli, write_system

from cosim.description import table as tables
from fmus import toolchain

CONFIG = 2
GOOD = "time,u,ud,n,b\n0,0,1.5,0,0\n0.5,1,1.5,3,1\n1,2,0,3,1\n"
pytestmark = pytest.mark.skipif(toolchain.compiler() is None, reason="no C compiler for the C test FMU")


@pytest.fixture(scope="module")
def fmu():
    return cosimerr_builder.build_c("cosimerr_inputs", "CosimErrInputs")


def system(tmp_path, fmu, text=GOOD, connections=None, rec=None):
    path = tmp_path / "in.csv"
    path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    return write_system(tmp_path, {"rec": rec or {"table": "in.csv"}, "dut": {"fmu": str(fmu)}},
                        connections or [{"from": f"rec.{v}", "to": f"dut.{v}"} for v in ("u", "ud", "n", "b")])


def check(capsys, tmp_path, fmu, *phrases, **kwargs):
    code, out, err = main(capsys, system(tmp_path, fmu, **kwargs), "--validate")
    assert code == CONFIG, out + err
    assert err.startswith("config error: "), err
    for phrase in phrases:
        assert phrase in err, err
    return err


def test_good_table_is_valid(capsys, tmp_path, fmu):
    code, _, err = main(capsys, system(tmp_path, fmu), "--validate")
    assert code == 0, err


def test_empty_table(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "in.csv: the file is empty; an input table has a header line", text="")


def test_no_time_column(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "in.csv, line 1, column 1: the first column must be 'time' (found 'u')",
          text="u,time\n0,0\n")


def test_header_without_rows(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "the table has a header but no rows", text="time,u,ud,n,b\n")


def test_time_decreasing(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "in.csv, line 4, column 1 (time): time goes back from 0.5 to 0.25",
          text=GOOD.replace("1,2,0,3,1", "0.25,2,0,3,1"))


def test_not_a_finite_number(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "in.csv, line 3, column 3 (ud): nan is not a finite number",
          text=GOOD.replace("0.5,1,1.5", "0.5,1,nan"))


def test_not_a_number(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "in.csv, line 3, column 2: 'one' is not a number",
          text=GOOD.replace("0.5,1,", "0.5,one,"))


def test_row_of_the_wrong_width(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "in.csv, line 4: 4 cells, but the header names 5 columns",
          text=GOOD.replace("1,2,0,3,1", "1,2,0,3"))


def test_huge_line(capsys, tmp_path, fmu, monkeypatch):
    monkeypatch.setattr(tables, "MAX_LINE_BYTES", 1000)
    check(capsys, tmp_path, fmu, "in.csv, line 3: longer than 1000 bytes; not a line of an input table",
          text=GOOD.replace("0.5,1,", "0.5," + "1" * 2000 + ","))


def test_table_too_large(capsys, tmp_path, fmu, monkeypatch):
    monkeypatch.setattr(tables, "MAX_TABLE_BYTES", 40)
    check(capsys, tmp_path, fmu, "in.csv: larger than 0 MiB (or endless): not an input table")


def test_not_utf8(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "in.csv, line 3: not UTF-8 text (byte 30: invalid start byte)",
          text=GOOD.encode("utf-8").replace(b"0.5,1,", b"0.5,\xff,"))


def test_missing_table_file(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "cannot read the input table", "nowhere.csv: No such file or directory",
          rec={"table": "nowhere.csv"})


def test_column_that_is_not_in_the_table(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "$.connections[0].from: component 'rec' has no variable 'uu' (did you mean 'u'?)",
          connections=[{"from": "rec.uu", "to": "dut.u"}])


def test_table_as_a_target(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "(dut.y_u -> rec.u): the target is an output, not an input",
          connections=[{"from": "dut.y_u", "to": "rec.u"}])


def test_table_with_fmu_keys(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "$.components.rec: a \"table\" component takes no other key (got 'parameters')",
          rec={"table": "in.csv", "parameters": {"u": 1}})


def test_integer_input_fed_a_fraction(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "in.csv, line 3, column 4 (n): 2.5 is not an integer from -2147483648 to "
                                 "2147483647, as the Integer input it feeds needs (n (Integer, discrete))",
          text=GOOD.replace("0.5,1,1.5,3", "0.5,1,1.5,2.5"))


def test_boolean_input_fed_two(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "line 4, column 5 (b): 2.0 is not 0 or 1 (false or true)",
          text=GOOD.replace("1,2,0,3,1", "1,2,0,3,2"))


def test_column_read_two_ways(capsys, tmp_path, fmu):
    check(capsys, tmp_path, fmu, "column 'u' (component 'rec') feeds inputs that read it differently: "
                                 "u (Real, continuous), ud (Real, discrete)",
          connections=[{"from": "rec.u", "to": "dut.u"}, {"from": "rec.u", "to": "dut.ud"}])


def test_bad_table_from_the_command_line(tmp_path, fmu):
    """In a child process: exit 2 and no traceback for a table of the wrong kind."""
    code, _, err = run_cli(system(tmp_path, fmu, text="time;u\n0;1\n"), "--validate")
    assert code == CONFIG and "the table has a time column only" not in err and "column 1" in err, err


def test_table_is_not_exported_to_ssp(tmp_path, fmu):
    """SSP 1.0 has no input tables: the export says so instead of failing on the missing FMU."""
    from cosim.description import ssp_export
    from cosim.errors import ConfigError

    with pytest.raises(ConfigError, match=r"\$\.components\.rec: an input table has no SSP 1.0 form"):
        ssp_export.export(system(tmp_path, fmu), output=tmp_path / "s.ssp")
