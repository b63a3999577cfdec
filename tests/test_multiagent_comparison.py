"""The multi-agent comparison's tables (issue 23) and the shared comparison engine, from hand-made runs."""

import numpy as np
import pandas as pd
import pytest

from trafficsmooth.studies import comparison
from trafficsmooth.studies import multiagent_comparison as mc


def _runs() -> pd.DataFrame:
    rows = []
    for variant, seeds, gains in (("multi_sub_platoon", (0, 1), (10.0, 14.0)),
                                  ("single_agent", (0, 1, 2), (8.0, 9.0, 13.0))):
        for k in (10, 25):
            for s, g in zip(seeds, gains, strict=True):
                rows.append(dict(variant=variant, model_seed=s, index=6, av_every=k, penetration_pct=100.0 / k,
                                 lane_changes="none", mpg_gain_pct=g + (2.0 if k == 10 else 0.0),
                                 throughput_change_pct=-0.5 * g, av_failsafe_share=0.01, av_gap_closing_share=0.0,
                                 collisions=0))
    return pd.DataFrame(rows)


def test_the_table_has_the_issues_columns_and_one_row_per_cell_and_variant():
    table = mc.MULTIAGENT.table(_runs())
    assert list(table.columns) == ["index", "penetration_pct", "lane_changes", "variant", "mean_pct", "std_pct",
                                   "n_seeds", "throughput_change_pct"]
    # AV every 10 before every 25, the single-agent policy first (display order)
    assert table["variant"].tolist() == ["single_agent", "multi_sub_platoon"] * 2
    assert table["penetration_pct"].tolist() == [10.0, 10.0, 4.0, 4.0]
    single_4 = table.iloc[2]
    assert single_4["mean_pct"] == pytest.approx(10.0) and single_4["n_seeds"] == 3
    assert single_4["std_pct"] == pytest.approx(np.std([8.0, 9.0, 13.0], ddof=1))
    assert table.iloc[1]["mean_pct"] == pytest.approx(14.0)  # (12 + 16) / 2 at 10 %


def test_beats_gives_the_difference_in_pp_per_cell():
    diff = mc.MULTIAGENT.beats(mc.MULTIAGENT.table(_runs()), "multi_sub_platoon", "single_agent", drives=(6,))
    assert diff["difference_pp"].tolist() == [pytest.approx(2.0), pytest.approx(2.0)]
    assert diff["beats"].all()


def test_specs_of_the_variants_and_names_it_does_not_have():
    specs = mc.MULTIAGENT.specs({"multi_whole_platoon": {3: "w.zip"}, "single_agent": {0: "s.zip", 1: "t.zip"}})
    assert [(n, s.model, s.model_seed) for n, s in specs] == [("single_agent", "s.zip", 0),
                                                               ("single_agent", "t.zip", 1),
                                                               ("multi_whole_platoon", "w.zip", 3)]
    with pytest.raises(ValueError, match="unknown variant 'multi_centralised'"):
        mc.MULTIAGENT.specs({"multi_centralised": {0: "c.zip"}})
    assert comparison.first_runs(specs) == [specs[0], specs[2]]


def test_falls_every_step_counts_rises_beyond_the_combined_noise():
    assert comparison.falls_every_step([5.0, 4.0, 4.5, 3.0]) == (2, 3)  # 4 -> 4.5 rises
    # with a std of 0.4 on each value the rise of 0.5 is within hypot(0.4, 0.4) = 0.566
    assert comparison.falls_every_step([5.0, 4.0, 4.5, 3.0], 0.4) == (3, 3)
    assert comparison.falls_every_step([5.0, 4.0, 4.7, 3.0], 0.4) == (2, 3)
    assert comparison.falls_every_step([5.0]) == (0, 0)
    assert comparison.falls_every_step([5.0, 4.0, np.nan, 3.0]) == (1, 1)  # the steps to and from NaN are unknown
    assert comparison.falls_every_step([5.0, 5.2], [0.1, np.nan]) == (0, 1)  # one seed: no noise band


