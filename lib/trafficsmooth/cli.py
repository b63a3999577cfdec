"""The conventions of every ``python -m trafficsmooth.*`` command: a usage error or bad input prints one line
``error: <message>`` on stderr and exits with status 2 (argparse's convention), without a traceback unless
``--debug`` is given; Ctrl-C exits with status 130."""

from __future__ import annotations

import argparse
import sys
import zipfile
from collections.abc import Callable, Sequence

USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, KeyError, OSError, zipfile.BadZipFile)
"""What bad input raises (DriveFormatError and DataNotFoundError are ValueError / FileNotFoundError)."""


def add_debug_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")


def run(main: Callable[[list[str] | None], int], argv: Sequence[str] | None = None) -> int:
    """Call ``main(argv)`` under the conventions above and return the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    try:
        return main(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except USER_ERRORS as e:
        if debug:
            raise
        message = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"error: {message}", file=sys.stderr)
        return 2
