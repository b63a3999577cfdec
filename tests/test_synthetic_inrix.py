"""Synthetic INRIX (trafficsmooth.data.synthetic_inrix): smoothing, segments, sampling, delay, realism."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from trafficsmooth.data.drives import DT, DataNotFoundError, Drive, load_drive
from trafficsmooth.data.inrix import SegmentSpeeds, has_inrix, load_inrix
from trafficsmooth.data.synthetic_inrix import (
    MPH,
    SyntheticParams,
    adaptive_smoothing,
    covered_cells,
    random_segments,
    rmse,
    speeds_at_real_cells,
    synthetic_inrix,
)

P = SyntheticParams()
RAW = dataclasses.replace(P, calib_offset=0.0, calib_gain=1.0, quantize_mph=False)


def toy_drive(duration: float = 300.0) -> Drive:
    """A 300 s drive slowing from 30 m/s into a 10 m/s wave and back."""
    t = np.arange(0.0, duration + DT / 2, DT)
    v = 20.0 + 10.0 * np.cos(2 * np.pi * t / 200.0)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)])
    a = np.append(np.diff(v) / DT, 0.0)
    return Drive(name="toy", path=Path("toy.csv"), t=t, v=v, x=x, accel=a, accel_reported=a, sha256="0" * 64)


def test_constant_samples_give_a_constant_field():
    rng = np.random.default_rng(0)
    ts, xs = np.linspace(0, 300, 50), np.linspace(0, 6000, 50)
    t, x = rng.uniform(-600, 900, 200), rng.uniform(-3000, 15000, 200)
    np.testing.assert_allclose(adaptive_smoothing(ts, xs, np.full(50, 21.0), t, x, P), 21.0)


def test_adaptive_smoothing_at_a_hand_computed_point():
    # Samples (t, x, v) = (0 s, 0 m, 10 m/s) and (0 s, 1000 m, 30 m/s); query (20 s, 300 m).
    ts, xs, vs = np.array([0.0, 0.0]), np.array([0.0, 1000.0]), np.array([10.0, 30.0])

    def field(c):
        w = [math.exp(-abs(300 - xi) / P.sigma - abs(20 - (300 - xi) / c) / P.tau) for xi in (0.0, 1000.0)]
        return (w[0] * 10 + w[1] * 30) / (w[0] + w[1])

    v_free, v_cong = field(P.c_free), field(P.c_cong)
    weight = 0.5 * (1 + math.tanh((P.v_crit - min(v_free, v_cong)) / P.dv))
    expected = weight * v_cong + (1 - weight) * v_free
    assert adaptive_smoothing(ts, xs, vs, 20.0, 300.0, P) == pytest.approx(expected, rel=1e-12)
    # With the defaults (sigma 600 m, tau 30 s, c_free 14 m/s, c_cong -5 m/s, v_crit 11.1, dv 7 m/s):
    # free-flow weights exp(-0.5 - 1.43/30) = 0.578 and exp(-1.167 - 70/30) = 0.0302 -> 10.99 m/s;
    # congested weights exp(-0.5 - 80/30) = 0.0421 and exp(-1.167 - 120/30) = 0.0057 -> 12.38 m/s;
    # blend weight 0.5 (1 + tanh((11.1 - 10.99) / 7)) = 0.508 -> 11.70 m/s.
    assert (v_free, v_cong, weight) == pytest.approx((10.992, 12.384, 0.5077), abs=1e-3)
    assert expected == pytest.approx(11.698, abs=1e-3)


def test_random_segments_are_seeded_and_cover_the_road():
    a = random_segments(np.random.default_rng(3), -2500.0, 15000.0, P)
    b = random_segments(np.random.default_rng(3), -2500.0, 15000.0, P)
    c = random_segments(np.random.default_rng(4), -2500.0, 15000.0, P)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1] and not np.array_equal(a[0][:3], c[0][:3])
    starts, end = a
    lengths = np.diff(np.append(starts, end))
    assert -2500 - P.segment_max < starts[0] <= -2500 and starts[-1] < 15000 <= end
    assert lengths.min() >= P.segment_min and lengths.max() <= P.segment_max
    many = np.diff(random_segments(np.random.default_rng(0), 0.0, 2e6, P)[0])
    assert many.mean() == pytest.approx(P.segment_mean, rel=0.05)
    assert many.std() / many.mean() == pytest.approx(P.segment_cv, abs=0.05)


def test_sampling_coverage_and_quantisation():
    drive = toy_drive()
    seg = synthetic_inrix(drive, seed=5)
    times = seg.update_times
    np.testing.assert_allclose(np.diff(times), P.update_period)
    assert P.first_update - P.update_period <= times[0] < P.first_update
    assert times[-1] <= drive.duration < times[-1] + P.update_period
    assert seg.segment_starts[0] <= -P.upstream and seg.road_end >= drive.x[-1] + P.downstream
    assert seg.speeds.shape == (times.size, seg.n_segments)
    assert np.all((seg.speeds >= 0) & (seg.speeds <= 45))
    np.testing.assert_allclose(seg.speeds / MPH, np.round(seg.speeds / MPH), atol=1e-9)
    assert seg.confidence is None and "seed 5" in seg.source
    again = synthetic_inrix(drive, seed=5)
    np.testing.assert_array_equal(seg.speeds, again.speeds)
    other = synthetic_inrix(drive, seed=6)
    assert other.update_times[0] != times[0]


def test_delay_and_averaging_window():
    drive = toy_drive()
    starts, end = np.array([-500.0, 1000.0, 2500.0]), 4000.0
    u = np.array([100.0, 160.0, 400.0])
    # The value broadcast at u is the field of u - delay: shifting the delay is shifting the clock.
    delayed = synthetic_inrix(drive, params=RAW, segment_starts=starts, road_end=end, update_times=u)
    now = synthetic_inrix(drive, params=dataclasses.replace(RAW, delay=0.0), segment_starts=starts,
                          road_end=end, update_times=u - P.delay)
    np.testing.assert_allclose(delayed.speeds, now.speeds)
    # Without averaging it is the mean over the segment of the field exactly at u - 180 s.
    point = dataclasses.replace(RAW, averaging=0.0)
    seg = synthetic_inrix(drive, params=point, segment_starts=starts, road_end=end, update_times=u)
    ends = np.append(starts[1:], end)
    xq = starts[:, None] + (ends - starts)[:, None] * ((np.arange(P.n_x) + 0.5) / P.n_x)
    sub = round(P.sample_dt / DT)
    field = adaptive_smoothing(drive.t[::sub], drive.x[::sub], drive.v[::sub], (u - 180.0)[:, None, None],
                               xq[None], point)
    np.testing.assert_allclose(seg.speeds, field.mean(axis=2))
    # The averaging window reaches back `averaging` seconds before u - delay.
    avg = synthetic_inrix(drive, params=RAW, segment_starts=starts, road_end=end, update_times=u)
    n_t = round(P.averaging / P.dt_avg)
    tq = (u - P.delay)[:, None] - P.averaging * (1 - (np.arange(n_t) + 0.5) / n_t)
    fld = adaptive_smoothing(drive.t[::sub], drive.x[::sub], drive.v[::sub], tq[:, None, :, None],
                             xq[None, :, None, :], RAW)
    np.testing.assert_allclose(avg.speeds, fld.mean(axis=(2, 3)))


def test_params_are_validated():
    with pytest.raises(ValueError, match=r"SyntheticParams\.c_cong must be < 0"):
        SyntheticParams(c_cong=4.0)
    with pytest.raises(ValueError, match=r"SyntheticParams\.sigma"):
        SyntheticParams(sigma=-1.0)


# Measured with the defaults (scripts/validate_synthetic_inrix.py, seed 0): 3.82 m/s on this drive, whose
# constant-speed baseline is 7.40 m/s. Bound with margin for numerical/library drift.
RMSE_DRIVE = "2021-04-22-12-47-13_2T3MWRFVXLW056972_masterArray_1_5292"
RMSE_BOUND = 4.5


def test_real_cells_coverage_and_rmse_by_hand():
    """Real segments [-5, -1], [-1, 2], [2, 3] km (centres -3, 0.5, 2.5 km) and a drive ending near 250 m:
    the default coverage (-2.5 km to the end + 2 km) holds only the middle centre. The synthetic field
    reads 10 m/s before 0 and 20 m/s after."""
    drive = toy_drive(duration=10.0)
    real = SegmentSpeeds(segment_starts=np.array([-5000.0, -1000.0, 2000.0]), update_times=np.array([0.0, 60.0]),
                         speeds=np.array([[5.0, 12.0, 30.0], [5.0, 16.0, 30.0]]), road_end=3000.0)
    mask = covered_cells(real, drive, P)
    assert drive.x[-1] + P.downstream < 2500.0 and P.upstream < 3000.0
    np.testing.assert_array_equal(mask, [[False, True, False], [False, True, False]])
    syn = SegmentSpeeds(segment_starts=np.array([-5000.0, 0.0]), update_times=np.array([-10.0]),
                        speeds=np.array([[10.0, 20.0]]), road_end=5000.0)
    seen = speeds_at_real_cells(syn, real)
    np.testing.assert_array_equal(seen, [[10.0, 20.0, 20.0], [10.0, 20.0, 20.0]])
    # errors at the covered cells: 20 - 12 and 20 - 16 -> sqrt((64 + 16) / 2) = sqrt(40)
    assert rmse(seen[mask] - real.speeds[mask]) == pytest.approx(math.sqrt(40.0))
    assert math.isnan(rmse(np.array([])))


def test_rmse_against_real_inrix_on_one_drive():
    try:
        if not has_inrix(RMSE_DRIVE):
            pytest.skip("INRIX data not available")
        drive, real = load_drive(RMSE_DRIVE), load_inrix(RMSE_DRIVE)
    except DataNotFoundError:
        pytest.skip("I-24 data not available")
    syn = synthetic_inrix(drive, seed=0)
    tt, xx = np.meshgrid(real.update_times, real.segment_centres, indexing="ij")
    seen = syn.speed_at(tt, xx)
    assert np.isfinite(seen).all()
    rmse = float(np.sqrt(np.mean((seen - real.speeds) ** 2)))
    baseline = float(np.sqrt(np.mean((drive.v.mean() - real.speeds) ** 2)))
    assert rmse < RMSE_BOUND
    assert rmse < 0.7 * baseline
