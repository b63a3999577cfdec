"""Spot checks of Table I's tables (notebooks table1_mpg, planner_ablation, eval_drive_choice, lane_change_seeds,
train).

Rerun with the current code (every table saved with ``save_table``'s default ``%.4g``), compared to every printed
digit:

* ``table1_runs``: drive 1 at 4 % without lane changes, planner seed 0 (``table1.table1``);
* ``table1_runs_noplanner``: the same cell, no-planner seed 0;
* ``lane_change_seeds_runs``: the same cell with the paper's lane changes drawn from lane-change seed 1 (seed 0's
  rows are ``table1_runs``' "paper" rows: compared with them as committed);
* ``planner_use``: drive 6 at 4 %, planner seed 0 fed drive 1's targets ("other drive"): the jobs of
  ``studies.planner_use_runs`` restricted to that one (its "drive" rows are ``table1_runs``' rows: compared as
  committed);
* ``planner_ablation_ci``: drive 1 at 4 %, from ``studies.planner_pair_runs`` of seeds 0-5 of both arms (12 runs;
  their gains are also compared with the committed ``table1_runs*`` rows of the seeds those have); the other rows
  by their formula (``studies.planner_ablation_ci`` of pairs with each row's means and spread);
* ``eval_drive_candidates``: the notebook's code on the committed ``table1_runs.csv`` (which it reads too) and the
  left-out drive's fresh runs at 4 % (``studies.drive_runs``, planner seeds 0-3): every row but the left-out drive
  at 10 %.

Recomputed from the committed tables they are made of (``reread``, a formula check at the inputs' printed
precision: ``assert_table_close``, and :data:`GAIN_ATOL` for gains whose printing error does not scale with
them): ``table1_summary``, ``table1_mpg``, ``table1_mpg_layout``, ``table1_mpg_layout_x_ge_0`` and ``mpg_by_seed``
(each also ``_noplanner``) from the runs; ``planner_ablation`` and ``planner_ablation_by_seed`` from both runs
tables; ``lane_change_seeds`` and ``table1_lc_percentiles`` from ``lane_change_seeds_runs``.

``training_summary`` (and ``_noplanner``) is the last row of each committed model's ``progress.csv``: recomputed
exactly from them, with each model's sidecar matching the settings ``train.ipynb`` would train with (so that the
notebook reuses the model and trains nothing) and its ``final`` record agreeing with that last row.

Simulations (whole drives, 4 %): drive 1 without lane changes, all-IDM and 14 RL runs (planner seeds 0-5 and seed 0
again, no-planner seeds 0-5 and seed 0 again); drive 1 with lane-change seed 1, all-IDM and RL; drive 6, all-IDM and
RL; the left-out drive, all-IDM and 4 RL runs: 24 (the 12 of ``planner_ablation_ci``'s row about a third of the time).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from trafficsmooth.notebook.notebook_run import NOPLANNER_SEEDS
from trafficsmooth.notebook.registry import model_dir, paper_train_settings
from trafficsmooth.rl.sidecars import model_differences, read_sidecar
from trafficsmooth.studies import fidelity, studies, table1

from .spot import (
    FIGURES,
    MODELS,
    assert_rows_match,
    assert_table_close,
    assert_table_matches,
    close_text,
    committed,
    covers,
    model,
    printed,
    reread,
)

RUN_KEY = ["model_seed", "drive_index", "av_every", "lane_changes", "lc_seed"]
SEEDS = (0, 1, 2, 3)
"""The notebooks' default model seeds (the no-planner runs: those of them in ``NOPLANNER_SEEDS``)."""
CI_SEEDS = (0, 1, 2, 3, 4, 5)
"""planner_ablation.ipynb's ``ci_seeds``."""


def _table1_row(tag: str, lane_changes, lc_seed: int = 0) -> pd.DataFrame:
    """``table1.table1`` as table1_mpg.ipynb (and lane_change_seeds.ipynb) call it, restricted to model ``tag``'s
    seed, drive 1, 4 % and one lane-change set."""
    seed = int(tag.rpartition("seed")[2])
    return table1.table1({seed: model(tag)}, drives=(1,), av_every=(25,), lane_changes=[lane_changes], seed=lc_seed,
                         progress=False)


@pytest.fixture(scope="module")
def runs():
    return _table1_row("planner_seed0", None)


@pytest.fixture(scope="module")
def runs_noplanner():
    return _table1_row("noplanner_seed0", None)


