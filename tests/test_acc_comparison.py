"""The ACC comparison's tables (issue 22) from hand-made runs, and its controller list."""

import numpy as np
import pandas as pd
import pytest

from trafficsmooth.studies import acc_comparison as ac


def _runs() -> pd.DataFrame:
    rows = []
    for lc in ("none", "paper"):
        for controller, seeds, gains in (("rl_set_speed", (0, 1), (4.0, 6.0)), ("acc_limit", (-1,), (3.0,)),
                                         ("rl_accel", (0, 1, 2), (7.0, 8.0, 12.0))):
            for s, g in zip(seeds, gains, strict=True):
                rows.append(dict(controller=controller, model_seed=s, index=6, av_every=25, penetration_pct=4.0,
                                 lane_changes=lc, mpg_gain_pct=g + (1.0 if lc == "paper" else 0.0),
                                 throughput_change_pct=-1.0 * g, av_failsafe_share=0.01 * g,
                                 av_gap_closing_share=0.02, collisions=0))
    return pd.DataFrame(rows)


def test_the_table_has_one_row_per_cell_and_controller_with_means_over_seeds():
    table = ac.acc_table1(_runs())
    assert list(table.columns) == list(ac.TABLE_COLUMNS)
    assert table["controller"].tolist() == ["rl_set_speed", "acc_limit", "rl_accel"] * 2  # display order
    assert table["lane_changes"].tolist() == ["none"] * 3 + ["paper"] * 3
    first = table.iloc[0]
    assert first["mean_pct"] == 5.0 and first["std_pct"] == pytest.approx(np.sqrt(2.0)) and first["n_seeds"] == 2
    assert first["throughput_change_pct"] == -5.0
    assert np.isnan(table.iloc[1]["std_pct"]) and table.iloc[1]["n_seeds"] == 1  # one run: no std
    assert table.iloc[5]["mean_pct"] == 10.0  # (8 + 9 + 13) / 3 with lane changes


def test_shares_are_percent_per_cell_and_overall():
    shares = ac.acc_shares(_runs())
    overall = shares[(shares["controller"] == "rl_accel") & (shares["lane_changes"] == "all")].iloc[0]
    assert overall["failsafe_share_pct"] == pytest.approx(9.0) and overall["n_runs"] == 6
    assert overall["gap_closing_share_pct"] == pytest.approx(2.0)


def test_beats_compares_means_per_cell():
    diff = ac.beats(ac.acc_table1(_runs()), "rl_set_speed", "acc_limit", drives=(6,))
    assert diff["difference_pp"].tolist() == [2.0] and diff["beats"].tolist() == [True]
    assert ac.beats(ac.acc_table1(_runs()), "rl_set_speed_gap", "acc_limit").empty  # not in the runs


def test_dot_data_lists_each_controllers_runs_per_cell():
    labels, values, means = ac.dot_data(_runs())
    assert labels == ["6 · 4% w/o LC", "6 · 4% w/ LC"]
    assert list(values) == ["rl_set_speed", "acc_limit", "rl_accel"]
    assert values["rl_accel"][1] == [8.0, 9.0, 13.0] and means["acc_limit"] == [3.0, 4.0]


def test_controller_specs_follow_the_display_order_and_refuse_unknown_names():
    specs = ac.controller_specs({"rl_accel": {1: "b.zip"}, "rl_set_speed": {0: "a.zip", 2: "c.zip"}}, fixed=("fs",))
    assert [(n, s.name, s.model_seed) for n, s in specs] == [("rl_set_speed", "rl", 0), ("rl_set_speed", "rl", 2),
                                                               ("fs", "fs", -1), ("rl_accel", "rl", 1)]
    with pytest.raises(ValueError, match="unknown controller 'acc_limit'"):
        ac.controller_specs({"acc_limit": {0: "a.zip"}})
    with pytest.raises(ValueError, match="unknown controller 'ppo'"):
        ac.controller_specs({}, fixed=("ppo",))


@pytest.mark.parametrize(("bias", "span", "beyond", "top", "offset"), [(3.0, 10.0, 100.0, 100.0, 10.0),
                                                                       (-0.5, 5.0, 0.0, 0.0, -2.5)])
