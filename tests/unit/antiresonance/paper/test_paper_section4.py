"""antiresonance.paper.section4: Fig. 7 and the harmonic balance, from small synthetic sweep rows.

The synthetic closed-loop frequencies are the paper's (positive feedback about 4 Hz at w_o = 12 Hz
rising towards 5.7 Hz; negative feedback near 5.7 Hz; negative feedback + W near 3 Hz)."""

import math

import numpy as np
import pytest

from antiresonance.blocks.chain_dynamics import LinkChain
from antiresonance.paper import figures, section4
from antiresonance.paper.harmonic_balance import predicted_frequency
from antiresonance.paper.section4 import LAG, LOOPS, _all_in, _at, _span, fig7, loop_arrays


def rows(*runs) -> list[dict]:
    """(f_o, frequency, speed, periodic, ripple) -> sweep rows as the Fig. 7 sweeps write them."""
    keys = ("rio.f_o", "frequency", "speed", "periodic", "ripple")
    return [dict(zip(keys, run), status="ok") for run in runs]


def paper_like() -> dict[str, list[dict]]:
    return {
        "positive feedback": rows((20.0, 4.9, 0.06, 1, 0.1), (9.0, 4.8, 0.05, 0, 0.6), (12.0, 4.1, 0.07, 1, 0.1),
                                  (10.0, 3.6, 0.05, 1, 0.2)),
        "negative feedback": rows((0.1, 5.75, 0.03, 1, 0.1), (0.01, 5.7, 0.03, 1, 0.1)),
        "negative feedback + W(s)": rows((0.1, 3.25, 0.08, 1, 0.1), (0.01, 2.95, 0.08, 1, 0.1)),
    }


@pytest.fixture
def no_plots(monkeypatch):
    """Claims only: no PNG (test_paper_figures.py covers fig7_rio)."""
    monkeypatch.setattr(figures, "fig7_rio", lambda *args, **kwargs: None)


def by_quantity(claims, text):
    [claim] = [c for c in claims if text in c.quantity]
    return claim


def test_the_three_loops_are_the_papers():
    assert LOOPS == {"positive feedback": (+1, None), "negative feedback": (-1, None),
                     "negative feedback + W(s)": (-1, LAG)}
    assert LAG == pytest.approx((math.sqrt(2), 1 / (7 * math.pi)), rel=1e-15)  # a = sqrt 2, tau = 1/(7 pi)


def test_loop_arrays_sorts_by_rio_frequency_and_adds_the_prediction():
    d = loop_arrays(paper_like()["positive feedback"], +1, None)
    np.testing.assert_array_equal(d["f_o"], [9.0, 10.0, 12.0, 20.0])
    np.testing.assert_array_equal(d["frequency"], [4.8, 3.6, 4.1, 4.9])
    np.testing.assert_array_equal(d["periodic"], [0.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(d["ripple"], [0.6, 0.2, 0.1, 0.1])
    assert all(v.dtype == float for v in d.values())
    chain = LinkChain()
    np.testing.assert_array_equal(d["hbe"], [predicted_frequency(chain, f, +1) for f in d["f_o"]])
    assert 3.5 <= d["hbe"][2] <= 4.5  # the paper: about 4 Hz at w_o = 12 Hz
    assert np.all(np.diff(d["hbe"]) > 0) and d["hbe"][-1] < 5.7  # towards 5.7 Hz as w_o grows


def test_loop_arrays_passes_the_sign_and_the_lag_filter():
    plain = loop_arrays(rows((0.1, 5.7, 0.03, 1, 0.1)), -1, None)["hbe"][0]
    lagged = loop_arrays(rows((0.1, 3.2, 0.08, 1, 0.1)), -1, LAG)["hbe"][0]
    assert 5.5 <= plain <= 6.0  # a little below 6 Hz
    assert 2.6 <= lagged <= 3.5  # near the anti-resonance


def test_at_picks_the_row_of_a_rio_frequency():
    d = {"f_o": np.array([0.1, 12.0, 20.0]), "speed": np.array([0.01, 0.02, 0.03])}
    assert _at(d, 12.0, "speed") == 0.02
    assert _at(d, 0.1 * (1 + 1e-9), "speed") == 0.01  # float noise of a grid value
    assert math.isnan(_at(d, 11.0, "speed"))
    assert _at(d, 11.0, "speed", default=0.0) == 0.0


def test_span_renders_none_one_or_a_range():
    assert _span(np.array([])) == "no runs"
    assert _span(np.array([5.7])) == "5.7 Hz"
    assert _span(np.array([5.7, 5.7]), "m/s") == "5.7 m/s"
    assert _span(np.array([5.734, 3.2, 4.1])) == "3.2–5.73 Hz"


def test_all_in_is_inclusive_and_false_for_no_runs():
    assert _all_in(np.array([5.5, 5.9, 5.7]), 5.5, 5.9)
    assert not _all_in(np.array([5.5, 5.91]), 5.5, 5.9)
    assert not _all_in(np.array([]), 5.5, 5.9)
    assert not _all_in(np.array([math.nan]), 0.0, 10.0)


def test_fig7_claims_pass_on_the_papers_loops(tmp_path):
    claims = fig7(paper_like(), tmp_path)
    assert len(claims) == 11 and all(c.passed for c in claims), [c for c in claims if not c.passed]
    assert by_quantity(claims, "9–11 Hz").here == "1 of 2 runs flagged not periodic"
    assert by_quantity(claims, "predicts the closed-loop frequency, positive").here.endswith("over 3 periodic "
                                                                                               "low-ripple runs")
    assert (tmp_path / "fig7_rio.png").stat().st_size > 1000


@pytest.mark.parametrize("ripple, passed", [(0.3, True), (0.2, False)])
def test_fig7_holds_the_prediction_only_where_the_ripple_is_small(no_plots, tmp_path, ripple, passed):
    loops = paper_like()
    loops["positive feedback"] += rows((5.0, 5.5, 0.05, 1, ripple))  # HBE about 2.15 Hz: far off
    assert section4.SMALL_RIPPLE == 0.25
    assert by_quantity(fig7(loops, tmp_path), "predicts the closed-loop frequency, positive").passed is passed


def test_fig7_fastest_loop_claim(no_plots, tmp_path):
    loops = paper_like()
    loops["negative feedback"][0]["speed"] = 0.09  # at w_o = 0.1 Hz, faster than with W
    claim = by_quantity(fig7(loops, tmp_path), "fastest")
    assert not claim.passed and claim.here == "0.08 m/s vs 0.03–0.09 m/s (no filter)"


def test_fig7_without_runs_at_12_hz_and_above_fails_those_claims(no_plots, tmp_path):
    loops = paper_like()
    loops["positive feedback"] = [r for r in loops["positive feedback"] if r["rio.f_o"] < 12]
    claims = fig7(loops, tmp_path)
    assert not by_quantity(claims, "rises towards 5.7 Hz").passed
    for c in (by_quantity(claims, "positive feedback, ω_o = 12 Hz"), by_quantity(claims, "HBE at ω_o = 12 Hz")):
        assert not c.passed and c.here == "n/a Hz"
