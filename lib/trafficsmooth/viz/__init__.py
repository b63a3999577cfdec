"""Figures layer: plot helpers at IEEE column widths and the figures of the planner and the lane-change calibration."""
