"""Spot checks of the fidelity grid (notebooks/fidelity.py), the smoothing tables (notebooks/smoothing.py) and the
SUMO tables (``python -m trafficsmooth.sumo table`` / ``multilane``, read by notebooks/sumo_validation.py).

Rerun with the current code (:func:`trafficsmooth.studies.fidelity.evaluate_models` restricted to one model seed,
one drive, 4 %, no lane changes, with the settings :func:`~trafficsmooth.studies.fidelity.evaluate_grid` gives it):

* ``planner_seed0`` on drive 4: the smoothing notebook's seed 0 and the fidelity grid's ``spawn_authors`` seed 0
  (the same model and evaluation settings): its row of ``fidelity/spawn_authors/runs.csv``, and the RL and all-IDM
  rows of drive 4 at 4 % of ``smoothing_slots.csv`` and ``fidelity/spawn_authors/smoothing.csv``. Drive 4, not 1:
  on drives 1-3 the lag-shifted window is empty and the lagged metrics are blank.
* ``control+noplanner`` and ``spawn_authors+gap_closing_1`` seed 0 on drive 4 (no speed planner; the +1.0 m/s2 gap
  closing), sharing the all-IDM runs of the first: their rows of ``runs.csv`` and ``smoothing.csv``.
* ``authors_itsc_full`` seed 0 on drive 1 (the ITSC IDM set, the authors' start gaps with the baseline started
  where the controlled platoon starts, every follower's acceleration bounded, the authors' reward, failsafe and gap
  closing): its rows of ``runs.csv`` and ``smoothing.csv``.

A smoothing row's window start and lagged span depend on every seed's runs of its drive (the latest moment all
AVs of all of them are controlled; the longest span every run fits), so they are taken from the committed rows; every
other column (the window end included) is fresh. The runs rows and ``smoothing_slots`` are compared to every printed
digit. The caches (printed to 6 digits, the notebooks' tables to 4) lack the lagged columns where they were made
before them (the cache is keyed by models and settings, not by code): their rows are compared on the columns they
have, each number within one unit of its 6th digit: the caches of 15 December (``spawn_authors``,
``control+noplanner``, ``+gap_closing_1``) were made where the RL runs came out some 1e-7 (relative) away from this
host's at the back of the platoon (the library of that commit gives this host's numbers: the machine or its
libraries, not the code), which moves about 1 % of their cells in the 6th digit.

The other cached configurations (``control``, ``spawn_authors+noplanner``, ``+continuing``, ``+reward_authors``,
``+idm_itsc``, ``+idm_paper18``, ``spawn_authors [eval spawn: authors]``, ``[eval idm: paper18]``) are checked for
consistency: ``evaluate_grid`` reads every cache back (its key matches the committed models and the current settings,
so none is re-evaluated), their rows are the whole grid of seeds, drives, penetrations and lane changes with the
evaluation settings the current code picks, their gains follow from their MPGs, and the all-IDM baselines agree
across seeds and across configurations of the same evaluation settings (so those of seven configurations meet the
fresh baseline of drive 4). ``fidelity_grid`` and ``fidelity_cells`` are remade exactly from the caches, as the
notebook remakes them (no simulation); ``fig2_smoothing_table`` from the committed ``smoothing_slots`` (a formula
check: a standard deviation over the seeds within one unit of its inputs' last printed digit); and the committed
``smoothing_slots`` is compared with ``fidelity/spawn_authors/smoothing.csv`` on all its rows (the same runs).

SUMO (skipped when it is not installed): ``sumo_crosscheck`` is rerun on PI, drive 1, 4 % (both engines and their
all-IDM platoons), ``sumo_multilane`` on FS, drive 1, 4 % (and the all-human highway); the summaries' rows of those
(one seed) follow from the fresh rows exactly, and the whole summaries are recomputed from the committed tables
(the engines' difference of mean gains within what gains printed to 4 digits can give). Wall times are not
reproducible and are not compared; the engines' differences at rounding level (< 1e-9: gain difference, largest speed
differences) are compared as such.

Simulations: in the project's simulator 4 RL runs, 2 all-IDM baselines and 4 all-IDM runs of the smoothing metrics
(``evaluate_models`` makes one per call; a third of an RL run each); the cross-check's 2 project and 2 SUMO runs; 2
SUMO highway runs (the dearest: about a third of the file's time).
"""

