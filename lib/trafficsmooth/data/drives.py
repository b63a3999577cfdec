"""Finding, reading and validating the I-24 drives.

A *drive* is one ``trajectory.csv`` of the I-24 Trajectory Dataset: the instrumented RAV4's speed every
0.1 s. :func:`load_drive` turns it into an immutable :class:`Drive` in SI units, with time from 0 s and
positions integrated from the speeds starting at 0 m (the frame of the INRIX segment positions).

The data folder is found, in order, from the ``root`` argument, the ``I24_DATA`` environment variable,
then ``../shared/data/i24`` relative to the repository. It is read-only input: nothing here writes to it.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from ..common import cli
from ..common.outputs import atomic_path
from ..common.paths import CHECKSUMS_FILE, DEFAULT_DATA_ROOT, SPLITS_FILE

DT = 0.1
"""Sampling period of the drives and time step of the simulator (s)."""

DATA_ENV = "I24_DATA"
DEFAULT_ROOT = DEFAULT_DATA_ROOT
DIRECTIONS = ("west", "east")

KMH_TO_MS = 1.0 / 3.6
MAX_SPEED = 45.0
"""Largest plausible speed of a drive (m/s); faster rows are rejected as corrupt."""
MAX_INTERPOLATED_GAP_S = 1.0
"""Longest hole in the time column (s) that is filled by linear interpolation; longer is an error."""
MAX_NAN_RUN = 10
"""Longest run of missing speeds (rows) that is filled by linear interpolation; longer is an error."""
TIME_TOLERANCE = 0.01
REQUIRED_COLUMNS = ("Time", "Velocity")

DOWNLOAD_HINT = (
    "The I-24 Trajectory Dataset is published at https://doi.org/10.5281/zenodo.6456348 "
    "(ICRA'22 subset: https://doi.org/10.5281/zenodo.6366761). Unpack it so that the folder holds "
    "west/<drive>/trajectory.csv (and inrix/, east/), then set I24_DATA to that folder."
)


class DataNotFoundError(FileNotFoundError):
    """The data folder or a drive in it does not exist."""


class DriveFormatError(ValueError):
    """A trajectory file does not have the expected content; the message names the file and row."""


@dataclass(frozen=True)
class Drive:
    """One real drive, resampled on a regular 0.1 s grid.

    Attributes:
        name: folder name of the drive (or the file stem for a file outside the data folder).
        path: the ``trajectory.csv`` it was read from.
        t: time since the first row (s), shape (n,), ``t[k] = k * DT``.
        v: speed (m/s), shape (n,).
        x: position (m), shape (n,), trapezoidal integral of ``v`` from ``x[0] = 0``.
        accel: acceleration replayed by the simulator (m/s^2), shape (n,), ``(v[k+1] - v[k]) / DT``
            (last value repeated), so that ``x``, ``v`` and ``accel`` are exactly consistent.
        accel_reported: the file's ``Acceleration`` column (m/s^2), NaN where absent.
        sha256: checksum of the file's bytes.
        repairs: human-readable notes on what was interpolated, each naming the column and the rows.
    """

    name: str
    path: Path
    t: np.ndarray
    v: np.ndarray
    x: np.ndarray
    accel: np.ndarray
    accel_reported: np.ndarray
    sha256: str
    repairs: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        for arr in (self.t, self.v, self.x, self.accel, self.accel_reported):
            arr.setflags(write=False)

    @property
    def n_steps(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Duration (s)."""
        return float(self.t[-1])


MIN_DRIVE_ROWS = 2
"""Fewest rows of a drive: one step of the simulation needs a start and an end."""


def data_root(root: str | os.PathLike | None = None) -> Path:
    """The I-24 data folder: ``root``, else ``$I24_DATA``, else ``../shared/data/i24``."""
    candidate = Path(root) if root is not None else Path(os.environ.get(DATA_ENV, DEFAULT_ROOT))
    if not candidate.is_dir():
        raise DataNotFoundError(f"I-24 data folder not found: {candidate}. {DOWNLOAD_HINT}")
    return candidate


def list_drives(direction: str = "west", root: str | os.PathLike | None = None) -> list[str]:
    """Names of the drives of one direction ("west" or "east"), sorted."""
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    folder = data_root(root) / direction
    if not folder.is_dir():
        raise DataNotFoundError(f"no {direction}/ folder in {folder.parent}. {DOWNLOAD_HINT}")
    return sorted(p.parent.name for p in folder.glob("*/trajectory.csv"))