@pytest.fixture(scope="module")
def lc_seed_runs():
    return _table1_row("planner_seed0", "paper", lc_seed=1)


@covers("table1_runs.csv")
def test_runs_row(runs):
    assert_rows_match("table1_runs.csv", runs, RUN_KEY)


@covers("table1_runs_noplanner.csv")
def test_runs_noplanner_row(runs_noplanner):
    assert_rows_match("table1_runs_noplanner.csv", runs_noplanner, RUN_KEY)


@covers("lane_change_seeds_runs.csv")
def test_lane_change_seeds_runs_row(lc_seed_runs):
    assert_rows_match("lane_change_seeds_runs.csv", lc_seed_runs, RUN_KEY)


@covers("lane_change_seeds_runs.csv", "table1_runs.csv")
def test_lane_change_seed_0_rows_are_table1s():
    """Lane-change seed 0 is Table I's protocol: those rows of ``lane_change_seeds_runs`` are ``table1_runs``' rows
    with the paper's lane changes, cell for cell."""
    seeds = committed("lane_change_seeds_runs.csv")
    ours = seeds[seeds["lc_seed"] == "0"].reset_index(drop=True)
    t1 = committed("table1_runs.csv")
    t1 = t1[t1["lane_changes"] == "paper"]
    assert len(ours) == len(t1) > 0
    merged = ours.merge(t1, on=RUN_KEY, how="left", suffixes=("", "_t1"), indicator=True)
    assert (merged["_merge"] == "both").all(), "lane_change_seeds_runs rows at lc_seed 0 without a table1_runs row"
    problems = [f"row {dict(r[RUN_KEY])}: {c} {r[c]!r} in lane_change_seeds_runs, {r[c + '_t1']!r} in table1_runs"
                for _, r in merged.iterrows() for c in ours.columns if c not in RUN_KEY and r[c] != r[c + "_t1"]]
    assert not problems, "\n".join(problems)


# ---------------------------------------------------------------------------------------------------------------
# Derived from the committed runs

GAIN_ATOL = 0.0065
"""Absolute tolerance (pp) of a gain derived from the committed runs' gains, printed to 4 digits (each within
0.005 pp, gains under 100 %): their mean moves by 0.005 at most, their sample std by 0.005 sqrt(n / (n - 1)) <=
0.0061 (n >= 3), and a difference from the paper's exact value by the mean's error. ``assert_table_close``'s
relative tolerance does not hold for a small one (a difference of 0.002231 pp, now 0.0025)."""


def assert_gains_close(table: str, fresh: pd.DataFrame, gain_columns: list[str]) -> None:
    """``assert_table_close``, except that the numbers of ``gain_columns`` (gains derived from printed gains) may
    differ by :data:`GAIN_ATOL` too."""
    old, new = committed(table), printed(fresh)
    assert list(new.columns) == list(old.columns), (
        f"{table}: the columns differ: committed {list(old.columns)}, now {list(new.columns)}")
    assert len(new) == len(old), f"{table}: {len(old)} committed rows, {len(new)} now"
    assert set(gain_columns) <= set(old.columns)

    def near(column: str, a: str, b: str) -> bool:
        if close_text(a, b, 5e-3):
            return True
        return column in gain_columns and a != "" and b != "" and abs(float(a) - float(b)) <= GAIN_ATOL

    problems = [f"{table} row {i}: {column} committed {old[column].iloc[i]!r}, now {new[column].iloc[i]!r}"
                for column in old.columns for i in range(len(old))
                if not near(column, old[column].iloc[i], new[column].iloc[i])]
    assert not problems, "\n".join(problems[:20]) + (f"\n... {len(problems) - 20} more" if len(problems) > 20 else "")


@pytest.mark.parametrize("suffix", ["", "_noplanner"])
@covers("table1_summary.csv", "table1_summary_noplanner.csv", "table1_mpg.csv", "table1_mpg_noplanner.csv",
        "table1_mpg_layout.csv", "table1_mpg_layout_noplanner.csv", "table1_mpg_layout_x_ge_0.csv",
        "table1_mpg_layout_x_ge_0_noplanner.csv", "mpg_by_seed.csv", "mpg_by_seed_noplanner.csv")
