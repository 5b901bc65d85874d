"""One PNG per figure of the paper, in its axes and units. Plots only consume data objects."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .averaging import AccelerationCurves, MassStudy, SpeedResponse  # noqa: E402
from .frequency_response import Bode  # noqa: E402

DEG = 180 / np.pi


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig2_time_response(t, phi1, phi2, theta_o, vx, vy, path: Path) -> Path:
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax1.plot(t, phi1 * DEG, label=r"$\phi_1$")
    ax1.plot(t, phi2 * DEG, label=r"$\phi_2$")
    ax1.plot(t, theta_o * DEG, label=r"$\theta_o$")
    ax1.set_ylabel("angle [deg]")
    ax1.legend(loc="upper right")
    ax2.plot(t, vx, label=r"$v_x$")
    ax2.plot(t, vy, label=r"$v_y$")
    ax2.set_ylabel("velocity [m/s]")
    ax2.set_xlabel("time [s]")
    ax2.legend(loc="upper right")
    ax1.set_title(r"Fig. 2: responses to $u = 30\,\sin(4\pi t)$ $\mu$N$\cdot$m (co-simulation)")
    return _save(fig, path)


def fig3_bode(curves: list[Bode], rio_phases: dict[str, tuple[np.ndarray, np.ndarray]], amplitude: float,
              path: Path) -> Path:
    """Gain as the phi1 amplitude (deg) for the given torque amplitude; phase with angle R^-1 curves."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for c in curves:
        style = dict(color="red") if c.label.startswith("without") else dict(color="blue", alpha=0.5 + 5 * abs(c.vx))
        ax1.semilogy(c.f, c.gain(amplitude) * DEG, label=c.label, **style)
        ax2.plot(c.f, c.phase_deg, **style)
    for label, (f, phase) in rio_phases.items():
        ax2.plot(f, np.degrees(phase), "--", label=label)
    ax1.set_ylabel(r"$|\phi_1|$ for 30 $\mu$N$\cdot$m [deg]")
    ax1.legend(fontsize=8)
    ax2.set_ylabel("phase [deg]")
    ax2.set_xlabel("frequency [Hz]")
    ax2.set_ylim(-270, 90)
    ax2.legend(fontsize=8, loc="lower left")
    ax1.set_title(r"Fig. 3: frequency response from $u$ to $\phi_1$")
    return _save(fig, path)


def fig4_acceleration(curves: AccelerationCurves, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for fi, alpha, v0 in zip(curves.f, curves.alpha, curves.equilibrium):
        line, = ax.plot(curves.vx, alpha, label=f"{fi:g} Hz")
        ax.plot([v0], [0], "o", color=line.get_color())
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel(r"$v_x$ [m/s]")
    ax.set_ylabel(r"$\alpha_x$ [m/s$^2$]")
    ax.legend()
    ax.set_title("Fig. 4: acceleration-velocity relation (averaging)")
    return _save(fig, path)


def fig5_swimming(avg: SpeedResponse, cosim: dict[str, np.ndarray], path: Path) -> Path:
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    ax1.plot(avg.f, avg.speed, "r-", label="averaging, eq. (3)")
    ax1.plot(cosim["f"], cosim["speed"], "bo", ms=4, label="co-simulation (FMUs)")
    ax1.set_ylabel(r"$|v_x|$ [m/s]")
    ax1.legend()
    for i, style in enumerate(("r-", "m-")):
        ax2.plot(avg.f, avg.phi_amplitude_deg[:, i], style, label=rf"$|\phi_{i + 1}|$ averaging")
        ax2.plot(cosim["f"], cosim[f"amp_phi{i + 1}"], style[0] + "o", ms=3, label=rf"$|\phi_{i + 1}|$ co-sim")
    ax2.set_ylabel("amplitude [deg]")
    ax2.legend(fontsize=8)
    ax3.plot(avg.f, avg.phase_lag_deg, "r-", label="averaging")
    ax3.plot(cosim["f"], cosim["phase_lag"], "bo", ms=4, label="co-simulation")
    ax3.set_ylabel(r"$\phi_2$ lag behind $\phi_1$ [deg]")
    ax3.set_xlabel("driving frequency [Hz]")
    ax3.legend()
    ax1.set_title("Fig. 5: frequency response of the swimming locomotor")
    return _save(fig, path)


def fig6_mass(study: MassStudy, cosim_r: np.ndarray, cosim_peak: np.ndarray, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(study.r, study.f_resonance[:, 0], "k-", label=r"$\omega_1$ (undamped)")
    ax.plot(study.r, study.f_resonance[:, 1], "k--", label=r"$\omega_2$ (undamped)")
    ax.plot(study.r, study.f_antiresonance, "g-", label=r"$\omega_a$ (undamped)")
    ax.plot(study.r, study.f_peak, "r-", label=r"$\omega_{peak}$ averaging")
    ax.plot(cosim_r, cosim_peak, "bo", label=r"$\omega_{peak}$ co-simulation")
    gone = study.r[~study.wet_dip]
    if gone.size:
        ax.axvspan(gone.min(), study.r.max(), color="0.9", label="no wet anti-resonance dip")
    ax.set_xlabel("r")
    ax.set_ylabel("frequency [Hz]")
    ax.set_ylim(0, 10)
    ax.legend(fontsize=8)
    ax.set_title("Fig. 6: peak frequency vs anti-resonance under mass perturbation")
    return _save(fig, path)


def fig7_rio(loops: dict[str, dict[str, np.ndarray]], path: Path) -> Path:
    """loops: label -> arrays f_o, frequency, speed, periodic (bool), hbe (predicted Hz)."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for (label, d), color in zip(loops.items(), ("blue", "black", "red")):
        ok = d["periodic"] > 0.5  # NaN: no sustained oscillation
        ax1.semilogx(d["f_o"], d["frequency"], "-", color=color, label=label)
        ax1.semilogx(d["f_o"][~ok], d["frequency"][~ok], "x", color=color, ms=8)
        ax1.semilogx(d["f_o"], d["hbe"], ":", color=color)
        ax2.semilogx(d["f_o"], d["speed"], "-o", color=color, ms=3, label=label)
    ax1.set_ylabel("closed-loop frequency [Hz]")
    ax1.legend(fontsize=8, title="solid: co-sim, dotted: HBE, x: not periodic", title_fontsize=8)
    ax2.set_ylabel(r"$|v_x|$ [m/s]")
    ax2.set_xlabel(r"RIO frequency $\omega_o$ [Hz]")
    ax1.set_title("Fig. 7: steady-state locomotion driven by the RIO")
    return _save(fig, path)
