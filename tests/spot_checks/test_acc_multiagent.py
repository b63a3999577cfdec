"""Spot checks of the acc_controller and multiagent notebooks' tables (issue 38).

Exact reruns (the notebooks' library functions and default parameters, restricted to the rows named):

* ``acc_runs``: at 4 % without lane changes, on drive 1 the ACC alone at 35 m/s (``acc_limit``) and at the
  planner's target (``acc_planner``), on drive 6 the FollowerStopper (the cell of ``acc_per_av``, whose all-IDM
  baseline it shares); ``acc_table1``: the same three cells (one run each, so mean = the run, std empty).
* ``acc_per_av``: the FollowerStopper's rows on drive 6 at 4 % (``trace_drive``, ``trace_av_every``). The table's
  window is common to all of its runs (from the latest time at which every AV of a run is past the warm-up line);
  the FS run is the latest (252.5 s; the others 240.5-251.3 s), so its rows alone give the committed window.
* ``acc_set_speed_trace``: its first :data:`TRACE_STEPS` steps (rows; a step's row depends on the steps before it
  only), the set-speed policy's seed 0 and the ACC alone on drive 6 at 4 %.
* ``acc_action_summary``: the gap-setting policy's seed 0 (one policy seed: 4 training episodes of 8 platoons; the
  only rows with every column).
* ``multiagent_runs``: drive 1 at 4 % without lane changes, the whole-platoon variant (seed 0);
  ``multiagent_table1``: that cell of that variant (its only seed).
* ``multiagent_penetration_runs``: drive 1 at 1 %, the whole-platoon variant (seed 0).
* ``multiagent_per_av``: the sub-platoon variant's seed 0 on drive 6 at 4 %, the run that sets the table's common
  window (240.7 s; every other run is at or before 240.6 s).

Formula checks (:func:`~.spot.assert_table_close`, from the committed inputs): ``acc_table1`` and ``acc_shares``
from ``acc_runs``; ``multiagent_table1`` and ``multiagent_shares`` from ``multiagent_runs``;
``multiagent_penetration`` from ``multiagent_penetration_runs`` and ``multiagent_runs``;
``multiagent_per_av_trend`` from ``multiagent_per_av``. The two Table I layouts' stds over seeds are held to what
the runs' printed gains allow (:func:`assert_table1_close`).

Nine whole-drive simulations (drive 1: the two ACC runs, the two whole-platoon runs and their all-IDM baseline;
drive 6: the FS run of ``acc_runs``, that of ``acc_per_av``, the sub-platoon run and their baseline), two 600-step
runs of drive 6 (the trace) and one policy's 1,600 decisions on training episodes (the action summary).
"""

from __future__ import annotations

import pandas as pd
import pytest

from trafficsmooth.studies import acc_comparison as ac
from trafficsmooth.studies import multiagent_comparison as mc

from .spot import assert_rows_match, assert_table_close, committed, covers, last_digit, model, printed, reread

MA = mc.MULTIAGENT
DRIVE = 1  # the shortest evaluation drive of the runs
AV_EVERY = 25  # 4 %
TRACE_DRIVE, TRACE_AV_EVERY = 6, 25  # the notebooks' trace_drive and trace_av_every
TRACE_STEPS = 600
"""Steps of the set-speed trace rerun (its first rows)."""
ACC_KEY = ["index", "controller", "model_seed", "av_every", "lane_changes"]
MA_KEY = ["variant", "index", "model_seed", "av_every", "lane_changes"]
TABLE1_KEY = ["index", "penetration_pct", "lane_changes"]


def assert_table1_close(table: str, fresh: pd.DataFrame, runs_table: str, column: str) -> None:
    """:func:`~.spot.assert_table_close` of a Table I layout recomputed from the committed ``runs_table``, with its
    ``std_pct`` (over model seeds) held to what the runs' printed gains allow: seeds whose gains agree to 4
    digits (3.202 each, std 5.4e-05 committed) give 0 from the printed ones. Each seed's gain is off by at most
    half a unit of its last printed digit u, so the std of n of them moves by at most sqrt(n / (n - 1)) * u / 2
    (the largest u of the cell's runs), besides the committed std's own 1.5 units of its last digit."""
    keys = ["index", "penetration_pct", "lane_changes", column]
    runs = reread(runs_table).assign(_u=committed(runs_table)["mpg_gain_pct"].map(last_digit))
    cells = runs.groupby(keys, sort=False).agg(_u=("_u", "max"), _n=("_u", "count")).reset_index()
    new = fresh.reset_index(drop=True).merge(cells, on=keys, how="left", validate="one_to_one")
    old = committed(table)["std_pct"]
    assert len(old) == len(new), f"{table}: {len(old)} committed rows, {len(new)} now"
    problems = []
    for i, (text, std, u, n) in enumerate(zip(old, new["std_pct"], new["_u"], new["_n"], strict=True)):
        ok = pd.isna(std) if text == "" else (
            n > 1 and abs(float(text) - std) <= (n / (n - 1)) ** 0.5 * u / 2 + 1.5 * last_digit(text))
        if not ok:
            problems.append(f"{table} row {i}: std_pct committed {text!r}, now {std!r} (gains to {u:g}, {n} runs)")
    assert not problems, "\n".join(problems[:20])
    # every other column (and the rows' order) as assert_table_close; the stds checked above
    assert_table_close(table, fresh.assign(std_pct=pd.to_numeric(old, errors="coerce").to_numpy()))


# ---------------------------------------------------------------------------------------------------------------
# acc_controller


