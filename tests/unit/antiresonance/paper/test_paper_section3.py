"""antiresonance.paper.section3: Figs. 2-6 from synthetic runs and sweep rows (no FMUs).

Synthetic Fig. 2 runs are sinusoids with known means, amplitudes and lags; synthetic sweep rows
of Figs. 5-6 are eq. (3) itself (a 'co-simulation' that agrees with the averaging exactly), then
perturbed just past a claim's tolerance."""

import numpy as np
import pytest
from scipy.optimize import brentq

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain, mass_perturbation
from antiresonance.paper import figures, section3
from antiresonance.paper.averaging import speed_response

HZ = 2 * np.pi
DEG = np.pi / 180


class FakeResult:
    """What section3 reads of an orchestrator Result: .time and result['plant.name']."""

    def __init__(self, t, **signals):
        self.time, self._signals = t, {f"plant.{k}": v for k, v in signals.items()}

    def __getitem__(self, column):
        return self._signals[column]


def fig2_run(amp1=80.0, amp2=50.0, lag=90.0, amp_o=5.0, vx=-0.065, vy=0.0):
    """15 s at 2 Hz: a transient in v_x for t < 4 s, then steady sinusoids of the given amplitudes (deg)."""
    t = np.arange(0.0, 15.0 + 1e-9, 1e-3)
    w = HZ * 2.0
    steady_vx = np.where(t < 4.0, vx * t / 4.0, vx) + 0.004 * np.sin(2 * w * t)
    return FakeResult(t, phi1=amp1 * DEG * np.sin(w * t), phi2=amp2 * DEG * np.sin(w * t - lag * DEG),
                      theta_o=amp_o * DEG * np.cos(w * t + 0.3), vx=steady_vx, vy=vy + 0.002 * np.sin(w * t))


@pytest.fixture
def no_plots(monkeypatch):
    """Claims only: the figure functions do nothing (test_paper_figures.py covers them)."""
    for name in ("fig2_time_response", "fig4_acceleration", "fig5_swimming", "fig6_mass"):
        monkeypatch.setattr(figures, name, lambda *args, **kwargs: None)


def by_quantity(claims, text):
    [claim] = [c for c in claims if text in c.quantity]
    return claim


def test_peak_of_finds_the_vertex_of_unsorted_parabola_samples():
    f = np.array([3.5, 2.0, 3.0, 4.0, 2.5])
    fp, yp = section3.peak_of(f, 0.09 - 0.01 * (f - 3.1234) ** 2)
    assert fp == pytest.approx(3.1234, abs=1e-12) and yp == pytest.approx(0.09, abs=1e-14)


def test_peak_of_convex_samples_is_the_largest_sample():
    f = np.array([1.0, 2.0, 3.0, 4.0])
    assert section3.peak_of(f, np.array([0.5, 0.1, 0.2, 0.6])) == (4.0, 0.6)


def test_peak_of_a_rising_edge_stays_on_the_grid():
    f = np.array([0.0, 1.0, 2.0, 3.0, 4.0])  # vertex at 5, beyond the last sample
    assert section3.peak_of(f, -((f - 5.0) ** 2)) == pytest.approx((4.0, -1.0), abs=1e-12)


def test_steady_vx_averages_the_last_5_s_only():
    assert section3.steady_vx(fig2_run()) == pytest.approx(-0.065, abs=1e-9)
    assert section3.steady_vx(fig2_run(vx=-0.03)) == pytest.approx(-0.03, abs=1e-9)


def test_fig2_claims_pass_on_the_papers_response(tmp_path):
    claims = section3.fig2(fig2_run(), tmp_path)
    assert [c.where for c in claims] == ["Fig. 2"] * 6 and all(c.passed for c in claims), claims
    assert by_quantity(claims, "amplitude of φ1").here == "80 deg"
    assert by_quantity(claims, "phase lag").here == "90 deg"
    assert (tmp_path / "fig2_time_response.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("change, failing", [
    (dict(vx=-0.07), "mean v_x"),  # 7.7 % off, tolerance 5 %
    (dict(vy=0.004), "mean v_y"),
    (dict(amp1=85.0), "amplitude of φ1"),
    (dict(amp2=45.0), "amplitude of φ2"),
    (dict(lag=-90.0), "phase lag"),  # phi2 leading: a tail-to-head wave
    (dict(amp_o=17.0), "θ_o"),  # more than a third of |phi2|
])
def test_fig2_each_claim_fails_on_its_own_departure(no_plots, tmp_path, change, failing):
    claims = section3.fig2(fig2_run(**change), tmp_path)
    assert [c.quantity for c in claims if not c.passed] == [by_quantity(claims, failing).quantity]


def test_fig3_claims_hold_on_the_plain_model(tmp_path):
    claims = section3.fig3(tmp_path)
    assert len(claims) == 9 and all(c.passed for c in claims), [c for c in claims if not c.passed]
    assert by_quantity(claims, "dry Bode").here == "2.51, 5.84 / 3.26 Hz"
    assert (tmp_path / "fig3_bode.png").stat().st_size > 1000


