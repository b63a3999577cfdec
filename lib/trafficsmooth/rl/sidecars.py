"""The sidecar ``model.json`` next to every trained ``model.zip``: reading it, upgrading the parameters of older
models, and whether a finished model matches the settings and data a training would use.

Its own module so that the policy, the export, the registry and the studies read sidecars without importing
the training code (and :mod:`trafficsmooth.rl.train` imports :mod:`trafficsmooth.rl.policy`).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

from ..common import portable as portable_mode
from ..controllers.acc import TIME_GAP_SETTINGS
from ..data.drives import file_sha256, load_drive, load_splits
from ..sim.safety import PAPER_GAP_CLOSING

if TYPE_CHECKING:
    from .settings import TrainSettings

LEGACY_DEFAULTS = {"spawn": "equilibrium", "reward": "paper", **PAPER_GAP_CLOSING.to_params(), "action": "accel",
                   "acc_time_gap": TIME_GAP_SETTINGS[0], "human_accel": "none", "agents": "single",
                   "ma_n_vehicles": 100, "ma_av_every": "25,10", "ma_energy_scope": "sub_platoon",
                   "ma_critic": "own", "ma_chained_episodes": 1, "action_mean": "linear", "acc_set_speed_span": 5.0}
"""Settings a sidecar may lack (one written by a version of the package without them), with the value a model
whose sidecar lacks them was trained with."""


def upgrade_parameters(params: dict) -> dict:
    """A sidecar's ``parameters`` in the form of :class:`TrainSettings`: a setting it lacks gets its value of
    :data:`LEGACY_DEFAULTS`, and a ``horizon_is_terminal`` flag becomes ``episode_end``."""
    out = dict(params)
    if "horizon_is_terminal" in out:
        out["episode_end"] = "terminal" if out.pop("horizon_is_terminal") else "time_limit"
    for k, v in LEGACY_DEFAULTS.items():
        out.setdefault(k, v)
    return out


def read_sidecar(model_path: str | os.PathLike) -> dict:
    """The sidecar record of ``model.zip`` (``model.json``) with upgraded ``parameters``; {} if missing."""
    sidecar = Path(model_path).with_suffix(".json")
    if not sidecar.is_file():
        return {}
    try:
        record = json.loads(sidecar.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{sidecar}: not a model sidecar (invalid JSON: {e}); delete it or retrain") from None
    if not isinstance(record, dict) or not isinstance(record.get("parameters", {}), dict):
        raise ValueError(f"{sidecar}: not a model sidecar (expected a JSON object with 'parameters')")
    record["parameters"] = upgrade_parameters(record.get("parameters", {}))
    return record


def data_checksums(data_root: str | None = None) -> dict[str, str]:
    """SHA-256 of the training drives (by name)."""
    return {n: load_drive(n, data_root).sha256 for n in load_splits()["train"]}


def setting_differences(recorded: dict, settings: TrainSettings) -> list[str]:
    wanted = json.loads(json.dumps(asdict(settings)))
    return [f"{k} ({recorded.get(k, 'absent')!r} there, {wanted.get(k, 'absent')!r} requested)"
            for k in sorted(set(recorded) | set(wanted)) if recorded.get(k) != wanted.get(k)]


def mode_differences(recorded_on: object, portable: bool | None = None) -> list[str]:
    """``["portable mode (off there, on requested)"]`` when a model or checkpoint recorded as made in portable mode
    (``recorded_on`` True) or not (anything else: older records lack it) differs from this run's mode (``portable``,
    default: :func:`trafficsmooth.common.portable.record`'s ``on``); else []. The two modes' kernels differ in the
    last bits, so neither stands for, nor continues, the other."""
    wanted = bool(portable_mode.record()["on"] if portable is None else portable)
    there = recorded_on is True
    word = {True: "on", False: "off"}
    return [] if there == wanted else [f"portable mode ({word[there]} there, {word[wanted]} requested)"]


def model_differences(settings: TrainSettings, out_dir: str | os.PathLike, data_root: str | None = None
                      ) -> list[str] | None:
    """How the finished model in ``out_dir`` differs from what ``settings`` and the data would train: None when
    there is no ``model.zip``, [] when it matches (same settings, same data checksums, the same portable mode
    (:func:`mode_differences`), the model's bytes the ones its sidecar names), else one entry per difference."""
    model_path = Path(out_dir) / "model.zip"
    if not model_path.is_file():
        return None
    if not model_path.with_suffix(".json").is_file():
        return ["model.zip has no sidecar model.json (its settings are unknown)"]
    record = read_sidecar(model_path)
    diffs = setting_differences(record.get("parameters", {}), settings)
    recorded_mode = record.get("platform", {}).get("portable", {}) if isinstance(record.get("platform"), dict) else {}
    diffs += mode_differences(recorded_mode.get("on") if isinstance(recorded_mode, dict) else None)
    if record.get("data_sha256") != data_checksums(data_root):
        diffs.append("data_sha256 (the training drives' checksums differ)")
    recorded_sha = record.get("model_sha256")
    if recorded_sha is not None and recorded_sha != file_sha256(model_path):
        diffs.append("model_sha256 (model.zip is not the model its sidecar describes)")
    return diffs


def cached_model(settings: TrainSettings, out_dir: str | os.PathLike, data_root: str | None = None) -> Path | None:
    """``out_dir/model.zip`` if its sidecar records exactly these settings and data checksums, else None."""
    return Path(out_dir) / "model.zip" if model_differences(settings, out_dir, data_root) == [] else None
