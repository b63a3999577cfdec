"""Notebook layer: the one call that starts every notebook (``preamble.start``), the checks of its parameters
(``spec``, ``params``), where a run writes (``notebook_run``), the model registry, smoke settings, run records."""
