"""Reading and validating the INRIX segment speeds matched to the I-24 drives.

INRIX divides the highway into segments (about 0.5 mile on average, with a large spread) and broadcasts
the average speed of each segment about every 60 s, with a delay of about 3 minutes. The data folder
holds, for 11 of the ``west`` drives, ``<root>/inrix/<drive>/`` with

- ``segments.json``: the segment start positions (m), in the drive's own frame (0 = the drive's first
  row, positions integrated from ``Velocity``; negative = upstream of the start), strictly increasing;
- ``speed.csv``: header ``time, 0, 1, ...``; one row per update; ``time`` in s relative to the drive's
  first row (negative = before the drive started), strictly increasing; then one column per segment,
  the broadcast speed (m/s, already delayed), each in [0, 45] m/s;
- ``confidence.csv``, ``cvalue.csv`` (optional): INRIX's quality indicators for the same cells
  (confidence score 30/20/10, c-value in [0, 100]), same times and columns as ``speed.csv``.

:func:`load_inrix` returns an immutable :class:`SegmentSpeeds`; every problem raises
:class:`InrixFormatError` naming the file, the row (data row and line number) or column and what was
expected. :class:`SegmentSpeeds` is also what :mod:`trafficsmooth.data.synthetic_inrix` produces, and what
:mod:`trafficsmooth.controllers.planner` consumes.

Public API::

    has_inrix(drive, root=None) -> bool
    load_inrix(drive, root=None) -> SegmentSpeeds          # drive: name, Drive, or an inrix folder
    SegmentSpeeds(segment_starts, update_times, speeds, confidence=None, cvalue=None,
                  source="", sha256={}, road_end=None)
    SegmentSpeeds.speed_at(t, x) -> array                  # broadcast field, piecewise constant
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .drives import MAX_SPEED, DataNotFoundError, data_root, file_sha256

INRIX_DIR = "inrix"
SEGMENTS_FILE = "segments.json"
SPEED_FILE = "speed.csv"
CONFIDENCE_FILE = "confidence.csv"
CVALUE_FILE = "cvalue.csv"
TIME_COLUMN = "time"
MIN_SPEED = 0.0
"""Bounds of a plausible broadcast speed (m/s): [MIN_SPEED, data.MAX_SPEED] = [0, 45]."""
CVALUE_RANGE = (0.0, 100.0)
DEFAULT_SEGMENT_LENGTH = 804.672
"""Length of a lone segment whose end is unknown (m): half a mile, INRIX's average segment."""
TIME_MATCH_TOLERANCE = 1e-6
"""Largest difference (s) allowed between the ``time`` columns of speed.csv and its companions."""


class InrixFormatError(ValueError):
    """An INRIX file is missing or does not have the expected content; the message names file and row."""


class InrixNotFoundError(DataNotFoundError):
    """There is no INRIX folder for this drive."""


