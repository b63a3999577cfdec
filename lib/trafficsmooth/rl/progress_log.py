"""A training's ``progress.csv``: trimming it to a checkpoint, its last row, and its golden rows.

The golden rows (:func:`golden_rows`) are a log's first rows without the wall time, as the text the log holds
(each float as Python writes it, so exactly): ``tests/golden/train_seed0_portable.csv`` holds those of the default
seed-0 training in portable mode, and :func:`golden_differences` compares a new log with them.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from ..common.outputs import atomic_path
from ..common.paths import REPO_ROOT

GOLDEN = REPO_ROOT / "tests" / "golden" / "train_seed0_portable.csv"
"""The golden rows of the default seed-0 training in portable mode (its first 5 iterations)."""
UNTIMED_OUT = ("wall_s",)
"""The columns of ``progress.csv`` a golden file leaves out: the wall time differs from run to run."""


def trim_progress(csv_path: Path, iteration: int) -> None:
    """Drop rows logged after the checkpoint we resume from (they will be redone)."""
    if not csv_path.is_file():
        return
    lines = csv_path.read_text().splitlines()
    keep = [lines[0]] + [ln for ln in lines[1:] if int(ln.split(",")[0]) <= iteration]
    with atomic_path(csv_path) as tmp:
        tmp.write_text("\n".join(keep) + "\n")


def last_progress_row(csv_path: Path) -> dict:
    """The last row of ``progress.csv`` as numbers ({} without one)."""
    if not csv_path.is_file():
        return {}
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {k: (int(v) if k in ("iteration", "timesteps") else float(v)) for k, v in rows[-1].items()}


def golden_rows(csv_path: str | os.PathLike, n_rows: int | None = None) -> list[dict[str, str]]:
    """The first ``n_rows`` rows (all if None) of a ``progress.csv`` or golden file, as the text they hold, without
    the :data:`UNTIMED_OUT` columns."""
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in row.items() if k not in UNTIMED_OUT} for row in rows[:n_rows]]


def write_golden(progress_csv: str | os.PathLike, golden_csv: str | os.PathLike, n_rows: int,
                 header: str = "") -> Path:
    """Write the first ``n_rows`` :func:`golden_rows` of ``progress_csv`` to ``golden_csv`` (atomically), after
    ``header`` lines (each written as a ``#`` comment)."""
    rows = golden_rows(progress_csv, n_rows)
    if len(rows) < n_rows:
        raise ValueError(f"{progress_csv} has {len(rows)} rows, fewer than the {n_rows} asked for")
    with atomic_path(golden_csv) as tmp, open(tmp, "w", newline="") as f:
        f.writelines(f"# {line}\n" for line in header.splitlines())
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return Path(golden_csv)


def read_golden(golden_csv: str | os.PathLike) -> list[dict[str, str]]:
    """The rows of a golden file (its ``#`` comment lines skipped), as text."""
    with open(golden_csv, newline="") as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def golden_differences(progress_csv: str | os.PathLike, golden_csv: str | os.PathLike,
                       n_rows: int | None = None) -> list[str]:
    """How the first rows of ``progress_csv`` differ from the first ``n_rows`` (all if None) of ``golden_csv``: one
    entry per differing cell (``iteration 1 reward_per_step: -0.17 here, -0.18 golden``), a missing column or a
    missing row; [] when they are the same to the last digit."""
    golden = read_golden(golden_csv)[:n_rows]
    new = golden_rows(progress_csv, len(golden))
    out = []
    if len(new) < len(golden):
        out.append(f"{progress_csv} has {len(new)} rows, the golden file {len(golden)}")
    for want, got in zip(golden, new, strict=False):
        for key, value in want.items():
            if got.get(key) != value:
                out.append(f"iteration {want.get('iteration')} {key}: {got.get(key, 'absent')} here, {value} golden")
    return out


def retrain_command(out_dir: str | os.PathLike, iterations: int, data_root: str | None = None) -> list[str]:
    """The command line of the golden run: the default seed-0 training in portable mode, ``iterations`` long."""
    command = [sys.executable, "-m", "trafficsmooth.train", "--portable", "--seed", "0", "--iterations",
               str(iterations), "--checkpoint-every", "1000000", "--out", str(out_dir)]
    return command + (["--data-root", str(data_root)] if data_root else [])


def check_reproduction(iterations: int | None = None, golden: str | os.PathLike = GOLDEN,
                       data_root: str | None = None, out_dir: str | os.PathLike | None = None) -> list[str]:
    """Retrain the first ``iterations`` (default: as many as ``golden`` holds) of the golden run in a new process
    (:func:`retrain_command`, into ``out_dir`` or a temporary folder) and return :func:`golden_differences` ([]: the
    same bits). A training that fails raises RuntimeError with the end of its output."""
    n = len(read_golden(golden)) if iterations is None else iterations
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(out_dir) if out_dir is not None else Path(tmp) / "run"
        done = subprocess.run(retrain_command(out, n, data_root), capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"the portable training failed (exit {done.returncode}): "
                               + (done.stderr or done.stdout).strip()[-2000:])
        return golden_differences(out / "progress.csv", golden, n)
