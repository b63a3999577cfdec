"""The multi-lane SUMO highway (trafficsmooth.sumo.highway, highway_metrics, lc_calibration, multilane) and the
controller tables (trafficsmooth.sumo.table): lane-change events and collisions counted as defined, the leaders
replayed exactly, AVs that keep their lane, outputs that never land on the default ones, resumable runs."""

import importlib.util
import json
import math
import subprocess
import sys
from typing import ClassVar

import numpy as np
import pandas as pd
import pytest

from trafficsmooth.common.paths import FIGURES_DIR, OUTPUT_DIR
from trafficsmooth.data.drives import DT, eval_drive, load_drive
from trafficsmooth.sim.fuel import METERS_PER_MILE, load_fuel_model
from trafficsmooth.sim.simulator import AV, HUMAN, LEADER, VEHICLE_LENGTH
from trafficsmooth.sumo.highway import HighwayJob, HighwayRecord, lane_leaders, leader_positions
from trafficsmooth.sumo.highway_metrics import collisions, lane_events, score_highway
from trafficsmooth.sumo.lc_calibration import loss
from trafficsmooth.sumo.table import TableSpec, output_stem, rows_by_drive, summary

HAVE_SUMO = importlib.util.find_spec("libsumo") is not None and importlib.util.find_spec("sumo") is not None
needs_sumo = pytest.mark.skipif(not HAVE_SUMO, reason="SUMO is not installed (pip install -e .[sumo])")


def record(lanes, leaders, gaps, kinds, x=None, v=None):
    """A HighwayRecord from per-step lists (n_steps + 1, n_ids)."""
    lanes, leaders = np.array(lanes), np.array(leaders)
    n, m = lanes.shape
    x = np.zeros((n, m)) if x is None else np.array(x, float)
    v = np.full((n, m), 10.0) if v is None else np.array(v, float)
    return HighwayRecord(x=x, v=v, a=np.zeros((n, m)), lane=lanes, leader=leaders, gap=np.array(gaps, float),
                         kind=np.array(kinds), dt=DT)


def test_a_cut_in_and_a_cut_out_are_counted_for_the_follower_with_its_gap_ratio():
    # ids: 0 leader (lane 0), 1 human ahead of 2 in lane 0, 2 the ego, 3 a human in lane 1
    # step 0 -> 1: 3 moves into lane 0 between 1 and 2: a cut-in for 2, gap 40 m -> 10 m
    # step 1 -> 2: 3 moves back out to lane 1: a cut-out for 2 (its leader changed lanes)
    kinds = [LEADER, HUMAN, HUMAN, HUMAN]
    lanes = [[0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 1]]
    leaders = [[-1, 0, 1, -1], [-1, 0, 3, 1], [-1, 0, 1, -1]]
    gaps = [[np.nan, 20, 40, np.nan], [np.nan, 20, 10, 25], [np.nan, 20, 39, np.nan]]
    ev = lane_events(record(lanes, leaders, gaps, kinds))
    assert ev["cut_in"].sum() == 1 and ev["cut_in"][0, 2]
    assert ev["cut_out"].sum() == 1 and ev["cut_out"][1, 2]
    np.testing.assert_allclose(ev["gap_ratio"], [10 / 40])


def test_the_vehicle_that_changes_lanes_is_not_its_own_cut_in_and_a_new_leader_that_stayed_is_not_one():
    # id 2 changes lanes (lane 0 -> 1) behind 3: no cut-in for 2; id 1's leader changes from 0 to 4, which stayed in
    # lane 0 (0 escaped): no cut-in either
    kinds = [LEADER, HUMAN, HUMAN, HUMAN, HUMAN]
    lanes = [[0, 0, 0, 1, 0], [0, 0, 1, 1, 0]]
    leaders = [[-1, 4, 1, -1, 0], [-1, 4, 3, -1, 0]]
    gaps = np.full((2, 5), 30.0)
    ev = lane_events(record(lanes, leaders, gaps, kinds))
    assert ev["cut_in"].sum() == 0 and ev["cut_out"].sum() == 0


def test_collisions_are_attributed_to_the_follower_kind_and_to_a_recent_lane_change():
    kinds = [LEADER, AV, HUMAN]
    lanes = [[0, 0, 1]] * 5 + [[0, 0, 0]] * 5  # id 2 changes into lane 0 at step 4 -> 5
    rec = record(lanes, [[-1, 0, -1]] * 10, np.full((10, 3), 5.0), kinds)
    rec.gap[7, 1] = -0.2
    rec.collisions = [(round(7 * DT, 6), 1, 2, "collision"), (round(9 * DT, 6), 2, 0, "collision")]
    c = collisions(rec)
    assert c == {"collisions": 2, "av_follower": 1, "human_follower": 1, "at_lane_change": 2, "gap_le_0": 1}
    rec.collisions = [(round(9.0 * DT, 6) + 2.0, 2, 0, "collision")]  # 2 s later: not at a lane change
    rec.lane = np.vstack([rec.lane, np.repeat(rec.lane[-1:], 25, axis=0)])
    assert collisions(rec)["at_lane_change"] == 0


