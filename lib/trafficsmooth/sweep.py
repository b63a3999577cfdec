"""Command line ``python -m trafficsmooth.sweep``: a grid file (TOML) trained on Ray Tune, then
its results table.

Entry point only: the code is in :mod:`trafficsmooth.studies.sweep`.
"""

import sys

from .common import cli
from .studies.sweep import main

if __name__ == "__main__":
    sys.exit(cli.run(main))
