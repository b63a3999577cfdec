"""The golden test of issue 25: this machine retrains the committed portable rows bit for bit.

``tests/golden/train_seed0_portable.csv`` holds the first 5 progress rows of the default seed-0 training in
portable mode (how it was made: its header). The test retrains those 5 iterations in a new process, through the
command line (which restarts itself with the pinned kernels), and compares every column but the wall time, as
text: any CPU with AVX2 and FMA that runs ``make test`` checks that it reproduces them.
"""

from __future__ import annotations

import csv

import pytest

from trafficsmooth.rl.progress_log import GOLDEN, check_reproduction, golden_differences, read_golden, write_golden
from trafficsmooth.rl.sidecars import model_differences
from trafficsmooth.rl.train import TrainSettings


@pytest.mark.slow
def test_a_portable_training_reproduces_the_golden_rows(tmp_path):
    from trafficsmooth.common.portable import cpu_problem

    if cpu_problem():
        pytest.skip(cpu_problem())
    assert check_reproduction(out_dir=tmp_path / "run") == []
    record = (tmp_path / "run" / "model.json").read_text()
    assert '"on": true' in record and '"MKL_CBWR": "COMPATIBLE"' in record
    # a default run does not take the portable model for its own
    assert model_differences(TrainSettings(iterations=5, checkpoint_every=1000000), tmp_path / "run") == [
        "portable mode (on there, off requested)"]


def test_the_golden_file_holds_five_rows_of_every_column_but_the_wall_time():
    rows = read_golden(GOLDEN)
    assert [r["iteration"] for r in rows] == ["1", "2", "3", "4", "5"]
    assert "wall_s" not in rows[0] and {"reward_per_step", "episode_mpg", "loss", "std"} <= set(rows[0])


def _progress(path, rewards):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["iteration", "timesteps", "wall_s", "reward_per_step"])
        for i, r in enumerate(rewards, 1):
            w.writerow([i, 9000 * i, 0.5 * i, r])
    return path


def test_golden_rows_compare_as_text_to_the_last_digit_and_ignore_the_wall_time(tmp_path):
    golden = write_golden(_progress(tmp_path / "a.csv", [-0.1785001719792684, -0.15]), tmp_path / "g.csv", 2,
                          header="made by a test\nsecond line")
    assert golden.read_text().startswith("# made by a test\n# second line\niteration,timesteps,reward_per_step\n")
    same = _progress(tmp_path / "b.csv", [-0.1785001719792684, -0.15])
    same.write_text(same.read_text().replace(",0.5,", ",9.9,"))  # another wall time
    assert golden_differences(same, golden) == []
    other = _progress(tmp_path / "c.csv", [-0.17850017166137697, -0.15])
    assert golden_differences(other, golden) == [
        "iteration 1 reward_per_step: -0.17850017166137697 here, -0.1785001719792684 golden"]
    assert golden_differences(other, golden, n_rows=1) != [] and golden_differences(same, golden, n_rows=1) == []
    short = _progress(tmp_path / "d.csv", [-0.1785001719792684])
    assert golden_differences(short, golden) == [f"{short} has 1 rows, the golden file 2"]
    with pytest.raises(ValueError, match="fewer than the 3"):
        write_golden(same, tmp_path / "g3.csv", 3)
