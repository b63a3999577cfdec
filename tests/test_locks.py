"""Folder locks (common/locks.py): one training at a time into a folder, one grid runner at a time on a trial, and
no stale lock after a killed process (issue 37: the PID file was written after the trial started)."""

from __future__ import annotations

import subprocess
import sys
import time
from types import SimpleNamespace

import pytest

from trafficsmooth.common import locks
from trafficsmooth.studies import grid

HOLDER = """
import sys, time
from trafficsmooth.common import locks
lock = locks.try_hold(sys.argv[1])
print("held" if lock else "busy", flush=True)
time.sleep(60)
"""


def _hold_in_another_process(path):
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_lock_held_by_another_process_is_seen_and_goes_with_it_when_it_is_killed(tmp_path):
    path = locks.lock_path(tmp_path / "run")
    assert path == tmp_path / ".run.train.lock"
    assert not locks.is_held(path) and not locks.is_held(tmp_path / "missing" / ".x.train.lock")
    proc = _hold_in_another_process(path)
    try:
        assert locks.is_held(path)
        assert locks.try_hold(path) is None
    finally:
        proc.kill()
        proc.wait()
    deadline = time.time() + 10
    while locks.is_held(path) and time.time() < deadline:  # the kernel drops the lock with the process
        time.sleep(0.05)
    assert not locks.is_held(path)


def test_a_second_training_into_the_same_folder_stops_at_once_naming_it(tmp_path, capsys):
    from trafficsmooth.common import cli
    from trafficsmooth.rl.train import TrainSettings, main, train

    out = tmp_path / "run"
    out.mkdir()
    held = locks.try_hold(locks.lock_path(out))
    try:
        with pytest.raises(locks.FolderBusy, match=f"another process is training into {out}"):
            train(TrainSettings(iterations=1), out)
        assert cli.run(main, ["--iterations", "1", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"error: another process is training into {out}") and len(err.splitlines()) == 1
    finally:
        held.release()
    assert list(out.iterdir()) == []  # nothing was trained or written


def test_a_grid_runner_claims_a_trial_atomically_and_skips_one_held_elsewhere(tmp_path):
    trial = SimpleNamespace(out_dir=tmp_path / "trial", label="x")
    first = grid._claim(trial)
    assert first is not None and grid._running_elsewhere(trial)
    assert grid._claim(trial) is None  # a second runner (another lock object) cannot take it
    first.release()
    assert not grid._running_elsewhere(trial)
    proc = _hold_in_another_process(locks.lock_path(trial.out_dir))  # a training that outlived its runner
    try:
        assert grid._running_elsewhere(trial) and grid._claim(trial) is None
        assert not locks.is_held(locks.lock_path(trial.out_dir, locks.CLAIM_LOCK))  # the refused claim was let go
    finally:
        proc.kill()
        proc.wait()
