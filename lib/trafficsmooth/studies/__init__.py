"""Studies layer: Table I, fidelity, grids and sweeps of trainings, further runs, lane-change calibration."""
