"""antiresonance.paper.claims: pass/fail boundaries, NaN handling and the report's rendering."""

import math

import numpy as np
import pytest

from antiresonance.paper.claims import Claim, between, holds, near, render_report, write_report


@pytest.mark.parametrize("here, passed", [(2.5, True), (1.5, True), (2.0, True), (2.5000001, False),
                                          (1.4999999, False)])
def test_near_relative_tolerance_is_inclusive(here, passed):
    # 2.0 +- 25 % = [1.5, 2.5], every bound exact in binary
    assert near("Fig. 5", "q", 2.0, here, rel=0.25).passed is passed


@pytest.mark.parametrize("here, passed", [(-0.0625, True), (-0.0625 - 0.0078125, True),
                                          (-0.0625 + 0.0078125, True), (-0.0625 + 0.0078126, False)])
def test_near_absolute_tolerance_is_inclusive(here, passed):
    assert near("Fig. 2", "v", -0.0625, here, abs_tol=0.0078125, unit="m/s").passed is passed


def test_near_absolute_tolerance_wins_over_relative():
    assert near("w", "q", 10.0, 10.5, rel=0.01, abs_tol=1.0).passed
    assert not near("w", "q", 10.0, 10.5, rel=0.1, abs_tol=0.25).passed


def test_near_relative_tolerance_of_a_negative_paper_value():
    assert near("Fig. 2", "v_x", -0.065, -0.068, rel=0.05).passed  # |paper| * rel, not paper * rel
    assert not near("Fig. 2", "v_x", -0.065, -0.07, rel=0.05).passed


@pytest.mark.parametrize("here", [math.nan, math.inf, -math.inf, np.float64("nan")])
def test_near_and_between_fail_on_non_finite_values(here):
    c = near("Fig. 7", "f", 4.0, here, abs_tol=1e9, unit="Hz")
    assert not c.passed
    assert not between("Fig. 7", "f", "about 4 Hz", here, -math.inf, math.inf, "Hz").passed
    if math.isnan(here):
        assert c.here == "n/a Hz"


def test_near_renders_values_units_and_tolerances():
    c = near("Fig. 2", "mean v_x", -0.065, -0.06312345, rel=0.05, unit="m/s", source="co-simulation")
    assert c == Claim("Fig. 2", "mean v_x", "-0.065 m/s", "-0.06312 m/s", "±5 %", True, "co-simulation")
    d = near("Fig. 2", "amplitude", 80, 78.04, abs_tol=4, unit="deg")
    assert (d.paper, d.here, d.tolerance, d.source) == ("80 deg", "78.04 deg", "±4 deg", "")
    assert near("x", "q", 1.0, 1.0, abs_tol=0.5).tolerance == "±0.5"  # no unit: no trailing blank


@pytest.mark.parametrize("here, passed", [(3.0, True), (3.35, True), (3.2, True), (2.999999, False),
                                          (3.350001, False)])
def test_between_bounds_are_inclusive(here, passed):
    assert between("Fig. 5", "peak", "near 3 Hz", here, 3.0, 3.35, "Hz").passed is passed


def test_between_renders_its_interval():
    c = between("Fig. 5", "peak speed", "about 0.09 m/s", 0.088283, 0.085, 0.095, "m/s", "averaging")
    assert c == Claim("Fig. 5", "peak speed", "about 0.09 m/s", "0.08828 m/s", "[0.085, 0.095] m/s", True, "averaging")
    assert between("w", "q", "p", math.nan, 0.0, 1.0).here == "n/a"


def test_holds_keeps_the_verdict_as_a_plain_bool():
    c = holds("Fig. 4", "slope", "negative", "-3 1/s", np.bool_(True))
    assert c.passed is True and c.tolerance == "–" and c.source == ""
    assert holds("Fig. 4", "slope", "negative", "+3 1/s", 0, "slope < 0", "averaging").passed is False


def test_render_report_counts_lists_and_appends_notes():
    claims = [near("Fig. 2", "v_x", -0.065, -0.064, rel=0.05, unit="m/s", source="co-sim"),
              between("Fig. 5", "peak", "near 3 Hz", math.nan, 3.0, 3.35, "Hz", "averaging")]
    text = render_report(claims, 12.34, "Reproduction", notes=["## Wall times", "- all: 12.3 s"])
    lines = text.split("\n")
    assert lines[0] == "# Reproduction"
    assert lines[2] == "1 of 2 claims pass. Total wall time: 12.3 s."
    assert lines[4] == "| where | quantity | paper | here | tolerance | how | result |"
    assert lines[6] == "| Fig. 2 | v_x | -0.065 m/s | -0.064 m/s | ±5 % | co-sim | pass |"
    assert lines[7] == "| Fig. 5 | peak | near 3 Hz | n/a Hz | [3, 3.35] Hz | averaging | **FAIL** |"
    assert lines[8:] == ["", "## Wall times", "- all: 12.3 s", ""]  # ends with a newline


def test_render_report_without_claims_or_notes():
    text = render_report([], 0.0, "Empty")
    assert "0 of 0 claims pass. Total wall time: 0.0 s." in text
    assert text.endswith("| --- | --- | --- | --- | --- | --- | --- |\n")


def test_write_report_replaces_the_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "report.md"
    path.write_text("old", encoding="utf-8")
    write_report("# new ±5 %\n", path)
    assert path.read_text(encoding="utf-8") == "# new ±5 %\n"
    assert [p.name for p in tmp_path.iterdir()] == ["report.md"]
