"""Parameter checks of the notebooks' validation cells: each ``check_*`` returns the value (normalised) or
raises :class:`ParameterError` (a ``ValueError``) naming the parameter and what is allowed."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal, NamedTuple, overload

import numpy as np

from ..common.paths import NOTEBOOKS_DIR


class ParameterError(ValueError):
    """A notebook parameter has a value that is not allowed; the message names it and what is allowed."""


def _fail(name: str, value: Any, allowed: str) -> ParameterError:
    return ParameterError(f"parameter {name!r} = {value!r} is not allowed: {allowed}")


def check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise _fail(name, value, "expected True or False")
    return bool(value)


@overload
def check_int(name: str, value: Any, minimum: float | None = None, maximum: float | None = None,
              optional: Literal[False] = False) -> int: ...
@overload
def check_int(name: str, value: Any, minimum: float | None = None, maximum: float | None = None,
              optional: bool = False) -> int | None: ...
def check_int(name: str, value: Any, minimum: float | None = None, maximum: float | None = None,
              optional: bool = False) -> int | None:
    """An integer in [minimum, maximum]; ``None`` too when ``optional``."""
    if value is None and optional:
        return None
    rng = f" in [{'-inf' if minimum is None else minimum}, {'inf' if maximum is None else maximum}]"
    what = "expected an integer" + rng + (" or None" if optional else "")
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise _fail(name, value, what)
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise _fail(name, value, what)
    return int(value)


def check_float(name: str, value: Any, minimum: float | None = None, maximum: float | None = None) -> float:
    """A finite real number (int or float, not bool) in [minimum, maximum]."""
    what = f"expected a number in [{'-inf' if minimum is None else minimum}, {'inf' if maximum is None else maximum}]"
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise _fail(name, value, what)
    value = float(value)
    if not math.isfinite(value) or (minimum is not None and value < minimum) or \
            (maximum is not None and value > maximum):
        raise _fail(name, value, what)
    return value


def check_positive(name: str, value: Any) -> float:
    """A finite real number > 0 (:func:`check_float` with an open lower bound)."""
    number = check_float(name, value)
    if not number > 0:
        raise _fail(name, value, "expected a number > 0")
    return number


def check_choice(name: str, value: Any, choices: Iterable[Any]) -> Any:
    choices = list(choices)
    if not any(value == c and isinstance(value, bool) == isinstance(c, bool) for c in choices):
        raise _fail(name, value, f"choose one of {choices}")
    return value


def check_int_list(name: str, value: Any, minimum: float | None = None, maximum: float | None = None,
                   allow_empty: bool = False) -> list[int]:
    """A list of distinct integers; also accepts one integer or a string such as ``"0 1 2"`` or ``"0,1"``
    (what ``papermill -p seeds "$(SEEDS)"`` passes)."""
    raw = value
    if isinstance(value, str):
        parts = value.replace(",", " ").split()
        try:
            value = [int(p) for p in parts]
        except ValueError:
            raise _fail(name, raw, "expected integers, e.g. [0, 1] or '0 1'") from None
    elif isinstance(value, int | np.integer) and not isinstance(value, bool):
        value = [int(value)]
    if not isinstance(value, list | tuple) or (not value and not allow_empty):
        raise _fail(name, raw, "expected a non-empty list of integers, e.g. [0, 1] or '0 1'")
    out = [check_int(f"{name}[{i}]", v, minimum, maximum) for i, v in enumerate(value)]
    if len(set(out)) != len(out):
        raise _fail(name, raw, "the integers must be distinct")
    return out


def check_choice_list(name: str, value: Any, choices: Iterable[Any], allow_empty: bool = False) -> list:
    """A list of allowed values; also accepts one value or a string such as ``"fs pi"``."""
    if isinstance(value, str):
        value = value.split()
    if not isinstance(value, list | tuple) or (not value and not allow_empty):
        raise _fail(name, value, f"expected a {'' if allow_empty else 'non-empty '}list of {list(choices)}")
    return [check_choice(f"{name}[{i}]", v, choices) for i, v in enumerate(value)]


def check_str(name: str, value: Any, optional: bool = False) -> str | None:
    if value is None and optional:
        return None
    if not isinstance(value, str) or not value:
        raise _fail(name, value, "expected a non-empty string" + (" or None" if optional else ""))
    return value


def notebook_dir() -> Path:
    """The folder of the notebooks: relative notebook paths are resolved from here, whatever the cwd."""
    return NOTEBOOKS_DIR


@overload
def check_dir(name: str, value: Any, must_exist: bool = False, optional: Literal[False] = False,
              base: str | os.PathLike | None = None) -> Path: ...
@overload
def check_dir(name: str, value: Any, must_exist: bool = False, optional: bool = False,
              base: str | os.PathLike | None = None) -> Path | None: ...
def check_dir(name: str, value: Any, must_exist: bool = False, optional: bool = False,
              base: str | os.PathLike | None = None) -> Path | None:
    """A folder path (str or Path) made absolute: a relative one is taken from ``base`` (default: the
    notebooks folder, so "../figures" means the repository's figures/). It must exist when ``must_exist``."""
    if value is None and optional:
        return None
    if not isinstance(value, str | os.PathLike) or not str(value).strip():
        raise _fail(name, value, "expected a folder path (string)" + (" or None" if optional else ""))
    p = Path(value).expanduser()
    if not p.is_absolute():
        p = Path(base if base is not None else notebook_dir()) / p
    p = p.resolve()
    if must_exist and not p.is_dir():
        raise _fail(name, value, f"the folder {p} does not exist")
    return p


def check_suffix(name: str, value: Any, speed_planner: bool) -> str:
    """Output-name suffix: ``None`` means "" with the speed planner and "_noplanner" without."""
    if value is None:
        return "" if speed_planner else "_noplanner"
    if not isinstance(value, str) or any(c in value for c in "/\\ \t\n"):
        raise _fail(name, value, "expected None or a string without spaces or slashes, e.g. '_noplanner'")
    return value


def check_lane_changes(name: str, value: Any, optional: bool = True) -> str | None:
    """``None`` (or "none") for no lane changes, "paper", "calibrated", or a JSON file of coefficients."""
    if value is None or (isinstance(value, str) and value.lower() == "none"):
        if optional:
            return None
        raise _fail(name, value, "expected 'paper', 'calibrated' or a JSON file path")
    if not isinstance(value, str):
        raise _fail(name, value, "expected None, 'paper', 'calibrated' or a JSON file path")
    if value not in ("paper", "calibrated") and not Path(value).is_file():
        raise _fail(name, value, "expected None, 'paper', 'calibrated' or an existing JSON file path")
    return value


def check_lane_change_list(name: str, value: Any) -> list[str | None]:
    if isinstance(value, str) or value is None:
        value = [value]
    if not isinstance(value, list | tuple) or not value:
        raise _fail(name, value, "expected a non-empty list of None / 'paper' / 'calibrated'")
    return [check_lane_changes(f"{name}[{i}]", v) for i, v in enumerate(value)]


class CommonParameters(NamedTuple):
    """The parameters every notebook has, checked (:func:`check_common`)."""

    smoke: bool
    out_dir: Path
    models_dir: Path | None
    data_root: Path | None
    seed: int


def check_common(smoke: Any, out_dir: Any, models_dir: Any, data_root: Any, seed: Any, *,
                 models: bool = True) -> CommonParameters:
    """The checks of the five parameters every notebook has: ``smoke`` (bool), ``out_dir`` (a folder path; the
    run makes it), ``models_dir`` (a folder path; not checked, and None, for a notebook without models:
    ``models=False``), ``data_root`` (an existing folder, or None for the default lookup) and ``seed`` (an
    integer >= 0). Unpack the result into the same names."""
    return CommonParameters(
        smoke=check_bool("smoke", smoke),
        out_dir=check_dir("out_dir", out_dir),
        models_dir=check_dir("models_dir", models_dir) if models else None,
        data_root=check_dir("data_root", data_root, must_exist=True, optional=True),
        seed=check_int("seed", seed, minimum=0),
    )