def test_table1_shapes_from_the_committed_runs(suffix):
    runs = reread(f"table1_runs{suffix}.csv")
    summary = table1.summarize_table1(runs)
    assert_gains_close(f"table1_summary{suffix}.csv", summary,
                       ["mpg_gain_pct_mean", "mpg_gain_pct_std", "difference_pp", "throughput_change_pct_mean"])
    assert_gains_close(f"table1_mpg{suffix}.csv", fidelity.table1_cells(runs), ["mean_pct", "std_pct"])
    assert_table_close(f"table1_mpg_layout{suffix}.csv", table1.paper_layout(summary))
    x_ge_0 = table1.summarize_table1(runs.assign(mpg_gain_pct=runs["mpg_gain_pct_x_ge_0"]))
    assert_table_close(f"table1_mpg_layout_x_ge_0{suffix}.csv", table1.paper_layout(x_ge_0))
    assert_gains_close(f"mpg_by_seed{suffix}.csv", table1.mpg_by_seed(runs, av_every=25, lane_changes="none"),
                       ["mpg_gain_pct_mean", "mpg_gain_pct_std"])


# ---------------------------------------------------------------------------------------------------------------
# planner_ablation.ipynb


@covers("planner_ablation.csv", "planner_ablation_by_seed.csv")
def test_planner_ablation_from_the_committed_runs():
    a, b = reread("table1_runs.csv"), reread("table1_runs_noplanner.csv")
    table1.check_comparable_runs(a, b)
    assert_gains_close("planner_ablation.csv", table1.planner_ablation(a, b),
                       ["mpg_gain_pct_with_planner", "mpg_gain_pct_without_planner", "difference_pp"])
    assert_gains_close("planner_ablation_by_seed.csv", table1.planner_ablation_by_seed(a, b),
                       ["with_planner_pct", "without_planner_pct", "difference_pp"])