@dataclass(frozen=True)
class SegmentSpeeds:
    """Segment speeds as broadcast by INRIX (real or synthetic), in the drive's frame.

    Attributes:
        segment_starts: start position of each segment (m), shape (n_seg,), strictly increasing.
        update_times: time of each broadcast (s, relative to the drive's first row), shape (n_upd,),
            strictly increasing. Row ``k`` is what a vehicle knows from ``update_times[k]`` on.
        speeds: broadcast speed (m/s), shape (n_upd, n_seg); delays are already included.
        confidence: INRIX confidence score (30/20/10), shape (n_upd, n_seg), or None.
        cvalue: INRIX c-value (0-100), shape (n_upd, n_seg), or None.
        source: where it comes from (a folder, or a description of the synthetic generator).
        sha256: checksums of the files read, keyed by their path relative to the data folder (or the
            drive file's checksum for synthetic data).
        road_end: end of the last segment (m), or None when unknown (real INRIX gives only starts);
            then :attr:`segment_ends` takes the last segment as long as the median segment.
    """

    segment_starts: np.ndarray
    update_times: np.ndarray
    speeds: np.ndarray
    confidence: np.ndarray | None = None
    cvalue: np.ndarray | None = None
    source: str = ""
    sha256: dict[str, str] = field(default_factory=dict)
    road_end: float | None = None

    def __post_init__(self) -> None:
        starts = np.asarray(self.segment_starts, dtype=float)
        times = np.asarray(self.update_times, dtype=float)
        speeds = np.asarray(self.speeds, dtype=float)
        if starts.ndim != 1 or starts.size == 0:
            raise ValueError(f"segment_starts must be a non-empty 1-D array, got shape {starts.shape}")
        if times.ndim != 1:
            raise ValueError(f"update_times must be 1-D, got shape {times.shape}")
        if speeds.shape != (times.size, starts.size):
            raise ValueError(
                f"speeds must have shape (n_upd, n_seg) = ({times.size}, {starts.size}), got {speeds.shape}"
            )
        if not np.all(np.isfinite(starts)) or np.any(np.diff(starts) <= 0):
            raise ValueError("segment_starts must be finite and strictly increasing")
        if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise ValueError("update_times must be finite and strictly increasing")
        if speeds.size and (not np.all(np.isfinite(speeds)) or speeds.min() < MIN_SPEED
                            or speeds.max() > MAX_SPEED):
            raise ValueError(f"speeds must be finite and within [{MIN_SPEED}, {MAX_SPEED}] m/s")
        if self.road_end is not None and not self.road_end > starts[-1]:
            raise ValueError(f"road_end ({self.road_end}) must lie after the last segment start ({starts[-1]})")
        arrays = {"segment_starts": starts, "update_times": times, "speeds": speeds}
        for name in ("confidence", "cvalue"):
            value = getattr(self, name)
            if value is not None:
                value = np.asarray(value, dtype=float)
                if value.shape != speeds.shape:
                    raise ValueError(f"{name} must have the shape of speeds {speeds.shape}, got {value.shape}")
                arrays[name] = value
        for name, arr in arrays.items():
            arr = arr.copy()
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "sha256", dict(self.sha256))

    @property
    def n_segments(self) -> int:
        return int(self.segment_starts.size)

    @property
    def n_updates(self) -> int:
        return int(self.update_times.size)

    @property
    def segment_ends(self) -> np.ndarray:
        """End of each segment (m), shape (n_seg,): the next start; the last one is ``road_end``."""
        starts = self.segment_starts
        if self.road_end is not None:
            last = float(self.road_end)
        elif starts.size > 1:
            last = float(starts[-1] + np.median(np.diff(starts)))
        else:
            last = float(starts[-1] + DEFAULT_SEGMENT_LENGTH)
        return np.append(starts[1:], last)

    @property
    def segment_centres(self) -> np.ndarray:
        """Middle of each segment (m), shape (n_seg,)."""
        return 0.5 * (self.segment_starts + self.segment_ends)

    def update_index(self, t) -> np.ndarray:
        """Index of the latest update at or before time ``t`` (s); -1 before the first. Shape of ``t``."""
        return np.searchsorted(self.update_times, np.asarray(t, dtype=float), side="right") - 1

    def segment_index(self, x) -> np.ndarray:
        """Index of the segment containing position ``x`` (m); -1 upstream, n_seg downstream of the data."""
        x = np.asarray(x, dtype=float)
        idx = np.searchsorted(self.segment_starts, x, side="right") - 1
        return np.where(x >= self.segment_ends[-1], self.n_segments, idx)

    def speed_at(self, t, x, fill: float = np.nan) -> np.ndarray:
        """The broadcast field seen at time ``t`` (s) and position ``x`` (m), piecewise constant.

        ``t`` and ``x`` broadcast against each other; the value is the speed (m/s) of the segment holding
        ``x`` in the latest update at or before ``t``, or ``fill`` before the first update or off the road.
        """
        t, x = np.broadcast_arrays(np.asarray(t, dtype=float), np.asarray(x, dtype=float))
        k = self.update_index(t)
        i = self.segment_index(x)
        ok = (k >= 0) & (i >= 0) & (i < self.n_segments)
        out = np.full(t.shape, float(fill))
        out[ok] = self.speeds[k[ok], i[ok]]
        return out


def _inrix_folder(drive, root) -> Path:
    if hasattr(drive, "name") and hasattr(drive, "x") and not isinstance(drive, (str, os.PathLike)):
        drive = drive.name  # a trafficsmooth.data.drives.Drive
    p = Path(drive)
    if p.is_dir() and (p / SPEED_FILE).exists():
        return p
    return data_root(root) / INRIX_DIR / str(drive)


