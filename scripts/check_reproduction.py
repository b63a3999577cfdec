"""Does this machine reproduce the committed training bit for bit? Retrains the first N iterations of the default
seed-0 training in portable mode (``python -m trafficsmooth.train --portable``, in a new process) and compares its
progress rows, every column but the wall time, with ``tests/golden/train_seed0_portable.csv``.

    PYTHONPATH=lib python scripts/check_reproduction.py [--iterations N] [--keep DIR]

Last line: ``reproduction identical <N> rows`` (exit 0) or ``reproduction differs <number of cells>`` after one line
per differing cell (exit 1). A training that fails is an ``error:`` line (exit 2).
"""

from __future__ import annotations

import argparse
import sys

from trafficsmooth.common import cli
from trafficsmooth.rl.progress_log import GOLDEN, check_reproduction, read_golden


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    n_golden = len(read_golden(GOLDEN))
    ap.add_argument("--iterations", type=cli.int_arg(1, n_golden, "the golden file's rows"), default=n_golden,
                    help=f"iterations to retrain and compare (1..{n_golden}, default {n_golden})")
    ap.add_argument("--data-root", default=None, help="I-24 data folder (default: $I24_DATA or ../shared/data/i24)")
    ap.add_argument("--keep", default=None, metavar="DIR", help="train into DIR (kept) instead of a temporary folder")
    args = ap.parse_args(argv)
    try:
        diffs = check_reproduction(args.iterations, data_root=args.data_root, out_dir=args.keep)
    except RuntimeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for line in diffs:
        print(line)
    print(f"reproduction differs {len(diffs)}" if diffs else f"reproduction identical {args.iterations} rows")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
