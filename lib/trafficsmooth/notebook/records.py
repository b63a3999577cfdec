"""The provenance written next to every output: the notebook's parameters, the seed, the SHA-256 of every
drive and model used (:func:`record`), with no absolute path of the machine that wrote it."""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..common.outputs import portable_path, provenance
from ..data.drives import file_sha256 as _sha
from ..data.drives import load_drive
from ..data.inrix import inrix_checksums
from ..rl.sidecars import read_sidecar
from ..sim.fuel import MODEL_FILE
from ..sim.lanes import PARAM_FILES


def file_sha256(path: str | os.PathLike) -> str:
    return _sha(path)


def drive_checksums(names: Iterable[str], data_root: str | None = None) -> dict[str, str]:
    return {n: load_drive(n, data_root).sha256 for n in names}


def input_checksums(drives: Iterable[str], data_root: str | None = None) -> dict[str, str]:
    """SHA-256 of the inputs every simulation reads besides the drives: the fuel model (``fuel_model``), each
    lane-change coefficient set that exists (``lane_changes:<set>``) and the real INRIX files of the drives
    that have them (``inrix:<file relative to the data folder>``)."""
    sums = {"fuel_model": file_sha256(MODEL_FILE)}
    sums |= {f"lane_changes:{k}": file_sha256(f) for k, f in PARAM_FILES.items() if Path(f).is_file()}
    for name in drives:
        sums |= {f"inrix:{k}": v for k, v in inrix_checksums(name, data_root).items()}
    return sums


def model_summaries(models: Mapping[str, Path]) -> dict[str, dict]:
    """Per model tag, the training settings that shape an evaluation (from its sidecar): seed, planner
    switch, the IDM set of its humans, the spawn rule, the gap-closing settings."""
    keys = ("seed", "speed_planner", "idm", "spawn", "reward", "gap_closing_accel", "gap_closing_min",
            "gap_closing_time", "iterations")
    out = {}
    for tag, path in models.items():
        params = read_sidecar(path).get("parameters", {})
        out[tag] = {k: params[k] for k in keys if k in params}
    return out


def record(parameters: Mapping[str, Any], drives: Iterable[str] = (), models: Mapping[str, Path] | None = None,
           seed: int | None = None, data_root: str | None = None, **extra) -> dict:
    """Provenance for an output: the notebook's parameters, the seed, the SHA-256 of every drive used, of
    every model (keys ``model:<tag>``) and of the other inputs (:func:`input_checksums`), and each model's
    training settings (``models``); ``extra`` entries are added at the top level."""
    drives = list(drives)
    sums = drive_checksums(drives, data_root)
    for tag, path in (models or {}).items():
        sums[f"model:{tag}"] = file_sha256(path)
    sums |= input_checksums(drives, data_root)
    rec = provenance({k: _plain(v, data_root) for k, v in parameters.items()}, sums, seed=seed)
    if models:
        rec["models"] = model_summaries(models)
    rec.update({k: _plain(v, data_root) for k, v in extra.items()})
    return rec


def _plain(v: Any, data_root: str | os.PathLike | None = None) -> Any:
    """``v`` as JSON-ready data; paths inside the repository or the data folder (``data_root`` or the
    default lookup) become relative to it (``<data>/...`` for the data), so that no machine's absolute
    path lands in a committed sidecar."""
    if isinstance(v, Path) or (isinstance(v, str) and os.path.isabs(v)):
        return portable_path(v, data_root)
    if isinstance(v, tuple | list):
        return [_plain(x, data_root) for x in v]
    if isinstance(v, dict):
        return {str(k): _plain(x, data_root) for k, x in v.items()}
    if isinstance(v, np.generic):
        return v.item()
    return v


