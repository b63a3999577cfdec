"""Command line ``trafficsmooth <command> ...`` (also ``python -m trafficsmooth <command> ...``): one command for
every ``python -m trafficsmooth.<command>``, which keep working. ``trafficsmooth evaluate ARGS`` calls the same
``main(ARGS)`` as ``python -m trafficsmooth.evaluate ARGS``, through :func:`trafficsmooth.common.cli.run`: bad
input is one line ``error: <message>`` on stderr and exit status 2. Usage lines name the command as it was
invoked: ``trafficsmooth evaluate`` from the console script, ``python -m trafficsmooth evaluate`` from
``python -m trafficsmooth``.

A command's module is imported only when it runs, so ``--version`` and ``--help`` are quick.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Sequence

from .common import cli

COMMANDS: dict[str, tuple[str, str]] = {
    "evaluate": ("trafficsmooth.evaluate", "whole-drive evaluation of a controller ({controllers})"),
    "train": ("trafficsmooth.train", "PPO training of the policy, resumable"),
    "export": ("trafficsmooth.export", "ONNX export of a trained policy"),
    "grid": ("trafficsmooth.grid", "training grids (TOML): train (local processes or Ray Tune), status, evaluate"),
    "sweep": ("trafficsmooth.sweep", "a grid file trained on Ray Tune, then its results table"),
    "stress": ("trafficsmooth.stress", "fuzzed leader profiles through the simulator and its failsafes"),
    "data": ("trafficsmooth.data.__main__", "I-24 data utilities: check, catalogue"),
    "sumo": ("trafficsmooth.sumo.__main__", "SUMO as a referee: the one-lane cross-check (needs the sumo extra)"),
}
"""Each subcommand: the entry module whose ``main(argv)`` it calls, and its line in ``--help`` (``{controllers}``:
the registered controllers, :func:`controller_names`)."""


def controller_names() -> tuple[str, ...]:
    """Every registered controller (:func:`trafficsmooth.controllers.base.names`), once the modules that register
    them are imported (``--help`` alone does so: it loads torch, about 2 s)."""
    from .controllers import base
    from .evaluation import evaluate  # noqa: F401 (imports every controller module, each registers itself)

    return base.names()

PROG = "trafficsmooth"
"""The console script's name; ``python -m trafficsmooth`` passes its own to :func:`main`."""


def version() -> str:
    """The installed distribution's version (importlib.metadata); the package's ``__version__`` outside an install."""
    from importlib import metadata

    try:
        return metadata.version("trafficsmooth")
    except metadata.PackageNotFoundError:
        from . import __version__

        return __version__


def help_text(prog: str = PROG) -> str:
    width = max(map(len, COMMANDS))
    lines = [f"usage: {prog} [--version] [--help] <command> [<args>]", "",
             "Traffic-smoothing controllers learned with deep RL on I-24 trajectories.", "",
             "commands:"]
    controllers = ", ".join(controller_names())
    lines += [f"  {name:<{width}}  {line.format(controllers=controllers)}" for name, (_, line) in COMMANDS.items()]
    lines += ["", "options:",
              "  -h, --help  show this message and exit",
              "  --version   show the package version and exit", "",
              f"'{prog} <command> --help' shows a command's flags;",
              f"'{prog} <command> ARGS' runs 'python -m trafficsmooth.<command> ARGS'."]
    return "\n".join(lines)


def command_main(name: str) -> Callable[[list[str] | None], int]:
    """The ``main`` of subcommand ``name`` (imports its module)."""
    return importlib.import_module(COMMANDS[name][0]).main


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Run ``argv`` (default ``sys.argv[1:]``): ``<command> ARGS``, ``--help`` or ``--version``; ``prog`` is the
    name the command line was invoked by."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(help_text(prog), file=sys.stdout if args else sys.stderr)
        return 0 if args else 2
    first, rest = args[0], args[1:]
    if first == "--version":
        print(f"{PROG} {version()}")
        return 0
    if first not in COMMANDS:
        what = "option" if first.startswith("-") else "command"
        print(f"error: unknown {what} {first!r}; the commands are {', '.join(COMMANDS)} "
              f"(see '{prog} --help')", file=sys.stderr)
        return 2
    return cli.run(command_main(first), rest, invoked_as=f"{prog} {first}", own_command_line=argv is None)


if __name__ == "__main__":
    sys.exit(main(prog="python -m trafficsmooth"))
