"""Notebook layer: parameters, the model registry, smoke settings, run records, the notebooks' ex.* namespace."""
