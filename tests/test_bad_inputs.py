"""A bad-input corpus for the entry points: small defective files made here, each giving one clear message
that names the file (and row or line) and what was expected, and nothing written."""

import json
import shutil

import numpy as np
import pytest
from stable_baselines3 import PPO

from trafficsmooth import cli, evaluate
from trafficsmooth.data import REPO_ROOT, DataNotFoundError, DriveFormatError, load_drive
from trafficsmooth.policy import PolicyController

MODEL = REPO_ROOT / "models" / "planner_seed0" / "model.zip"


def _rows(n: int, speed: str = "10") -> list[str]:
    return [f"{k / 10:.1f},{speed}" for k in range(n)]


DRIVE_DEFECTS = [
    ("non_utf8", b"Time,Velocity\n0.0,10\n0.1,\xff\xfe1\n", DriveFormatError, r"line 3: not UTF-8 text \(byte 0xff"),
    ("duplicated_header", b"Time,Velocity\n0.0,10\n0.1,10\nTime,Velocity\n0.2,10\n", DriveFormatError,
     r"column 'Time', row 2 \(line 4\): expected a number, got 'Time'"),
    ("huge_value", b"Time,Velocity\n0.0,1e300\n0.1,10\n", DriveFormatError, r"speed 2.778e\+299 m/s is outside"),
    ("all_zero", ("\n".join(["Time,Velocity", *_rows(50, "0")]) + "\n").encode(), DriveFormatError,
     "the leader never moves"),
    ("too_short", b"Time,Velocity\n0.0,10\n", DriveFormatError, "at least 2 rows"),
    ("negative_speed", b"Time,Velocity\n0.0,10\n0.1,-5\n", DriveFormatError, r"row 1 \(line 3\).*outside \[0, 45"),
]


@pytest.mark.parametrize(("name", "content", "error", "words"), DRIVE_DEFECTS, ids=[d[0] for d in DRIVE_DEFECTS])
def test_drive_defects_name_the_file_and_place(tmp_path, name, content, error, words):
    path = tmp_path / f"{name}.csv"
    path.write_bytes(content)
    with pytest.raises(error, match=words) as err:
        load_drive(path)
    assert str(path) in str(err.value)


def test_a_folder_where_a_drive_file_is_expected(tmp_path):
    with pytest.raises(DataNotFoundError, match="no trajectory.csv in the folder"):
        load_drive(tmp_path)
    (tmp_path / "trajectory.csv").mkdir()  # a folder named like the file
    with pytest.raises(DataNotFoundError, match="no trajectory.csv in the folder .*trajectory.csv"):
        load_drive(tmp_path / "trajectory.csv")


@pytest.mark.parametrize(("name", "content", "error", "words"), DRIVE_DEFECTS[:3],
                         ids=[d[0] for d in DRIVE_DEFECTS[:3]])
def test_the_evaluation_cli_reports_the_defect_and_writes_nothing(tmp_path, capsys, name, content, error, words):
    path = tmp_path / f"{name}.csv"
    path.write_bytes(content)
    out = tmp_path / "emissions.csv"
    assert cli.run(evaluate.main, ["--drive", str(path), "--emissions", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and str(path) in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


# --------------------------------------------------------------------------------------------------------------
# model files


def _tiny_ppo(tmp_path, n_obs: int, n_actions: int = 1):
    import gymnasium as gym
    from gymnasium import spaces

    class Toy(gym.Env):
        observation_space = spaces.Box(-1, 1, (n_obs,), np.float32)
        action_space = spaces.Box(-3, 1.5, (n_actions,), np.float32)

        def reset(self, *, seed=None, options=None):
            return np.zeros(n_obs, np.float32), {}

        def step(self, action):
            return np.zeros(n_obs, np.float32), 0.0, True, False, {}

    path = tmp_path / "model.zip"
    PPO("MlpPolicy", Toy(), n_steps=8, batch_size=8, device="cpu").save(path)
    return path


@pytest.mark.parametrize(("n_obs", "n_actions", "words"), [(5, 1, "at least 14 entries"),
                                                          (14, 2, "one acceleration")])
def test_a_model_of_another_shape_is_refused(tmp_path, n_obs, n_actions, words):
    path = _tiny_ppo(tmp_path, n_obs, n_actions)
    with pytest.raises(ValueError, match=words) as err:
        PolicyController.load(path, speed_planner=False)
    assert str(path) in str(err.value)


@pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")
def test_a_sidecar_that_belongs_to_another_model(tmp_path):
    model = tmp_path / "model.zip"
    shutil.copy(MODEL, model)
    record = json.loads(MODEL.with_suffix(".json").read_text())
    record["parameters"]["augmented_value"] = False
    model.with_suffix(".json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="the sidecar belongs to another model"):
        PolicyController.load(model)
    model.with_suffix(".json").write_text("{not json")
    with pytest.raises(ValueError, match="model.json: not a model sidecar"):
        PolicyController.load(model)


@pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")
def test_a_model_without_sidecar_warns_and_assumes_the_planner(tmp_path):
    model = tmp_path / "model.zip"
    shutil.copy(MODEL, model)
    with pytest.warns(UserWarning, match="no sidecar"):
        controller = PolicyController.load(model)
    assert controller.speed_planner is True
