"""Tests of the lane-change model in the simulator (trafficsmooth.sim.lanes)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from trafficsmooth.data.drives import DataNotFoundError, data_root, eval_drive, load_drive
from trafficsmooth.sim.lanes import (
    PARAM_FILES,
    LaneChangeParamsError,
    LaneChanger,
    balancing_factors,
    load_lane_change_params,
    p_cut_in,
    p_cut_out,
)
from trafficsmooth.sim.simulator import AV, EMPTY, HUMAN, LEADER, VEHICLE_LENGTH, LeaderSchedule, Platoon, Simulator

PAPER = load_lane_change_params("paper")
RATE_SIGMAS = 4.0
"""Tolerance of the simulated-vs-expected event counts, in standard deviations of the Poisson-binomial."""


def _drive_or_skip():
    try:
        data_root()
    except DataNotFoundError:
        pytest.skip("I-24 data not available (set I24_DATA)")
    return load_drive(eval_drive(6))


# ------------------------------------------------------------------------------------------- parameters
def test_paper_params_match_json():
    raw = json.loads(PARAM_FILES["paper"].read_text())
    assert PAPER.in_breaks == (25.0,)
    assert PAPER.in_coeffs[0] == tuple(raw["cut_in"]["pieces"][0]["poly_in_h"])
    assert PAPER.in_divisors == (100.0, 500.0)
    assert PAPER.out_coeffs == tuple(raw["cut_out"]["poly_in_v_lead"])
    assert (PAPER.ratio_mean, PAPER.ratio_std, PAPER.ratio_clip) == (0.439, 0.2175, (0.0, 1.0))


def test_unknown_and_malformed_params(tmp_path):
    with pytest.raises(LaneChangeParamsError, match="unknown lane-change set 'nope'"):
        load_lane_change_params("nope")
    bad = tmp_path / "bad.json"
    bad.write_text('{"cut_in": ')
    with pytest.raises(LaneChangeParamsError, match=re.escape("bad.json: not valid JSON")):
        load_lane_change_params(bad)
    raw = json.loads(PARAM_FILES["paper"].read_text())
    del raw["cut_out"]["divide_by"]
    missing = tmp_path / "missing.json"
    missing.write_text(json.dumps(raw))
    with pytest.raises(LaneChangeParamsError, match=re.escape("missing field 'cut_out.divide_by'")):
        load_lane_change_params(missing)
    raw = json.loads(PARAM_FILES["paper"].read_text())
    raw["cut_in"]["pieces"][1]["when"] = "v_lead > 20"
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps(raw))
    with pytest.raises(LaneChangeParamsError, match=r"cut_in.pieces\[1\].when"):
        load_lane_change_params(wrong)


# ------------------------------------------------------------------------------------------ probabilities
def test_probabilities_at_hand_computed_points():
    # piece v_lead <= 25: (0.019 - 0.0008975 h + 0.0001002 h^2) / 100
    assert p_cut_in(20.0, 20.0, PAPER) == pytest.approx((0.019 - 0.01795 + 0.04008) / 100, rel=1e-12)
    assert p_cut_in(50.0, 25.0, PAPER) == pytest.approx((0.019 - 0.044875 + 0.2505) / 100, rel=1e-12)
    # piece v_lead > 25: (-0.005068 + 0.001347 h + 8.912e-6 h^2) / 500
    assert p_cut_in(50.0, 25.01, PAPER) == pytest.approx((-0.005068 + 0.06735 + 0.02228) / 500, rel=1e-12)
    assert p_cut_in(0.0, 30.0, PAPER) == 0.0  # negative polynomial clipped to 0
    # cut-out: (-0.00898 + 0.008763 v - 0.00021 v^2) / 500
    assert p_cut_out(20.0, PAPER) == pytest.approx((-0.00898 + 0.17526 - 0.084) / 500, rel=1e-12)
    assert p_cut_out(0.0, PAPER) == 0.0 and p_cut_out(50.0, PAPER) == 0.0
    # vectorised: shapes broadcast
    p = p_cut_in(np.array([[20.0], [50.0]]), np.array([20.0, 30.0]), PAPER)
    assert p.shape == (2, 2) and p[0, 0] == pytest.approx(4.113e-4) and p[1, 1] == pytest.approx(1.69124e-4)


def test_balancing_factors():
    f_in, f_out = balancing_factors(np.array([25, 30, 20]), np.array([25.0, 25.0, 25.0]))
    np.testing.assert_allclose(f_in, [1.0, np.exp(-2.0), np.exp(2.0)])
    np.testing.assert_allclose(f_out, [1.0, np.exp(2.0), np.exp(-2.0)])


# ------------------------------------------------------------------------------------- event statistics
def _steady_sim(n_envs: int = 120, n_followers: int = 30, capacity: int = 40, seed: int = 3) -> Simulator:
    """Platoons standing still in time: each row at one speed (10 or 30 m/s), gaps varying by slot."""
    kinds = [HUMAN] * n_followers
    for j in (0, 10):
        if j < n_followers:
            kinds[j] = AV
    platoon = Platoon((LEADER, *kinds))
    speeds = np.where(np.arange(n_envs) % 2 == 0, 10.0, 30.0)
    v_leader = np.repeat(speeds[:, None], 2, axis=1)
    sched = LeaderSchedule(np.zeros((n_envs, 2)), v_leader, np.zeros((n_envs, 2)))
    sim = Simulator(platoon, sched, capacity=capacity)
    rng = np.random.default_rng(seed)
    s = sim.state
    # gaps 40..100 m (room, placement and safety checks always pass at 10 and 30 m/s)
    gaps = rng.uniform(40.0, 100.0, (n_envs, n_followers))
    s.x[:, 1:n_followers + 1] = -np.cumsum(gaps + VEHICLE_LENGTH, axis=1)
    s.v[:, :n_followers + 1] = speeds[:, None]
    return sim


def _poisson_binomial_bounds(p: np.ndarray, n_steps: int) -> tuple[float, float, float]:
    mean = n_steps * p.sum()
    sd = np.sqrt(n_steps * (p * (1 - p)).sum())
    return mean, mean - RATE_SIGMAS * sd, mean + RATE_SIGMAS * sd


def test_event_rates_match_probabilities():
    """Apply the changer many times to one frozen state; counts must match sum of probabilities."""
    sim = _steady_sim()
    n_envs = sim.n_envs
    n0 = np.where(np.arange(n_envs) % 3 == 0, 27.0, 30.0)  # a third of the rows "above" their N0
    changer = LaneChanger(PAPER, np.random.default_rng(11), n0)
    saved = sim.state.copy()
    p_in, p_out = changer.probabilities(sim)
    # hand check of the balancing and kinds: a row with N = 30, N0 = 27
    factor = np.exp(-10 * (30 - 27) / 27)
    gap = saved.x[0, 0] - saved.x[0, 1] - VEHICLE_LENGTH
    assert p_in[0, 0] == pytest.approx(p_cut_in(gap, 10.0, PAPER) * factor)
    assert p_out[0, 0] == 0.0  # the ego behind the trajectory leader: no cut-out
    assert p_out[0, 1] == 0.0  # follower 1 is behind an AV
    assert p_out[0, 2] == pytest.approx(p_cut_out(10.0, PAPER) / factor)
    n_steps = 600
    n_in = n_out = 0
    for _ in range(n_steps):
        a, b = changer.apply(sim)
        n_in += a
        n_out += b
        for e in changer.events[len(changer.events) - a - b:]:
            if e.kind == "out":  # the removed vehicle was a human, never slot 0 or an AV
                assert saved.kind[e.env, e.slot - 1] == HUMAN and saved.vid[e.env, e.slot - 1] == e.other_vid
        sim.state = saved.copy()
        sim.refresh_layout()
    mean_in, lo_in, hi_in = _poisson_binomial_bounds(p_in, n_steps)
    mean_out, lo_out, hi_out = _poisson_binomial_bounds(p_out, n_steps)
    print(f"cut-ins {n_in} expected {mean_in:.1f} [{lo_in:.1f}, {hi_in:.1f}]; "
          f"cut-outs {n_out} expected {mean_out:.1f} [{lo_out:.1f}, {hi_out:.1f}]")
    assert lo_in <= n_in <= hi_in
    assert lo_out <= n_out <= hi_out
    # all cut-in attempts passed the checks in this set-up (conflicts are ~1e-7 per slot-step)
    assert changer.skipped_room.sum() == changer.skipped_placement.sum() == changer.skipped_safety.sum() == 0
    assert changer.cut_ins.sum() == n_in and changer.cut_outs.sum() == n_out


def test_inserted_vehicle_placement():
    """An inserted human sits between ego and leader, at a speed between theirs, with the bounded gaps."""
    sim = _steady_sim(n_envs=4, n_followers=5, capacity=10)
    s = sim.state
    s.v[0, 2], s.v[0, 3] = 12.0, 8.0  # ego (slot 3) slower than its leader (slot 2)
    changer = LaneChanger(PAPER, np.random.default_rng(0), np.full(4, 5.0))
    x_lead, x_ego = s.x[0, 2], s.x[0, 3]
    h = x_lead - x_ego - VEHICLE_LENGTH
    new = changer._cut_in(sim, 0, 3)
    assert new is not None and s.kind[0, 3] == HUMAN and s.vid[0, 3] == new
    assert s.x[0, 2] == x_lead and s.x[0, 4] == x_ego  # the ego moved back one slot
    g_front = s.x[0, 2] - s.x[0, 3] - VEHICLE_LENGTH
    g_back = s.x[0, 3] - s.x[0, 4] - VEHICLE_LENGTH
    assert 8.0 <= s.v[0, 3] <= 12.0
    assert g_back >= max(1.0, 0.5 * 8.0) - 1e-9 and g_front >= max(1.0, 0.5 * s.v[0, 3]) - 1e-9
    assert g_front + g_back + VEHICLE_LENGTH == pytest.approx(h)
    # no room: h <= L + 2 min_gap
    s.x[1, 2] = s.x[1, 1] - VEHICLE_LENGTH - 6.5
    assert changer._cut_in(sim, 1, 2) is None and changer.skipped_room[1] == 1


def test_full_row_skips_cut_in():
    sim = _steady_sim(n_envs=2, n_followers=5, capacity=6)  # no empty slot
    changer = LaneChanger(PAPER, np.random.default_rng(0), np.full(2, 5.0))
    assert changer._cut_in(sim, 0, 2) is None and changer.skipped_full[0] == 1
    with pytest.raises(ValueError, match="n0 has 3 entries"):
        LaneChanger(PAPER, np.random.default_rng(0), np.full(3, 5.0)).probabilities(sim)


# ----------------------------------------------------------------------------------- on a real drive
def _run_drive(drive, seed: int, n_steps: int | None = None, check: bool = False):
    sim = Simulator(Platoon.build(200, av_every=25), LeaderSchedule.from_drive(drive, n_steps=n_steps),
                    capacity=260)
    changer = LaneChanger.for_simulator(sim, PAPER, seed)
    n_avs = sim.n_avs
    min_gap = np.inf
    while not sim.done:
        sim.step()
        n_in, n_out = changer.apply(sim)
        if check:
            alive = sim.state.kind != EMPTY
            gaps = sim.state.gaps()[:, 1:][alive[:, 1:]]
            min_gap = min(min_gap, float(gaps.min()))
            if n_in or n_out:
                assert gaps.min() > 0.0, f"negative gap after a lane change at step {sim.k}"
            assert sim.state.kind[0, 0] == LEADER and sim.state.vid[0, 0] == 0
            assert sim.n_avs == n_avs
    return sim, changer, min_gap


def test_no_collision_behind_real_drive():
    drive = _drive_or_skip()
    sim, changer, min_gap = _run_drive(drive, seed=5, check=True)
    print(f"{drive.name}: {changer.cut_ins.sum()} cut-ins, {changer.cut_outs.sum()} cut-outs, "
          f"min gap {min_gap:.2f} m, followers at the end {(sim.state.kind[0, 1:] != EMPTY).sum()}")
    assert changer.cut_ins.sum() > 20 and changer.cut_outs.sum() > 20
    assert min_gap > 0.0
    kinds = sim.state.kind[0]
    assert (kinds == AV).sum() == 8
    removed = {e.other_vid for e in changer.events if e.kind == "out"}
    av_ids = set(range(1, 201, 25))  # vehicle ids of the AVs (followers 0, 25, ...) at the start
    assert not removed & av_ids and 0 not in removed


def test_same_seed_same_events():
    drive = _drive_or_skip()
    a_sim, a, _ = _run_drive(drive, seed=7, n_steps=1500)
    b_sim, b, _ = _run_drive(drive, seed=7, n_steps=1500)
    _, c, _ = _run_drive(drive, seed=8, n_steps=1500)
    assert len(a.events) > 0
    assert a.events == b.events
    np.testing.assert_array_equal(a_sim.state.x, b_sim.state.x)
    np.testing.assert_array_equal(a_sim.state.vid, b_sim.state.vid)
    assert a.events != c.events
