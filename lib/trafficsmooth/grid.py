"""Command line ``python -m trafficsmooth.grid``: training grids (TOML): train (local processes or
Ray Tune), status, evaluate.

Entry point only: the code is in :mod:`trafficsmooth.studies.grid`.
"""

import sys

from .common import cli
from .studies.grid import main

if __name__ == "__main__":
    sys.exit(cli.run(main))
