"""The strict CSV reader shared by the estimate and PSD loaders (issue 14, classes 1, 4, 5)."""

from __future__ import annotations

import csv
import warnings

import numpy as np
import pytest

from platvib.analysis.excitation import psd_from_csv
from platvib.apps.estimation import load_csv
from platvib.cli import main
from platvib.csvread import parse_number, read_table
from platvib.errors import DataError


@pytest.mark.parametrize("text", ["1", "-2.5", "+.5", "3.", "1e-3", "2E+06", " 7 ", "0.0"])
def test_plain_decimals_are_numbers(text):
    assert parse_number(text) == float(text)


@pytest.mark.parametrize(
    "text",
    ["1_000", "\u0663", "\uff13", "nan", "inf", "-Infinity", "0x10", "1,5", "", "1e", ".", "--1"],
)
def test_anything_else_is_not(text):
    with pytest.raises(ValueError):
        parse_number(text)


def _first_two(header):
    return [0, 1]


def test_bom_blank_lines_and_line_numbers(tmp_path):
    path = tmp_path / "a.csv"
    path.write_bytes("\ufeffa,b\n1,2\n\n3,4\n".encode())
    table = read_table(path, _first_two)
    assert table.header == ("a", "b")
    np.testing.assert_array_equal(table.data, [[1, 2], [3, 4]])
    np.testing.assert_array_equal(table.lines, [2, 4])
    np.testing.assert_array_equal(table.column("b"), [2, 4])


@pytest.mark.parametrize("bad", ["1_000", "\u0663", "\uff13", "nan"])
def test_both_loaders_refuse_lenient_numbers_with_line_and_column(tmp_path, bad):
    est = tmp_path / "e.csv"
    est.write_text("t,f,y\n" + "".join(f"{i},1,2\n" for i in range(60)) + f"60,{bad},2\n")
    with pytest.raises(DataError, match=r"column 'f'.*line 62.*plain decimal"):
        load_csv(est)
    psd = tmp_path / "p.csv"
    psd.write_text(f"frequency_hz,psd\n1,1e-6\n2,{bad}\n")
    with pytest.raises(DataError, match=r"column 'psd'.*line 3"):
        psd_from_csv(psd)


def test_psd_loader_accepts_a_bom(tmp_path):
    psd = tmp_path / "p.csv"
    psd.write_bytes("\ufefffrequency_hz,psd\n1,1e-6\n10,1e-8\n".encode())
    table = psd_from_csv(psd)
    assert table(np.array([1.0]))[0] == pytest.approx(1e-6)


def test_a_field_over_the_csv_limit_is_one_data_error(tmp_path):
    path = tmp_path / "long.csv"
    path.write_text("a,b\n1," + "9" * (csv.field_size_limit() + 10) + "\n")
    with pytest.raises(DataError, match=r"line 2: .*longer than"):
        read_table(path, _first_two)
    path.write_text("frequency_hz,psd\n1," + "9" * (csv.field_size_limit() + 10) + "\n")
    with pytest.raises(DataError, match="longer than"):
        psd_from_csv(path)


def test_row_cap_is_enforced_while_streaming(tmp_path):
    path = tmp_path / "big.csv"
    path.write_text("a,b\n" + "1,2\n" * 25 + "oops,oops\n")
    # the cap is met before the bad row: the cap, not the parse error, is reported
    with pytest.raises(DataError, match="more than 20 data rows"):
        read_table(path, _first_two, max_rows=20)
    with pytest.raises(DataError, match="line 27"):
        read_table(path, _first_two, max_rows=30)


def test_short_row(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("a,b\n1,2\n3\n")
    with pytest.raises(DataError, match="line 3: 1 fields"):
        read_table(path, _first_two)


def _record(tmp_path, name, t, f, y):
    path = tmp_path / name
    with open(path, "w") as fh:
        fh.write("t,f,y\n")
        for row in zip(t, f, y):
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    return str(path)


@pytest.mark.parametrize(
    "case,text",
    [
        ("tiny time", "sample interval"),
        ("huge time", "sample interval"),
        ("late huge time", "double precision"),
        ("huge force", "column 'f'"),
        ("tiny position", "column 'y'"),
    ],
)
def test_extreme_magnitudes_exit_2_with_one_line_and_no_warning(tmp_path, capsys, case, text):
    n = 200
    t = np.arange(n) * 1e-3
    f = np.sin(np.arange(n) * 0.3) + np.sin(np.arange(n) * 0.05)
    y = 1e-3 * np.cos(np.arange(n) * 0.1)
    if case == "tiny time":
        t = t * 1e-297
    elif case == "huge time":
        t = t * 1e303
    elif case == "late huge time":
        t = 1e10 + t
    elif case == "huge force":
        f = f * 1e307
    else:
        y = y * 1e-300
    path = _record(tmp_path, "x.csv", t, f, y)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code = main(["estimate", path])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and text in err[0] and path in err[0]