@pytest.fixture(scope="module")
def acc_runs():
    cells = [(DRIVE, ("acc_limit", "acc_planner")), (TRACE_DRIVE, ("fs",))]
    return pd.concat([ac.acc_runs({}, drives=(drive,), av_every=(AV_EVERY,), lane_changes=(None,), progress=False,
                                  fixed=fixed) for drive, fixed in cells], ignore_index=True)


@covers("acc_runs.csv")
def test_acc_runs_rows(acc_runs):
    assert_rows_match("acc_runs.csv", acc_runs, ACC_KEY)


@covers("acc_table1.csv")
def test_acc_table1_rows(acc_runs):
    table = ac.acc_table1(acc_runs)
    assert len(table) == 3 and (table["n_seeds"] == 1).all()
    assert_rows_match("acc_table1.csv", table, [*TABLE1_KEY, "controller"])


@covers("acc_table1.csv", "acc_shares.csv")
def test_acc_table1_and_shares_from_the_committed_runs():
    runs = reread("acc_runs.csv")
    assert_table1_close("acc_table1.csv", ac.acc_table1(runs), "acc_runs.csv", "controller")
    assert_table_close("acc_shares.csv", ac.acc_shares(runs))


@covers("acc_per_av.csv")
def test_acc_per_av_rows():
    specs = dict(ac.controller_specs({}, fixed=("fs",)))
    per_av = ac.per_av_smoothing(specs, TRACE_DRIVE, TRACE_AV_EVERY, progress=False)
    assert_rows_match("acc_per_av.csv", per_av, ["controller", "model_seed", "slot"])


@covers("acc_set_speed_trace.csv")
def test_acc_set_speed_trace_first_steps():
    trace = ac.set_speed_trace(model("acc/set_speed_planner/seed0"), TRACE_DRIVE, TRACE_AV_EVERY, 1,
                               n_steps=TRACE_STEPS)
    assert len(trace) == TRACE_STEPS
    old, new = committed("acc_set_speed_trace.csv").iloc[:TRACE_STEPS], printed(trace)
    assert list(new.columns) == list(old.columns), f"acc_set_speed_trace.csv: columns {list(new.columns)}"
    problems = [f"acc_set_speed_trace.csv step {i + 1}: {c} committed {old[c].iloc[i]!r}, now {new[c].iloc[i]!r}"
                for c in old.columns for i in range(TRACE_STEPS) if old[c].iloc[i] != new[c].iloc[i]]
    assert not problems, "\n".join(problems[:20]) + (f"\n... {len(problems) - 20} more" if len(problems) > 20 else "")


@covers("acc_action_summary.csv")
def test_acc_action_summary_row():
    row = {"controller": "rl_set_speed_gap", "model_seed": 0,
           **ac.action_summary(model("acc/set_speed_planner_gap/seed0"))}
    assert_rows_match("acc_action_summary.csv", pd.DataFrame([row]), ["controller", "model_seed"])


# ---------------------------------------------------------------------------------------------------------------
# multiagent


@pytest.fixture(scope="module")
def ma_runs():
    models = {"multi_whole_platoon": {0: model("multiagent/whole_platoon/seed0")}}
    return MA.runs(models, (DRIVE,), (AV_EVERY,), (None,), progress=False)


@covers("multiagent_runs.csv")
def test_multiagent_runs_rows(ma_runs):
    assert_rows_match("multiagent_runs.csv", ma_runs, MA_KEY)


@covers("multiagent_table1.csv")
def test_multiagent_table1_row(ma_runs):
    table = MA.table(ma_runs)
    assert len(table) == 1 and (table["n_seeds"] == 1).all()
    assert_rows_match("multiagent_table1.csv", table, [*TABLE1_KEY, "variant"])


@covers("multiagent_table1.csv", "multiagent_shares.csv")
def test_multiagent_table1_and_shares_from_the_committed_runs():
    runs = reread("multiagent_runs.csv")
    assert_table1_close("multiagent_table1.csv", MA.table(runs), "multiagent_runs.csv", "variant")
    assert_table_close("multiagent_shares.csv", MA.shares(runs))


@covers("multiagent_penetration_runs.csv")
def test_multiagent_penetration_runs_row():
    models = {"multi_whole_platoon": {0: model("multiagent/whole_platoon/seed0")}}
    runs = mc.penetration_runs(models, (1,), (DRIVE,), progress=False)
    assert_rows_match("multiagent_penetration_runs.csv", runs, ["variant", "index", "target_pct", "model_seed"])


@covers("multiagent_penetration.csv")
def test_multiagent_penetration_from_the_committed_runs():
    pen_runs, runs = reread("multiagent_penetration_runs.csv"), reread("multiagent_runs.csv")
    trained = runs[runs["lane_changes"] == "none"].assign(target_pct=lambda r: 100.0 / r["av_every"])
    both = pd.concat([pen_runs, trained[pen_runs.columns.intersection(trained.columns)]], ignore_index=True)
    assert_table_close("multiagent_penetration.csv", mc.penetration_table(both))


@covers("multiagent_per_av.csv")
def test_multiagent_per_av_rows():
    specs = MA.specs({"multi_sub_platoon": {0: model("multiagent/sub_platoon/seed0")}})
    per_av = MA.per_av_smoothing(specs, TRACE_DRIVE, TRACE_AV_EVERY, progress=False)
    assert_rows_match("multiagent_per_av.csv", per_av, ["variant", "model_seed", "slot"])


@covers("multiagent_per_av_trend.csv")
def test_multiagent_per_av_trend_from_the_committed_per_av():
    per_av = reread("multiagent_per_av.csv")
    trend = pd.concat([mc.per_av_trend(per_av, m) for m in ("speed_std_m_s", "speed_std_lagged_m_s")],
                      ignore_index=True)
    assert_table_close("multiagent_per_av_trend.csv", trend)