def test_mpg_at_constant_speed_is_distance_over_the_fuel_models_rate():
    v = 20.0
    rec = record([[0, 0]] * 11, [[-1, 0]] * 11, np.full((11, 2), 40.0), [LEADER, HUMAN],
                 x=np.arange(11)[:, None] * v * DT + np.array([0.0, -45.0]), v=np.full((11, 2), v))
    gph = float(load_fuel_model().gallons_per_hour(np.array([v]), np.array([0.0]))[0])
    expected = v * 3600 / METERS_PER_MILE / gph
    m = score_highway(rec)
    assert m["system_mpg"] == pytest.approx(expected, rel=1e-12)
    assert m["collisions"] == 0 and m["cut_ins"] == 0 and m["vehicles"] == 1


def test_shifted_leaders_replay_the_drive_delayed_and_move_ballistically():
    d = load_drive(eval_drive(3))
    job = HighwayJob(d, lanes=3, shift_s=30.0, n_steps=1000)
    v = lane_leaders(job)
    assert v.shape == (3, 1001)
    np.testing.assert_array_equal(v[0], d.v[:1001])
    np.testing.assert_array_equal(v[1, 300:], d.v[:701])
    assert (v[1, :300] == d.v[0]).all() and (v[2, :600] == d.v[0]).all()
    x = leader_positions(v, 5.0)
    assert x[2, 0] == 5.0
    assert x[0, 2] == pytest.approx(5.0 + (v[0, 0] + 2 * v[0, 1] + v[0, 2]) * DT / 2, abs=1e-12)


def test_other_drives_as_leaders_are_never_evaluation_drives():
    from trafficsmooth.data.drives import load_splits

    d = load_drive(eval_drive(2))
    v = lane_leaders(HighwayJob(d, leaders="drives", n_steps=500))
    assert v.shape == (3, 501) and (v[0] == d.v[:501]).all()
    evaluation = [load_drive(n).v[:501] for n in load_splits()["eval"]]
    for lane in (1, 2):
        assert not any(np.array_equal(v[lane], e) for e in evaluation)


def test_bad_highway_settings_are_value_errors():
    d = load_drive(eval_drive(1))
    with pytest.raises(ValueError, match="leaders must be one of"):
        HighwayJob(d, leaders="mirror")
    with pytest.raises(ValueError, match=r"lanes must be in 1\.\.6"):
        HighwayJob(d, lanes=0)


@needs_sumo
def test_a_short_highway_run_replays_every_leader_and_keeps_every_av_in_its_lane():
    from trafficsmooth.controllers.classic import FollowerStopperController
    from trafficsmooth.sumo.highway import run_highway

    d = load_drive(eval_drive(6))
    job = HighwayJob(d, n_per_lane=12, av_every=4, controller="fs", n_steps=400, shift_s=20.0)
    rec = run_highway(job, FollowerStopperController(desired_speed=20.0))
    leaders = np.flatnonzero(rec.kind == LEADER)
    v = lane_leaders(job)
    np.testing.assert_allclose(rec.v[:, leaders].T, v, atol=1e-9)
    np.testing.assert_allclose(rec.x[:, leaders].T, leader_positions(v, float(d.x[0])), atol=1e-6)
    avs = rec.kind == AV
    assert avs.sum() == 9 and rec.commanded
    assert (rec.lane[:, avs] == rec.lane[0, avs]).all()
    assert np.nanmin(rec.gap[:, rec.kind != LEADER]) > 0
    k, i = np.nonzero(rec.leader >= 0)  # the recorded gap is the bumper-to-bumper gap to the leader
    j = rec.leader[k, i]
    np.testing.assert_allclose(rec.gap[k, i], rec.x[k, j] - rec.x[k, i] - VEHICLE_LENGTH, atol=1e-6)


def test_loss_is_zero_at_the_targets_and_infinite_without_lane_changes():
    t = {"cut_ins_per_veh_h": 9.0, "cut_outs_per_veh_h": 10.0, "gap_ratio_mean": 0.5}
    assert loss(dict(t), t) == 0.0
    assert loss({**t, "cut_ins_per_veh_h": 9.0 * math.e, "gap_ratio_mean": 0.6}, t) == pytest.approx(2.0)
    assert loss({**t, "cut_outs_per_veh_h": 0.0}, t) == math.inf


