"""Plain numpy analyses of recorded signals (steady-state metrics), shared by sweeps and studies."""
