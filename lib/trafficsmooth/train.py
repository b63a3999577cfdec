"""Command line ``python -m trafficsmooth.train``: PPO training of the policy, resumable.

Entry point only: the code is in :mod:`trafficsmooth.rl.train`.
"""

import sys

from .common import cli
from .rl.train import main

if __name__ == "__main__":
    sys.exit(cli.run(main))
