"""Command line ``python -m trafficsmooth.data check|catalogue``.

Entry point only: the code is in :mod:`trafficsmooth.data.drives`.
"""

import sys

from ..common import cli
from .drives import main

if __name__ == "__main__":
    sys.exit(cli.run(main))
