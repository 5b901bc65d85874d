"""The averaging analysis of section 3.3 (eq. (3)): Figs. 4, 5 and 6 from the plain model."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize_scalar

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain, mass_perturbation

from .frequency_response import local_extrema

HZ = 2 * np.pi
DRIVE_AMPLITUDE = 30e-6  # N*m, section 3


@dataclass(frozen=True)
class AccelerationCurves:
    """Fig. 4: alpha_x(v_x) for several driving frequencies."""

    vx: np.ndarray  # m/s
    f: np.ndarray  # Hz
    alpha: np.ndarray  # m/s^2, shape (len(f), len(vx))
    equilibrium: np.ndarray  # m/s, the zero of each curve (fixed point)
    slope: np.ndarray  # 1/s, d alpha/d v_x at the equilibrium


def acceleration_curves(chain: LinkChain, f: np.ndarray, vx: np.ndarray,
                        amplitude: float = DRIVE_AMPLITUDE) -> AccelerationCurves:
    alpha = np.array([[chain.mean_acceleration(HZ * fi, v, amplitude) for v in vx] for fi in f])
    eq = np.array([chain.averaged_speed(HZ * fi, amplitude).vx for fi in f])
    dv = 1e-5
    slope = np.array([(chain.mean_acceleration(HZ * fi, v + dv, amplitude)
                       - chain.mean_acceleration(HZ * fi, v - dv, amplitude)) / (2 * dv) for fi, v in zip(f, eq)])
    return AccelerationCurves(vx, f, alpha, eq, slope)


@dataclass(frozen=True)
class SpeedResponse:
    """Fig. 5 (averaging): speed, joint amplitudes and phase lag against driving frequency."""

    f: np.ndarray  # Hz
    vx: np.ndarray  # m/s (negative)
    phi_amplitude_deg: np.ndarray  # shape (len(f), n-1)
    phase_lag_deg: np.ndarray  # phi2 behind phi1

    @property
    def speed(self) -> np.ndarray:
        return np.abs(self.vx)


def speed_response(chain: LinkChain, f: np.ndarray, amplitude: float = DRIVE_AMPLITUDE) -> SpeedResponse:
    swims = [chain.averaged_speed(HZ * fi, amplitude) for fi in f]
    return SpeedResponse(np.asarray(f, dtype=float), np.array([s.vx for s in swims]),
                         np.degrees(np.abs([s.phi_hat for s in swims])),
                         np.array([s.phase_lag_deg for s in swims]))


def peak_speed_frequency(chain: LinkChain, f_lo: float = 0.5, f_hi: float = 10.0,
                         amplitude: float = DRIVE_AMPLITUDE) -> tuple[float, float]:
    """(f_peak Hz, peak speed m/s) of the averaged speed: grid search, then a bounded refinement."""
    grid = np.linspace(f_lo, f_hi, 96)
    speeds = [abs(chain.averaged_speed(HZ * fi, amplitude).vx) for fi in grid]
    i = int(np.argmax(speeds))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    best = minimize_scalar(lambda fi: -abs(chain.averaged_speed(HZ * fi, amplitude).vx), bounds=(lo, hi),
                           method="bounded", options={"xatol": 1e-6})
    return float(best.x), float(-best.fun)


@dataclass(frozen=True)
class MassStudy:
    """Fig. 6: undamped resonances, anti-resonance and peak-speed frequency against r."""

    r: np.ndarray
    f_resonance: np.ndarray  # Hz, shape (len(r), 2)
    f_antiresonance: np.ndarray  # Hz
    f_peak: np.ndarray  # Hz (averaging)
    wet_dip: np.ndarray  # bool: |P| has a local minimum near f_a at some |v_x| <= 0.1 considered
    wet_dip_speeds: tuple[float, ...]


def mass_study(r: np.ndarray, base: ChainParameters | None = None, dip_speeds=(0.0, -0.05, -0.1),
               amplitude: float = DRIVE_AMPLITUDE) -> MassStudy:
    base = base or ChainParameters()
    m_o = sum(base.masses) / base.n
    res, anti, peak, dip = [], [], [], []
    f_dense = np.linspace(0.5, 12.0, 4601)
    for ri in r:
        params = replace(base, masses=mass_perturbation(ri, m_o))
        dry = LinkChain(replace(params, water=False))
        wet = LinkChain(params)
        res.append(dry.undamped_resonances())
        fa = dry.undamped_antiresonances()[0]
        anti.append(fa)
        peak.append(peak_speed_frequency(wet, amplitude=amplitude)[0])
        dips = [local_extrema(f_dense, np.abs(wet.transfer(HZ * f_dense, vx)), "min") for vx in dip_speeds]
        dip.append(any(np.any(np.abs(d - fa) < 0.25 * fa) for d in dips))
    return MassStudy(np.asarray(r, dtype=float), np.array(res), np.array(anti), np.array(peak), np.array(dip),
                     tuple(dip_speeds))
