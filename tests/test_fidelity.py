"""The fidelity settings (spawn rule, IDM set, reward set, episode end, gap-closing acceleration), the grid
file, the smoothing metrics and the distance to the paper."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from trafficsmooth.evaluation.metrics import Recorder
from trafficsmooth.rl.env import EnvConfig, TrafficSmoothingVecEnv
from trafficsmooth.rl.reward import REWARD_SETS
from trafficsmooth.rl.sidecars import cached_model, upgrade_parameters
from trafficsmooth.rl.train import TrainSettings
from trafficsmooth.sim.idm import idm_params, instability_boundary
from trafficsmooth.sim.safety import GapClosing, av_wrapped_accel
from trafficsmooth.sim.simulator import AV, HUMAN, Platoon, Simulator, initial_state, spawn_gaps
from trafficsmooth.studies import fidelity
from trafficsmooth.studies.grid import load_grid
from trafficsmooth.studies.table1 import PAPER_TABLE1, paper_value

from .test_sim import constant_leader

# ---------------------------------------------------------------------------------------------------------------
# Settings


def test_authors_spawn_rule_by_hand():
    platoon = Platoon.from_spec("1 AV + 2 humans")
    gaps = spawn_gaps(platoon, np.array([20.0, 2.0]), idm_params("authors"), "authors")
    # 3 s x 20 m/s = 60 m for the AV, 1.1 s x 20 = 22 m for humans; at 2 m/s the 5 m floor binds (AV: 6 m)
    np.testing.assert_allclose(gaps, [[60.0, 22.0, 22.0], [6.0, 5.0, 5.0]])
    state = initial_state(platoon, np.array([1000.0]), np.array([20.0]), idm_params("authors"), spawn="authors")
    np.testing.assert_allclose(state.x[0], [1000.0, 1000 - 65.0, 1000 - 65.0 - 27.0, 1000 - 65.0 - 54.0])
    assert (state.v[0] == 20.0).all()


def test_equilibrium_spawn_needs_a_speed_below_v0():
    platoon = Platoon.build(3)
    with pytest.raises(ValueError, match=re.escape("v0 = 35.0")):
        spawn_gaps(platoon, np.array([35.08]), idm_params("itsc"), "equilibrium")
    assert np.isfinite(spawn_gaps(platoon, np.array([35.08]), idm_params("itsc"), "authors")).all()
    with pytest.raises(ValueError, match="unknown spawn rule"):
        spawn_gaps(platoon, np.array([20.0]), idm_params("authors"), "nearest")


def test_itsc_idm_set_is_unstable_below_20_m_s():
    assert instability_boundary(idm_params("itsc")) == pytest.approx(20.0, abs=0.1)


def test_gap_closing_acceleration_is_a_parameter():
    # gap 200 m >= h_max = max(120, 6 x 20) at 20 m/s behind a leader at 20 m/s
    assert av_wrapped_accel(np.array([0.0]), 20.0, 20.0, 200.0)[0] == 1.5
    assert av_wrapped_accel(np.array([0.0]), 20.0, 20.0, 200.0, GapClosing(accel=1.0))[0] == 1.0
    sim = Simulator(Platoon.from_spec("1 AV + 0 humans"), constant_leader(20.0, 10), gap_closing=GapClosing(accel=1.0))
    sim.state.x[0, 1] = sim.state.x[0, 0] - 300.0
    sim.step(np.array([-1.0]))
    assert sim.state.a[0, 1] == pytest.approx(1.0)


def test_reward_set_reaches_the_environment():
    cfg = TrainSettings(reward="authors_itsc").env_config()
    assert cfg.reward == REWARD_SETS["authors_itsc"] and cfg.reward.c1 == 0.01 and cfg.reward.c4 == 0.0
    with pytest.raises(ValueError, match=r"reward \(--reward\) must be one of"):
        TrainSettings(reward="mine").validate()


def test_continuing_episodes_do_not_signal_the_horizon():
    env = TrafficSmoothingVecEnv(2, EnvConfig(speed_planner=False, horizon=3, episode_end="continuing",
                                              spawn="authors"), seed=0)
    env.reset()
    starts = env.batch.starts.copy()
    for _ in range(3):
        _, _, dones, infos = env.step(np.zeros((2, 1)))
    assert not dones.any() and "terminal_observation" not in infos[0]
    assert env.batch.t_action == 0 and not np.array_equal(env.batch.starts, starts)  # a new chunk


def test_training_platoon_starts_with_the_authors_gaps():
    env = TrafficSmoothingVecEnv(3, EnvConfig(speed_planner=False, spawn="authors"), seed=1)
    env.reset()
    s, rows = env.batch.sim.state, env.batch._rows
    gap_av = s.x[rows, 0] - s.x[rows, 1] - 5.0
    np.testing.assert_allclose(gap_av, np.maximum(3.0 * s.v[rows, 0], 5.0))
    assert s.kind[0, 1] == AV and s.kind[0, 2] == HUMAN


def test_old_sidecars_still_match_their_settings(tmp_path):
    """A model trained before the new settings existed is reused for the settings it implicitly had."""
    old = {"seed": 0, "iterations": 2, "horizon_is_terminal": True, "idm": "authors"}
    new = upgrade_parameters(old)
    assert new["episode_end"] == "terminal" and new["spawn"] == "equilibrium" and new["gap_closing_accel"] == 1.5
    assert "horizon_is_terminal" not in new
    settings = TrainSettings(iterations=2, spawn="equilibrium")
    from dataclasses import asdict

    params = {k: v for k, v in asdict(settings).items() if k not in ("episode_end", "spawn", "reward",
                                                                      "gap_closing_accel")}
    params["horizon_is_terminal"] = True
    from trafficsmooth.rl.sidecars import data_checksums

    (tmp_path / "model.zip").write_bytes(b"zip")
    (tmp_path / "model.json").write_text(json.dumps({"parameters": params, "data_sha256": data_checksums()}))
    assert cached_model(settings, tmp_path) is not None
    assert cached_model(TrainSettings(iterations=2, spawn="authors"), tmp_path) is None


# ---------------------------------------------------------------------------------------------------------------
# Grid files


def _grid(tmp_path, text: str):
    p = tmp_path / "g.toml"
    p.write_text(text)
    return p


def test_grid_order_and_folders(tmp_path):
    g = load_grid(_grid(tmp_path, """