def has_inrix(drive, root: str | os.PathLike | None = None) -> bool:
    """Whether real INRIX data exists for ``drive`` (a name, a :class:`~trafficsmooth.data.drives.Drive`, or a
    folder)."""
    try:
        folder = _inrix_folder(drive, root)
    except DataNotFoundError:
        return False
    return (folder / SPEED_FILE).is_file() and (folder / SEGMENTS_FILE).is_file()


def _line(row: int) -> str:
    """Human name of data row ``row`` (0-based, after the header): its line number in the file."""
    return f"row {row} (line {row + 2})"


def _read_segments(path: Path) -> np.ndarray:
    if not path.is_file():
        raise InrixFormatError(f"{path}: missing file; expected a JSON list of segment start positions (m)")
    try:
        raw = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InrixFormatError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}); expected a JSON "
                               "list of segment start positions (m)") from None
    if not isinstance(raw, list) or not raw:
        raise InrixFormatError(f"{path}: expected a non-empty JSON list of segment start positions (m), "
                               f"got {type(raw).__name__}")
    for i, value in enumerate(raw):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise InrixFormatError(f"{path}: entry {i}: expected a finite number (segment start in m), got {value!r}")
    starts = np.asarray(raw, dtype=float)
    bad = np.flatnonzero(np.diff(starts) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise InrixFormatError(
            f"{path}: entry {i}: segment starts must increase strictly, but go from {starts[i - 1]:g} to "
            f"{starts[i]:g} m"
        )
    return starts


def _read_table(path: Path, n_seg: int, segments_path: Path, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Read a ``time, 0, 1, ...`` table: (times (n_upd,), values (n_upd, n_seg)), validated for shape."""
    if not path.is_file():
        raise InrixFormatError(f"{path}: missing file; expected a CSV of {what} with columns "
                               f"'{TIME_COLUMN}, 0, ..., {n_seg - 1}'")
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise InrixFormatError(f"{path}: the file is empty; expected a header '{TIME_COLUMN}, 0, 1, ...'") from None
    except pd.errors.ParserError as exc:
        raise InrixFormatError(f"{path}: cannot be parsed as CSV ({str(exc).strip()}); expected {n_seg + 1} "
                               "comma-separated columns per row") from None
    columns = [str(c).strip() for c in frame.columns]
    if not columns or columns[0] != TIME_COLUMN:
        raise InrixFormatError(f"{path}: the first column must be {TIME_COLUMN!r}, found {columns[:3]}")
    if len(columns) - 1 != n_seg:
        raise InrixFormatError(
            f"{path}: {len(columns) - 1} segment column(s) after {TIME_COLUMN!r}, but {segments_path.name} "
            f"lists {n_seg} segment(s); expected one column per segment"
        )
    expected = [str(i) for i in range(n_seg)]
    if columns[1:] != expected:
        j = next(i for i, (a, b) in enumerate(zip(columns[1:], expected, strict=True)) if a != b)
        raise InrixFormatError(f"{path}: segment column {j} is named {columns[j + 1]!r}; expected the segment "
                               f"columns to be named 0..{n_seg - 1} in order")
    if len(frame) == 0:
        raise InrixFormatError(f"{path}: no data rows after the header")
    # pandas fills short rows with "" and rejects long ones; a row with a trailing comma gives an extra
    # unnamed column, caught above. Check every cell is a finite number.
    values = np.empty((len(frame), n_seg + 1))
    for j, col in enumerate(frame.columns):
        raw = frame[col].astype(str).str.strip()
        num = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(num)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            cell = frame[col].iloc[row]
            got = "an empty cell (or a short row)" if raw.iloc[row] == "" else repr(cell)
            raise InrixFormatError(
                f"{path}: column {columns[j]!r}, {_line(row)}: expected a finite number, got {got}"
            )
        values[:, j] = num
    times = values[:, 0]
    back = np.flatnonzero(np.diff(times) <= 0)
    if back.size:
        row = int(back[0]) + 1
        raise InrixFormatError(
            f"{path}: column {TIME_COLUMN!r}, {_line(row)}: update times must increase strictly, but go "
            f"from {times[row - 1]:g} to {times[row]:g} s"
        )
    return times, values[:, 1:]


def _check_range(path: Path, values: np.ndarray, times: np.ndarray, lo: float, hi: float, what: str) -> None:
    bad = np.argwhere((values < lo) | (values > hi))
    if bad.size:
        row, col = (int(v) for v in bad[0])
        raise InrixFormatError(
            f"{path}: column '{col}', {_line(row)} (time {times[row]:g} s): {what} {values[row, col]:g} is "
            f"outside [{lo:g}, {hi:g}]"
        )


def inrix_checksums(drive, root: str | os.PathLike | None = None) -> dict[str, str]:
    """SHA-256 of the real INRIX files of ``drive`` (those present of segments.json, speed.csv and the
    companion files), keyed as :attr:`SegmentSpeeds.sha256` by :func:`load_inrix`; {} without INRIX. Reads the
    bytes only (no parsing), for provenance records."""
    if not has_inrix(drive, root):
        return {}
    folder = _inrix_folder(drive, root)
    try:
        base = data_root(root).resolve()
    except DataNotFoundError:  # an INRIX folder given as a path, outside any data folder
        base = folder.parent.resolve()
    files = [folder / f for f in (SEGMENTS_FILE, SPEED_FILE, CONFIDENCE_FILE, CVALUE_FILE) if (folder / f).is_file()]
    return {str(f.resolve().relative_to(base)) if base in f.resolve().parents else str(f): file_sha256(f)
            for f in files}


def load_inrix(drive, root: str | os.PathLike | None = None) -> SegmentSpeeds:
    """Read and validate the INRIX data of one drive; see :class:`SegmentSpeeds`.

    Args:
        drive: a drive name (the folder ``<root>/inrix/<name>``), a :class:`~trafficsmooth.data.drives.Drive`, or
            the path of an INRIX folder.
        root: the data folder (default: ``$I24_DATA``, see :func:`trafficsmooth.data.drives.data_root`).

    Raises:
        InrixNotFoundError: no INRIX folder for this drive.
        InrixFormatError: a required file (segments.json, speed.csv) is missing, a cell is not a number,
            times or segment starts do not increase, the column count differs from the segment count,
            a speed is outside [0, 45] m/s, or a companion file disagrees with speed.csv.
    """
    folder = _inrix_folder(drive, root)
    if not folder.is_dir():
        raise InrixNotFoundError(f"no INRIX folder for drive {str(drive)!r}: {folder} does not exist "
                                 "(only some drives have INRIX data; see has_inrix)")
    seg_path = folder / SEGMENTS_FILE
    starts = _read_segments(seg_path)
    speed_path = folder / SPEED_FILE
    times, speeds = _read_table(speed_path, starts.size, seg_path, "segment speeds (m/s)")
    _check_range(speed_path, speeds, times, MIN_SPEED, MAX_SPEED, "speed (m/s)")
    files = [seg_path, speed_path]
    extras: dict[str, np.ndarray | None] = {}
    for name, fname, lo, hi, what in (("confidence", CONFIDENCE_FILE, 0.0, 100.0, "confidence score"),
                                      ("cvalue", CVALUE_FILE, *CVALUE_RANGE, "c-value")):
        path = folder / fname
        if not path.is_file():
            extras[name] = None
            continue
        t2, values = _read_table(path, starts.size, seg_path, what)
        if t2.size != times.size or np.max(np.abs(t2 - times)) > TIME_MATCH_TOLERANCE:
            raise InrixFormatError(f"{path}: its {TIME_COLUMN!r} column ({t2.size} rows) differs from "
                                   f"{speed_path.name}'s ({times.size} rows); expected the same update times")
        _check_range(path, values, times, lo, hi, what)
        extras[name] = values
        files.append(path)
    try:
        base = data_root(root)
    except DataNotFoundError:
        base = folder.parent
    sha = {}
    for f in files:
        try:
            key = str(f.resolve().relative_to(base.resolve()))
        except ValueError:
            key = str(f)
        sha[key] = file_sha256(f)
    return SegmentSpeeds(segment_starts=starts, update_times=times, speeds=speeds,
                         confidence=extras["confidence"], cvalue=extras["cvalue"],
                         source=f"INRIX {folder}", sha256=sha)