def resolve_drive(name_or_path: str | os.PathLike, root: str | os.PathLike | None = None) -> Path:
    """The ``trajectory.csv`` of a drive given by name (west first, then east), folder or file path."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    if p.is_dir() and (p / "trajectory.csv").is_file():
        return p / "trajectory.csv"
    text = str(name_or_path)
    if p.is_absolute() or os.sep in text or (os.altsep and os.altsep in text) or text.endswith(".csv"):
        what = f"no trajectory.csv in the folder {p}" if p.is_dir() else f"no such file or folder: {p}"
        raise DataNotFoundError(f"{what} (a drive is a trajectory.csv, its folder, or a drive name)")
    base = data_root(root)
    for direction in DIRECTIONS:
        f = base / direction / str(name_or_path) / "trajectory.csv"
        if f.is_file():
            return f
    matches = [f for d in DIRECTIONS for f in (base / d).glob(f"{name_or_path}*/trajectory.csv")]
    if len(matches) == 1:
        return matches[0]
    if len(matches) > 1:
        names = ", ".join(sorted(m.parent.name for m in matches))
        raise DataNotFoundError(f"drive {name_or_path!r} is ambiguous in {base}: {names}")
    raise DataNotFoundError(
        f"no drive named {str(name_or_path)!r} in {base}/west or {base}/east, and no such file. {DOWNLOAD_HINT}"
    )


def file_sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _line(row: int) -> str:
    """Human name of data row ``row`` (0-based, after the header): its line number in the file."""
    return f"row {row} (line {row + 2})"


def read_columns(path: Path, columns: tuple[str, ...], required: tuple[str, ...] = REQUIRED_COLUMNS) -> pd.DataFrame:
    """Read the named columns of a trajectory file as float64, with clear errors.

    Columns in ``columns`` but not in ``required`` are returned as NaN when absent. Raises
    :class:`DriveFormatError` naming the file, column and row of the first problem.
    """
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except UnicodeDecodeError:
        content = Path(path).read_bytes()
        try:
            content.decode("utf-8")
            start = 0
        except UnicodeDecodeError as e:  # pandas reports offsets within its buffer; find the byte in the file
            start = e.start
        line = content[:start].count(b"\n") + 1
        raise DriveFormatError(
            f"{path}: line {line}: not UTF-8 text (byte 0x{content[start]:02x} at offset {start}); expected a CSV "
            "file of numbers"
        ) from None
    except IsADirectoryError:
        raise DriveFormatError(f"{path}: is a folder; expected a CSV file") from None
    except pd.errors.EmptyDataError:
        raise DriveFormatError(
            f"{path}: the file is empty; expected a CSV header with columns {list(required)}"
        ) from None
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise DriveFormatError(
            f"{path}: missing required column(s) {missing}; found {list(frame.columns)[:12]}"
        )
    if len(frame) == 0:
        raise DriveFormatError(f"{path}: no data rows after the header")
    out = {}
    for col in columns:
        if col not in frame.columns:
            out[col] = np.full(len(frame), np.nan)
            continue
        raw = frame[col].str.strip()
        values = pd.to_numeric(raw.where(raw != "", None), errors="coerce")
        bad = values.isna() & (raw != "") & ~raw.str.lower().isin(["nan", "na", "null"])
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise DriveFormatError(
                f"{path}: column {col!r}, {_line(row)}: expected a number, got {frame[col].iloc[row]!r}"
            )
        out[col] = values.to_numpy(dtype=float)
    return pd.DataFrame(out)


def _fill_short_nan_runs(values: np.ndarray, path: Path, col: str, repairs: list[str]) -> np.ndarray:
    nan = np.isnan(values)
    if not nan.any():
        return values
    if nan.all():
        raise DriveFormatError(f"{path}: column {col!r} has no values")
    edges = np.diff(np.concatenate([[0], nan.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    longest = int(np.argmax(ends - starts))
    if ends[longest] - starts[longest] > MAX_NAN_RUN:
        raise DriveFormatError(
            f"{path}: column {col!r} is empty from {_line(int(starts[longest]))} to "
            f"{_line(int(ends[longest]) - 1)} ({ends[longest] - starts[longest]} rows); "
            f"at most {MAX_NAN_RUN} missing rows in a row can be interpolated"
        )
    idx = np.arange(len(values))
    filled = np.interp(idx, idx[~nan], values[~nan])
    repairs.append(f"column {col!r}: interpolated {int(nan.sum())} missing value(s) in {len(starts)} run(s): "
                   + _row_runs(starts, ends))
    return filled


def _row_runs(starts: np.ndarray, ends: np.ndarray, most: int = 10) -> str:
    """Human names of the data row runs [starts[i], ends[i]), the first ``most`` of them."""
    names = [_line(int(a)) if b - a == 1 else f"rows {a}-{b - 1} (lines {a + 2}-{b + 1})"
             for a, b in zip(starts[:most], ends[:most], strict=True)]
    return ", ".join(names) + (f" and {len(starts) - most} more" if len(starts) > most else "")


def load_drive(name_or_path: str | os.PathLike, root: str | os.PathLike | None = None) -> Drive:
    """Read and validate one drive; see :class:`Drive` for what it returns.

    Checks: columns Time and Velocity present and numeric; time strictly increasing at 0.1 s (holes up
    to ``MAX_INTERPOLATED_GAP_S`` are filled by interpolation and reported in ``Drive.repairs``);
    at most ``MAX_NAN_RUN`` missing speeds in a row (filled); speeds within [0, 45] m/s.
    """
    path = resolve_drive(name_or_path, root)
    return _load_drive_cached(path.resolve(), path.stat().st_mtime_ns)


@lru_cache(maxsize=64)
def _load_drive_cached(path: Path, _mtime_ns: int) -> Drive:
    frame = read_columns(path, ("Time", "Velocity", "Acceleration"))
    repairs: list[str] = []
    time = frame["Time"].to_numpy()
    if np.isnan(time).any():
        row = int(np.flatnonzero(np.isnan(time))[0])
        raise DriveFormatError(f"{path}: column 'Time', {_line(row)}: expected a timestamp, the cell is empty")
    speed = _fill_short_nan_runs(frame["Velocity"].to_numpy() * KMH_TO_MS, path, "Velocity", repairs)
    accel_rep = frame["Acceleration"].to_numpy()

    dts = np.diff(time)
    backwards = np.flatnonzero(dts <= TIME_TOLERANCE)
    if backwards.size:
        row = int(backwards[0]) + 1
        raise DriveFormatError(
            f"{path}: column 'Time', {_line(row)}: time must increase strictly by {DT} s, "
            f"but goes from {time[row - 1]!r} to {time[row]!r}"
        )
    steps = dts / DT
    off_grid = np.flatnonzero(np.abs(steps - np.round(steps)) > TIME_TOLERANCE / DT)
    if off_grid.size:
        row = int(off_grid[0]) + 1
        raise DriveFormatError(
            f"{path}: column 'Time', {_line(row)}: expected steps of {DT} s, got {dts[row - 1]:.4f} s"
        )
    too_long = np.flatnonzero(dts > MAX_INTERPOLATED_GAP_S + TIME_TOLERANCE)
    if too_long.size:
        row = int(too_long[0]) + 1
        raise DriveFormatError(
            f"{path}: column 'Time', {_line(row)}: a hole of {dts[row - 1]:.1f} s in the time column; "
            f"at most {MAX_INTERPOLATED_GAP_S} s can be interpolated"
        )
    if len(time) < MIN_DRIVE_ROWS:
        raise DriveFormatError(f"{path}: {len(time)} data row(s); a drive needs at least {MIN_DRIVE_ROWS} rows "
                               f"({MIN_DRIVE_ROWS - 1} step(s) of {DT} s) to be simulated")
    t_rel = time - time[0]
    n = round(t_rel[-1] / DT) + 1
    grid = np.arange(n) * DT
    if n != len(time):
        holes = np.flatnonzero(np.round(steps) > 1)
        where = ", ".join(f"{round(steps[k]) - 1} after {_line(int(k))}" for k in holes[:10])
        where += f" and {len(holes) - 10} more hole(s)" if len(holes) > 10 else ""
        repairs.append(f"column 'Time': {n - len(time)} missing 0.1 s step(s) filled by linear interpolation "
                       f"({where})")
        speed = np.interp(grid, t_rel, speed)
        accel_rep = np.interp(grid, t_rel, accel_rep)

    out_of_range = np.flatnonzero((speed < 0) | (speed > MAX_SPEED))
    if out_of_range.size:
        k = int(out_of_range[0])
        where = _line(k) if n == len(time) else f"sample {k}"
        value = f"{speed[k]:.2f}" if abs(speed[k]) < 1e6 else f"{speed[k]:.4g}"
        raise DriveFormatError(
            f"{path}: column 'Velocity', {where} (t = {k * DT:.1f} s): speed {value} m/s is outside "
            f"[0, {MAX_SPEED}] m/s (the column is in km/h)"
        )
    if not (speed > 0).any():
        raise DriveFormatError(f"{path}: column 'Velocity' is 0 in all {n} samples: the leader never moves, so "
                               "there is no distance to score (MPG and throughput are undefined)")
    x = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * DT)])
    accel = np.empty_like(speed)
    accel[:-1] = np.diff(speed) / DT
    accel[-1] = accel[-2] if n > 1 else 0.0
    name = path.parent.name if path.name == "trajectory.csv" else path.stem
    return Drive(
        name=name, path=path, t=grid, v=speed, x=x, accel=accel, accel_reported=accel_rep,
        sha256=file_sha256(path), repairs=tuple(repairs),
    )


def load_splits(path: str | os.PathLike = SPLITS_FILE) -> dict:
    """The committed split: ``{"train": [names], "eval": [names, index 1 first], ...}``."""
    with open(path) as f:
        return json.load(f)


def eval_drive(index: int, path: str | os.PathLike = SPLITS_FILE) -> str:
    """Name of evaluation drive ``index`` (1 = free flow ... 6 = heaviest stop-and-go, as Fig. 3)."""
    names = load_splits(path)["eval"]
    if not 1 <= index <= len(names):
        raise ValueError(f"evaluation drive index must be in 1..{len(names)}, got {index}")
    return names[index - 1]


def verify_checksums(root: str | os.PathLike | None = None, sums: str | os.PathLike = CHECKSUMS_FILE) -> list[str]:
    """Check every file listed in ``sums`` under the data folder; return the problems (empty = all good)."""
    base = data_root(root)
    problems = []
    for line in Path(sums).read_text().splitlines():
        if not line.strip():
            continue
        digest, rel = line.split(maxsplit=1)
        rel = rel.lstrip("*").strip()
        f = base / rel
        if not f.is_file():
            problems.append(f"missing: {f}")
        elif file_sha256(f) != digest:
            problems.append(f"checksum mismatch: {f}")
    return problems


def waviness(drive: Drive) -> float:
    """Speed total variation per second, mean |v[k+1] - v[k]| / dt (m/s per s): the order of Fig. 3."""
    return float(np.abs(np.diff(drive.v)).sum() / max(drive.duration, DT))


def catalogue(direction: str = "west", root: str | os.PathLike | None = None) -> pd.DataFrame:
    """One row per drive: duration (s), mean and min speed (m/s), waviness, time below 10 m/s (s),
    whether real INRIX data exists, and the drive's role in the committed split."""
    base = data_root(root)
    splits = load_splits()
    role = {n: "train" for n in splits["train"]} | {n: f"eval {i + 1}" for i, n in enumerate(splits["eval"])}
    rows = []
    for name in list_drives(direction, root):
        d = load_drive(name, root)
        rows.append({
            "drive": name, "direction": direction, "duration_s": d.duration,
            "mean_speed_m_s": float(d.v.mean()), "min_speed_m_s": float(d.v.min()),
            "waviness_m_s_per_s": waviness(d), "time_below_10_m_s_s": float((d.v < 10.0).sum() * DT),
            "has_inrix": (base / "inrix" / name / "speed.csv").is_file(), "role": role.get(name, ""),
        })
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog=cli.prog_name("trafficsmooth.data"), description="I-24 data utilities")
    cli.add_debug_flag(ap)
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("check", help="verify every data file against data/SHA256SUMS")
    cat = sub.add_parser("catalogue", help="per-drive statistics as CSV")
    cat.add_argument("--direction", default="west", choices=DIRECTIONS)
    cat.add_argument("--out", default=None, help="CSV path (default: print)")
    ap.add_argument("--root", default=None, help="data folder (default: $I24_DATA or ../shared/data/i24)")
    args = ap.parse_args(argv)
    if args.cmd == "check":
        problems = verify_checksums(args.root)
        for p in problems:
            print(p)
        n = sum(1 for line in CHECKSUMS_FILE.read_text().splitlines() if line.strip())
        print(f"{n - len(problems)} of {n} files match data/SHA256SUMS in {data_root(args.root)}")
        return 1 if problems else 0
    frame = catalogue(args.direction, args.root)
    if args.out:
        with atomic_path(args.out) as tmp:
            frame.to_csv(tmp, index=False, float_format="%.4g")
        print(f"wrote {args.out} ({len(frame)} drives)")
    else:
        print(frame.to_string(index=False))
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(cli.run(main))