name = "t"
first_seeds = 1
[[config]]
name = "a"
overrides = { spawn = "authors", gap_closing_accel = 1 }
seeds = [0, 1]
[[config]]
name = "b"
seeds = [3]
"""))
    trials = g.trials()
    assert [t.label for t in trials] == ["a/seed0", "b/seed3", "a/seed1"]
    assert trials[0].settings.gap_closing_accel == 1.0 and trials[0].settings.spawn == "authors"
    assert trials[1].out_dir.parts[-3:] == ("t", "b", "seed3")


@pytest.mark.parametrize("body, message", [
    ('[[config]]\nname = "a"\noverrides = { spwan = "authors" }', "unknown setting 'spwan'"),
    ('[[config]]\nname = "a"\noverrides = { iterations = "many" }', "must be int"),
    ('[[config]]\nname = "a"\noverrides = { spawn = "nearest" }', "setting 'spawn' must be one of"),
    ('[[config]]\nname = "a"\nseeds = []', "non-empty list"),
    ('name = "empty"', "no \\[\\[config\\]\\]"),
    ('[[config]]\nname = "a"\n[[config]]\nname = "a"', "repeat"),
    ("[[config]\n", "not valid TOML"),
])
def test_bad_grid_files_name_the_problem(tmp_path, body, message):
    with pytest.raises(ValueError, match=message):
        load_grid(_grid(tmp_path, body))


def test_the_committed_fidelity_grid_loads():
    from trafficsmooth.common.paths import REPO_ROOT

    g = load_grid(REPO_ROOT / "grids" / "fidelity.toml")
    assert {"control", "spawn_authors"} <= {c.name for c in g.configs}


# ---------------------------------------------------------------------------------------------------------------
# Smoothing metrics


def _record(v: np.ndarray, kinds, dt: float = 0.1) -> Recorder:
    """A hand-made record: speeds ``v`` (n, n_vehicles), positions far downstream, accelerations from v."""
    sim = Simulator(Platoon(tuple(kinds)), constant_leader(20.0, 10))
    rec = Recorder(sim, len(v) - 1)
    rec.v[:] = v
    rec.a[:] = np.vstack([np.zeros((1, v.shape[1])), np.diff(v, axis=0) / dt])
    rec.x[:] = 1000.0 - 50.0 * np.arange(v.shape[1])
    rec.kind[:] = np.asarray(kinds, dtype=np.int8)
    rec.vid[:] = np.arange(v.shape[1])
    rec.n = len(v)
    return rec


def test_slot_smoothing_of_a_sine_wave():
    t = np.arange(0, 600.0 + 1e-9, 0.1)
    wave = 20.0 + 3.0 * np.sin(2 * np.pi * t / 30.0)  # period 30 s, well inside the 120 s trend window
    rec = _record(np.stack([np.full_like(t, 20.0), wave, wave + 0.02 * t], axis=1), (0, AV, HUMAN))
    sm = fidelity.slot_smoothing(rec, (90.0, 480.0)).set_index("slot")  # 13 whole periods
    assert sm.loc[0, "speed_std_m_s"] == pytest.approx(0.0, abs=1e-12)
    assert sm.loc[1, "speed_std_m_s"] == pytest.approx(3.0 / np.sqrt(2), rel=1e-3)
    # RMS of the derivative 3 (2 pi / 30) cos(.)
    assert sm.loc[1, "accel_rms_m_s2"] == pytest.approx(3.0 * 2 * np.pi / 30 / np.sqrt(2), rel=1e-2)
    # a slow ramp adds speed variance but no wave
    assert sm.loc[2, "speed_std_m_s"] > sm.loc[1, "speed_std_m_s"] + 0.5
    assert sm.loc[2, "wave_std_m_s"] == pytest.approx(sm.loc[1, "wave_std_m_s"], rel=2e-2)
    assert list(sm["av_number"]) == [0, 1, 0] and list(sm["kind"]) == ["leader", "av", "human"]


def test_common_window_starts_when_every_av_is_controlled():
    t = np.arange(0, 100.0 + 1e-9, 0.1)
    rec = _record(np.full((len(t), 3), 10.0), (0, AV, AV))
    rec.x[:, 2] = -100.0 + 10.0 * t  # crosses 0 at t = 10 s
    assert fidelity.controlled_since(rec, [1, 2]) == pytest.approx(10.0)
    assert fidelity.common_window([rec], [1, 2]) == pytest.approx((10.0, 100.0))


# ---------------------------------------------------------------------------------------------------------------
# Table I cells and the distance to the paper


def _runs(offset: float = 0.0, seeds=(0, 1)) -> pd.DataFrame:
    rows = []
    for s in seeds:
        for i in range(1, 7):
            for k in (10, 25):
                for lc in ("none", "paper"):
                    p = paper_value(i, k, None if lc == "none" else lc)
                    gain = p + offset + (0.5 if s else -0.5)
                    rows.append(dict(model_seed=s, drive_index=i, av_every=k, lane_changes=lc,
                                     config=f"{'10%' if k == 10 else '4%'} {'w/o LC' if lc == 'none' else 'w/ LC'}",
                                     mpg_gain_pct_paper=gain, mpg_gain_pct_x_ge_0=gain + 1.0, paper_mpg_gain_pct=p))
    return pd.DataFrame(rows)


def test_table1_cells_columns_and_values():
    cells = fidelity.table1_cells(_runs())
    assert list(cells.columns) == list(fidelity.CELL_COLUMNS)
    assert len(cells) == 48 and set(cells["mpg_definition"]) == {"paper", "x_ge_0"}
    c = cells[(cells["index"] == 6) & (cells["penetration_pct"] == 4.0) & (cells["lane_changes"] == "none")]
    paper_row = c[c["mpg_definition"] == "paper"].iloc[0]
    assert paper_row["mean_pct"] == pytest.approx(19.96) and paper_row["paper_pct"] == 19.96
    assert paper_row["std_pct"] == pytest.approx(np.std([-0.5, 0.5], ddof=1)) and paper_row["n_seeds"] == 2
    assert c[c["mpg_definition"] == "x_ge_0"].iloc[0]["mean_pct"] == pytest.approx(20.96)


def test_distance_to_paper():
    exact = fidelity.distance_to_paper(fidelity.table1_cells(_runs()))
    assert exact["cells"] == 24 and exact["mean_abs_diff_pp"] == pytest.approx(0.0, abs=1e-12)
    assert exact["within_1std_or_2pp"] == 24
    # the paper's own trends, by hand from its Table I
    assert (exact["paper_10pct_ge_4pct_pass"], exact["10pct_ge_4pct_of"]) == (10, 10)
    assert exact["paper_without_ge_with_lc_pass"] == sum(
        a >= b for a, b in zip(PAPER_TABLE1["10% w/o LC"] + PAPER_TABLE1["4% w/o LC"],
                               PAPER_TABLE1["10% w/ LC"] + PAPER_TABLE1["4% w/ LC"], strict=True))
    assert exact["10pct_ge_4pct_pass"] == exact["paper_10pct_ge_4pct_pass"]
    off = fidelity.distance_to_paper(fidelity.table1_cells(_runs(offset=-2.5)))
    assert off["mean_abs_diff_pp"] == pytest.approx(2.5)
    assert off["within_1std_or_2pp"] == 0 and off["within_1std_or_3pp"] == 24


def test_av_speed_std_trend_counts_decreasing_pairs():
    rows = [dict(controller="rl", drive_index=6, av_every=25, kind="av", av_number=n, model_seed=0,
                 speed_std_m_s=std) for n, std in zip(range(1, 5), [5.0, 4.0, 4.5, 3.0], strict=True)]
    assert fidelity.av_speed_std_trend(pd.DataFrame(rows)) == (2, 3)


@pytest.mark.slow
def test_a_configuration_just_evaluated_gives_the_tables_of_its_cache_read_back(tmp_path):
    """The fidelity grid's tables are the same whether its cache was there or was just written (6 digits): the
    figures of a fresh evaluation used to be drawn from the unrounded runs, those of every later one from the
    cache (issue 38)."""
    from trafficsmooth.common.paths import REPO_ROOT
    from trafficsmooth.studies import fidelity

    grid = load_grid(REPO_ROOT / "grids" / "fidelity.toml")
    kw = dict(n_vehicles=12, n_steps=150, configs=["control"], progress=False)
    first = fidelity.evaluate_grid(grid, tmp_path, **kw)
    again = fidelity.evaluate_grid(grid, tmp_path, **kw)  # read back from the cache
    assert len(first[0]) == 4 * 24
    for made, read in zip(first, again, strict=True):
        pd.testing.assert_frame_equal(made, read)
    written = pd.read_csv(tmp_path / "control" / "runs.csv", keep_default_na=False, na_values=[""])
    assert first[0]["system_mpg"].tolist() == written["system_mpg"].tolist()
