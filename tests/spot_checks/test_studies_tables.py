"""Spot checks of the studies' tables (penetration sweep, gap-threshold sweep, generalisation, data overview,
synthetic INRIX, lane-change coefficients).

Rows rerun with the current code (exact, to every printed digit):

* ``penetration_sweep_runs``: evaluation drive 1 at 4 % (``target_pct`` 4), the RL seed-0 policy and FS;
* ``gap_threshold_runs``: drive 1 at 4 %, the seed-0 policy under h_max = max(60 m, 3 s v);
* ``gap_threshold_retrained``: drive 1 at 4 %, the policy retrained for (60 m, 3 s) (``g60_tau3``, seed 0) under
  its own threshold (the committed grid file restricted to that configuration);
* ``generalisation_runs`` / ``generalisation_runs_noplanner``: the shortest drive of the study (west,
  2021-04-27 ..._1_3558, 3,557 steps, synthetic INRIX), the seed-0 policy with / without the speed planner;
* ``drive_catalogue``: the whole table (no simulation: the catalogue of the west drives);
* ``synthetic_inrix_rmse``: its first drive's row (``evaluate_drive`` of scripts/validate_synthetic_inrix.py); the
  pooled row needs every drive and is not rerun.

Tables derived without simulation, recomputed from the committed tables they are made of (formula checks,
:func:`assert_table_close`): ``penetration_sweep_summary``, ``gap_threshold_summary`` (:func:`summarize_penetration`,
:func:`summarize_thresholds`, which the notebooks call), ``generalisation_weakest`` and
``generalisation_weakest_noplanner`` (:func:`weakest_drives`).

``lane_change_coefficients``: the calibration over every east drive is too long for a spot check (~35 s), so the
table is rebuilt by :func:`report.coefficient_table` from the committed ``data/lane_change_calibrated.json`` (the
point estimates the simulator reads, the bootstrap interval ends it stores) and the authors' coefficients, and
compared exactly: the table says what the committed coefficients are.

Simulations: 8, about 7 of drive 1's length (drive 1: the all-IDM baseline, RL and FS at 4 %, RL under (60 m, 3 s),
the retrained policy; the shortest drive, 0.72 of drive 1's length: its baseline, the two policies).
"""

from __future__ import annotations

import importlib.util
import json

import pandas as pd
import pytest

from trafficsmooth.data.drives import catalogue
from trafficsmooth.sim.lanes import PARAM_FILES, load_lane_change_params
from trafficsmooth.studies import studies

from .spot import REPO, assert_rows_match, assert_table_close, assert_table_matches, covers, model, reread

DRIVE = 1
"""The evaluation drive of the sweeps' rows (4,926 steps)."""
AV_EVERY = 25
SHORTEST = "2021-04-27-21-37-32_2T3MWRFVXLW056972_masterArray_1_3558"
"""The shortest drive of the generalisation study (3,557 steps; no real INRIX)."""
THRESHOLD = (60.0, 3.0)
RETRAINED = "g60_tau3"
"""The configuration of grids/gap_threshold.toml trained for :data:`THRESHOLD`."""

RUN_KEY = ["drive_index", "controller", "model_seed", "av_every"]


# ---------------------------------------------------------------------------------------------------------------
# Penetration sweep


@pytest.fixture(scope="module")
def penetration():
    return studies.penetration_runs({0: model("planner_seed0")}, [4], [DRIVE], ["fs"], progress=False)


@covers("penetration_sweep_runs.csv")
def test_penetration_runs_rows(penetration):
    assert list(penetration["controller"]) == ["rl", "fs"]
    assert_rows_match("penetration_sweep_runs.csv", penetration, [*RUN_KEY, "target_pct"])


@covers("penetration_sweep_summary.csv")
def test_penetration_summary_from_the_committed_runs():
    summary = studies.summarize_penetration(reread("penetration_sweep_runs.csv"))
    assert_table_close("penetration_sweep_summary.csv", summary)


# ---------------------------------------------------------------------------------------------------------------
# Gap-closing threshold sweep


@pytest.fixture(scope="module")
def threshold():
    return studies.gap_threshold_runs({0: model("planner_seed0")}, [THRESHOLD], [DRIVE], AV_EVERY, progress=False)


@covers("gap_threshold_runs.csv")
def test_gap_threshold_runs_row(threshold):
    assert (threshold["gap_closing_min_m"].iloc[0], threshold["gap_closing_time_s"].iloc[0]) == THRESHOLD
    assert_rows_match("gap_threshold_runs.csv", threshold, [*RUN_KEY, "gap_closing_min_m", "gap_closing_time_s"])


@covers("gap_threshold_summary.csv")
def test_gap_threshold_summary_from_the_committed_runs():
    assert_table_close("gap_threshold_summary.csv", studies.summarize_thresholds(reread("gap_threshold_runs.csv")))


@pytest.fixture(scope="module")
def retrained(tmp_path_factory):
    """The notebook's grid file (grids/gap_threshold.toml) with only the :data:`RETRAINED` configuration."""
    header, *blocks = (REPO / "grids" / "gap_threshold.toml").read_text().split("[[config]]")
    mine = [b for b in blocks if f'name = "{RETRAINED}"' in b]
    assert len(mine) == 1, f"grids/gap_threshold.toml has no single configuration {RETRAINED}"
    grid = tmp_path_factory.mktemp("grid") / "gap_threshold.toml"
    grid.write_text(header + "[[config]]" + mine[0])
    return studies.retrained_threshold_runs(grid, [DRIVE], AV_EVERY, progress=False)


