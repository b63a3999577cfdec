"""Command line ``python -m trafficsmooth.stress``: fuzzed leader profiles through the simulator and its failsafes.

Entry point only: the code is in :mod:`trafficsmooth.sim.stress`.
"""

import sys

from .common import cli
from .sim.stress import main

if __name__ == "__main__":
    sys.exit(cli.run(main))
