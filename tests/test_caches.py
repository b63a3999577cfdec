"""The module-level caches are bounded, and a dropped entry comes back with the same numbers."""

import numpy as np
import pytest

from trafficsmooth.common.caches import BoundedCache
from trafficsmooth.data.drives import load_drive
from trafficsmooth.evaluation import evaluate, jobs


def test_bounded_cache_drops_the_least_recently_used_entry():
    cache = BoundedCache(2)
    made = []

    def make(k):
        return lambda: made.append(k) or k * 10

    assert cache.get_or_make(1, make(1)) == 10 and cache.get_or_make(2, make(2)) == 20
    assert cache.get_or_make(1, make(1)) == 10  # a hit: 1 is now the most recent
    assert cache.get_or_make(3, make(3)) == 30  # full: drops 2
    assert len(cache) == 2 and 1 in cache and 3 in cache and 2 not in cache
    assert made == [1, 2, 3]
    for k in range(10):
        cache.get_or_make(k, make(k))
        assert len(cache) <= cache.maxsize
    cache.clear()
    assert len(cache) == 0
    with pytest.raises(ValueError, match="at least one"):
        BoundedCache(0)


def test_the_module_caches_state_their_bound():
    assert evaluate._BASELINES.maxsize == evaluate.BASELINE_CACHE_SIZE >= 1
    assert jobs._CONTROLLERS.maxsize == jobs.CONTROLLER_CACHE_SIZE >= 1


def test_the_baseline_cache_holds_its_bound_and_recomputes_the_same_numbers(monkeypatch):
    monkeypatch.setattr(evaluate, "_BASELINES", BoundedCache(2))
    drive = load_drive(evaluate.eval_drive(1))
    first = evaluate.baseline_metrics(drive, 4, n_steps=20)
    for n_steps in (21, 22, 23):
        evaluate.baseline_metrics(drive, 4, n_steps=n_steps)
        assert len(evaluate._BASELINES) == 2
    again = evaluate.baseline_metrics(drive, 4, n_steps=20)  # dropped, simulated again
    assert again is not first
    np.testing.assert_equal(again.metrics, first.metrics)  # arrays and NaN included, bit for bit


def test_the_controller_cache_holds_its_bound(monkeypatch):
    monkeypatch.setattr(jobs, "_CONTROLLERS", BoundedCache(2))
    made = []
    monkeypatch.setattr(jobs, "make_controller", lambda name, model, data_root=None: made.append(name) or object())
    specs = [jobs.ControllerSpec(n) for n in ("fs", "pi", "idm")]
    a = jobs.controller_of(specs[0], None)
    assert jobs.controller_of(specs[0], None) is a and made == ["fs"]
    for spec in specs[1:]:
        jobs.controller_of(spec, None)
        assert len(jobs._CONTROLLERS) <= 2
    assert (specs[0], None) not in jobs._CONTROLLERS and made == ["fs", "pi", "idm"]
