"""Bode data of P(jw) (Fig. 3) and its resonance peaks / anti-resonance dips."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain

HZ = 2 * np.pi


@dataclass(frozen=True)
class Bode:
    label: str
    vx: float  # m/s, the swim speed P was linearised at
    f: np.ndarray  # Hz
    response: np.ndarray  # complex P(j 2 pi f), rad/(N*m)

    @property
    def phase_deg(self) -> np.ndarray:
        """Phase in degrees, as a lag: in (-270, 90], so a real negative P (dry) reads -180."""
        phase = np.degrees(np.unwrap(np.angle(self.response)))
        return np.where(phase > 90, phase - 360, phase)

    def gain(self, amplitude: float = 1.0) -> np.ndarray:
        """|P| times an input amplitude: the phi1 amplitude (rad) for that torque amplitude."""
        return np.abs(self.response) * amplitude

    def peaks(self) -> np.ndarray:
        return local_extrema(self.f, np.abs(self.response), kind="max")

    def dips(self) -> np.ndarray:
        return local_extrema(self.f, np.abs(self.response), kind="min")

    def phase_at(self, f_hz: float) -> float:
        return float(np.interp(f_hz, self.f, self.phase_deg))


def local_extrema(x: np.ndarray, y: np.ndarray, kind: str) -> np.ndarray:
    """x of strict interior local maxima ("max") or minima ("min"), refined by a parabola."""
    s = 1.0 if kind == "max" else -1.0
    z = s * np.asarray(y)
    i = np.where((z[1:-1] > z[:-2]) & (z[1:-1] > z[2:]))[0] + 1
    a, b, c = z[i - 1], z[i], z[i + 1]
    dx = x[1] - x[0]
    return x[i] + 0.5 * dx * (a - c) / (a - 2 * b + c)


def bode_curves(params: ChainParameters, f: np.ndarray, speeds=(0.0, -0.05, -0.1)) -> list[Bode]:
    """Fig. 3: the dry curve and one wet curve per swim speed."""
    dry = LinkChain(ChainParameters(masses=params.masses, stiffness=params.stiffness, length=params.length,
                                    width=params.width, water=False))
    wet = LinkChain(params)
    curves = [Bode("without water", 0.0, f, dry.transfer(HZ * f, 0.0))]
    curves += [Bode(f"water, v_x = {vx:g} m/s", vx, f, wet.transfer(HZ * f, vx)) for vx in speeds]
    return curves