def test_the_action_summary_says_where_the_mean_action_lies(tmp_path, bias, span, beyond, top, offset):
    """A set-speed policy whose head gives u = bias on every observation (weights zeroed): beyond [-1, 1] and at the
    top end on all decisions for u = 3, on none for u = -0.5; the mean offset is span x clip(u, -1, 1) (hand-computed:
    +10 and -2.5 m/s); the gap-setting shares only for a policy that chooses the gap."""
    import torch as th

    from trafficsmooth.rl.policy import load_ppo
    from trafficsmooth.rl.train import TrainSettings, train

    model = train(TrainSettings(iterations=1, n_envs=4, n_steps=10, batch_size=20, action="acc_set_speed_planner",
                                acc_set_speed_span=span, seed=0, horizon=5), tmp_path / "m")
    ppo = load_ppo(model)
    with th.no_grad():
        ppo.policy.action_net.weight.zero_()
        ppo.policy.action_net.bias.fill_(bias)
    ppo.save(tmp_path / "edited.zip")
    (tmp_path / "edited.json").write_text((tmp_path / "m" / "model.json").read_text())
    summary = ac.action_summary(tmp_path / "edited.zip", episodes=2, n_envs=3)
    assert summary["decisions"] == 2 * 5 * 3
    assert summary["beyond_range_pct"] == beyond and summary["near_top_pct"] == top
    assert summary["near_bottom_pct"] == 0.0 and summary["mean_u"] == pytest.approx(bias)
    assert summary["offset_m_s"] == pytest.approx(offset) and summary["span_m_s"] == span
    assert not any(k.startswith("gap_") for k in summary)


def test_the_action_summary_refuses_an_acceleration_policy(tmp_path):
    from trafficsmooth.rl.train import TrainSettings, train

    model = train(TrainSettings(iterations=1, n_envs=4, n_steps=10, batch_size=20, seed=0, horizon=5), tmp_path / "m")
    with pytest.raises(ValueError, match="needs a set-speed policy"):
        ac.action_summary(model)


def test_the_action_summary_counts_the_gap_settings_of_a_gap_choosing_policy(tmp_path):
    import torch as th

    from trafficsmooth.rl.policy import load_ppo
    from trafficsmooth.rl.train import TrainSettings, train

    model = train(TrainSettings(iterations=1, n_envs=4, n_steps=10, batch_size=20, horizon=5, seed=0,
                                action="acc_set_speed_planner_gap"), tmp_path / "m")
    ppo = load_ppo(model)
    with th.no_grad():
        ppo.policy.action_net.weight.zero_()
        ppo.policy.action_net.bias.copy_(th.tensor([0.2, 0.0]))  # u_gap = 0: the middle setting, 1.6 s
    ppo.save(tmp_path / "edited.zip")
    (tmp_path / "edited.json").write_text((tmp_path / "m" / "model.json").read_text())
    summary = ac.action_summary(tmp_path / "edited.zip", episodes=1, n_envs=2)
    assert (summary["gap_1.1s_pct"], summary["gap_1.6s_pct"], summary["gap_2.2s_pct"]) == (0.0, 100.0, 0.0)
    assert summary["offset_m_s"] == pytest.approx(1.0)  # 5 m/s x 0.2


def test_the_notebook_finds_a_set_speed_policy_by_its_span():
    from trafficsmooth.common.paths import MODELS_DIR
    from trafficsmooth.notebook.registry import get_action_models

    pattern = "acc/set_speed_planner_tanh/seed{seed}"
    found = get_action_models(MODELS_DIR, pattern, [0], "acc_set_speed_planner", action_mean="tanh")
    assert found[0] == MODELS_DIR / "acc/set_speed_planner_tanh/seed0/model.zip"
    with pytest.raises(ValueError, match=r"acc_set_speed_span=5\.0, not 10\.0"):
        get_action_models(MODELS_DIR, pattern, [0], "acc_set_speed_planner", action_mean="tanh", span=10.0)
    with pytest.raises(ValueError, match=r"set_speed_planner_wide/seed0/model.zip was trained with "
                                         r"acc_set_speed_span=10\.0, not 5\.0"):  # the default span is checked too
        get_action_models(MODELS_DIR, "acc/set_speed_planner_wide/seed{seed}", [0], "acc_set_speed_planner",
                          action_mean="tanh")
