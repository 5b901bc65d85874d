"""antiresonance.paper.figures (smoke): each figure writes a non-empty PNG for a tiny input and
closes its matplotlib figure."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from antiresonance.paper import figures
from antiresonance.paper.averaging import AccelerationCurves, MassStudy, SpeedResponse
from antiresonance.paper.frequency_response import Bode

PNG = b"\x89PNG\r\n\x1a\n"
F = np.linspace(0.5, 8.0, 6)


def assert_png(written, path):
    assert written == path
    data = path.read_bytes()
    assert data[:8] == PNG and len(data) > 1000
    assert plt.get_fignums() == []  # closed after saving


def test_fig2_time_response(tmp_path):
    t = np.linspace(0.0, 1.0, 11)
    path = tmp_path / "fig2.png"
    assert_png(figures.fig2_time_response(t, np.sin(t), np.cos(t), 0.1 * t, -0.06 + 0 * t, 0 * t, path), path)


def test_fig3_bode_with_dry_and_wet_curves_and_rio_phases(tmp_path):
    response = 1 / (1 + 1j * F)
    curves = [Bode("without water", 0.0, F, -response), Bode("water, v_x = -0.05 m/s", -0.05, F, response)]
    path = tmp_path / "fig3.png"
    assert_png(figures.fig3_bode(curves, {"R^-1": (F, -0.5 + 0 * F)}, 30e-6, path), path)


def test_fig4_acceleration(tmp_path):
    vx = np.linspace(-0.1, 0.0, 4)
    curves = AccelerationCurves(vx, np.array([2.0, 3.0]), np.array([-vx - 0.05, -vx - 0.08]),
                                np.array([-0.05, -0.08]), np.array([-1.0, -1.0]))
    path = tmp_path / "fig4.png"
    assert_png(figures.fig4_acceleration(curves, path), path)


def test_fig5_swimming(tmp_path):
    avg = SpeedResponse(F, -0.01 * F, np.column_stack([10 * F, 9 * F]), 20 * F)
    cosim = {"f": F[::2], "speed": 0.01 * F[::2], "amp_phi1": 10 * F[::2], "amp_phi2": 9 * F[::2],
             "phase_lag": 20 * F[::2]}
    path = tmp_path / "fig5.png"
    assert_png(figures.fig5_swimming(avg, cosim, path), path)


@pytest.mark.parametrize("dip", [[True, True, True], [True, False, False]])  # with and without the grey band
def test_fig6_mass(tmp_path, dip):
    r = np.array([0.0, 0.4, 0.8])
    study = MassStudy(r, np.array([[2.5, 5.8], [2.7, 6.5], [2.9, 7.5]]), np.array([3.2, 4.0, 5.0]),
                      np.array([3.1, 3.9, 4.0]), np.array(dip), (0.0, -0.1))
    path = tmp_path / "fig6.png"
    assert_png(figures.fig6_mass(study, r[:2], np.array([3.1, 3.9]), path), path)


def test_fig7_rio_with_a_non_periodic_and_a_failed_run(tmp_path):
    f_o = np.array([0.1, 1.0, 10.0])
    loop = {"f_o": f_o, "frequency": np.array([5.7, 4.5, np.nan]), "speed": np.array([0.03, 0.05, np.nan]),
            "periodic": np.array([1.0, 0.0, np.nan]), "hbe": np.array([5.7, np.nan, 3.5])}
    loops = {"positive feedback": loop, "negative feedback": loop, "negative feedback + W(s)": loop}
    path = tmp_path / "fig7.png"
    assert_png(figures.fig7_rio(loops, path), path)
