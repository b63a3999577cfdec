"""Table I's cells, defined once (issue 37): the six evaluation drives x the two penetrations x the lane-change
sets, and the jobs of a list of controllers on them. Table I (:mod:`~trafficsmooth.studies.table1`), the fidelity
runs (:mod:`~trafficsmooth.studies.fidelity`), the comparisons (:mod:`~trafficsmooth.studies.comparison`), the
studies and the sweeps' evaluation all take their defaults from here."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..data.drives import eval_drive
from ..evaluation.jobs import ControllerSpec, Job

TABLE1_DRIVES = (1, 2, 3, 4, 5, 6)
"""The evaluation drives (indices into data/splits.json's ``eval``), the rows of Table I."""
TABLE1_AV_EVERY = (10, 25)
"""One AV every 10 (10 %) or every 25 (4 %) vehicles: the paper's two penetrations."""
TABLE1_LANE_CHANGES: tuple[str | None, ...] = (None, "paper")
"""Without lane changes and with the authors' lane-change model: the paper's columns."""
TABLE1_ROBUSTNESS_LANE_CHANGES: tuple[str | None, ...] = (*TABLE1_LANE_CHANGES, "calibrated")
"""The paper's columns and ours with the calibrated lane-change model (the robustness rows of our Table I)."""


@dataclass(frozen=True)
class Cell:
    """One cell: evaluation drive ``drive_index`` at one AV every ``av_every``, lane-change set ``lane_changes``
    (None: one lane, none)."""

    drive_index: int
    av_every: int
    lane_changes: str | None = None


def table1_cells(drives: Sequence[int] = TABLE1_DRIVES, av_every: Sequence[int] = TABLE1_AV_EVERY,
                 lane_changes: Sequence[str | None] = TABLE1_LANE_CHANGES) -> list[Cell]:
    """Every cell of ``drives`` x ``av_every`` x ``lane_changes``, in that order (drive first)."""
    return [Cell(i, k, lc) for i in drives for k in av_every for lc in lane_changes]


def cell_jobs(runs: Sequence[tuple[tuple, ControllerSpec]], cells: Sequence[Cell], index_tag: str = "drive_index",
              n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None,
              **settings: Any) -> list[Job]:
    """One job per (run, cell), runs first: each run is ``(tags, spec)``, its tags copied into every job's, the
    cell's drive index added as ``index_tag``; ``settings`` are the other :class:`~trafficsmooth.evaluation.jobs.Job`
    fields, the same for all."""
    return [Job(eval_drive(c.drive_index), spec, c.av_every, n_vehicles, n_steps, data_root=data_root,
                tags=(*tags, (index_tag, c.drive_index)), lane_changes=c.lane_changes, **settings)
            for tags, spec in runs for c in cells]
