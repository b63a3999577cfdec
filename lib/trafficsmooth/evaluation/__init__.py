"""Evaluation layer: whole-drive runs of any controller, their metrics, the physical bound, single scenarios."""
