"""Command line ``python -m trafficsmooth.evaluate``: whole-drive evaluation of a controller.

Entry point only: the code is in :mod:`trafficsmooth.evaluation.command`.
"""

import sys

from .common import cli
from .evaluation.command import main

if __name__ == "__main__":
    sys.exit(cli.run(main))
