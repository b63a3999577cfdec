"""Tests of the lane-change detector and fits (trafficsmooth.studies.lane_calibration) on synthetic data."""

from __future__ import annotations

import os
import re

import numpy as np
import pandas as pd
import pytest

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import DT, DriveFormatError
from trafficsmooth.sim.lanes import PARAM_FILES, load_lane_change_params, p_cut_in, p_cut_out
from trafficsmooth.studies.lane_calibration import (
    EVENT_COLUMNS,
    NO_TARGET_GAP,
    Detection,
    DetectorConfig,
    RadarSeries,
    bin_rates,
    calibrate,
    detect_lane_changes,
    fit_clipped_normal,
    fit_piecewise_cut_in,
    fit_poly_rate,
    poisson_interval,
    read_radar,
    wilson_interval,
)

N_ROWS = 3000
FIT_RTOL = 0.15
"""Relative tolerance of a fitted curve inside the data (about 3 standard errors with ~1000 events)."""
CUT_IN_ROW, CUT_OUT_ROW, DROPOUT_ROW, SPURIOUS_ROW, HOLD_ROW = 800, 1800, 1300, 2400, 500


def synthetic_series(seed: int = 0) -> RadarSeries:
    """Smooth following at ~25 m/s with one cut-in, one cut-out and three radar artefacts.

    * cut-in at row 800: gap 40 m -> 18 m over 2 interpolated rows (new leader 0.1 m/s faster);
    * cut-out at row 1800: gap +25 m over 3 rows (the new leader 0.2 m/s slower);
    * dropout at row 1300: 6 rows of "no target" (252 m), then the same track again;
    * spurious target at row 2400: the gap drops 15 m for 6 rows, then returns to the same track;
    * a hold at row 500: the radar repeats its value for 8 rows, then catches up.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(N_ROWS) * DT
    v_ego = 25.0 + 1.5 * np.sin(2 * np.pi * t / 40.0)
    v_lead = 25.0 + 1.5 * np.sin(2 * np.pi * (t - 1.5) / 40.0)
    v_lead[CUT_IN_ROW + 1:] += 0.1
    v_lead[CUT_OUT_ROW + 1:] -= 0.2
    rel_v = v_lead - v_ego
    gap = 40.0 + np.concatenate([[0.0], np.cumsum(0.5 * (rel_v[1:] + rel_v[:-1]) * DT)])
    track = np.full(N_ROWS, 390.0)
    lateral = rng.normal(0.0, 0.1, N_ROWS)
    # cut-in: a 22 m drop spread over 2 rows by the publisher's interpolation
    gap[CUT_IN_ROW + 1] -= 11.0
    gap[CUT_IN_ROW + 2:] -= 22.0
    track[CUT_IN_ROW + 1], track[CUT_IN_ROW + 2:] = 390.5, 391.0
    lateral[CUT_IN_ROW + 1:CUT_IN_ROW + 20] += np.linspace(1.5, 0.2, 19)
    # cut-out: a 25 m rise over 3 rows
    gap[CUT_OUT_ROW + 1:CUT_OUT_ROW + 3] += np.array([8.0, 16.0])
    gap[CUT_OUT_ROW + 3:] += 25.0
    track[CUT_OUT_ROW + 1:CUT_OUT_ROW + 3], track[CUT_OUT_ROW + 3:] = 391.5, 392.0
    gap += rng.normal(0.0, 0.02, N_ROWS)
    # artefacts that are not lane changes
    gap[DROPOUT_ROW:DROPOUT_ROW + 6] = NO_TARGET_GAP
    gap[SPURIOUS_ROW:SPURIOUS_ROW + 6] -= 15.0
    gap[HOLD_ROW:HOLD_ROW + 8] = gap[HOLD_ROW - 1]
    return RadarSeries("synthetic", gap, rel_v, v_ego, track, lateral, np.ones(N_ROWS, dtype=bool))


def test_detector_finds_cut_in_and_cut_out_only():
    det = detect_lane_changes(synthetic_series())
    ev = det.events
    assert list(ev["kind"]) == ["in", "out"], det.candidates[["kind", "row_before", "jump", "reason"]]
    cut_in, cut_out = ev.iloc[0], ev.iloc[1]
    assert cut_in["row_before"] == CUT_IN_ROW and cut_in["row_after"] == CUT_IN_ROW + 2
    assert cut_in["jump"] == pytest.approx(-22.0, abs=0.3)
    assert cut_in["ratio"] == pytest.approx(cut_in["gap_after"] / cut_in["gap_before"])
    assert bool(cut_in["track_changed"])
    assert cut_in["track_before"] == 390.0 and cut_in["track_after"] == 391.0
    assert cut_out["row_before"] == CUT_OUT_ROW and cut_out["jump"] == pytest.approx(25.0, abs=0.3)
    v_lead_true = 25.0 + 1.5 * np.sin(2 * np.pi * (CUT_IN_ROW * DT - 1.5) / 40)
    assert cut_in["v_lead_before"] == pytest.approx(v_lead_true, abs=0.05)
    # the spurious target was seen as a pair of transitions that undo each other
    spurious = det.candidates[(det.candidates["row_before"] >= SPURIOUS_ROW - 2)
                              & (det.candidates["row_before"] <= SPURIOUS_ROW + 8)]
    assert len(spurious) == 2 and spurious["reason"].str.startswith("dropout").all()
    # exposure: every row but those near the dropout, the transitions and the ends
    assert 0.9 * N_ROWS < det.n_exposure < N_ROWS


def test_detector_respects_validity_and_persistence():
    s = synthetic_series()
    s.valid[CUT_IN_ROW + 5] = False  # an invalid row right after the cut-in: not persistent-checkable
    det = detect_lane_changes(s)
    assert list(det.events["kind"]) == ["out"]
    # a bigger threshold than either jump: nothing
    assert len(detect_lane_changes(synthetic_series(), DetectorConfig(jump_min=30.0)).events) == 0
    # a series without relative velocity is skipped with a reason
    no_rv = synthetic_series()
    no_rv.rel_v[:] = np.nan
    det = detect_lane_changes(no_rv)
    assert det.skipped == "no RelativeVelocity values" and det.n_exposure == 0
    with pytest.raises(ValueError, match=re.escape("DetectorConfig.jump_min")):
        DetectorConfig(jump_min=0.0)


def test_read_radar_errors(tmp_path):
    f = tmp_path / "trajectory.csv"
    f.write_text("Time,Velocity,SpaceGap,RelativeVelocity,TrackID,LateralDistance,ValidPt\n"
                 "0.0,90,30,0,1,0,True\n0.1,90,30,0,1,0,maybe\n")
    with pytest.raises(DriveFormatError, match=r"trajectory.csv: column 'ValidPt', row 1 \(line 3\)"):
        read_radar(f)
    f.write_text("Time,Velocity,SpaceGap,RelativeVelocity,TrackID,LateralDistance,ValidPt\n"
                 "0.0,90,30,0,1,0,True\n0.1,90,30,0,1,0,False\n")
    s = read_radar(f)
    assert list(s.valid) == [True, False] and s.v_ego[0] == pytest.approx(25.0)


# ---------------------------------------------------------------------------------------- rates and CIs
def test_wilson_and_poisson_intervals():
    lo, hi = wilson_interval(np.array([0, 5, 10]), np.array([10, 10, 10]))
    np.testing.assert_allclose(lo, [0.0, 0.236593, 0.722467], atol=1e-5)
    np.testing.assert_allclose(hi, [0.277533, 0.763407, 1.0], atol=1e-5)
    lo, hi = poisson_interval(np.array([0, 10]), np.array([100.0, 100.0]))
    np.testing.assert_allclose(lo, [0.0, 0.0479539], atol=1e-6)
    np.testing.assert_allclose(hi, [0.0368888, 0.183904], atol=1e-6)


def test_bin_rates_known_counts():
    exposure = np.concatenate([np.full(100, 5.0), np.full(300, 15.0), np.full(50, 25.0), [99.0]])
    events = np.array([5.0, 5.0, 15.0, 15.0, 15.0, 16.0, 99.0])
    tab = bin_rates(events, exposure, [0, 10, 20, 30])
    assert list(tab["exposure"]) == [100, 300, 50] and list(tab["events"]) == [2, 4, 0]
    np.testing.assert_allclose(tab["rate"], [0.02, 4 / 300, 0.0])
    np.testing.assert_allclose(tab["x_mean"], [5.0, 15.0, 25.0])
    lo, hi = wilson_interval(np.array([2, 4, 0]), np.array([100, 300, 50]))
    np.testing.assert_allclose(tab["ci_lo"], lo)
    np.testing.assert_allclose(tab["ci_hi"], hi)


# ------------------------------------------------------------------------------------------------- fits
def _bernoulli(p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return rng.random(p.shape) < p


def test_poly_fit_recovers_known_coefficients():
    rng = np.random.default_rng(1)
    true = (2e-4, 8e-6, 6e-8)
    x = rng.uniform(5.0, 120.0, 3_000_000)
    p = true[0] + true[1] * x + true[2] * x * x
    hits = _bernoulli(p, rng)
    fit = fit_poly_rate(x[hits], x)
    grid = np.array([20.0, 40.0, 80.0, 110.0])
    expected = true[0] + true[1] * grid + true[2] * grid**2
    np.testing.assert_allclose(fit(grid), expected, rtol=FIT_RTOL)
    np.testing.assert_allclose(fit.coeffs, true, rtol=0.6)  # coefficients correlate; the curve is tight
    assert fit.n_events == hits.sum() and fit.exposure == x.size


def test_piecewise_fit_recovers_breakpoint_and_pieces():
    rng = np.random.default_rng(2)
    n = 2_000_000
    h = rng.uniform(5.0, 100.0, n)
    v = rng.uniform(5.0, 35.0, n)
    low = (1e-4, 2e-5, 0.0)  # v <= 20
    high = (5e-4, -2e-6, 1e-7)
    p = np.where(v <= 20.0, low[0] + low[1] * h + low[2] * h * h, high[0] + high[1] * h + high[2] * h * h)
    hits = _bernoulli(p, rng)
    fit = fit_piecewise_cut_in(h[hits], v[hits], h, v, candidates=np.arange(12.0, 29.0, 2.0))
    assert fit.breakpoint == 20.0
    grid = np.array([25.0, 50.0, 85.0])
    np.testing.assert_allclose(fit.low(grid), low[0] + low[1] * grid, rtol=FIT_RTOL)
    np.testing.assert_allclose(fit.high(grid), high[0] + high[1] * grid + high[2] * grid**2, rtol=FIT_RTOL)


def test_clipped_normal_fit():
    rng = np.random.default_rng(3)
    x = np.clip(rng.normal(0.439, 0.2175, 20000), 0.0, 1.0)
    assert (x == 0).sum() > 100  # censoring matters here
    fit = fit_clipped_normal(x)
    assert fit.mean == pytest.approx(0.439, abs=0.006) and fit.std == pytest.approx(0.2175, abs=0.006)
    with pytest.raises(ValueError, match="at least 2"):
        fit_clipped_normal([0.5])


def test_calibrated_file_reads_like_the_papers():
    if not PARAM_FILES["calibrated"].is_file():
        pytest.skip("data/lane_change_calibrated.json not produced yet (run the calibration notebook)")
    ours = load_lane_change_params("calibrated")
    assert len(ours.in_coeffs) == 2 and 0.0 < ours.ratio_mean < 1.0
    h, v = np.array([20.0, 50.0, 80.0]), np.array([15.0, 25.0, 30.0])
    assert np.all((p_cut_in(h, v, ours) >= 0) & (p_cut_in(h, v, ours) < 0.01))
    assert np.all((p_cut_out(v, ours) >= 0) & (p_cut_out(v, ours) < 0.01))


def _synthetic_detections(n_drives: int = 10, steps: int = 80_000, seed: int = 4) -> list:
    """Detections of drives whose events follow a known piecewise model (breakpoint 22 m/s)."""
    rng = np.random.default_rng(seed)
    cols = {c: [] for c in EVENT_COLUMNS}
    dets = []
    for i in range(n_drives):
        h = rng.uniform(10.0, 110.0, steps)
        v = rng.uniform(5.0, 35.0, steps)
        p_in = np.where(v <= 22.0, 2e-4 + 1e-5 * h, 1e-4 + 4e-6 * h)
        p_out = 1e-4 + 1e-5 * v
        hit_in, hit_out = rng.random(steps) < p_in, rng.random(steps) < p_out
        rows = []
        for kind, hit in (("in", hit_in), ("out", hit_out)):
            k = np.flatnonzero(hit)
            ratio = np.clip(rng.normal(0.5, 0.2, k.size), 0.0, 1.0)
            frame = {c: np.zeros(k.size) for c in cols}
            frame.update(drive=f"d{i}", kind=kind, row_before=k, row_after=k + 2, gap_before=h[k],
                         gap_after=h[k] * ratio, ratio=ratio, v_lead_before=v[k], track_changed=True)
            rows.append(pd.DataFrame(frame)[list(EVENT_COLUMNS)])
        events = pd.concat(rows, ignore_index=True)
        dets.append(Detection(f"d{i}", events, events.assign(reason="accepted"), h, v, np.zeros(0), steps))
    return dets


def test_calibrate_round_trip_through_json(tmp_path):
    dets = _synthetic_detections()
    cal = calibrate(dets, "east", DetectorConfig(), breakpoints=tuple(np.arange(14.0, 31.0, 4.0)),
                    breakpoint_method="cv")
    assert cal.cut_in.method == "cv" and cal.cut_in.breakpoint in (18.0, 22.0, 26.0)
    assert "cv_loglik" in cal.cut_in.scan
    doc = cal.to_json()
    assert doc["counts"]["cut_ins"] == sum(int((d.events.kind == "in").sum()) for d in dets)
    path = tmp_path / "ours.json"
    outputs.write_json(path, doc)
    params = load_lane_change_params(path)
    h = np.array([15.0, 40.0, 90.0, 15.0, 40.0, 90.0])
    v = np.array([10.0, 10.0, 10.0, 30.0, 30.0, 30.0])
    np.testing.assert_allclose(p_cut_in(h, v, params), cal.cut_in(h, v), rtol=1e-12)
    np.testing.assert_allclose(p_cut_out(v, params), cal.cut_out(v), rtol=1e-12)
    np.testing.assert_allclose(p_cut_in(h[1:3], v[1:3], params), 2e-4 + 1e-5 * h[1:3], rtol=FIT_RTOL)
    assert params.ratio_mean == pytest.approx(0.5, abs=0.03)


def _fake_calibration(breakpoint=20.0):
    """A Calibration stand-in with known coefficients: cut-in pieces c = (1e-3, -1e-5, 0) below and
    (2e-3, 0, 0) above ``breakpoint``, cut-out (1e-4, 1e-5, 0), gap ratio N(0.4, 0.2)."""
    from types import SimpleNamespace

    low, high, out = (1e-3, -1e-5, 0.0), (2e-3, 0.0, 0.0), (1e-4, 1e-5, 0.0)

    class CutIn:
        def __init__(self):
            self.breakpoint, self.low, self.high = breakpoint, SimpleNamespace(coeffs=low), SimpleNamespace(coeffs=high)

        def __call__(self, h, v):
            h, v = np.asarray(h, float), np.asarray(v, float)
            return np.where(v <= breakpoint, low[0] + low[1] * h, high[0] + 0 * h)

    class CutOut:
        coeffs = out

        def __call__(self, v):
            return out[0] + out[1] * np.asarray(v, float)

    return SimpleNamespace(cut_in=CutIn(), cut_out=CutOut(), gap_ratio=SimpleNamespace(mean=0.4, std=0.2))


def test_coefficient_table_and_operating_points_by_hand():
    from trafficsmooth.studies.lane_calibration import report

    paper = load_lane_change_params("paper")
    cal = _fake_calibration()
    boot = pd.DataFrame({f"{k}_c{i}": np.linspace(0.0, 1.0, 41) * (i + 1) for k in ("in_low", "in_high", "out")
                         for i in range(3)} | {"ratio_mean": np.linspace(0.3, 0.5, 41), "ratio_std": np.nan})
    assert report.bootstrap_ci(boot, "in_low_c0") == pytest.approx((0.025, 0.975))  # percentiles of 0..1
    assert all(np.isnan(report.bootstrap_ci(boot, "ratio_std")))  # no values
    assert all(np.isnan(report.bootstrap_ci(pd.DataFrame(), "x")))
    tab = report.coefficient_table(cal, paper, boot)
    assert len(tab) == 1 + 9 + 2
    assert tab.iloc[0].ours == 20.0 and tab.iloc[0].authors == paper.in_breaks[0]
    low_c1 = tab[(tab.part.str.startswith("cut-in, v_lead <=")) & tab.coefficient.str.startswith("c1")].iloc[0]
    assert low_c1.ours == -1e-5 and low_c1.authors == pytest.approx(paper.in_coeffs[0][1] / paper.in_divisors[0])
    assert (low_c1.ours_ci_lo, low_c1.ours_ci_hi) == pytest.approx((0.05, 1.95))  # c1 draws are 2 x 0..1
    out_c0 = tab[(tab.part == "cut-out") & tab.coefficient.str.startswith("c0")].iloc[0]
    assert out_c0.authors == pytest.approx(paper.out_coeffs[0] / paper.out_divisor)

    points = report.operating_points(cal, paper, boot, points=((50.0, 10.0), (50.0, 30.0)))
    assert points["P_in ours"].tolist() == pytest.approx([1e-3 - 5e-4, 2e-3])
    assert points["P_out ours"].tolist() == pytest.approx([2e-4, 4e-4])
    assert points["P_in authors'"].tolist() == pytest.approx(p_cut_in(np.array([50.0, 50.0]), np.array([10.0, 30.0]),
                                                                      paper).tolist())
    # every draw's probability is clipped to [0, 1]: draws c = (s, 2s, 3s), s in 0..1, at h = 50 give >= 1 for s > 0
    assert points["P_in ours 97.5%"].tolist() == [1.0, 1.0] and points["P_in ours 2.5%"].min() >= 0.0
    assert "P_in ours 2.5%" not in report.operating_points(cal, paper, pd.DataFrame()).columns


def test_check_positive_names_the_parameter():
    from trafficsmooth.notebook.params import check_positive

    assert check_positive("jump_min", 5) == 5.0
    for bad in (0, -1.0, "5", True, float("inf")):
        with pytest.raises(ValueError, match="jump_min"):
            check_positive("jump_min", bad)


BOOTSTRAP_PROBE = """
import json, sys
import numpy as np
from trafficsmooth.studies import lane_calibration as lc
from trafficsmooth.studies.lane_calibration import report
from trafficsmooth.sim.lanes import load_lane_change_params
dets, _ = lc.detect_drives("east", limit=8)
cal = lc.calibrate(dets, "east", lc.DetectorConfig(), breakpoint_method="ml", min_events=2)
boot = lc.bootstrap_coefficients(dets, cal.cut_in.breakpoint, 40, np.random.default_rng(0))
from numpy._core._multiarray_umath import __cpu_features__ as features
print(json.dumps({"ci": {c: report.bootstrap_ci(boot, c) for c in boot.columns},
                  "points": report.operating_points(cal, load_lane_change_params("paper"), boot).to_dict("list"),
                  "raw": boot.to_dict("list"), "avx512": bool(features.get("AVX512_SKX"))}))
