"""The physical bound of a drive (constant speed at the leader's mean) and the captured share."""

import numpy as np
import pytest

from trafficsmooth.data.drives import Drive
from trafficsmooth.evaluation.bounds import captured_share, physical_bound
from trafficsmooth.evaluation.evaluate import baseline_metrics
from trafficsmooth.sim.fuel import METERS_PER_MILE, load_fuel_model


def make_drive(v: np.ndarray) -> Drive:
    t = np.arange(len(v)) * 0.1
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) * 0.05)])
    accel = np.append(np.diff(v) / 0.1, 0.0)
    return Drive(name="toy", path=None, t=t, v=v, x=x, accel=accel, accel_reported=accel, sha256="0" * 64)


def test_constant_speed_mpg_by_hand():
    fuel = load_fuel_model()
    b = physical_bound(make_drive(np.full(101, 20.0)), 5)
    expected = (20.0 * 3600.0 / METERS_PER_MILE) / float(fuel.gallons_per_hour(20.0, 0.0))
    assert b["constant_speed_mpg"] == pytest.approx(expected)
    assert b["followers_constant_speed_mpg"] == pytest.approx(expected)
    assert b["duration_s"] == pytest.approx(10.0) and b["mean_speed_m_s"] == pytest.approx(20.0)


def test_a_platoon_at_constant_speed_scores_the_bound():
    drive = make_drive(np.full(601, 25.0))
    b = physical_bound(drive, 20)
    base = baseline_metrics(drive, 20).metrics
    assert base["system_mpg"] == pytest.approx(b["followers_constant_speed_mpg"], rel=1e-9)


def test_a_wavy_leader_leaves_room_and_the_leader_stays_as_driven():
    v = 20.0 + 5.0 * np.sin(np.arange(3001) * 0.1 * 2 * np.pi / 60.0)
    b = physical_bound(make_drive(v), 10)
    assert b["leader_mpg"] < b["followers_constant_speed_mpg"] < b["constant_speed_mpg"]


def test_captured_share():
    assert captured_share(45.0, 40.0, 50.0) == pytest.approx(0.5)
    assert captured_share(40.0, 40.0, 50.0) == 0.0
    assert np.isnan(captured_share(41.0, 40.0, 40.0))
    with pytest.raises(ValueError, match="n_followers"):
        physical_bound(make_drive(np.full(11, 1.0)), -1)
