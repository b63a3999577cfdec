"""Reading the instrumented vehicle's radar columns of a drive, the detector's thresholds and the constants
of the calibration."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from ...data.drives import DT, DriveFormatError, file_sha256, read_columns, resolve_drive

RADAR_COLUMNS = ("Time", "Velocity", "SpaceGap", "RelativeVelocity", "TrackID", "LateralDistance")
KMH_TO_MS = 1.0 / 3.6
NO_TARGET_GAP = 252.0
"""SpaceGap value (m) the radar reports when it sees no vehicle ahead."""
Z95 = float(stats.norm.ppf(0.975))
"""Two-sided 95 % normal quantile."""
DEFAULT_H_EDGES = tuple(float(e) for e in np.arange(0.0, 130.0 + 1e-9, 10.0))
"""Gap bins (m) of the cut-in rate tables."""
DEFAULT_V_EDGES = tuple(float(e) for e in np.arange(0.0, 40.0 + 1e-9, 2.5))
"""Leader-speed bins (m/s) of the cut-out rate tables."""
DEFAULT_BREAKPOINTS = tuple(float(b) for b in np.arange(8.0, 32.0 + 1e-9, 1.0))
"""Candidate v_lead breakpoints (m/s) of the piecewise cut-in fit."""
LIKELIHOOD_FLOOR = 1e-12
"""Smallest per-step probability used inside a logarithm."""
MIN_PIECE_EVENTS = 10
"""Cut-in events needed on each side of a candidate breakpoint."""
CV_FOLDS = 5
"""Folds (groups of drives) of the cross-validated breakpoint choice."""


@dataclass(frozen=True)
class DetectorConfig:
    """Thresholds of the lane-change detector (see the module docstring). Units: m and 0.1 s steps."""

    res_tol: float = 0.5
    jump_min: float = 5.0
    merge_steps: int = 3
    pre_steps: int = 10
    persist_steps: int = 10
    max_transition_steps: int = 30
    dropout_steps: int = 30
    max_hold_steps: int = 15
    max_gap: float = 200.0
    require_track_change: bool = True

    def __post_init__(self) -> None:
        for name in ("res_tol", "jump_min", "max_gap"):
            if not getattr(self, name) > 0:
                raise ValueError(f"DetectorConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("merge_steps", "pre_steps", "persist_steps", "max_transition_steps", "dropout_steps",
                     "max_hold_steps"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value < 0:
                raise ValueError(f"DetectorConfig.{name} must be an integer >= 0, got {value!r}")
        if not isinstance(self.require_track_change, bool | np.bool_):
            raise ValueError(f"DetectorConfig.require_track_change must be True or False, "
                             f"got {self.require_track_change!r}")
        if self.max_transition_steps < 1 or self.persist_steps < 1:
            raise ValueError("DetectorConfig.max_transition_steps and persist_steps must be >= 1")


DEFAULT_DETECTOR = DetectorConfig()
"""The detector's default thresholds."""


@dataclass(frozen=True)
class RadarSeries:
    """The radar columns of one drive on its 0.1 s grid, each (n,), SI units.

    ``gap`` (m), ``rel_v`` = v_lead - v_ego (m/s), ``v_ego`` (m/s), ``track_id`` (radar track number, may be
    fractional where the publisher interpolated), ``lateral`` (m), ``valid`` (the publisher's ValidPt).
    """

    name: str
    gap: np.ndarray
    rel_v: np.ndarray
    v_ego: np.ndarray
    track_id: np.ndarray
    lateral: np.ndarray
    valid: np.ndarray
    sha256: str = ""

    @property
    def n(self) -> int:
        return len(self.gap)

    @property
    def has_rel_v(self) -> bool:
        return bool(np.isfinite(self.rel_v).any())


def read_radar(name_or_path: str | os.PathLike, root: str | os.PathLike | None = None) -> RadarSeries:
    """Read the radar columns of a drive (name or path); :class:`DriveFormatError` names file and row.

    Rows must be 0.1 s apart (the published drives are); ValidPt must be True/False (1/0).
    """
    path = resolve_drive(name_or_path, root)
    frame = read_columns(path, RADAR_COLUMNS, required=("Time", "Velocity", "SpaceGap"))
    dts = np.diff(frame["Time"].to_numpy())
    off = np.flatnonzero(np.abs(dts - DT) > 0.01)
    if off.size:
        row = int(off[0]) + 1
        raise DriveFormatError(
            f"{path}: column 'Time', row {row} (line {row + 2}): the radar detector needs rows {DT} s apart, "
            f"got a step of {dts[row - 1]:.3f} s"
        )
    raw = pd.read_csv(path, usecols=lambda c: c == "ValidPt", dtype=str, keep_default_na=False)
    if "ValidPt" in raw.columns:
        text = raw["ValidPt"].str.strip().str.lower()
        known = text.isin(["true", "false", "1", "0", "1.0", "0.0"])
        if not known.all():
            row = int(np.flatnonzero(~known.to_numpy())[0])
            raise DriveFormatError(
                f"{path}: column 'ValidPt', row {row} (line {row + 2}): expected True or False, got "
                f"{raw['ValidPt'].iloc[row]!r}"
            )
        valid = text.isin(["true", "1", "1.0"]).to_numpy()
    else:
        valid = np.ones(len(frame), dtype=bool)
    name = path.parent.name if path.name == "trajectory.csv" else path.stem
    return RadarSeries(
        name=name, gap=frame["SpaceGap"].to_numpy(), rel_v=frame["RelativeVelocity"].to_numpy(),
        v_ego=frame["Velocity"].to_numpy() * KMH_TO_MS, track_id=frame["TrackID"].to_numpy(),
        lateral=frame["LateralDistance"].to_numpy(), valid=valid, sha256=file_sha256(path),
    )