@covers("gap_threshold_retrained.csv")
def test_gap_threshold_retrained_row(retrained):
    assert len(retrained) == 1, f"the {RETRAINED} policy is not finished (models/gap_threshold/{RETRAINED}/seed0)"
    assert (retrained["gap_closing_min_m"].iloc[0], retrained["gap_closing_time_s"].iloc[0]) == THRESHOLD
    assert_rows_match("gap_threshold_retrained.csv", retrained, [*RUN_KEY, "trained_for"])


# ---------------------------------------------------------------------------------------------------------------
# Generalisation


@pytest.fixture(scope="module")
def shortest_drive():
    """Its row of the notebook's drive table (that of the west drives only: a drive's row is its own)."""
    drives = studies.generalisation_drives(["west"])
    return drives[drives["drive"] == SHORTEST].reset_index(drop=True)


@pytest.mark.parametrize("table, tag", [("generalisation_runs.csv", "planner_seed0"),
                                        ("generalisation_runs_noplanner.csv", "noplanner_seed0")])
@covers("generalisation_runs.csv", "generalisation_runs_noplanner.csv")
def test_generalisation_runs_row(shortest_drive, table, tag):
    assert len(shortest_drive) == 1, f"{SHORTEST} is not a drive of the generalisation study"
    runs = studies.generalisation_runs({0: model(tag)}, shortest_drive, AV_EVERY, progress=False)
    assert_rows_match(table, runs, ["drive", "controller", "model_seed", "av_every"])


@pytest.mark.parametrize("suffix", ["", "_noplanner"])
@covers("generalisation_weakest.csv", "generalisation_weakest_noplanner.csv")
def test_generalisation_weakest_from_the_committed_runs(suffix):
    weakest = studies.weakest_drives(reread(f"generalisation_runs{suffix}.csv"))
    assert_table_close(f"generalisation_weakest{suffix}.csv", weakest)


# ---------------------------------------------------------------------------------------------------------------
# Data: the drive catalogue, synthetic INRIX


@covers("drive_catalogue.csv")
def test_drive_catalogue():
    assert_table_matches("drive_catalogue.csv", catalogue("west"))


def validate_synthetic_inrix():
    spec = importlib.util.spec_from_file_location("validate_synthetic_inrix",
                                                  REPO / "scripts" / "validate_synthetic_inrix.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


@covers("synthetic_inrix_rmse.csv")
def test_synthetic_inrix_rmse_first_row():
    from trafficsmooth.data.synthetic_inrix import SyntheticParams

    script = validate_synthetic_inrix()
    first = script.inrix_drives()[0]
    row, _ = script.evaluate_drive(first, 0, SyntheticParams())  # the script's default seed and parameters
    assert_rows_match("synthetic_inrix_rmse.csv", pd.DataFrame([row]), ["drive"])


# ---------------------------------------------------------------------------------------------------------------
# Lane-change coefficients


def calibration_of(doc: dict):
    """The fits of the calibrated document ``doc`` (``data/lane_change_calibrated.json``) as a
    :class:`~trafficsmooth.studies.lane_calibration.calibration.Calibration` (no detections: only its fits)."""
    from trafficsmooth.studies.lane_calibration.calibration import Calibration
    from trafficsmooth.studies.lane_calibration.fits import ClippedNormalFit, PiecewiseFit, PolyFit
    from trafficsmooth.studies.lane_calibration.radar import DEFAULT_DETECTOR

    params = load_lane_change_params("calibrated")  # the coefficients as the simulator reads them

    def poly(coeffs, part: dict, x_range: str) -> PolyFit:
        return PolyFit(tuple(coeffs), float("nan"), part["events"], part["exposure_steps"], tuple(part[x_range]))

    low, high = doc["cut_in"]["pieces"]
    cut_in = PiecewiseFit(params.in_breaks[0], poly(params.in_coeffs[0], low, "h_range_m"),
                          poly(params.in_coeffs[1], high, "h_range_m"),
                          pd.DataFrame(doc["cut_in"]["breakpoint_scan"]), doc["cut_in"]["breakpoint_method"])
    cut_out = poly(params.out_coeffs, doc["cut_out"], "v_lead_range_m_s")
    ratio = doc["inserted_vehicle"]["gap_ratio"]
    gap_ratio = ClippedNormalFit(params.ratio_mean, params.ratio_std, *ratio["clip"], ratio["n"])
    return Calibration("east", DEFAULT_DETECTOR, [], cut_in, cut_out, gap_ratio)


def bootstrap_of(doc: dict) -> pd.DataFrame:
    """Draws whose 2.5 and 97.5 percentiles are the stored interval ends of ``doc["bootstrap_95ci"]``: 21 at the
    low end, 20 at the high end (41 draws: the percentiles fall on draws 1 and 39, each between equal draws)."""
    return pd.DataFrame({k: [lo] * 21 + [hi] * 20 for k, (lo, hi) in doc["bootstrap_95ci"].items()})


@covers("lane_change_coefficients.csv")
def test_lane_change_coefficients_from_the_committed_calibration():
    from trafficsmooth.studies.lane_calibration import report

    doc = json.loads(PARAM_FILES["calibrated"].read_text())
    assert doc["bootstrap_draws"] > 0 and doc["bootstrap_95ci"], "the committed calibration has no bootstrap"
    table = report.coefficient_table(calibration_of(doc), load_lane_change_params("paper"), bootstrap_of(doc))
    assert_table_matches("lane_change_coefficients.csv", table)
