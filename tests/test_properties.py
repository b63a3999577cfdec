"""Property-based tests of the simulator and its failsafes behind fuzzed leaders (hypothesis; fast profile).

``make stress`` runs the same checks on at least 10,000 profiles (:mod:`trafficsmooth.stress`).
"""

from __future__ import annotations

from dataclasses import astuple

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trafficsmooth.data.drives import Drive
from trafficsmooth.sim import stress
from trafficsmooth.sim.idm import IDM_SETS

FAST = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])

scenarios = st.fixed_dictionaries({
    "seed": st.integers(0, 2**32 - 1),
    "n_steps": st.one_of(st.integers(1, 5), st.integers(6, 400)),
    "n_followers": st.integers(1, 25),
    "av_every": st.sampled_from([None, 1, 2, 5, 25]),
    "idm": st.sampled_from(sorted(IDM_SETS)),
    "spawn": st.sampled_from(["authors", "equilibrium"]),
    "spikes": st.booleans(),
    "lane_changes": st.sampled_from([None, "paper"]),
})


def _run(sc: dict) -> stress.BatchResult:
    kw = dict(sc)
    rng = np.random.default_rng(kw.pop("seed"))
    return stress.run_batch(rng, 3, kw.pop("n_steps"), kw.pop("n_followers"), kw.pop("av_every"), **kw)


@FAST
@given(scenarios)
def test_no_collision_no_bad_speed_no_unprovoked_hard_braking(sc):
    r = _run(sc)
    assert r.collisions == 0 and r.min_gap_m > 0.0
    assert r.speed_violations == 0 and r.non_finite == 0
    assert r.decel_violations == 0  # checked without lane changes only (see trafficsmooth.stress)
    if sc["lane_changes"] is None and np.isfinite(r.min_follower_accel):
        assert r.min_follower_accel >= stress.FOLLOWER_DECEL_LIMIT


@settings(max_examples=10, deadline=None)
@given(scenarios)
def test_the_same_seed_gives_identical_results(sc):
    assert astuple(_run(sc)) == astuple(_run(sc))


def test_leader_profiles_stay_in_range():
    rng = np.random.default_rng(0)
    for n in (1, 2, 50, 5000):
        v, x = stress.random_leader(rng, n)
        assert v.shape == x.shape == (n + 1,)
        assert (v >= 0).all() and (v <= stress.MAX_LEADER_SPEED).all() and (np.diff(x) >= 0).all()


def _drive_from(v: np.ndarray, x: np.ndarray) -> Drive:
    accel = np.empty_like(v)
    accel[:-1] = np.diff(v) / 0.1
    accel[-1] = accel[-2] if len(v) > 1 else 0.0
    return Drive(name="fuzzed", path=None, t=np.arange(len(v)) * 0.1, v=v, x=x, accel=accel,
                 accel_reported=np.full_like(v, np.nan), sha256="fuzzed", repairs=())


@pytest.mark.slow
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), lane_changes=st.sampled_from([None, "paper"]))
def test_a_committed_policy_behind_fuzzed_leaders(seed, lane_changes):
    """AVs driven by a trained policy (planner on synthetic INRIX) through a whole fuzzed drive."""
    from trafficsmooth.common.paths import REPO_ROOT
    from trafficsmooth.evaluation.evaluate import make_controller, simulate
    from trafficsmooth.sim.simulator import Platoon

    model = REPO_ROOT / "models" / "planner_seed0" / "model.zip"
    if not model.is_file():
        pytest.skip("no committed policy")
    v, x = stress.random_leader(np.random.default_rng(seed), 1500)
    run = simulate(_drive_from(v, x), Platoon.build(30, av_every=5), make_controller("rl", str(model)),
                   lane_changes=lane_changes, seed=seed, spawn="authors")
    m = run.metrics
    assert m["collisions"] == 0 and m["min_gap_m"] > 0
    assert np.isfinite(m["system_mpg"]) or m["total_miles"] == 0.0
    # the x_ge_0 variant scores only followers' samples at x >= 0: NaN by definition when none got there
    rec = run.recorder
    reached = ((rec.x[1:rec.n] >= 0.0) & (rec.kind[1:rec.n] > 0)).any()
    assert np.isfinite(m["system_mpg_x_ge_0"]) or not reached


def test_the_stress_report_gives_finite_figures_or_says_why_there_are_none(capsys):
    """One batch has lane changes or not, so a short run lacks one of the two braking figures: it says so."""
    import math
    import re

    assert stress.main(["--profiles", "3"]) in (0, 1)
    lines = capsys.readouterr().out.strip().splitlines()
    assert not any(re.search(r"\binf\b", line) for line in lines), lines
    name, profiles, collisions, gap, accel = lines[-1].split()
    assert name == "stress" and int(profiles) == 3 and int(collisions) >= 0 and math.isfinite(float(gap))
    assert math.isfinite(float(accel)) or (accel == "nan" and "(the last field): none (" in lines[-2])
    quiet = stress.report_lines(stress.BatchResult(4, min_gap_m=1.0))  # no run with lane changes, no braking
    assert "with lane changes none (no profile ran with lane changes)" in quiet[0]
    assert "none (no follower braked harder than the vehicle ahead of it)" in quiet[-2] and quiet[-1].endswith(" nan")