from __future__ import annotations

import functools
import importlib.util
import json

import numpy as np
import pandas as pd
import pytest

from trafficsmooth.data.drives import eval_drive, load_drive
from trafficsmooth.evaluation.jobs import models_human_accel, models_idm_set
from trafficsmooth.studies import fidelity
from trafficsmooth.studies.grid import load_grid
from trafficsmooth.studies.table1 import RUN_COLUMNS, config_label, paper_value, penetration_label

from .spot import (
    FIGURES,
    REPO,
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

RUN_KEY = ["model_seed", "drive_index", "av_every", "lane_changes"]
SLOT_KEY = ["controller", "model_seed", "av_every", "drive_index", "slot"]
CACHE_FORMAT = "%.6g"  # evaluate_grid writes its caches with this float_format; the notebooks' tables "%.4g"
SEED, AV_EVERY = 0, 25
CONFIGURATIONS = ("control", "control+noplanner", "spawn_authors", "spawn_authors+noplanner", "spawn_authors+idm_itsc",
                  "spawn_authors+reward_authors", "spawn_authors+continuing", "spawn_authors+gap_closing_1",
                  "authors_itsc_full", "spawn_authors+idm_paper18", "spawn_authors__eval_spawn_authors",
                  "spawn_authors__eval_idm_paper18")
"""The folders of figures/fidelity/: the grid's configurations and the evaluation-only variants of the notebook's
``eval_spawn_authors`` and ``eval_idm``."""
NOTEBOOK_VARIANTS = dict(eval_spawn_authors=["spawn_authors"], eval_idm={"spawn_authors": "paper18"})
"""The fidelity notebook's defaults of the evaluation-only variants."""
ROUNDING = 1e-9
"""Below this, a difference between the two engines is their rounding (the same IDM computed in two programs)."""
HAVE_SUMO = importlib.util.find_spec("libsumo") is not None and importlib.util.find_spec("sumo") is not None


def unit(values) -> float:
    """One unit in the last digit of the largest of ``values`` printed to 4 significant digits (0 for all zero)."""
    largest = float(np.nanmax(np.abs(np.asarray(values, dtype=float)))) if len(values) else 0.0
    return 10.0 ** (np.floor(np.log10(largest)) - 3) if largest > 0 else 0.0


def settle(fresh: pd.DataFrame, table: str, key: list[str], columns, accept) -> pd.DataFrame:
    """``fresh`` with the committed value of each of ``columns`` (for the committed row of ``table`` with the same
    ``key``) where ``accept(column, fresh value, committed value, fresh row)``: for a number that cannot be
    reproduced to its printed digits (a wall time; the engines' rounding; a standard deviation of inputs printed to 4
    digits), once it is within what can be asked of it. The other columns are left to the comparison."""
    old = reread(table)
    fresh = fresh.copy()
    for i, row in fresh.iterrows():
        match = old[(old[key] == row[key]).all(axis=1)]
        if len(match) != 1:
            continue  # the comparison names it
        for c in columns:
            if accept(c, row[c], match[c].iloc[0], row):
                fresh.loc[i, c] = match[c].iloc[0]
    return fresh


def assert_rows_close(table: str, fresh: pd.DataFrame, key: list[str], float_format: str) -> None:
    """:func:`assert_rows_match`, each number within 1.5 units of its committed last digit (:func:`close_text`)."""
    old, new = committed(table), printed(fresh, float_format)
    assert list(new.columns) == list(old.columns), f"{table}: columns {list(old.columns)}, now {list(new.columns)}"
    assert not old.duplicated(key).any(), f"{table}: committed rows of the same {key}"
    merged = new.merge(old, on=key, how="left", suffixes=("", "_committed"), indicator=True)
    problems = [f"{table}: no committed row with {dict(row[key])}" for _, row in merged.iterrows()
                if row["_merge"] != "both"]
    problems += [f"{table} row {dict(row[key])}: {c} committed {row[c + '_committed']!r}, now {row[c]!r}"
                 for c in old.columns if c not in key
                 for _, row in merged[(merged["_merge"] == "both") & (merged[c] != merged[c + "_committed"])].iterrows()
                 if not close_text(row[c + "_committed"], row[c], 0.0)]
    assert not problems, "\n".join(problems[:20]) + (f"\n... {len(problems) - 20} more" if len(problems) > 20 else "")


# ---------------------------------------------------------------------------------------------------------------
# Fresh runs


@functools.cache
def grid():
    return load_grid(REPO / "grids" / "fidelity.toml")


@functools.cache
def settings(folder: str) -> dict:
    """What ``evaluate_grid`` evaluates the cached configuration ``folder`` with: its models, the humans' IDM set, the
    start gaps, the followers' acceleration bounds (the notebook's defaults for the evaluation-only variants)."""
    name, _, variant = folder.partition("__")
    models = grid().config(name).finished_models()
    if not models:
        pytest.fail(f"fidelity configuration {name}: no finished model (the cached rows were made with them)")
    idm = NOTEBOOK_VARIANTS["eval_idm"][name] if variant.startswith("eval_idm") else models_idm_set(models)
    spawn = "authors" if variant == "eval_spawn_authors" else fidelity.evaluation_spawn(idm)  # over all six drives
    return dict(models=models, idm=idm, spawn=spawn, human_accel=models_human_accel(models))


def evaluate_row(models: dict, drive: int, idm: str, spawn: str, human_accel: str):
    """:func:`fidelity.evaluate_models` of model seed :data:`SEED` on ``drive`` at 4 % without lane changes: its runs
    row, and the records of its RL run and of the all-IDM run of its smoothing metrics."""
    seen: dict = {}
    simulate, drive_smoothing = fidelity.simulate, fidelity._drive_smoothing

    def keep_idm(*args, **kwargs):
        run = simulate(*args, **kwargs)
        seen["idm"] = run.recorder
        return run

    def keep_rl(drive, drive_index, rl_recs, n_vehicles, kw):
        seen["rl"] = rl_recs[(SEED, AV_EVERY)]
        return drive_smoothing(drive, drive_index, rl_recs, n_vehicles, kw)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(fidelity, "simulate", keep_idm)
        patch.setattr(fidelity, "_drive_smoothing", keep_rl)
        runs, _ = fidelity.evaluate_models({SEED: models[SEED]}, drives=(drive,), av_every=(AV_EVERY,),
                                           lane_changes=(None,), idm=idm, spawn=spawn, human_accel=human_accel,
                                           progress=False)
    return runs, seen["rl"], seen["idm"]


def slot_rows(rec, table: str, drive: int, controller: str, model_seed: int) -> pd.DataFrame:
    """:func:`fidelity.slot_smoothing` of ``rec`` as ``_drive_smoothing`` assigns it, over the committed window of
    ``table``'s rows of ``drive`` at 4 % (its start and lagged span come from every seed's runs: module docstring)."""
    old = reread(table)
    old = old[(old["drive_index"] == drive) & (old["av_every"] == AV_EVERY)]
    start = round(float(old["window_start_s"].iloc[0]) / rec.dt) * rec.dt  # on the record's grid, as computed there
    window = (start, (rec.n - 1) * rec.dt)  # a whole drive: every run ends with it
    span = float(old["span_s"].iloc[0]) if "span_s" in old else None
    frame = fidelity.slot_smoothing(rec, window, None, span)
    return frame.assign(controller=controller, model_seed=model_seed, av_every=AV_EVERY, drive_index=drive,
                        window_start_s=window[0], window_end_s=window[1])


def fresh_run(folder: str, drive: int) -> dict:
    s = settings(folder)
    runs, rl, idm = evaluate_row(s["models"], drive, s["idm"], s["spawn"], s["human_accel"])
    return dict(folder=folder, drive=drive, runs=runs, rl=rl, idm=idm)


@pytest.fixture(scope="module")
def planner():
    """planner_seed0 (the smoothing notebook's seed 0 = the fidelity grid's spawn_authors seed 0), drive 4."""
    run = fresh_run("spawn_authors", 4)
    assert settings("spawn_authors")["models"][SEED].resolve() == (REPO / model("planner_seed0")).resolve()
    return run


@pytest.fixture(scope="module")
def noplanner(planner):
    return fresh_run("control+noplanner", 4)


@pytest.fixture(scope="module")
def gap_closing(planner):
    return fresh_run("spawn_authors+gap_closing_1", 4)


@pytest.fixture(scope="module")
def itsc_full():
    return fresh_run("authors_itsc_full", 1)


FRESH = ("planner", "noplanner", "gap_closing", "itsc_full")


def cache_slot_rows(run: dict) -> pd.DataFrame:
    """The fresh RL and all-IDM rows of a run's ``smoothing.csv``, on the columns the cache has (in its order)."""
    table = f"fidelity/{run['folder']}/smoothing.csv"
    fresh = pd.concat([slot_rows(run["idm"], table, run["drive"], "idm", -1),
                       slot_rows(run["rl"], table, run["drive"], "rl", SEED)], ignore_index=True)
    columns = list(committed(table).columns)
    assert [c for c in fresh.columns if c in columns] == columns, (
        f"{table}: columns the current code does not make, or in another order: {columns} / {list(fresh.columns)}")
    return fresh[columns]


# ---------------------------------------------------------------------------------------------------------------
# The fidelity grid: fresh rows of four configurations


@covers("fidelity/spawn_authors/runs.csv", "fidelity/control+noplanner/runs.csv",
        "fidelity/spawn_authors+gap_closing_1/runs.csv", "fidelity/authors_itsc_full/runs.csv")
@pytest.mark.parametrize("fresh", FRESH)
def test_cached_runs_rows(fresh, request):
    run = request.getfixturevalue(fresh)
    assert_rows_match(f"fidelity/{run['folder']}/runs.csv", run["runs"], RUN_KEY, CACHE_FORMAT)


@covers("fidelity/spawn_authors/smoothing.csv", "fidelity/control+noplanner/smoothing.csv",
        "fidelity/spawn_authors+gap_closing_1/smoothing.csv", "fidelity/authors_itsc_full/smoothing.csv")
@pytest.mark.parametrize("fresh", FRESH)
def test_cached_smoothing_rows(fresh, request):
    run = request.getfixturevalue(fresh)
    table = f"fidelity/{run['folder']}/smoothing.csv"
    av_slots = [int(s) for s in np.flatnonzero(run["rl"].kind[0] == fidelity.AV)]
    old = reread(table)
    start = float(old.loc[old["drive_index"] == run["drive"], "window_start_s"].iloc[0])
    assert fidelity.controlled_since(run["rl"], av_slots) <= start + 1e-9, (
        f"{table}: the fresh run's AVs are not all controlled at the committed window start {start} s")
    assert_rows_close(table, cache_slot_rows(run), SLOT_KEY, CACHE_FORMAT)


# ---------------------------------------------------------------------------------------------------------------
# The smoothing notebook


@covers("smoothing_slots.csv")
def test_smoothing_slots_rows(planner):
    """Drive 4 at 4 %: planner_seed0's slots and the all-IDM platoon's, every column (the lagged ones too)."""
    fresh = pd.concat([slot_rows(planner["idm"], "smoothing_slots.csv", 4, "idm", -1),
                       slot_rows(planner["rl"], "smoothing_slots.csv", 4, "rl", SEED)], ignore_index=True)
    assert fresh["speed_std_lagged_m_s"].notna().all(), "drive 4 should have a lag-shifted window"
    assert_rows_match("smoothing_slots.csv", fresh, SLOT_KEY)


@covers("fig2_smoothing_table.csv")
def test_fig2_smoothing_table_from_the_committed_slots():
    """The notebook's table (drive 6, 4 %) from the committed slots; a standard deviation over the seeds within one
    unit of its inputs' last printed digit (4 digits: 4.815 +- 0.037 moves in the std's third digit)."""
    slots = reread("smoothing_slots.csv")
    table = fidelity.av_table(slots, 6, 25)
    seeds = slots[(slots["drive_index"] == 6) & (slots["av_every"] == 25) & (slots["controller"] == "rl")]

    def within_inputs(column, fresh, old, row) -> bool:
        inputs = seeds.loc[seeds["slot"] == row["slot"], column.removesuffix("_std")]
        return bool(np.isfinite(fresh) and np.isfinite(old) and abs(fresh - old) <= unit(inputs) + 1.5 * unit([old]))

    stds = [c for c in table.columns if c.endswith("_std")]
    assert_table_close("fig2_smoothing_table.csv", settle(table, "fig2_smoothing_table.csv", ["slot"], stds,
                                                          within_inputs))


@covers("smoothing_slots.csv", "fidelity/spawn_authors/smoothing.csv")
def test_smoothing_slots_agree_with_the_spawn_authors_cache():
    """The same models and evaluation settings: every row of the cache (6 digits), printed as the notebook prints, is
    the notebook's (within one unit of its last digit: rounding twice), on the columns the cache has. A cache the code
    has moved away from, or a table of other runs, fails here."""
    cache = printed(reread("fidelity/spawn_authors/smoothing.csv"))
    merged = committed("smoothing_slots.csv").merge(cache, on=SLOT_KEY, how="outer", suffixes=("", "_cache"),
                                                    indicator=True)
    assert (merged["_merge"] == "both").all(), "smoothing_slots and the spawn_authors cache hold other rows"
    problems = [f"{dict(zip(SLOT_KEY, row[SLOT_KEY], strict=True))}: {c} {row[c]!r}, cache {row[c + '_cache']!r}"
                for c in cache.columns if c not in SLOT_KEY
                for _, row in merged[merged[c] != merged[c + "_cache"]].iterrows()
                if not close_text(row[c], row[c + "_cache"], 0.0)]
    assert not problems, "\n".join(problems[:20]) + (f"\n... {len(problems) - 20} more" if len(problems) > 20 else "")


# ---------------------------------------------------------------------------------------------------------------
# The fidelity grid: every cached configuration, without simulation


@pytest.fixture(scope="module")
def from_caches():
    """The notebook's call on the committed caches: every one read back (its key matches the committed models and the
    current settings; a stale key would re-evaluate it, which fails here)."""
    def stale(*args, **kwargs):
        raise AssertionError(f"evaluate_grid would re-evaluate a configuration (models {list(args[0].values())}): "
                             "its cached result.json no longer matches the models or the settings")

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(fidelity, "evaluate_models", stale)
        runs, _, summary = fidelity.evaluate_grid(grid(), FIGURES / "fidelity", progress=False, **NOTEBOOK_VARIANTS)
    return runs, summary


@covers("fidelity_grid.csv")
def test_fidelity_grid_from_the_caches(from_caches):
    assert_table_matches("fidelity_grid.csv", from_caches[1])


@covers("fidelity_cells.csv")
def test_fidelity_cells_from_the_caches(from_caches):
    runs = from_caches[0]
    assert_table_matches("fidelity_cells.csv", pd.concat([fidelity.table1_cells(g).assign(configuration=c)
                                                          for c, g in runs.groupby("configuration", sort=False)]))


def close(a: pd.Series, b: pd.Series, atol: float) -> bool:
    return bool(np.allclose(a.to_numpy(float), b.to_numpy(float), rtol=2e-5, atol=atol, equal_nan=True))


@covers("fidelity/control/runs.csv", "fidelity/control/smoothing.csv", "fidelity/control+noplanner/runs.csv",
        "fidelity/control+noplanner/smoothing.csv", "fidelity/spawn_authors/runs.csv",
        "fidelity/spawn_authors/smoothing.csv", "fidelity/spawn_authors+noplanner/runs.csv",
        "fidelity/spawn_authors+noplanner/smoothing.csv", "fidelity/spawn_authors+idm_itsc/runs.csv",
        "fidelity/spawn_authors+idm_itsc/smoothing.csv", "fidelity/spawn_authors+reward_authors/runs.csv",
        "fidelity/spawn_authors+reward_authors/smoothing.csv", "fidelity/spawn_authors+continuing/runs.csv",
        "fidelity/spawn_authors+continuing/smoothing.csv", "fidelity/spawn_authors+gap_closing_1/runs.csv",
        "fidelity/spawn_authors+gap_closing_1/smoothing.csv", "fidelity/authors_itsc_full/runs.csv",
        "fidelity/authors_itsc_full/smoothing.csv", "fidelity/spawn_authors+idm_paper18/runs.csv",
        "fidelity/spawn_authors+idm_paper18/smoothing.csv", "fidelity/spawn_authors__eval_spawn_authors/runs.csv",
        "fidelity/spawn_authors__eval_spawn_authors/smoothing.csv", "fidelity/spawn_authors__eval_idm_paper18/runs.csv",
        "fidelity/spawn_authors__eval_idm_paper18/smoothing.csv")
@pytest.mark.parametrize("folder", CONFIGURATIONS)
def test_cached_configuration_is_consistent(folder):
    s = settings(folder)
    table = f"fidelity/{folder}/runs.csv"
    runs, text = reread(table), committed(table)
    assert list(runs.columns) == list(RUN_COLUMNS), f"{table}: columns {list(runs.columns)}"
    # every (drive, penetration, lane changes, seed) in evaluate_models' order, with the current evaluation settings
    order = [(i, k, lc, seed) for i in fidelity.TABLE1_INDICES for k in fidelity.TABLE1_AV_EVERY
             for lc in ("none", "paper") for seed in sorted(s["models"])]
    assert list(runs[["drive_index", "av_every", "lane_changes", "model_seed"]].itertuples(index=False, name=None)) \
        == order, f"{table}: not the rows of every seed, drive, penetration and lane-change set"
    drives = {i: load_drive(eval_drive(i)) for i in fidelity.TABLE1_INDICES}
    expected = printed(pd.DataFrame({
        "drive": [drives[i].name for i, *_ in order], "n_steps": [drives[i].n_steps - 1 for i, *_ in order],
        "penetration": [penetration_label(k) for _, k, _, _ in order],
        "config": [config_label(k, None if lc == "none" else lc) for _, k, lc, _ in order],
        "paper_mpg_gain_pct": [paper_value(i, k, None if lc == "none" else lc) for i, k, lc, _ in order],
        "idm": s["idm"], "spawn": s["spawn"], "lc_seed": 0}), CACHE_FORMAT)
    for c in expected.columns:
        assert (expected[c] == text[c]).all(), f"{table}: column {c} is not what evaluate_models writes now"
    # the gains follow from the MPGs (each printed to 6 digits)
    for gain, mpg, base in (("mpg_gain_pct", "system_mpg", "baseline_system_mpg"),
                            ("mpg_gain_pct_x_ge_0", "system_mpg_x_ge_0", "baseline_system_mpg_x_ge_0")):
        assert close(runs[gain], 100 * (runs[mpg] / runs[base] - 1), 2e-3), f"{table}: {gain}"
    assert runs["mpg_gain_pct_paper"].equals(runs["mpg_gain_pct"]), f"{table}: mpg_gain_pct_paper"
    # one all-IDM baseline per drive, penetration and lane-change set, whatever the model
    base = runs.groupby(["drive_index", "av_every", "lane_changes"])[
        ["baseline_system_mpg", "baseline_system_mpg_x_ge_0", "baseline_collisions"]].nunique()
    assert (base == 1).all().all(), f"{table}: baselines that differ between seeds"

    table = f"fidelity/{folder}/smoothing.csv"
    smoothing = reread(table)
    basic = ["slot", "kind", "av_number", *fidelity.SMOOTHING_METRICS]
    tail = ["controller", "model_seed", "av_every", "drive_index", "window_start_s", "window_end_s"]
    assert list(smoothing.columns) in ([*basic, *fidelity.LAGGED_COLUMNS, *tail], [*basic, *tail]), (
        f"{table}: columns {list(smoothing.columns)}")
    # per drive: the all-IDM run (at both penetrations) and every seed's at both, slots 0..200 each, one window
    runs_of = sorted([("idm", -1, k) for k in fidelity.TABLE1_AV_EVERY]
                     + [("rl", seed, k) for k in fidelity.TABLE1_AV_EVERY for seed in s["models"]])
    groups = smoothing.groupby(["drive_index", "controller", "model_seed", "av_every"], sort=True)
    assert list(groups.groups) == [(i, *r) for i in fidelity.TABLE1_INDICES for r in runs_of], (
        f"{table}: not the all-IDM and every seed's runs at both penetrations on every drive")
    assert (groups.cumcount() == smoothing["slot"]).all() and (groups.size() == 201).all(), f"{table}: slots"
    windows = smoothing.groupby("drive_index")[["window_start_s", "window_end_s"]].nunique()
    assert (windows == 1).all().all(), f"{table}: a drive whose rows have other windows"
    ends = smoothing.groupby("drive_index")["window_end_s"].first()
    assert np.allclose(ends, [(drives[i].n_steps - 1) * 0.1 for i in ends.index]), f"{table}: window ends"
    # kinds: the leader, an AV every av_every followers of the RL runs (numbered), the humans
    av = (smoothing["controller"] == "rl") & (smoothing["slot"] > 0) & ((smoothing["slot"] - 1)
                                                                         % smoothing["av_every"] == 0)
    kind = np.where(smoothing["slot"] == 0, "leader", np.where(av, "av", "human"))
    assert (smoothing["kind"] == kind).all(), f"{table}: kinds that are not those of the platoon"
    assert (smoothing["av_number"] == av.groupby([smoothing[c] for c in groups.keys]).cumsum() * av).all(), (
        f"{table}: AV numbers")
    idm = [smoothing[(smoothing["controller"] == "idm") & (smoothing["av_every"] == k)].drop(columns="av_every")
           .reset_index(drop=True) for k in fidelity.TABLE1_AV_EVERY]
    assert idm[0].equals(idm[1]), f"{table}: the all-IDM rows differ between the penetrations"


@covers("fidelity/control/runs.csv", "fidelity/spawn_authors+noplanner/runs.csv",
        "fidelity/spawn_authors+continuing/runs.csv", "fidelity/spawn_authors+reward_authors/runs.csv",
        "fidelity/spawn_authors+idm_paper18/runs.csv", "fidelity/spawn_authors__eval_idm_paper18/runs.csv")
def test_baselines_agree_between_configurations():
    """Configurations evaluated with the same humans, start gaps and bounds have the same all-IDM baselines (so the
    fresh baseline of drive 4 of the runs above checks those of the seven configurations of the default settings)."""
    groups: dict[tuple, list[str]] = {}
    for folder in CONFIGURATIONS:
        s = settings(folder)
        groups.setdefault((s["idm"], s["spawn"], s["human_accel"]), []).append(folder)
    assert len(groups[("authors", "equilibrium", "none")]) == 7, groups
    columns = ["drive_index", "av_every", "lane_changes", "baseline_system_mpg", "baseline_system_mpg_x_ge_0",
               "baseline_collisions"]
    for key, folders in groups.items():
        tables = [committed(f"fidelity/{f}/runs.csv")[columns].drop_duplicates().reset_index(drop=True)
                  for f in folders]
        for folder, table in zip(folders[1:], tables[1:], strict=True):
            assert table.equals(tables[0]), f"{folder}: other all-IDM baselines than {folders[0]} ({key})"


# ---------------------------------------------------------------------------------------------------------------
# SUMO


def _parameters(table: str) -> dict:
    return json.loads((FIGURES / table).with_suffix(".json").read_text())["parameters"]


def wall_time(column, fresh, old, row) -> bool:
    return True  # a wall time: not reproducible, taken as committed


def rounding(column, fresh, old, row) -> bool:
    return abs(fresh) < ROUNDING and abs(old) < ROUNDING


def assert_made_with_the_defaults(table: str, default: dict) -> None:
    """The committed table was made with the defaults of its spec (but for what the spot check restricts)."""
    there = _parameters(table)
    assert {k: v for k, v in default.items() if k not in SUMO_RESTRICTED} == \
        {k: v for k, v in there.items() if k not in SUMO_RESTRICTED}, f"{table}: made with other settings {there}"


CROSSCHECK_KEY = ["index", "controller", "seed", "av_every"]
SUMMARY_KEY = ["index", "controller", "penetration_pct"]
SUMO_RESTRICTED = ("drives", "av_every", "seeds", "classic", "models_dir")
"""Parameters of a SUMO table the spot check restricts (or that name a folder); the others must be the table's."""


@pytest.fixture(scope="module")
def crosscheck() -> pd.DataFrame:
    if not HAVE_SUMO:
        pytest.skip("SUMO is not installed (pip install -e .[sumo])")
    from trafficsmooth.sumo.runner import run_sumo_jobs
    from trafficsmooth.sumo.table import TABLE_COLUMNS, TableSpec, crosscheck_rows, drive_jobs

    spec = TableSpec(drives=(1,), av_every=(AV_EVERY,), seeds=(SEED,), classic=("pi",))
    jobs = drive_jobs(spec, 1)
    jobs = jobs[:2] + [j for j in jobs[2:] if j.controller == "pi"]  # the two baselines, then PI in both engines
    return pd.DataFrame(crosscheck_rows(spec, 1, list(run_sumo_jobs(jobs))), columns=list(TABLE_COLUMNS))


@covers("sumo_crosscheck.csv")
def test_sumo_crosscheck_row(crosscheck):
    from trafficsmooth.sumo.table import TableSpec

    assert_made_with_the_defaults("sumo_crosscheck.csv", TableSpec().record())
    rows = settle(crosscheck, "sumo_crosscheck.csv", CROSSCHECK_KEY, ["project_wall_s", "sumo_wall_s"], wall_time)
    rows = settle(rows, "sumo_crosscheck.csv", CROSSCHECK_KEY, ["gain_diff_pp", "max_dv_avs", "max_dv_humans"],
                  rounding)
    assert_rows_match("sumo_crosscheck.csv", rows, CROSSCHECK_KEY)


@covers("sumo_crosscheck_summary.csv")
def test_sumo_crosscheck_summary(crosscheck):
    """The row of PI, drive 1, 4 % from the fresh row (one seed: exact); the whole summary from the committed table,
    its difference of the engines' mean gains within what gains printed to 4 digits can give."""
    from trafficsmooth.sumo.table import summary

    table = "sumo_crosscheck_summary.csv"
    assert_rows_match(table, settle(summary(crosscheck), table, SUMMARY_KEY, ["gain_diff_pp"], rounding), SUMMARY_KEY)
    runs = reread("sumo_crosscheck.csv")

    def within_inputs(column, fresh, old, row) -> bool:
        group = runs[(runs[SUMMARY_KEY] == row[SUMMARY_KEY]).all(axis=1)]
        inputs = group[["project_mpg_gain_pct", "sumo_mpg_gain_pct"]].to_numpy().ravel()
        return abs(fresh - old) <= unit(inputs) + 1.5 * unit([old])

    assert_table_close(table, settle(summary(runs), table, SUMMARY_KEY, ["gain_diff_pp"], within_inputs))


@pytest.fixture(scope="module")
def multilane() -> pd.DataFrame:
    if not HAVE_SUMO:
        pytest.skip("SUMO is not installed (pip install -e .[sumo])")
    from trafficsmooth.sumo.multilane import (
        MULTILANE_COLUMNS,
        MultilaneSpec,
        drive_jobs,
        in_processes,
        multilane_rows,
        run_scored,
    )

    spec = MultilaneSpec(drives=(1,), av_every=(AV_EVERY,), seeds=(SEED,), classic=("fs",))
    jobs = [j for j in drive_jobs(spec, 1) if j.controller != "rl"]  # the all-human highway, then FS
    return pd.DataFrame(multilane_rows(1, jobs, list(in_processes(run_scored, jobs))), columns=list(MULTILANE_COLUMNS))


@covers("sumo_multilane.csv")
def test_sumo_multilane_row(multilane):
    from trafficsmooth.sumo.multilane import MultilaneSpec

    assert_made_with_the_defaults("sumo_multilane.csv", MultilaneSpec().record())
    assert_rows_match("sumo_multilane.csv", settle(multilane, "sumo_multilane.csv", CROSSCHECK_KEY, ["wall_s"],
                                                   wall_time), CROSSCHECK_KEY)


@covers("sumo_multilane_summary.csv")
def test_sumo_multilane_summary(multilane):
    """The row of FS, drive 1, 4 % from the fresh row (one seed: exact); the whole summary from the committed table."""
    from trafficsmooth.sumo.multilane import multilane_summary

    assert_rows_match("sumo_multilane_summary.csv", multilane_summary(multilane), SUMMARY_KEY)
    assert_table_close("sumo_multilane_summary.csv", multilane_summary(reread("sumo_multilane.csv")))