def averaged_2hz_speed() -> float:
    chain = LinkChain()
    return brentq(lambda v: chain.mean_acceleration(HZ * 2.0, v, 30e-6), -0.5, 0.0, xtol=1e-14)


def test_fig4_compares_the_zero_of_alpha_at_2_hz_with_the_cosimulated_speed(no_plots, tmp_path):
    v = averaged_2hz_speed()
    [stable] = section3.fig4(tmp_path)
    assert stable.passed
    assert section3.fig4(tmp_path, v + 0.0029)[1].passed
    assert not section3.fig4(tmp_path, v + 0.0031)[1].passed
    assert not section3.fig4(tmp_path, v - 0.0031)[1].passed


FIG5_F = np.array([0.5, 1.0, 2.0, 2.75, 3.0, 3.25, 3.5, 4.0, 6.0])  # the --quick grid, and 0.5 Hz


def fig5_rows(chain: LinkChain, f: np.ndarray = FIG5_F) -> list[dict]:
    """Sweep rows as the Fig. 5 sweep writes them, with the averaged values as the 'co-simulation'."""
    avg = speed_response(chain, f)
    return [{"source.f": fi, "speed": s, "amp_phi1": a[0], "amp_phi2": a[1], "phase_lag": lag, "status": "ok"}
            for fi, s, a, lag in zip(f, avg.speed, avg.phi_amplitude_deg, avg.phase_lag_deg)]


def test_fig5_claims_pass_when_the_cosimulation_is_the_averaging(tmp_path):
    claims = section3.fig5(fig5_rows(LinkChain()), tmp_path)
    assert len(claims) == 9 and all(c.passed for c in claims), [c for c in claims if not c.passed]
    assert by_quantity(claims, "almost overlap").here == "max difference 0 m/s over 8 frequencies"
    assert (tmp_path / "fig5_swimming.png").exists()


@pytest.mark.parametrize("f_off, offset, overlap", [(2.0, 0.0029, True), (2.0, 0.0031, False), (0.5, 0.01, True)])
def test_fig5_overlap_tolerance_applies_from_1_hz(no_plots, tmp_path, f_off, offset, overlap):
    rows = fig5_rows(LinkChain())
    for row in rows:
        row["speed"] += offset * (row["source.f"] == f_off)
    assert by_quantity(section3.fig5(rows, tmp_path), "almost overlap").passed is overlap


def test_fig5_peak_claims_fail_for_a_peak_off_3_hz(no_plots, tmp_path):
    rows = fig5_rows(LinkChain())
    for row in rows:  # move the co-simulated peak to 4 Hz, at the same height
        row["speed"] = 0.088 - 0.01 * (row["source.f"] - 4.0) ** 2
    claims = section3.fig5(rows, tmp_path)
    co_peak = [c for c in claims if c.quantity == "peak-speed frequency" and c.source.startswith("co-sim")]
    assert not co_peak[0].passed and co_peak[0].here == "4 Hz"
    assert [c.passed for c in claims if c.quantity == "peak speed"] == [True, True]


def fig6_rows(r_values, f=(2.75, 3.0, 3.25, 3.5, 3.75, 4.0, 4.25)) -> list[dict]:
    rows = []
    for r in r_values:
        f_arr = np.asarray(f)
        speeds = speed_response(LinkChain(ChainParameters(masses=mass_perturbation(r))), f_arr).speed
        rows += [{"r": r, "source.f": fi, "speed": s} for fi, s in zip(f_arr, speeds)]
    return rows


R_DENSE = np.array([0.0, 0.2, 0.4, 0.5, 0.7])


def test_fig6_claims_pass_when_the_cosimulation_is_the_averaging(tmp_path):
    claims = section3.fig6(fig6_rows((0.0, 0.4)), tmp_path, r_dense=R_DENSE)
    assert len(claims) == 4 and all(c.passed for c in claims), [c for c in claims if not c.passed]
    assert by_quantity(claims, "dip exists").here == "3 of 3"
    assert by_quantity(claims, "dip gone").here == "dip at 0 of 2"
    assert (tmp_path / "fig6_mass.png").exists()


def test_fig6_cosimulated_peak_far_from_the_antiresonance_fails(no_plots, tmp_path):
    rows = fig6_rows((0.0,), f=(2.0, 2.25, 2.5, 2.75, 3.0))  # the peak at r = 0 (3.16 Hz) is off this grid
    claims = section3.fig6(rows, tmp_path, r_dense=R_DENSE)
    co = [c for c in claims if c.source.startswith("co-sim")]
    assert not co[0].passed and co[0].here.startswith("max 8.1 %")  # 3 Hz against w_a = 3.26 Hz
    assert all(c.passed for c in claims if not c.source.startswith("co-sim"))