@pytest.fixture(scope="module")
def planner_use_row():
    """``studies.planner_use_runs`` as planner_ablation.ipynb calls it (drive 6, 4 %), restricted to planner seed 0
    fed drive 1's targets: its jobs filtered before they run."""
    run = studies.study_runs

    def only_other_drive(jobs, *args, **kwargs):
        kept = [j for j in jobs if dict(j.tags)["targets"] == "other drive"]
        assert len(kept) == 1
        return run(kept, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(studies, "study_runs", only_other_drive)
        return studies.planner_use_runs({0: model("planner_seed0")}, drives=(6,), av_every=(25,), workers=1,
                                        progress=False)


@covers("planner_use.csv")
def test_planner_use_row(planner_use_row):
    assert planner_use_row["targets_drive"].tolist() == [1]
    assert_rows_match("planner_use.csv", planner_use_row, ["drive_index", "targets", "model_seed", "av_every"])


@covers("planner_use.csv", "table1_runs.csv")
def test_planner_use_own_targets_are_table1s():
    """A planner policy fed its own drive's targets is Table I's run (drive 6, 4 %, no lane changes): the columns
    both tables have agree, seed by seed."""
    use = committed("planner_use.csv")
    use = use[use["targets"] == "drive"]
    t1 = committed("table1_runs.csv")
    t1 = t1[(t1["lane_changes"] == "none") & t1["drive_index"].isin(use["drive_index"])
            & t1["av_every"].isin(use["av_every"])]
    key = ["drive_index", "model_seed", "av_every", "n_steps"]
    merged = use.merge(t1, on=key, how="left", suffixes=("", "_t1"), indicator=True)
    assert len(merged) == len(use) > 0 and (merged["_merge"] == "both").all()
    shared = [c for c in use.columns if c in t1.columns and c not in key]
    assert {"mpg_gain_pct", "system_mpg", "baseline_system_mpg", "throughput_change_pct"} <= set(shared)
    problems = [f"row {dict(r[key])}: {c} {r[c]!r} in planner_use, {r[c + '_t1']!r} in table1_runs"
                for _, r in merged.iterrows() for c in shared if r[c] != r[c + "_t1"]]
    assert not problems, "\n".join(problems)


@pytest.fixture(scope="module")
def ci_pairs():
    """``studies.planner_pair_runs`` as planner_ablation.ipynb calls it (``ci_seeds`` 0-5 of both arms), restricted
    to drive 1 at 4 %."""
    arms = [{s: model(f"{arm}_seed{s}") for s in CI_SEEDS} for arm in ("planner", "noplanner")]
    return studies.planner_pair_runs(*arms, drives=(1,), av_every=(25,), workers=1, progress=False)


@covers("planner_ablation_ci.csv")
def test_planner_ablation_ci_row(ci_pairs):
    assert_rows_match("planner_ablation_ci.csv", studies.planner_ablation_ci(ci_pairs), ["index", "penetration_pct"])


@covers("table1_runs.csv", "table1_runs_noplanner.csv")
def test_ci_pairs_are_table1s_runs(ci_pairs):
    """The pairs' runs are Table I's (drive 1, 4 %, no lane changes): their gains are the committed runs' of the
    seeds those have (planner 0-3, no-planner 0-2)."""
    problems = []
    for arm, suffix in ((True, ""), (False, "_noplanner")):
        t1 = committed(f"table1_runs{suffix}.csv")
        t1 = t1[(t1["drive_index"] == "1") & (t1["av_every"] == "25") & (t1["lane_changes"] == "none")]
        assert len(t1) > 0
        fresh = printed(ci_pairs[ci_pairs["speed_planner"] == arm][["model_seed", "mpg_gain_pct", "system_mpg"]])
        merged = t1.merge(fresh, on="model_seed", suffixes=("", "_pair"))
        assert len(merged) == len(t1)
        problems += [f"table1_runs{suffix} seed {r['model_seed']}: {c} committed {r[c]!r}, the pair run's "
                     f"{r[c + '_pair']!r}" for _, r in merged.iterrows() for c in ("mpg_gain_pct", "system_mpg")
                     if r[c] != r[c + "_pair"]]
    assert not problems, "\n".join(problems)


@covers("planner_ablation_ci.csv")
def test_planner_ablation_ci_formula():
    """Each row's interval, difference and n from ``studies.planner_ablation_ci`` applied to 6 pairs whose
    differences have the row's mean and std and whose with-planner gains have the row's mean (the runs themselves,
    12 per row, are not rerun): the interval is mean ± t_5 s / sqrt(6), and the without-planner mean follows."""
    ci = reread("planner_ablation_ci.csv")
    z = np.array([-1.5, -0.5, 0.0, 0.25, 0.75, 1.0])
    z = (z - z.mean()) / z.std(ddof=1)
    pairs = []
    for _, r in ci.iterrows():
        assert r["n_pairs"] == len(z)
        diff = r["mean_diff_pp"] + r["std_diff_pp"] * z
        with_ = r["mean_with_pct"] + diff - r["mean_diff_pp"]
        k = round(100.0 / r["penetration_pct"])
        for seed, (w, d) in enumerate(zip(with_, diff, strict=True)):
            pairs += [dict(drive_index=int(r["index"]), av_every=k, model_seed=seed, speed_planner=True,
                           mpg_gain_pct=w),
                      dict(drive_index=int(r["index"]), av_every=k, model_seed=seed, speed_planner=False,
                           mpg_gain_pct=w - d)]
    assert_table_close("planner_ablation_ci.csv", studies.planner_ablation_ci(pd.DataFrame(pairs)))


# ---------------------------------------------------------------------------------------------------------------
# eval_drive_choice.ipynb


@pytest.fixture(scope="module")
def left_out_runs():
    """``studies.drive_runs`` as eval_drive_choice.ipynb calls it (planner seeds 0-3 on the left-out drive),
    restricted to 4 %."""
    left_out = studies.candidate_drives().query("role == 'left out'")["drive"].tolist()
    assert len(left_out) == 1
    return studies.drive_runs({s: model(f"planner_seed{s}") for s in SEEDS}, left_out, (25,), workers=1,
                              progress=False)


@covers("eval_drive_candidates.csv")
def test_eval_drive_candidates_rows(left_out_runs):
    """The notebook's table (its code, as it reads the committed ``table1_runs.csv``) from the drive catalogue, the
    evaluation drives' committed runs and the left-out drive's fresh runs at 4 %: every row but the left-out drive
    at 10 %, exactly."""
    candidates = studies.candidate_drives()
    t1 = table1.read_runs(FIGURES / "table1_runs.csv")
    t1 = t1[(t1["lane_changes"] == "none") & t1["model_seed"].isin(SEEDS)]
    runs = pd.concat([t1[["drive", "av_every", "model_seed", "mpg_gain_pct"]],
                      left_out_runs[["drive", "av_every", "model_seed", "mpg_gain_pct"]]], ignore_index=True)
    cells = (runs.groupby(["drive", "av_every"])["mpg_gain_pct"].agg(["mean", "std", "count"])
             .rename(columns={"mean": "mpg_gain_pct_mean", "std": "mpg_gain_pct_std", "count": "n_seeds"})
             .reset_index())
    out = candidates.merge(cells, on="drive")
    out["penetration"] = out["av_every"].map(table1.penetration_label)
    out["paper_mpg_gain_pct"] = [table1.paper_value(int(i), int(k), None) if pd.notna(i) else float("nan")
                                 for i, k in zip(out["drive_index"], out["av_every"], strict=True)]
    out = out.sort_values(["av_every", "waviness_m_s_per_s"]).reset_index(drop=True)
    assert len(out) == 2 * len(candidates) - 1
    assert_rows_match("eval_drive_candidates.csv", out, ["drive", "av_every"])


# ---------------------------------------------------------------------------------------------------------------
# lane_change_seeds.ipynb


@covers("lane_change_seeds.csv", "table1_lc_percentiles.csv")
def test_lane_change_seed_tables_from_the_committed_runs():
    """Both tables from the committed runs; ``paper_percentile`` counts the runs below the paper's value, so a run
    whose printed gain ties with it (within its printing) moves it by half a run: the committed percentile must lie
    between those of the runs with every such gain above and below the paper's."""
    runs = reread("lane_change_seeds_runs.csv")
    assert_gains_close("lane_change_seeds.csv", table1.lane_change_seed_spread(runs, default_lc_seed=0),
                       ["mpg_gain_pct_mean", "std_across_lc_seeds", "std_across_model_seeds", "default_protocol_pct",
                        "mean_minus_default_pp"])
    fresh = table1.lane_change_percentiles(runs)
    paper, gain = runs["paper_mpg_gain_pct"], runs["mpg_gain_pct"]
    tie = (gain - paper).abs() <= 5e-4 * paper.abs()
    low = table1.lane_change_percentiles(runs.assign(mpg_gain_pct=gain.mask(tie, paper + 1e-9)))
    high = table1.lane_change_percentiles(runs.assign(mpg_gain_pct=gain.mask(tie, paper - 1e-9)))
    old = reread("table1_lc_percentiles.csv")["paper_percentile"]
    outside = [i for i in range(len(old)) if not low["paper_percentile"][i] <= old[i] <= high["paper_percentile"][i]]
    assert not outside, (f"table1_lc_percentiles.csv rows {outside}: paper_percentile committed "
                         f"{old[outside].tolist()}, now between {low['paper_percentile'][outside].tolist()} and "
                         f"{high['paper_percentile'][outside].tolist()}")
    assert (low["paper_percentile"] <= fresh["paper_percentile"]).all()
    assert (fresh["paper_percentile"] <= high["paper_percentile"]).all()
    # paper_percentile checked by its bounds; every other column as printed
    assert_gains_close("table1_lc_percentiles.csv", fresh.assign(paper_percentile=old),
                       ["mean_pct", "p05_pct", "p50_pct", "p95_pct"])


# ---------------------------------------------------------------------------------------------------------------
# train.ipynb (nothing trained: the committed models' logs)

SUMMARY_COLUMNS = ["iteration", "timesteps", "wall_s", "reward_per_step", "penalty_energy", "penalty_accel",
                   "penalty_gap_band", "penalty_time_gap", "episode_mpg"]


@pytest.mark.parametrize(("speed_planner", "suffix"), [(True, ""), (False, "_noplanner")])
@covers("training_summary.csv", "training_summary_noplanner.csv")
def test_training_summary_from_the_committed_models(speed_planner, suffix):
    """train.ipynb with its default seeds (the no-planner run: those with a committed model) reuses every
    committed model (its sidecar records the settings and data the notebook would train with) and summarises the
    last row of each ``progress.csv``; the sidecar's ``final`` record is that row."""
    seeds = [s for s in SEEDS if speed_planner or s in NOPLANNER_SEEDS]
    progress = {}
    for s in seeds:
        folder = model_dir(MODELS, s, speed_planner)
        model(folder.name)
        assert model_differences(paper_train_settings(s, speed_planner), folder) == [], (
            f"{folder}: train.ipynb would retrain this model")
        progress[f"seed {s}"] = pd.read_csv(folder / "progress.csv")
        final = read_sidecar(folder / "model.zip")["final"]
        last = progress[f"seed {s}"].iloc[-1]
        assert all(math.isclose(final[c], last[c], rel_tol=1e-9) for c in SUMMARY_COLUMNS), (
            f"{folder}: the sidecar's final record is not the last row of progress.csv")
    last = pd.DataFrame([{"seed": int(k.split()[1]), **df.iloc[-1][SUMMARY_COLUMNS].to_dict()}
                         for k, df in progress.items()])
    assert_table_matches(f"training_summary{suffix}.csv", last)