"""


@pytest.mark.slow
def test_the_bootstrap_statistics_are_the_same_bytes_on_the_hosts_kernels_and_on_avx2_and_baseline_ones(
        tmp_path, record_property):
    """The calibration's bootstrap on 8 real drives, run three times: numpy's kernels for this host, with its
    AVX-512 targets off (what an AVX2 host runs) and with everything above the baseline off. The interval ends it
    writes (to BOOTSTRAP_DIGITS digits) are the same in all three, even where the raw draws' last bits differ."""
    import json
    import subprocess
    import sys

    from trafficsmooth.data.drives import data_root

    if not (data_root() / "east").is_dir():
        pytest.skip("I-24 data not available (set I24_DATA)")
    runs = {}
    for label, disabled in (("host", None), ("avx2", "X86_V4 AVX512_ICL AVX512_SPR"),
                            ("baseline", "X86_V3 X86_V4 AVX512_ICL AVX512_SPR")):
        env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
        if disabled:
            env["NPY_DISABLE_CPU_FEATURES"] = disabled
        done = subprocess.run([sys.executable, "-c", BOOTSTRAP_PROBE], env=env, capture_output=True, text=True,
                              cwd=tmp_path, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        runs[label] = json.loads(done.stdout.splitlines()[-1])
    assert runs["avx2"]["avx512"] is False and runs["baseline"]["avx512"] is False
    for label in ("avx2", "baseline"):
        assert json.dumps(runs[label]["ci"]) == json.dumps(runs["host"]["ci"]), label
        assert json.dumps(runs[label]["points"]) == json.dumps(runs["host"]["points"]), label
    raw_host, raw_avx2 = runs["host"]["raw"], runs["avx2"]["raw"]
    differing = sum(a != b and not (np.isnan(a) and np.isnan(b))
                    for k in raw_host for a, b in zip(raw_host[k], raw_avx2[k], strict=True))
    record_property("raw_draw_values_differing_host_vs_avx2", differing)  # 24 of 440 on an AVX-512 host, 0 on AVX2
    finite = [v for vs in runs["host"]["ci"].values() for v in vs if np.isfinite(v)]
    assert finite and all(v == float(f"{v:.6g}") for v in finite)