def test_table_outputs_never_land_on_the_default_ones():
    assert output_stem(TableSpec()) == FIGURES_DIR / "sumo_crosscheck"
    off = output_stem(TableSpec(human_safe_speed=False))
    assert off == FIGURES_DIR / "variants" / "sumo_crosscheck" / "human_safe_speed=off" / "sumo_crosscheck"
    smoke = OUTPUT_DIR / "smoke" / "sumo_crosscheck" / "sumo_crosscheck"
    assert output_stem(TableSpec(seeds=(0,)), smoke=True) == smoke
    assert "seeds=0-1" in str(output_stem(TableSpec(seeds=(0, 1))))


def test_rows_by_drive_resumes_the_drives_a_run_of_the_same_spec_finished(tmp_path):
    calls = []

    def run(i):
        calls.append(i)
        if i == 3 and len(calls) == 2:
            raise KeyboardInterrupt
        return [{"index": i}]

    with pytest.raises(KeyboardInterrupt):
        rows_by_drive({"a": 1}, [1, 3], tmp_path / "t", run)
    assert rows_by_drive({"a": 1}, [1, 3], tmp_path / "t", run) == [{"index": 1}, {"index": 3}]
    assert calls == [1, 3, 3]
    rows_by_drive({"a": 2}, [1], tmp_path / "t", run)  # another spec: its partial file is not reused
    assert calls == [1, 3, 3, 1]


def test_summary_says_whether_sumo_lies_in_the_projects_seed_range():
    t = pd.DataFrame({"index": 6, "controller": ["rl"] * 3 + ["fs"], "penetration_pct": 4.0, "seed": [0, 1, 2, -1],
                      "project_mpg_gain_pct": [10.0, 12.0, 14.0, 3.0], "sumo_mpg_gain_pct": [13.0, 14.0, 15.0, 3.5],
                      "project_collisions": 0, "sumo_collisions": 0})
    s = summary(t).set_index("controller")
    assert s.loc["rl", "sumo_gain_mean"] == 14.0 and bool(s.loc["rl", "within_seed_range"])
    assert s.loc["rl", "gain_diff_pp"] == pytest.approx(2.0)
    assert s.loc["fs", "within_seed_range"] is None
    t.loc[:2, "sumo_mpg_gain_pct"] = 20.0
    assert not bool(summary(t).set_index("controller").loc["rl", "within_seed_range"])


@needs_sumo
def test_a_table_of_other_settings_is_not_overwritten(tmp_path):
    stem = tmp_path / "t"
    (tmp_path / "t.csv").write_text("x\n1\n")
    (tmp_path / "t.json").write_text(json.dumps({"parameters": {"other": 1}}))
    cmd = [sys.executable, "-m", "trafficsmooth.sumo", "table", "--smoke", "--out", str(stem)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 2 and "holds a table of other settings" in done.stderr
    assert (tmp_path / "t.csv").read_text() == "x\n1\n"


def test_a_follower_ahead_of_its_lanes_leader_is_removed_and_counted():
    from trafficsmooth.sumo.highway import _remove_escaped

    class FakeSumo:
        class vehicle:  # as libsumo's module: sumo.vehicle.remove(...)
            removed: ClassVar[list[str]] = []

            @classmethod
            def unsubscribe(cls, vid):
                pass

            @classmethod
            def remove(cls, vid):
                cls.removed.append(vid)

    kinds = [LEADER, HUMAN, LEADER, HUMAN, HUMAN]  # lanes 0 and 1, each leader then its followers
    x = [[100.0, 80.0, 60.0, 70.0, 40.0]]  # id 3 (lane 0 now) is behind leader 0 but ahead of leader 2
    lanes = [[0, 0, 1, 0, 1]]
    rec = record(lanes, [[-1, 3, -1, 0, 2]], np.full((1, 5), 5.0), kinds, x=x)
    alive = np.ones(5, dtype=bool)
    _remove_escaped(FakeSumo, rec, 0, alive, np.array([0, 2]), [f"v{i}" for i in range(5)])
    assert rec.escaped == [] and alive.all()
    rec.lane[0, 3] = 1  # in lane 1 it is ahead of that lane's leader (70 > 60): it has left the platoon
    _remove_escaped(FakeSumo, rec, 0, alive, np.array([0, 2]), [f"v{i}" for i in range(5)])
    assert rec.escaped == [3] and FakeSumo.vehicle.removed == ["v3"] and not alive[3]
    assert np.isnan(rec.x[0, 3]) and rec.lane[0, 3] == -1
