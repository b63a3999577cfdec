"""Names of the folders that hold runs with other parameters than the defaults (``figures/variants/<name>/``)."""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

VARIANTS = "variants"
"""The folder of figures/ (and of models/) that holds the outputs of runs with other parameters."""
_MAX_NAME = 120


def _text(value: Any) -> str:
    if isinstance(value, list | tuple):
        parts = [_text(v) for v in value]
        return ("_" if any(isinstance(v, list | tuple) for v in value) else "-").join(parts) or "empty"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str) and ("/" in value or os.sep in value):
        value = Path(value).name or "root"
    return str(value)


def variant_name(overrides: Mapping[str, Any]) -> str:
    """A deterministic, filesystem-safe folder name for a set of overrides: ``key=value`` sorted by key, joined
    with commas; a list's items joined with "-" (``seeds=0-1``), a path by its file name; other characters than
    letters, digits and ``._+-`` become "_"; a name over 120 characters is cut and ends with a hash of the whole."""
    items = []
    for key in sorted(overrides):
        text = re.sub(r"[^A-Za-z0-9._+-]", "_", _text(overrides[key])).lstrip(".") or "_"
        items.append(f"{key}={text}")
    name = ",".join(items)
    if len(name) > _MAX_NAME:
        name = name[:_MAX_NAME - 11] + "~" + hashlib.sha1(name.encode()).hexdigest()[:10]
    return name
