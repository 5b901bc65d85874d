"""result.mat: decoded here by the Dymola layout itself (not by the writer's code), and by DyMat."""

from __future__ import annotations

import struct

import DyMat
import numpy as np
import pytest
import scipy.io

from orchestrator.results.mat_writer import VariableInfo, write_mat


def decode_dymola(path) -> dict:
    """{name: (description, values)} by the Dymola layout: Aclass says binTrans, so name and
    description hold one string per column; dataInfo column i says (block, column) of variable i,
    a negative column meaning the negated values; block 1 is data_1, 2 is data_2, time is (0, 1)."""
    mat = scipy.io.loadmat(path, chars_as_strings=False)
    aclass = ["".join(row).rstrip() for row in mat["Aclass"]]
    assert aclass[0] == "Atrajectory" and aclass[1] == "1.1" and aclass[3] == "binTrans"
    names = ["".join(column).rstrip() for column in mat["name"].T]
    texts = ["".join(column).rstrip() for column in mat["description"].T]
    found = {}
    for i, name in enumerate(names):
        block, column = mat["dataInfo"][0, i], mat["dataInfo"][1, i]
        data = mat["data_2" if block in (0, 2) else "data_1"]  # the abscissa is row 1 of data_2
        found[name] = (texts[i], np.sign(column) * data[abs(column) - 1])
    return found


@pytest.fixture
def table():
    rows = 7
    rng = np.random.default_rng(4)
    columns = ["time", "a.x", "a.v", "a.n", "a.on", "a.mode", "b.y"]
    data = [np.arange(rows) * 0.25, rng.standard_normal(rows) * 1e-7, np.array([0.0, -0.0, 1e300, -5e-324, 1, 2, 3]),
            np.arange(rows, dtype=np.int32) - 3, np.arange(rows) % 2 == 0, np.array(list("abcdefg"), dtype=object),
            rng.standard_normal(rows)]
    return columns, data


def test_signals_and_parameters_decode_to_the_values_written(tmp_path, table):
    columns, data = table
    info = {"a.x": VariableInfo("angle", "rad"), "b.y": VariableInfo("torque [N.m]", "N.m")}
    parameters = {"a.k": (2.5, VariableInfo("gain", "1/s")), "b.on": (True, VariableInfo())}
    skipped = write_mat(tmp_path / "r.mat", columns, data, info=info, parameters=parameters)
    assert skipped == ["a.mode"]
    found = decode_dymola(tmp_path / "r.mat")
    assert list(found) == ["time", "a.x", "a.v", "a.n", "a.on", "b.y", "a.k", "b.on"]
    for name, values in zip(columns, data):
        if name != "a.mode":
            assert np.array_equal(found[name][1].view(np.uint64), values.astype(np.float64).view(np.uint64)), name
    assert found["a.k"][1].tolist() == [2.5, 2.5] and found["b.on"][1].tolist() == [1.0, 1.0]
    assert [found[n][0] for n in ("time", "a.x", "b.y", "a.k", "b.on")] == [
        "Simulation time [s]", "angle [rad]", "torque [N.m]", "gain [1/s]", ""]


def test_dymat_reads_the_same(tmp_path, table):
    columns, data = table
    write_mat(tmp_path / "r.mat", columns, data, parameters={"a.k": (2.5, VariableInfo("gain", "1/s"))})
    result = DyMat.DyMatFile(str(tmp_path / "r.mat"))
    assert sorted(result.names()) == sorted(["a.x", "a.v", "a.n", "a.on", "b.y", "a.k"])
    assert np.array_equal(result.abscissa(2)[0], data[0])
    assert np.array_equal(result.data("a.v"), data[2]) and np.array_equal(result.data("a.n"), data[3])
    assert result.description("a.k") == "gain [1/s]" and result.data("a.k").tolist() == [2.5, 2.5]


def test_mat_v4_headers_byte_for_byte(tmp_path):
    """The first matrix, Aclass: type 51 (little-endian uint8 text), 4 rows, 11 columns, real, name
    of 7 bytes with its NUL; then its characters column by column."""
    write_mat(tmp_path / "r.mat", ["time", "x"], np.array([[0.0, 1.0], [1.0, 2.0]]))
    raw = (tmp_path / "r.mat").read_bytes()
    assert struct.unpack("<5i", raw[:20]) == (51, 4, 11, 0, 7) and raw[20:27] == b"Aclass\0"
    assert raw[27:35] == b"A1 bt. i"  # first two columns of "Atrajectory", "1.1", "", "binTrans"
    tail = raw.rindex(b"data_2\0")
    assert struct.unpack("<5i", raw[tail - 20:tail]) == (0, 2, 2, 0, 7)  # float64, 2 signals x 2 rows
    assert np.frombuffer(raw[tail + 7:], dtype="<f8").tolist() == [0.0, 1.0, 1.0, 2.0]  # row after row


def test_a_single_row_and_no_parameters(tmp_path):
    write_mat(tmp_path / "r.mat", ["time", "x"], np.array([[3.0, -1.0]]))
    found = decode_dymola(tmp_path / "r.mat")
    assert found["time"][1].tolist() == [3.0] and found["x"][1].tolist() == [-1.0]
    assert scipy.io.loadmat(tmp_path / "r.mat")["data_1"].tolist() == [[3.0, 3.0]]
