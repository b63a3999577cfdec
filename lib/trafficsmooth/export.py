"""Command line ``python -m trafficsmooth.export``: ONNX export of a trained policy.

Entry point only: the code is in :mod:`trafficsmooth.rl.export`.
"""

import sys

from .common import cli
from .rl.export import main

if __name__ == "__main__":
    sys.exit(cli.run(main))
