"""The vectorised value -> text conversion behind result.csv: exact round trips and the layout."""

from __future__ import annotations

import math
import sys
from fractions import Fraction

import numpy as np
import pytest

from orchestrator.results import text_format
from orchestrator.results.text_format import (
    REAL_WORDS,
    U64,
    boolean_text,
    integer_text,
    integer_width,
    real_text,
    string_fields,
)

EDGE = [0.0, -0.0, 5e-324, -5e-324, 1e-323, 2.2250738585072009e-308, 2.2250738585072014e-308,
        1.7976931348623157e308, -1.7976931348623157e308, 1e300, -1e300, 1e-300, 1e308, 1e-308,
        1.0, -1.0, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, 100.0, 1e15, 1e16, 9999999999999998.0, 1e16 - 2,
        1e17, 9007199254740992.0, 9007199254740993.0, 1e22, 1e23, 0.0001, 9.999999999999999e-05,
        0.00012345, 1e-05, 123.456, -2.5, 0.5, math.pi, math.e, 2.0**-1074, 2.0**-1022, 2.0**1023]


def texts(values) -> list[str]:
    x = np.asarray(values, dtype=np.float64)
    out = np.empty((*x.shape, REAL_WORDS), dtype=U64)
    real_text(x, out)
    return [row.tobytes().replace(b"\0", b"").decode() for row in out.reshape(-1, REAL_WORDS)]


def assert_round_trip(values) -> None:
    values = np.asarray(values, dtype=np.float64).ravel()
    for value, text in zip(values.tolist(), texts(values)):
        if math.isnan(value):
            assert text == "nan"
        else:
            back = float(text)
            assert back == value and math.copysign(1, back) == math.copysign(1, value), (value, text)


def test_edge_values_round_trip_exactly():
    assert_round_trip(EDGE)


def test_every_power_of_ten_and_its_neighbours_round_trips():
    powers = np.array([float(f"1e{k}") for k in range(-323, 309)])
    assert_round_trip(np.concatenate([powers, np.nextafter(powers, 0), np.nextafter(powers, np.inf), -powers]))


def test_random_bit_patterns_round_trip():
    bits = np.random.default_rng(7).integers(0, 2**64 - 1, 100_000, dtype=np.uint64, endpoint=True)
    assert_round_trip(bits.view(np.float64))


def test_random_values_of_every_magnitude_round_trip():
    rng = np.random.default_rng(8)
    assert_round_trip(rng.standard_normal(50_000) * 10.0 ** rng.integers(-310, 308, 50_000))


def test_non_finite_and_zero_texts():
    assert texts([np.nan, -np.nan, np.inf, -np.inf, 0.0, -0.0]) == ["nan", "nan", "inf", "-inf", "0.0", "-0.0"]


def test_layout_follows_python_repr():
    assert texts([0.001, 100.0, 1e16, -2.5, 0.0001, 1e-05, 1e300, 5e-324, 123.456, 1234567890123456.7,
                  0.1 * 3, 1 / 3]) == [
        "0.001", "100.0", "1e+16", "-2.5", "0.0001", "1e-05", "1.0000000000000001e+300",
        "4.9406564584124654e-324", "123.456", "1234567890123456.8", "0.30000000000000004", "0.33333333333333331"]


def significant_digits(text: str) -> int:
    mantissa = text.lstrip("-").split("e")[0].replace(".", "").lstrip("0").rstrip("0")
    return len(mantissa)


def test_values_repr_writes_in_15_digits_or_fewer_get_repr_text():
    """A time grid t0 + k*h and typed-in values: where repr needs at most 15 digits (and 10**m is an
    exact double), the text is repr's; the others keep 17 digits."""
    grid = 0.5 + np.arange(20_001) * 1e-3
    values = np.concatenate([grid, [1e-8, 2.5e-7, 3.75e20, 1e22, 123456789012345.0, 0.1, 0.7]])
    shown = texts(values)
    for value, text in zip(values.tolist(), shown):
        short = significant_digits(repr(value)) <= 15
        assert (text == repr(value)) if short else significant_digits(text) in (16, 17), (value, text)
    assert sum(t == repr(v) for v, t in zip(values.tolist(), shown)) > 0.5 * len(values)


def test_text_is_a_correctly_rounded_decimal_for_most_values():
    """Not required for round trips, but the digits should match %.17g's (or %.15g's, where those
    are written) wherever the exact decimal is not within 0.011 units of a rounding tie."""
    values = np.random.default_rng(9).standard_normal(2000) * 1e3
    same = sum(float(t) == v and Fraction(t) == Fraction(f"{v:.{16 if significant_digits(t) > 15 else 14}e}")
               for v, t in zip(values.tolist(), texts(values)))
    assert same >= 0.97 * len(values)


def test_two_dimensional_blocks_keep_their_order():
    x = np.arange(12, dtype=np.float64).reshape(3, 4) / 8
    assert texts(x) == [repr(v) for v in x.ravel().tolist()]


def test_the_powers_of_ten_are_correctly_rounded_to_64_bits():
    if not text_format.EXACT:
        pytest.skip("no 64-bit long double here: the repr fallback is used")
    for k in range(-310, 351, 7):
        value = Fraction(*text_format.POW10[k - text_format._K_MIN].as_integer_ratio())
        assert abs(value / Fraction(10) ** k - 1) <= Fraction(1, 2**64)


def test_the_repr_fallback_gives_the_same_values(monkeypatch):
    monkeypatch.setattr(text_format, "EXACT", False)
    assert texts(EDGE) == [repr(v) for v in EDGE]


def integer_texts(values, dtype) -> list[str]:
    x = np.asarray(values, dtype=dtype)
    out = np.zeros((len(x), integer_width(x.dtype)), dtype=np.uint8)
    integer_text(x, out)
    return [row.tobytes().replace(b"\0", b"").decode() for row in out]


@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.int8, np.uint64])
def test_integers(dtype):
    info = np.iinfo(dtype)
    values = [0, 1, 9, 10, 99, 100, info.max, info.min, info.max - 1, *(range(-12, 13) if info.min < 0 else [])]
    assert integer_texts(values, dtype) == [str(int(np.asarray(v, dtype=dtype))) for v in values]


def test_random_integers():
    values = np.random.default_rng(3).integers(-(2**31), 2**31, 50_000, dtype=np.int64).astype(np.int32)
    assert integer_texts(values, np.int32) == [str(v) for v in values.tolist()]


def test_booleans():
    out = np.zeros((3, 1), dtype=np.uint8)
    boolean_text(np.array([True, False, True]), out)
    assert out.tobytes() == b"101"


def test_strings_are_quoted_per_rfc_4180():
    fields = string_fields(np.array(["plain", "a,b", 'say "hi"', "two\nlines", "", "ünï"], dtype=object))
    assert [row.tobytes().rstrip(b"\0").decode() for row in fields] == [
        '"plain"', '"a,b"', '"say ""hi"""', '"two\nlines"', '""', '"ünï"']


def test_a_nul_inside_a_string_is_refused():
    with pytest.raises(ValueError, match="NUL"):
        string_fields(np.array(["a\0b"], dtype=object))


def test_little_endian_words_on_any_machine():
    out = np.empty((1, REAL_WORDS), dtype=U64)
    real_text(np.array([1.5]), out)
    assert out.tobytes().replace(b"\0", b"") == b"1.5", sys.byteorder
