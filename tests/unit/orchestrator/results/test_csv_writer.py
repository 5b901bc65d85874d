"""result.csv: every value read back bit for bit, each dtype's text, chunking, atomic writing."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from orchestrator.results import Result, csv_writer, read_csv
from orchestrator.results.csv_writer import csv_header, write_csv

SIGNALS = 5


def run_sized_table(rows: int = 200_001) -> Result:
    """A 200 s run at 1 ms: the grid, and signals of every magnitude and sign."""
    rng = np.random.default_rng(0)
    data = np.empty((rows, 1 + SIGNALS))
    data[:, 0] = np.arange(rows) * 1e-3
    data[:, 1:] = rng.standard_normal((rows, SIGNALS)) * 10.0 ** rng.integers(-300, 300, (rows, SIGNALS))
    return Result(["time", *(f"block{i}.y" for i in range(SIGNALS))], data)


def assert_same_bits(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape
    assert np.array_equal(np.asarray(a, dtype=np.float64).view(np.uint64), np.asarray(b, np.float64).view(np.uint64))


def test_a_run_sized_table_reads_back_bit_for_bit(tmp_path):
    result = run_sized_table()
    back = read_csv(result.to_csv(tmp_path / "result.csv"))
    assert back.columns == result.columns
    assert_same_bits(back.data, result.data)


def test_python_float_reads_every_text_back_as_the_value(tmp_path):
    """An independent reader (the csv module and float()) against numpy's: same bits."""
    bits = np.random.default_rng(3).integers(0, 2**64 - 1, (3000, 3), dtype=np.uint64, endpoint=True)
    data = bits.view(np.float64).copy()
    data[~np.isfinite(data)] = 1.0  # NaN payloads cannot survive any text; checked below
    data[:6, 1] = [0.0, -0.0, np.inf, -np.inf, 5e-324, -1.7976931348623157e308]
    data[:, 0] = np.arange(len(data)) * 0.1
    path = Result(["time", "a.x", "a.y"], data).to_csv(tmp_path / "result.csv")
    rows = list(csv.reader(path.open(newline="")))
    assert rows[0] == ["time", "a.x", "a.y"]
    assert_same_bits(np.array([[float(v) for v in row] for row in rows[1:]]), data)


def test_nan_is_written_as_nan(tmp_path):
    data = np.array([[0.0, np.nan], [1.0, -np.nan]])
    path = Result(["time", "a.x"], data).to_csv(tmp_path / "result.csv")
    assert path.read_text() == "time,a.x\n0.0,nan\n1.0,nan\n"


def test_grid_times_are_written_as_repr_writes_them(tmp_path):
    data = np.column_stack([np.arange(5) * 1e-3, [0.1, 0.2, 0.1 + 0.2, 1e-7, 12.0]])
    text = Result(["time", "a.x"], data).to_csv(tmp_path / "result.csv").read_text()
    assert text.splitlines()[1:] == [f"{t!r},{x!r}" for t, x in data.tolist()]


def test_each_dtype_gets_its_text():
    columns = ["time", "a.n", "a.big", "a.on", "a.s", "a.x"]
    strings = np.array(["plain", "a,b", 'say "hi"', "two\nlines"], dtype=object)
    data = [np.arange(4) * 0.5, np.array([0, -1, 2**31 - 1, -(2**31)], dtype=np.int32),
            np.array([2**63 - 1, -(2**63), 10, 0], dtype=np.int64), np.array([True, False, True, False]),
            strings, np.array([1.5, -0.0, 1e300, 2.0])]
    text = b"".join(csv_writer.csv_chunks(*csv_writer._runs(columns, data))).decode()
    assert text.splitlines(keepends=True)[:2] == ['0.0,0,9223372036854775807,1,"plain",1.5\n',
                                                  '0.5,-1,-9223372036854775808,0,"a,b",-0.0\n']
    rows = list(csv.reader(io.StringIO(text, newline="")))
    assert [row[4] for row in rows] == list(strings)
    assert [int(row[2]) for row in rows] == data[2].tolist()
    assert [int(row[1]) for row in rows] == data[1].tolist()
    assert [float(row[5]) for row in rows] == data[5].tolist()


def test_chunk_size_does_not_change_the_bytes(tmp_path):
    result = run_sized_table(300)
    whole = write_csv(tmp_path / "a.csv", result.columns, result.data).read_bytes()
    for rows in (1, 7, 256, 299):
        assert write_csv(tmp_path / "b.csv", result.columns, result.data, rows_per_chunk=rows).read_bytes() == whole
    per_column = write_csv(tmp_path / "c.csv", result.columns, list(result.data.T)).read_bytes()
    assert per_column == whole


def test_header_names_with_commas_or_quotes_are_quoted():
    assert csv_header(["time", "a,b", 'q"x', "plain.y"]) == b'time,"a,b","q""x",plain.y\n'


def test_a_failure_while_writing_keeps_the_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "result.csv"
    path.write_text("previous\n")
    result = run_sized_table(5000)

    def failing(runs, rows, rows_per_chunk=None):
        yield b"0.0,1.0\n"
        raise KeyboardInterrupt

    monkeypatch.setattr(csv_writer, "csv_chunks", failing)
    with pytest.raises(KeyboardInterrupt):
        result.to_csv(path)
    assert path.read_text() == "previous\n"
    assert [p.name for p in tmp_path.iterdir()] == ["result.csv"]


def test_mismatched_columns_are_refused(tmp_path):
    with pytest.raises(ValueError, match="2 column names for 3 columns"):
        write_csv(tmp_path / "x.csv", ["time", "a"], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="different lengths"):
        write_csv(tmp_path / "x.csv", ["time", "a"], [np.zeros(2), np.zeros(3)])
