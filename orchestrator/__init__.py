"""Generic FMI 2.0 co-simulation orchestrator: scenarios, master, sweeps, export."""
