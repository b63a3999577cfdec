"""The provenance next to every output (trafficsmooth.notebook.records): every input named by its checksum, each
model's training settings, and no absolute path of this machine."""

from __future__ import annotations

import json

import pytest

from trafficsmooth.data.drives import DataNotFoundError, file_sha256, load_drive, load_splits
from trafficsmooth.data.inrix import has_inrix, inrix_checksums, load_inrix
from trafficsmooth.notebook.records import record
from trafficsmooth.rl.env import EnvConfig, TrafficSmoothingVecEnv
from trafficsmooth.rl.train import TrainSettings, build_model
from trafficsmooth.sim.fuel import MODEL_FILE
from trafficsmooth.sim.lanes import PARAM_FILES


@pytest.fixture(scope="module")
def eval_drives():
    try:
        names = load_splits()["eval"]
        load_drive(names[0])
    except DataNotFoundError as e:
        pytest.skip(str(e))
    return names


def test_record_names_every_input_by_checksum(eval_drives):
    rec = record({"out_dir": "x"}, eval_drives, seed=3)
    sums = rec["data_sha256"]
    assert all(sums[n] == load_drive(n).sha256 for n in eval_drives)
    assert sums["fuel_model"] == file_sha256(MODEL_FILE)
    assert sums["lane_changes:paper"] == file_sha256(PARAM_FILES["paper"])
    with_inrix = [n for n in eval_drives if has_inrix(n)]
    assert with_inrix, "the evaluation drives have real INRIX (11 west drives do)"
    for n in with_inrix:
        expected = load_inrix(n).sha256
        assert inrix_checksums(n) == expected
        assert all(sums[f"inrix:{k}"] == v for k, v in expected.items())
    assert rec["seed"] == 3


def test_record_carries_each_models_training_settings(tmp_path):
    env = TrafficSmoothingVecEnv(2, EnvConfig(speed_planner=False), seed=0)
    settings = TrainSettings(seed=5, iterations=1, n_envs=2, n_steps=50, batch_size=100, n_epochs=1,
                             speed_planner=False, idm="itsc")
    path = tmp_path / "model.zip"
    build_model(settings, env).save(path)
    path.with_suffix(".json").write_text(json.dumps({"parameters": {**settings.__dict__}}))
    rec = record({}, models={"tiny": path})
    assert rec["data_sha256"]["model:tiny"] == file_sha256(path)
    assert rec["models"]["tiny"]["idm"] == "itsc" and rec["models"]["tiny"]["seed"] == 5
    assert rec["models"]["tiny"]["speed_planner"] is False and rec["models"]["tiny"]["spawn"] == "authors"


def test_record_makes_an_explicit_data_folder_portable(tmp_path, monkeypatch):
    """A data folder given as a parameter (neither $I24_DATA nor the default) becomes <data> in the record."""
    data = tmp_path / "my-i24"
    (data / "west").mkdir(parents=True)
    monkeypatch.setenv("I24_DATA", str(tmp_path / "nowhere"))
    rec = record({"data_root": data, "drive_file": str(data / "west")}, data_root=str(data))
    assert rec["parameters"] == {"data_root": "<data>", "drive_file": "<data>/west"}
    without = record({"data_root": data})
    assert without["parameters"]["data_root"] == str(data)  # not inside any known data folder: kept as given
