"""SUMO as a referee of the one-lane simulator (trafficsmooth.sumo): both engines agree where they model the same
thing, and bad input is one clear error.

The whole check (200 vehicles, every evaluation drive to its end) is the command ``python -m trafficsmooth.sumo
crosscheck --eval-index all --human-safe-speed off`` (10-15 s a drive on 2 cores, README "SUMO cross-check");
here the six drives run with 40 followers for their first 2000 steps (200 s, where the waves of drives 3-6 begin),
and the leader's replay over a whole drive."""

import importlib.util
import subprocess
import sys

import numpy as np
import pytest

from trafficsmooth.data.drives import eval_drive, load_drive, load_splits
from trafficsmooth.sim.simulator import LeaderSchedule, Platoon
from trafficsmooth.sumo import SumoError, SumoMissingError, network

HAVE_SUMO = importlib.util.find_spec("libsumo") is not None and importlib.util.find_spec("sumo") is not None
needs_sumo = pytest.mark.skipif(not HAVE_SUMO, reason="SUMO is not installed (pip install -e .[sumo])")

SPEED_TOL = 1e-4
"""Largest speed difference (m/s) allowed between the engines, pure IDM humans."""
LEADER_TOL = 1e-9
"""Largest error (m) of the leader's replay in SUMO."""
AV_TOL = 1e-9
"""Largest speed difference (m/s) of the first AV (it follows the leader only)."""


@pytest.fixture(scope="module")
def drives():
    return [load_drive(name) for name in load_splits()["eval"]]


@pytest.fixture(scope="module")
def idm_off(drives):
    from trafficsmooth.sumo.crosscheck import crosscheck

    return crosscheck(drives, 40, "idm", n_workers=2, n_steps=2000, human_safe_speed=False)


@needs_sumo
def test_pure_idm_agrees_with_sumo_on_every_follower_of_every_evaluation_drive(idm_off):
    assert len(idm_off) == 6
    for r in idm_off:
        assert r["steps"] == 2000 and r["vehicles"] == 40
        assert r["max_dv_followers"] <= SPEED_TOL, r
        assert r["leader_max_dx"] <= LEADER_TOL, r
        assert abs(r["mpg_diff_pct"]) < 1e-3, r
        assert r["sumo_collisions"] == r["project_collisions"] == r["sumo_reported_collisions"] == 0, r
        assert abs(r["sumo_min_gap_m"] - r["project_min_gap_m"]) < 1e-3, r
    # the humans do brake and accelerate here (the comparison is not of cars cruising at one speed)
    assert max(r["project_min_gap_m"] for r in idm_off) > 2 * min(r["project_min_gap_m"] for r in idm_off)


@needs_sumo
def test_with_the_clip_on_a_drive_where_it_never_binds_is_identical(drives):
    from trafficsmooth.controllers.base import IDMController
    from trafficsmooth.evaluation.evaluate import simulate
    from trafficsmooth.sumo.crosscheck import crosscheck

    [r] = crosscheck(drives[:1], 40, "idm", n_steps=2000, human_safe_speed=True)
    assert r["project_clip_binds_pct"] == 0.0
    assert abs(r["mpg_diff_pct"]) < 1e-9 and r["max_dv_followers"] <= SPEED_TOL, r
    on, off = (simulate(drives[0], Platoon.build(40), IDMController(), n_steps=2000, human_safe_speed=h)
               for h in (True, False))
    np.testing.assert_array_equal(on.recorder.v, off.recorder.v)  # never binding: the setting changes nothing


@needs_sumo
def test_the_leader_replays_a_whole_drive_to_1e_9_m_and_a_worker_runs_twice_the_same():
    from trafficsmooth.sumo.runner import Job, run_sumo_jobs

    drive = load_drive(eval_drive(6))
    run, again = run_sumo_jobs([Job("sumo", drive, 3), Job("sumo", drive, 3)])  # one worker, one after the other
    assert run.recorder.n == drive.n_steps
    np.testing.assert_allclose(run.recorder.x[:, 0], drive.x, rtol=0, atol=LEADER_TOL)
    np.testing.assert_array_equal(run.recorder.v[:, 0], drive.v)
    for f in ("x", "v", "a"):  # libsumo started twice in one process: the same run bit for bit
        np.testing.assert_array_equal(getattr(run.recorder, f), getattr(again.recorder, f))


@needs_sumo
def test_an_rl_av_drives_the_same_in_both_engines(drives):
    from trafficsmooth.common.paths import REPO_ROOT
    from trafficsmooth.sumo.crosscheck import crosscheck

    model = REPO_ROOT / "models" / "planner_seed0" / "model.zip"
    [r] = crosscheck(drives[5:], 30, "rl", av_every=25, model=str(model), n_steps=1500)
    assert r["max_dv_first_follower"] <= AV_TOL, r
    assert "max_dv_avs" in r and r["sumo_collisions"] == 0
    assert r["project_mpg_gain_pct"] != 0.0  # the policy drove (the AVs are not IDM humans)


