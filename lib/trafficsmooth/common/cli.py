"""The conventions of every ``python -m trafficsmooth.*`` command: a usage error or bad input prints one line
``error: <message>`` on stderr and exits with status 2 (argparse's convention), without a traceback unless
``--debug`` is given; Ctrl-C exits with status 130. A command's usage line names it as it was invoked
(:func:`prog_name`)."""

from __future__ import annotations

import argparse
import ast
import contextvars
import inspect
import itertools
import sys
import zipfile
from collections.abc import Callable, Sequence

USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, KeyError, OSError, zipfile.BadZipFile)
"""What bad input raises (DriveFormatError and DataNotFoundError are ValueError / FileNotFoundError)."""


_INVOKED_AS: contextvars.ContextVar[str | None] = contextvars.ContextVar("trafficsmooth_invoked_as", default=None)
"""The command line's name for the command :func:`run` is running, when its caller gave one."""


def prog_name(module: str) -> str:
    """The ``prog`` of command ``module``'s parser (e.g. ``"trafficsmooth.train"``): the name it was invoked by,
    ``trafficsmooth train`` (the console script) or ``python -m trafficsmooth train``, as the dispatcher passes it
    to :func:`run`; ``python -m <module>`` otherwise."""
    return _INVOKED_AS.get() or f"python -m {module}"


def add_debug_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")


BOOL_WORDS = {"1": True, "true": True, "yes": True, "on": True, "0": False, "false": False, "no": False, "off": False}


def parse_bool(text: str) -> bool:
    """An argparse ``type`` for true|false flags: any other word is a usage error, not a silent False."""
    try:
        return BOOL_WORDS[text.strip().lower()]
    except KeyError:
        raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}") from None


def int_arg(minimum: int | None = None, maximum: int | None = None, hint: str = "") -> Callable[[str], int]:
    """An argparse ``type``: an integer in [``minimum``, ``maximum``] (either bound may be None); any other word is a
    usage error that argparse prefixes with the flag: ``argument --seed: expected an integer >= 0, got '-1'``
    (``invalid int value: 'x'; expected ...`` for a word that is no integer).
    ``hint`` is appended to that message (why the bound is there).

    argparse names the flag only for an ``ArgumentTypeError`` (with its message) or a ``TypeError``/``ValueError``
    (with "invalid <type> value" instead of the message); anything else raised by a ``type`` escapes unnamed."""
    if minimum is not None and maximum is not None:
        allowed = f"an integer in {minimum}..{maximum}"
    elif minimum is not None:
        allowed = f"an integer >= {minimum}"
    elif maximum is not None:
        allowed = f"an integer <= {maximum}"
    else:
        allowed = "an integer"

    why = f" ({hint})" if hint else ""

    def parse(text: str) -> int:
        try:
            value = int(text.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid int value: {text!r}; expected {allowed}{why}") from None
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"expected {allowed}, got {text!r}{why}")
        return value

    parse.__name__ = "int"  # argparse's "invalid int value" wording, should anything bypass the message
    return parse


def run(main: Callable[[list[str] | None], int], argv: Sequence[str] | None = None,
        invoked_as: str | None = None, own_command_line: bool | None = None) -> int:
    """Call ``main(argv)`` under the conventions above and return the exit status; ``invoked_as`` (e.g.
    ``"trafficsmooth train"``) is the command's name in its usage line meanwhile (:func:`prog_name`). When ``argv``
    is the process's own command line (``own_command_line``; default: ``argv`` is None) and asks for portable
    mode, the process first restarts itself with the pinned kernels
    (:func:`trafficsmooth.common.portable.reexec_if_requested`)."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    token = _INVOKED_AS.set(invoked_as)
    try:
        if argv is None if own_command_line is None else own_command_line:
            from . import portable

            portable.reexec_if_requested(args)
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
    finally:
        _INVOKED_AS.reset(token)


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass (the string literal right under each field), by field name,
    for the classes it derives from too: the one place a setting is documented, read by the CLIs' help."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object:
            continue
        try:
            tree = ast.parse(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, after in itertools.pairwise(body):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs
