"""The CSV recorder's fast paths against what they replace: a block of floats joined by ``csv_lines`` is the
text csv.writer writes for it, byte for byte, and the values a recorder keeps (``keep``, ``series()``) are
bit for bit what ``read_csv`` reads back from the file it wrote; where they could differ (a value that is
not a number, a failed write, more rows than announced) nothing is kept and the file is read."""
import csv
import io
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cosim.errors import OutputError  # noqa: E402
from cosim.fmi import blackbox  # noqa: E402
from cosim.results import analysis  # noqa: E402
from cosim.results.recorder import CsvRecorder, SeriesRecorder, csv_lines, read_csv  # noqa: E402

#: the floats whose repr has a form of its own: signed zero, NaN, infinities, subnormals, the ends of the
#: fixed notation (1e16 and 1e-5 switch to the exponent), integers as floats, the shortest and longest digits
SPECIAL = [0.0, -0.0, math.nan, -math.nan, math.inf, -math.inf, 5e-324, -5e-324, 2.2250738585072014e-308,
           2.225073858507201e-308, 1.7976931348623157e308, 1e16, 9999999999999998.0, 1e15, 1e-5, 0.0001,
           9.999999999999999e-05, 1.0, -3.0, 2.0 ** 53, 2.0 ** 53 + 2, 0.1, 1 / 3, 123456789.0, 1e22, 1e23]
FLOATS = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
                   st.integers(-2 ** 60, 2 ** 60).map(float), st.floats(-1e-3, 1e-3), st.floats(-1e17, 1e17))


def rows_of(values, width=st.integers(1, 6)):
    return width.flatmap(lambda w: st.lists(st.lists(values, min_size=w, max_size=w), min_size=1, max_size=20))


def csv_writer_text(rows):
    out = io.StringIO(newline="")
    csv.writer(out, lineterminator="\n").writerows(rows)
    return out.getvalue()


def bits(array):
    return np.ascontiguousarray(array, dtype=np.float64).view(np.uint64)


@settings(max_examples=100, deadline=None)
@given(rows_of(FLOATS))
def test_a_block_of_floats_is_the_text_csv_writer_writes(rows):
    assert csv_lines(rows) == csv_writer_text(rows)


