"""Command line ``python -m trafficsmooth.evaluate``: whole-drive evaluation of a controller.

Entry point only: the code is in :mod:`trafficsmooth.evaluation.evaluate`.
"""

import sys

from .common import cli
from .evaluation.evaluate import main

if __name__ == "__main__":
    sys.exit(cli.run(main))
