"""Measuring a frequency response from time series, generically (numpy/scipy; no FMI, no block).

- `steady_state`: drive a run with a sine, wait until the fundamental settles, report gain, phase,
  distortion per output (`measure_sine_response`, `measure_frequency_response`).
- `features`: resonance peaks and anti-resonance dips of a gain curve, located between grid points
  and refined by asking for new measurements near each (`find_features`, `refine`).
- `interpolant`: a measured complex response on a grid as a callable H(j omega) (`ResponseInterpolant`).
"""