def test_every_kind_of_double_is_the_text_csv_writer_writes():
    """40000 doubles of random bit patterns (every exponent, NaN payloads of either sign), the special ones,
    and values as a run records them, in rows of 17 as the paper's CSV has."""
    rng = np.random.default_rng(26)
    values = np.concatenate([rng.integers(0, 2 ** 64, 40000, dtype=np.uint64, endpoint=False).view(np.float64),
                             SPECIAL, np.sin(np.arange(3000) * 1e-3) * 10.0 ** rng.integers(-8, 8, 3000)])
    rows = values[:len(values) // 17 * 17].reshape(-1, 17).tolist()
    assert csv_lines(rows) == csv_writer_text(rows)


@settings(max_examples=50, deadline=None)
@given(rows_of(st.one_of(FLOATS, st.integers(-2 ** 70, 2 ** 70))))
def test_a_block_of_ints_and_floats_is_the_text_csv_writer_writes(rows):
    assert csv_lines(rows) == csv_writer_text(rows)


def record(folder, rows, blocks, keep=True, columns=None, shared=False):
    """A CsvRecorder's file and series for ``rows`` given in ``blocks`` (sample for a block of None)."""
    columns = columns or [f"c{i}" for i in range(len(rows[0]) - 1)]
    arena = blackbox.HEADER
    blackbox.HEADER = blackbox.Header.from_buffer(blackbox.ARENA) if shared else None
    try:
        rec = CsvRecorder(Path(folder) / "x.csv", keep=keep)
        rec.start(columns, len(rows))
        assert (rec._spill is not None) == shared
        k = 0
        for size in blocks:
            if size is None:
                rec.sample(k, rows[k])
                k += 1
            else:
                rec.samples(k, rows[k:k + size])
                k += size
        rec.end("ok")
    finally:
        blackbox.HEADER = arena
    return (Path(folder) / "x.csv").read_text(encoding="utf-8"), rec.series()


@pytest.fixture(scope="module")
def shared_arena():
    blackbox.open_arena()
    yield
    blackbox.close_arena()


@settings(max_examples=50, deadline=None)
@given(rows_of(FLOATS), st.lists(st.one_of(st.none(), st.integers(1, 12))), st.booleans())
def test_the_kept_series_is_what_the_file_reads_back_as_bit_for_bit(shared_arena, rows, sizes, shared):
    blocks, left = [], len(rows)            # rows a row at a time (None) or in blocks, the rest as one block
    for size in sizes:
        if left:
            blocks.append(size if size is None else min(size, left))
            left -= 1 if size is None else blocks[-1]
    blocks += [left] if left else []
    with tempfile.TemporaryDirectory() as folder:
        text, series = record(folder, rows, blocks, shared=shared)
        back = read_csv(Path(folder) / "x.csv")
    header = ",".join(["time"] + [f"c{i}" for i in range(len(rows[0]) - 1)]) + "\n"
    assert text == header + csv_writer_text(rows)          # the file is csv.writer's, block or row at a time
    assert list(series) == list(back)
    for name in back:
        assert series[name].shape == back[name].shape and (bits(series[name]) == bits(back[name])).all()


def test_what_is_not_kept_is_read_from_the_file(tmp_path):
    rows = [[0.0, 1.5], [0.1, -0.0]]
    assert record(tmp_path, rows, [2], keep=False)[1] is None               # no keep: nothing in memory
    text, series = record(tmp_path, [[0.0, True], [0.1, False]], [None, None])
    assert text.splitlines()[1:] == ["0.0,True", "0.1,False"] and series is None   # a Boolean column is text
    text, series = record(tmp_path, [[0.0, "on"], [0.1, "off"]], [2])
    assert text.splitlines()[1:] == ["0.0,on", "0.1,off"] and series is None       # csv.writer's text, not repr
    kept = SeriesRecorder()
    kept.start(["x"], 1)
    kept.samples(0, [[0.0, 1.0], [0.1, 2.0]])                                      # more rows than announced
    assert kept.frame() is None
    kept.start(["x"], 3)
    kept.sample(0, [0.0, 1.0])
    kept.samples(1, [[0.1, 2.0], [0.2, "x"]])                                      # a later row not numbers
    assert kept.frame() is None
    for later in ([0.1, "x"], [0.1, 2.0, 3.0]):                                  # row by row: text, too long
        kept.start(["x"], 3)
        kept.sample(0, [0.0, 1.0])
        kept.sample(1, later)
        assert kept.frame() is None
    kept.start(["x"], 3)
    kept.sample(0, [0.0, 1.0])
    assert {k: v.tolist() for k, v in kept.frame().items()} == {"time": [0.0], "x": [1.0]}


def test_a_failed_write_keeps_no_series_the_file_has_fewer_rows(tmp_path, monkeypatch):
    rec = CsvRecorder(tmp_path / "x.csv", keep=True)
    rec.start(["a"], 3)
    rec.samples(0, [[0.0, 1.0]])

    def full(text):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(rec, "_out", type("Full", (), {"write": staticmethod(full), "flush": lambda self: None})())
    with pytest.raises(OutputError):
        rec.samples(1, [[0.1, 2.0]])
    rec.end("failed")
    assert rec.series() is None


def test_finished_gives_the_kept_series_else_reads_the_csv(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("time,a\n0.0,1.5\n0.001,nan\n")
    kept = {"time": np.array([0.0]), "a": np.array([7.0])}
    assert analysis.Finished("v", path, "ok", 1, kept).frame() is kept
    read = analysis.Finished("v", path, "ok", 1).frame()
    assert list(read) == ["time", "a"] and read["time"].tolist() == [0.0, 0.001] and math.isnan(read["a"][1])


@pytest.mark.parametrize("loop", ["compiled", "python"])
def test_a_run_keeps_what_its_csv_reads_back_as(tmp_path, loop):
    """A short paper run, each step loop: the series bit for bit the CSV's values, and the CSV as without keep."""
    from contextlib import nullcontext

    from cosim.description import config
    from cosim.run import execution, step_loop

    system = config.load(ROOT / "paper.json").system("NDO-NTSMC", {"stop": 0.05})
    with step_loop.python_loop() if loop == "python" else nullcontext():
        run = execution.Run(system)
        kept, plain = CsvRecorder(tmp_path / "kept.csv", keep=True), CsvRecorder(tmp_path / "plain.csv")
        assert run.execute([kept, plain]).status == "ok"
    assert (tmp_path / "kept.csv").read_bytes() == (tmp_path / "plain.csv").read_bytes()
    back, series = read_csv(tmp_path / "kept.csv"), kept.series()
    assert list(series) == list(back) and len(back["time"]) == 51
    for name in back:
        assert (bits(series[name]) == bits(back[name])).all()