def _smoothing() -> pd.DataFrame:
    rows = [dict(variant="single_agent", model_seed=-1, kind="leader", av_number=0, speed_std_m_s=7.4)]
    curves = {("single_agent", 0): [6.0, 5.0, 5.5], ("single_agent", 1): [6.2, 5.2, 5.9],
              ("multi_sub_platoon", 0): [6.0, 5.5, 5.0], ("multi_sub_platoon", 1): [6.1, 5.6, 5.2]}
    for (variant, seed), values in curves.items():
        rows += [dict(variant=variant, model_seed=seed, kind="av", av_number=j + 1, speed_std_m_s=v)
                 for j, v in enumerate(values)]
        rows.append(dict(variant=variant, model_seed=seed, kind="human", av_number=0, speed_std_m_s=99.0))
    return pd.DataFrame(rows)


def test_per_av_trend_over_seeds():
    trend = mc.per_av_trend(_smoothing()).set_index("variant")
    single, multi = trend.loc["single_agent"], trend.loc["multi_sub_platoon"]
    assert single["n_runs"] == 2 and single["steps"] == 2
    assert single["steps_not_rising"] == 1 and single["first_rise_after_av"] == 2  # 5.1 -> 5.7
    assert multi["steps_not_rising"] == 2 and pd.isna(multi["first_rise_after_av"])
    assert str(trend["first_rise_after_av"].dtype) == "Int64"
    assert multi["first_av_value"] == pytest.approx(6.05) and multi["last_av_value"] == pytest.approx(5.1)
    means = comparison.per_av_mean(_smoothing(), "variant", "speed_std_m_s")
    assert means[means["variant"] == "single_agent"]["mean"].tolist() == pytest.approx([6.1, 5.1, 5.7])


def test_penetration_table_averages_each_seed_over_drives_then_over_seeds():
    rows = []
    for seed, gains in ((0, (2.0, 4.0)), (1, (4.0, 6.0))):
        for drive, g in zip((1, 6), gains, strict=True):
            rows.append(dict(variant="multi_sub_platoon", model_seed=seed, index=drive, target_pct=7.0,
                             penetration_pct=7.5, mpg_gain_pct=g, throughput_change_pct=-1.0, collisions=0))
    out = mc.penetration_table(pd.DataFrame(rows)).iloc[0]
    assert out["mean_pct"] == pytest.approx(4.0) and out["n_seeds"] == 2
    assert out["std_pct"] == pytest.approx(np.std([3.0, 5.0], ddof=1))
    assert out["penetration_pct"] == 7.5 and out["collisions"] == 0


def test_a_model_of_other_settings_or_none_is_refused_by_name(tmp_path):
    from trafficsmooth.common.paths import MODELS_DIR
    from trafficsmooth.notebook.registry import get_multiagent_models

    with pytest.raises(ValueError, match=r"planner_seed0/model.zip was trained with agents='single', not 'multi'"):
        get_multiagent_models(MODELS_DIR, "planner_seed{seed}", [0], "sub_platoon")
    with pytest.raises(FileNotFoundError, match=r"grids/multiagent.toml.*--agents multi --ma-energy-scope "
                                                r"whole_platoon --horizon 300 --ma-chained-episodes 1 --seed 2"):
        get_multiagent_models(tmp_path, "multi/seed{seed}", [2], "whole_platoon", horizon=300)
    with pytest.raises(ValueError, match=r"sub_platoon/seed0/model.zip was trained with ma_chained_episodes=1, not 6"):
        get_multiagent_models(MODELS_DIR, "multiagent/sub_platoon/seed{seed}", [0], "sub_platoon",
                              ma_chained_episodes=6)
    with pytest.raises(ValueError, match=r"sub_platoon_long/seed0/model.zip was trained with horizon=300, not 50"):
        get_multiagent_models(MODELS_DIR, "multiagent/sub_platoon_long/seed{seed}", [0], "sub_platoon")
