"""Measuring frequency responses of any FMU, generically (no block by name).

- `steady_state`: from time series (numpy only): a sine run lengthened until its fundamental
  settles; gain, phase, distortion per output (`measure_sine_response`, `measure_frequency_response`).
- `features`: resonance peaks and anti-resonance dips located between grid points and refined by
  asking for new measurements near each (`find_features`, `refine`).
- `interpolant`: a measured complex response on a grid as a callable H(j omega) (`ResponseInterpolant`).
- `sine_runs`: sine experiments on a scenario's free input, driven by the master itself
  (`master.drive`), one job per frequency on the sweep executors (`sine_experiment`, `measure_points`).
- `campaign`: a grid, a second amplitude, the features refined (`run_campaign`).
- `report`: frequency_response.csv, features.csv, bode.png (`orchestrator frequency-response`).
"""
