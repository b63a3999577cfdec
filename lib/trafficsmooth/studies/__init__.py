"""Studies layer: Table I, fidelity, training grids and sweeps, the beyond-the-paper studies, lane-change calibration."""
