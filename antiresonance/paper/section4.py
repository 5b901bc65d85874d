"""Section 4 of the paper: the RIO in feedback (Fig. 7) and the harmonic-balance prediction."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain

from . import figures
from .claims import Claim, between, holds
from .harmonic_balance import predicted_frequency

LAG = (math.sqrt(2), 1 / (7 * math.pi))  # W(s) = a/(1 + tau s), a = sqrt(2), tau = 1/(7 pi)
SMALL_RIPPLE = 0.25  # peak-to-peak v_x over |mean v_x| below which the HBE (constant v_x) applies

# label -> (sign of g h, lag filter in the loop)
LOOPS = {
    "positive feedback": (+1, None),
    "negative feedback": (-1, None),
    "negative feedback + W(s)": (-1, LAG),
}


def loop_arrays(rows: list[dict], gh_sign: float, lag) -> dict[str, np.ndarray]:
    rows = sorted(rows, key=lambda r: r["rio.f_o"])
    chain = LinkChain(ChainParameters())
    d = {k: np.array([r[k] for r in rows], dtype=float) for k in ("frequency", "speed", "periodic", "ripple")}
    d["f_o"] = np.array([r["rio.f_o"] for r in rows], dtype=float)
    d["hbe"] = np.array([predicted_frequency(chain, f_o, gh_sign, lag) for f_o in d["f_o"]])
    return d


def fig7(loop_rows: dict[str, list[dict]], out: Path) -> list[Claim]:
    loops = {label: loop_arrays(loop_rows[label], *LOOPS[label]) for label in LOOPS}
    figures.fig7_rio(loops, out / "fig7_rio.png")
    pos, neg, lag = (loops[k] for k in LOOPS)
    co, hb = "co-simulation (FMUs)", "harmonic balance"
    claims: list[Claim] = []

    small = neg["f_o"] <= 0.1 + 1e-12
    claims.append(holds("Fig. 7", "negative feedback, ω_o ≤ 0.1 Hz: entrains near 5.7 Hz", "near 5.7 Hz",
                        _span(neg["frequency"][small]), _all_in(neg["frequency"][small], 5.5, 5.9),
                        "[5.5, 5.9] Hz", co))
    small_w = lag["f_o"] <= 0.1 + 1e-12
    claims.append(holds("Fig. 7", "negative feedback + W, ω_o ≤ 0.1 Hz: entrains near the anti-resonance",
                        "near 3 Hz", _span(lag["frequency"][small_w]), _all_in(lag["frequency"][small_w], 2.6, 3.5),
                        "[2.6, 3.5] Hz", co))
    common = np.intersect1d(lag["f_o"][small_w], neg["f_o"][small])
    fastest = all(_at(lag, f, "speed") > max(_at(neg, f, "speed"), _at(pos, f, "speed", default=0.0))
                  for f in common)
    claims.append(holds("Fig. 7", "negative feedback + W is the fastest of the three there", "best speed",
                        f"{_span(lag['speed'][small_w], 'm/s')} vs {_span(neg['speed'][small], 'm/s')} (no filter)",
                        bool(common.size) and fastest, "faster at every ω_o ≤ 0.1 Hz", co))
    claims.append(between("Fig. 7", "positive feedback, ω_o = 12 Hz: closed-loop frequency",
                          "≈ 4 Hz (the HBE's 4 Hz predicts it accurately)",
                          _at(pos, 12.0, "frequency"), 3.5, 4.5, "Hz", co))
    large = pos["f_o"] >= 12 - 1e-9
    rising = large.sum() >= 2 and np.all(np.diff(pos["frequency"][large]) > 0) and pos["frequency"][large][-1] < 5.7
    claims.append(holds("Fig. 7", "positive feedback: frequency rises towards 5.7 Hz as ω_o grows", "towards 5.7 Hz",
                        _span(pos["frequency"][large]) + f" for ω_o = {_span(pos['f_o'][large], 'Hz')}",
                        bool(rising), "rising, < 5.7 Hz", co))
    band = (pos["f_o"] >= 9 - 1e-9) & (pos["f_o"] <= 11 + 1e-9)
    if band.any():
        irregular = int((pos["periodic"][band] < 0.5).sum())
        claims.append(holds("Fig. 7", "positive feedback, ω_o = 9–11 Hz: not purely periodic", "not purely periodic",
                            f"{irregular} of {int(band.sum())} runs flagged not periodic", irregular > 0,
                            "at least one flagged", co))

    claims.append(between("§4", "HBE at ω_o = 12 Hz, positive feedback", "≈ 4 Hz", _at(pos, 12.0, "hbe"), 3.5, 4.5,
                          "Hz", hb))
    claims.append(between("§4", "HBE at ω_o = 0.1 Hz, negative feedback", "a little below 6 Hz",
                          _at(neg, 0.1, "hbe"), 5.5, 6.0, "Hz", hb))
    for label, d in loops.items():
        valid = (d["periodic"] > 0.5) & (d["ripple"] < SMALL_RIPPLE) & np.isfinite(d["hbe"])
        err = np.abs(d["hbe"] / d["frequency"] - 1)[valid]
        claims.append(holds("§4", f"HBE predicts the closed-loop frequency, {label}", "accurate where ripple is small",
                            f"max {100 * err.max():.2g} % over {int(valid.sum())} periodic low-ripple runs"
                            if err.size else "no periodic low-ripple run", bool(err.size and err.max() <= 0.10),
                            f"≤ 10 % (ripple < {SMALL_RIPPLE:g})", "HBE vs co-sim"))
    return claims


def _at(d: dict[str, np.ndarray], f_o: float, key: str, default: float = math.nan) -> float:
    i = np.where(np.isclose(d["f_o"], f_o))[0]
    return float(d[key][i[0]]) if i.size else default


def _all_in(x: np.ndarray, lo: float, hi: float) -> bool:
    return bool(x.size and np.all((x >= lo) & (x <= hi)))


def _span(x: np.ndarray, unit: str = "Hz") -> str:
    if not x.size:
        return "no runs"
    return f"{x.min():.3g} {unit}" if np.ptp(x) == 0 else f"{x.min():.3g}–{x.max():.3g} {unit}"