def test_sumo_missing_is_one_error_line_saying_how_to_install(monkeypatch, capsys):
    from trafficsmooth import __main__ as command

    monkeypatch.setitem(sys.modules, "libsumo", None)  # import libsumo raises ImportError
    with pytest.raises(SumoMissingError, match=r"pip install -e \.\[sumo\]"):
        network.require_sumo()
    assert command.main(["sumo", "crosscheck", "--eval-index", "6"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: SUMO is not installed") and "environment.lock" in err[0]


@needs_sumo
def test_netconvert_failing_shows_its_stderr(monkeypatch, tmp_path):
    fake = tmp_path / "netconvert"
    fake.write_text("#!/bin/sh\necho 'Error: the edge has no length' >&2\nexit 1\n")
    fake.chmod(0o755)
    real = network.binary
    monkeypatch.setattr(network, "binary", lambda name: fake if name == "netconvert" else real(name))
    with pytest.raises(SumoError, match=r"netconvert failed \(exit 1\).*the edge has no length"):
        network.write_network(tmp_path, 1000.0)


@needs_sumo
def test_a_real_netconvert_builds_the_road(tmp_path):
    net = network.write_network(tmp_path, 1234.5)
    text = net.read_text()
    assert f'id="{network.LANE}"' in text and 'length="1234.50"' in text


@needs_sumo
def test_a_drive_longer_than_the_road_is_refused(tmp_path):
    from trafficsmooth.sumo.adapter import SumoSimulator

    drive = load_drive(eval_drive(1))
    with pytest.raises(SumoError, match="the drive is longer than the road"):
        SumoSimulator(Platoon.build(5), LeaderSchedule.from_drive(drive), workdir=tmp_path, road_length=2000.0)
    assert not (tmp_path / "road.net.xml").exists()  # refused before anything was built


def test_a_controller_that_fails_in_a_sumo_worker_is_one_sumo_error():
    from trafficsmooth.sumo.runner import Job, _worker

    with pytest.raises(SumoError, match=r"the nope run on .* failed in SUMO: ValueError: unknown controller 'nope'"):
        _worker(Job("sumo", load_drive(eval_drive(1)), 3, controller="nope"))


def test_the_road_holds_the_platoon_and_the_drive():
    offset, length = network.road_layout(np.array([0.0, -30.0, -400.0]), 5000.0)
    assert offset - 400.0 - 5.0 == network.ROAD_MARGIN and length == offset + 5000.0 + network.ROAD_MARGIN
    network.check_fits(length, offset, 5000.0)
    with pytest.raises(SumoError, match="longer than the road"):
        network.check_fits(length - 200.0, offset, 5000.0)


def test_routes_write_every_start_position_at_full_precision(tmp_path):
    from trafficsmooth.sim.idm import idm_params

    x = np.array([1000.0 + 1 / 3, 970.123456789012345, 0.1 + 0.2])
    path = network.write_routes(tmp_path, (0, 1, 2), x, np.array([20.0, 20.0, 19.5]), idm_params("authors"), 0.1)
    text = path.read_text()
    for value in x:
        assert f'departPos="{float(value)!r}"' in text
    assert text.count('insertionChecks="none"') == 3 and 'speedDev="0.0"' in text and 'stepping="0.1"' in text
    assert 'collisionMinGapFactor="0.0"' in text and 'type="leader"' in text and 'type="av"' in text


@pytest.mark.parametrize(("argv", "words"), [
    (["--eval-index", "6", "--controller", "rl"], "--controller rl needs --model"),
    (["--eval-index", "6", "--steps", "999999"], "--steps 999999"),
    (["--eval-index", "9"], "--eval-index"),
])
def test_bad_crosscheck_input_is_one_error_line(capsys, argv, words):
    if not HAVE_SUMO:
        pytest.skip("SUMO is not installed")
    from trafficsmooth import __main__ as command

    assert command.main(["sumo", "crosscheck", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and words in err[0], err


@needs_sumo
def test_the_command_runs_end_to_end_and_prints_json():
    done = subprocess.run([sys.executable, "-m", "trafficsmooth", "sumo", "crosscheck", "--eval-index", "2",
                           "--vehicles", "5", "--steps", "100", "--controller", "fs", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    import json

    [line] = done.stdout.strip().splitlines()
    r = json.loads(line)
    assert r["controller"] == "fs" and r["steps"] == 100 and r["max_dv_first_follower"] <= AV_TOL
    assert {"project_mpg_gain_pct", "sumo_mpg_gain_pct", "project_wall_s", "sumo_wall_s"} <= set(r)
