"""Table I's cells, defined once (studies/cells.py, issue 37), and the jobs built on them."""

from __future__ import annotations

from trafficsmooth.data.drives import eval_drive
from trafficsmooth.evaluation.jobs import ControllerSpec
from trafficsmooth.studies import cells, comparison, fidelity, table1


def test_the_cells_are_the_papers_and_every_study_takes_them_from_one_place():
    assert cells.TABLE1_DRIVES == (1, 2, 3, 4, 5, 6) and cells.TABLE1_AV_EVERY == (10, 25)
    assert cells.TABLE1_LANE_CHANGES == (None, "paper")
    assert cells.TABLE1_ROBUSTNESS_LANE_CHANGES == (None, "paper", "calibrated")
    assert fidelity.TABLE1_INDICES is cells.TABLE1_DRIVES and comparison.TABLE1_DRIVES is cells.TABLE1_DRIVES
    assert len(cells.table1_cells()) == 24
    assert cells.table1_cells([2, 3], [25], [None, "paper"])[:3] == [
        cells.Cell(2, 25, None), cells.Cell(2, 25, "paper"), cells.Cell(3, 25, None)]


def test_the_jobs_of_table1_and_of_a_comparison_run_seed_by_seed_over_the_cells_in_order():
    jobs = table1.table1_jobs({0: "a.zip", 3: "b.zip"}, [1, 6], [10, 25], [None, "paper"], idm="paper18", lc_seed=4)
    assert len(jobs) == 16
    first, last = jobs[0], jobs[-1]
    assert (first.controller, first.drive, first.av_every, first.lane_changes) == (
        ControllerSpec("rl", "a.zip", 0), eval_drive(1), 10, None)
    assert (last.controller.model_seed, last.drive, last.av_every, last.lane_changes) == (3, eval_drive(6), 25, "paper")
    assert first.tags == (("drive_index", 1),) and {j.idm for j in jobs} == {"paper18"} and first.lc_seed == 4
    entries = comparison.Comparison({"fs": "FS"}, (), fixed={"fs": ControllerSpec("fs")})
    (job,) = entries.jobs({}, drives=[5], av_every=[25], lane_changes=[None])
    assert job.tags == (("entry", "fs"), ("index", 5)) and job.drive == eval_drive(5)
