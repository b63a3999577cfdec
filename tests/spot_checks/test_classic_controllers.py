"""Spot checks of the classic_controllers notebook's tables: drive 1 at 4 %, the RL seed-0 policy and FS."""

from __future__ import annotations

import pytest

from trafficsmooth.studies import studies

from .spot import assert_rows_match, assert_table_close, covers, model, reread

KEY = ["drive_index", "controller", "model_seed", "av_every"]


@pytest.fixture(scope="module")
def runs():
    return studies.controller_runs({0: model("planner_seed0")}, drives=(1,), av_every=(25,), classic=("fs",),
                                   progress=False)


@covers("classic_controllers_runs.csv")
def test_runs_rows(runs):
    assert_rows_match("classic_controllers_runs.csv", runs, KEY)


@covers("classic_controllers_summary.csv", "classic_controllers.csv")
def test_summary_and_layout_from_the_committed_runs():
    summary = studies.summarize_controllers(reread("classic_controllers_runs.csv"))
    assert_table_close("classic_controllers_summary.csv", summary)
    assert_table_close("classic_controllers.csv", studies.controller_layout(summary))
