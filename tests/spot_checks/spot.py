"""What every row spot-check shares (issue 38): the committed tables as text, and the comparison of freshly computed
rows with the committed ones to every printed digit.

A spot-check test reruns the cheapest row(s) of a committed table with the current code (one drive, one controller,
one penetration: the library function the table's notebook calls, restricted to that row), or, for a table derived
from others without simulation (a summary, a layout), recomputes it from the committed tables it is made of. The
fresh rows are printed as the notebook prints them (``DataFrame.to_csv`` with the table's ``float_format``) and
compared as text with the committed rows, column by column: a change to the simulator, a wrapper, a metric or a
controller that moves a committed number, or a column the committed table lacks, fails the test, naming the table,
the row and the column.

Each test says which tables it checks with :func:`covers`; ``test_coverage.py`` fails for a committed table that no
test covers. ``TRAFFICSMOOTH_SPOT_CHECK_FIGURES`` points the checks at another folder of outputs (a scratch run of
``make figures``) instead of the committed ``figures/``.
"""

from __future__ import annotations

import io
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path

import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]
FIGURES = Path(os.environ.get("TRAFFICSMOOTH_SPOT_CHECK_FIGURES", REPO / "figures"))
"""The folder of the outputs compared with (default the committed ``figures/``)."""
MODELS = REPO / "models"


def covers(*tables: str) -> Callable:
    """Mark a test as the spot check of ``tables`` (paths relative to ``figures/``, e.g.
    ``"classic_controllers_runs.csv"``). ``test_coverage.py`` reads these names from the test files' text, so
    write them as string literals."""
    return pytest.mark.spot_check(tables=tables)


def committed(table: str) -> pd.DataFrame:
    """The committed table ``figures/<table>`` as text: every cell the string the CSV holds ("" for an empty one)."""
    path = FIGURES / table
    if not path.is_file():
        pytest.fail(f"{path} is missing: the committed table this spot check compares with")
    return pd.read_csv(path, dtype=str, keep_default_na=False)


def printed(frame: pd.DataFrame, float_format: str = "%.4g") -> pd.DataFrame:
    """``frame`` as its notebook prints it: written by ``to_csv(float_format=...)`` (as
    :func:`trafficsmooth.common.outputs.save_table` does) and read back as text."""
    buffer = io.StringIO()
    frame.to_csv(buffer, index=False, float_format=float_format)
    buffer.seek(0)
    return pd.read_csv(buffer, dtype=str, keep_default_na=False)


def require_data() -> None:
    """Skip when the I-24 data is not there (``I24_DATA``)."""
    from trafficsmooth.data.drives import data_root

    if not (data_root() / "west").is_dir():
        pytest.skip(f"I-24 data not available at {data_root()} (set I24_DATA)")


def model(tag: str) -> str:
    """The committed model ``models/<tag>/model.zip`` (a failure if it is missing: the rows were made with it)."""
    path = MODELS / tag / "model.zip"
    if not path.is_file():
        pytest.fail(f"{path} is missing: the committed model the table's rows were made with")
    return str(path)


def _differences(table: str, key: dict, old: pd.Series, new: pd.Series) -> list[str]:
    return [f"{table} row {key}: {column} committed {old[column]!r}, now {new[column]!r}"
            for column in old.index if old[column] != new[column]]


def assert_rows_match(table: str, fresh: pd.DataFrame, key: Sequence[str], float_format: str = "%.4g") -> None:
    """Each row of ``fresh`` (computed now) equals, to every printed digit, the committed row of ``table`` with the
    same values of the ``key`` columns; ``fresh`` has exactly the committed table's columns, in its order."""
    old, new = committed(table), printed(fresh, float_format)
    assert list(new.columns) == list(old.columns), (
        f"{table}: the columns differ: committed lacks {[c for c in new.columns if c not in old.columns]}, "
        f"now lacks {[c for c in old.columns if c not in new.columns]} (or their order differs)")
    assert len(new), f"{table}: no fresh row to compare"
    problems = []
    for _, row in new.iterrows():
        where = dict(zip(key, row[list(key)], strict=True))
        match = old[(old[list(key)] == row[list(key)]).all(axis=1)]
        if len(match) != 1:
            problems.append(f"{table}: {len(match)} committed rows with {where} (expected 1)")
            continue
        problems += _differences(table, where, match.iloc[0], row)
    assert not problems, "\n".join(problems)


def assert_table_matches(table: str, fresh: pd.DataFrame, float_format: str = "%.4g") -> None:
    """The whole of ``fresh`` equals the committed ``table`` to every printed digit (for tables derived from other
    committed tables without simulation: summaries, layouts)."""
    old, new = committed(table), printed(fresh, float_format)
    assert list(new.columns) == list(old.columns), (
        f"{table}: the columns differ: committed {list(old.columns)}, now {list(new.columns)}")
    assert len(new) == len(old), f"{table}: {len(old)} committed rows, {len(new)} now"
    problems = []
    for i in range(len(old)):
        problems += _differences(table, {"row": i}, old.iloc[i], new.iloc[i])
    assert not problems, "\n".join(problems[:20]) + (f"\n... {len(problems) - 20} more" if len(problems) > 20 else "")


def reread(table: str) -> pd.DataFrame:
    """The committed ``table`` as its notebook's next step would read it (numbers parsed), for a table derived
    from it."""
    return pd.read_csv(FIGURES / table, keep_default_na=False, na_values=[""])


NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def last_digit(text: str) -> float:
    """The value of one unit in the last printed digit of the number ``text`` ("1.05" -> 0.01, "3e-05" -> 1e-05)."""
    mantissa, _, exponent = text.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def close_text(old: str, new: str, rtol: float) -> bool:
    """Whether two printed cells agree: the same text around their numbers, and each pair of numbers within
    ``rtol`` (relative) or 1.5 units of the committed number's last printed digit."""
    if old == new:
        return True
    if NUMBER.sub("#", old) != NUMBER.sub("#", new):
        return False
    pairs = zip(NUMBER.findall(old), NUMBER.findall(new), strict=True)
    return all(abs(float(a) - float(b)) <= max(rtol * abs(float(a)), 1.5 * last_digit(a)) for a, b in pairs)


def assert_table_close(table: str, fresh: pd.DataFrame, rtol: float = 5e-3, float_format: str = "%.4g") -> None:
    """Like :func:`assert_table_matches`, for a table recomputed from committed inputs that were themselves printed
    to a few digits (:func:`reread`): every cell the same text around its numbers, each number within ``rtol``
    (relative) or 1.5 units of its last printed digit (a standard deviation of inputs printed to 4 digits moves in
    its third: 1.05 against 1.053). The exact check of such a table is that of its inputs' rows; this one checks
    that the current code still derives it the same way (its columns, rows and formulas)."""
    old, new = committed(table), printed(fresh, float_format)
    assert list(new.columns) == list(old.columns), (
        f"{table}: the columns differ: committed {list(old.columns)}, now {list(new.columns)}")
    assert len(new) == len(old), f"{table}: {len(old)} committed rows, {len(new)} now"
    problems = [f"{table} row {i}: {column} committed {old[column].iloc[i]!r}, now {new[column].iloc[i]!r}"
                for column in old.columns for i in range(len(old))
                if not close_text(old[column].iloc[i], new[column].iloc[i], rtol)]
    assert not problems, "\n".join(problems[:20]) + (f"\n... {len(problems) - 20} more" if len(problems) > 20 else "")
