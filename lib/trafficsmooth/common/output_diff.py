"""How an output file made now differs from its committed version (``make figures-check``, issue 38).

One function per kind of file, each returning a list of lines that say what differs (empty: the same):

- a CSV table: the columns added or removed, the row count, and per common column how many rows differ, the
  first one and, for numbers, the largest difference;
- a JSON record: every path whose value differs, with the largest numeric difference, leaving out the entries
  that say when, where and from which commit the output was made (:data:`RECORD_VOLATILE`);
- a Markdown table or other text: how many lines differ and the first one;
- anything else (PNG, PDF): whether the bytes differ.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

RECORD_VOLATILE = ("created_utc", "git_commit", "platform")
"""Top-level entries of a record that change on every run, or with the host, without the output changing: the
time it was made, the commit it was made from, and the machine's description (CPU, kernels, threads)."""

MAX_LINES = 8
"""Most differences listed per file."""
MAX_WIDTH = 100
"""Most characters of a cell or line quoted in a difference."""


def _short(text: str) -> str:
    return repr(text if len(text) <= MAX_WIDTH else text[:MAX_WIDTH] + "...")


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def _walk(old: Any, new: Any, path: str) -> Iterator[tuple[str, str]]:
    """(path, what differs) for every leaf of two JSON values that differs."""
    if isinstance(old, dict) and isinstance(new, dict):
        for key in sorted(set(old) | set(new), key=str):
            if key not in new:
                yield f"{path}/{key}", "removed"
            elif key not in old:
                yield f"{path}/{key}", "added"
            else:
                yield from _walk(old[key], new[key], f"{path}/{key}")
    elif isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            yield path, f"length {len(old)} -> {len(new)}"
        for i, (a, b) in enumerate(zip(old, new, strict=False)):
            yield from _walk(a, b, f"{path}[{i}]")
    else:
        a, b = _number(old), _number(new)
        same_nan = a is not None and b is not None and math.isnan(a) and math.isnan(b)
        if old != new and not same_nan:
            yield path, (f"{old!r} -> {new!r} (by {b - a:.3g})" if a is not None and b is not None
                         else f"{old!r} -> {new!r}")


def diff_json(old: bytes, new: bytes, volatile: tuple[str, ...] = RECORD_VOLATILE) -> list[str]:
    """What differs between two JSON documents, leaving out the top-level entries ``volatile``."""
    a, b = json.loads(old), json.loads(new)
    if isinstance(a, dict) and isinstance(b, dict):
        a = {k: v for k, v in a.items() if k not in volatile}
        b = {k: v for k, v in b.items() if k not in volatile}
    found = list(_walk(a, b, ""))
    lines = [f"{path or '/'}: {what}" for path, what in found[:MAX_LINES]]
    return lines + ([f"... {len(found) - MAX_LINES} more entries"] if len(found) > MAX_LINES else [])


def diff_csv(old: bytes, new: bytes) -> list[str]:
    """What differs between two CSV tables: columns, rows, and per common column the rows that differ."""
    import numpy as np
    import pandas as pd

    if old == new:
        return []
    a = pd.read_csv(io.BytesIO(old), dtype=str, keep_default_na=False)
    b = pd.read_csv(io.BytesIO(new), dtype=str, keep_default_na=False)
    lines = []
    added, removed = [c for c in b.columns if c not in a.columns], [c for c in a.columns if c not in b.columns]
    if added:
        lines.append(f"columns added: {added}")
    if removed:
        lines.append(f"columns removed: {removed}")
    if len(a) != len(b):
        lines.append(f"rows: {len(a)} -> {len(b)}")
    n = min(len(a), len(b))
    for column in [c for c in a.columns if c in b.columns]:
        x, y = a[column].iloc[:n].reset_index(drop=True), b[column].iloc[:n].reset_index(drop=True)
        rows = np.flatnonzero((x != y).to_numpy())
        if not len(rows):
            continue
        first = int(rows[0])
        what = (f"column {column}: {len(rows)} of {n} rows differ "
                f"(first row {first}: {_short(x[first])} -> {_short(y[first])}")
        xn, yn = pd.to_numeric(x, errors="coerce"), pd.to_numeric(y, errors="coerce")
        delta = (yn - xn).abs().iloc[rows]
        if delta.notna().any():
            what += f"; largest change {delta.max():.3g}"
        lines.append(what + ")")
    if not lines:  # the same cells, other bytes (quoting, line ends)
        lines.append("the same cells, other bytes")
    return lines[:MAX_LINES] + ([f"... {len(lines) - MAX_LINES} more columns"] if len(lines) > MAX_LINES else [])


def diff_text(old: bytes, new: bytes) -> list[str]:
    """How many lines of two texts differ, and the first."""
    a, b = old.decode(errors="replace").splitlines(), new.decode(errors="replace").splitlines()
    changed = [i for i in range(max(len(a), len(b)))
               if (a[i] if i < len(a) else None) != (b[i] if i < len(b) else None)]
    if not changed:
        return [] if old == new else ["the same lines, other bytes"]
    i = changed[0]
    return [f"{len(changed)} of {max(len(a), len(b))} lines differ (first, line {i + 1}: "
            f"{_short(a[i]) if i < len(a) else '(none)'} -> {_short(b[i]) if i < len(b) else '(none)'})"]


def diff_file(name: str | Path, old: bytes | None, new: bytes | None) -> list[str]:
    """What differs between the committed (``old``) and the new bytes of the output ``name`` (None: the file is
    missing on that side), by the kind of file its suffix names."""
    if old is None and new is None:
        return []
    if old is None:
        return ["new file (not committed)"]
    if new is None:
        return ["missing (committed, not made)"]
    if old == new:
        return []
    suffix = Path(name).suffix.lower()
    try:
        if suffix == ".csv":
            return diff_csv(old, new)
        if suffix == ".json":
            return diff_json(old, new)
    except (ValueError, UnicodeDecodeError) as error:  # not parseable as its suffix says: compare as text
        return [f"cannot be read as {suffix[1:]} ({error})", *diff_text(old, new)]
    if suffix in (".md", ".txt", ".toml", ".mk"):
        return diff_text(old, new)
    return [f"bytes differ ({len(old):,} -> {len(new):,} bytes)"]
