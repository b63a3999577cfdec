"""ONNX export of a trained policy: same actions as torch, metadata, the onnx controller, CLI errors."""

import numpy as np
import pytest
import torch as th

from tests.helpers import compare
from trafficsmooth.common import cli
from trafficsmooth.common.paths import REPO_ROOT
from trafficsmooth.data.drives import eval_drive, load_drive
from trafficsmooth.evaluation.evaluate import make_controller
from trafficsmooth.rl import export
from trafficsmooth.rl.observation import N_POLICY_OBS
from trafficsmooth.rl.policy import PolicyController

MODEL = REPO_ROOT / "models" / "planner_seed0" / "model.zip"
pytestmark = pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")


@pytest.fixture(scope="module")
def onnx_file(tmp_path_factory):
    return export.export_onnx(MODEL, tmp_path_factory.mktemp("onnx") / "policy.onnx")


def test_onnx_and_torch_give_the_same_actions(onnx_file):
    torch_policy = PolicyController.load(MODEL)
    onnx_policy = export.OnnxController(onnx_file)
    obs = np.random.default_rng(0).uniform(-1.0, 1.0, (10_000, torch_policy.n_obs)).astype(np.float32)
    a_torch, a_onnx = torch_policy.actions(obs), onnx_policy.actions(obs)
    assert a_onnx.shape == (10_000,)
    np.testing.assert_allclose(a_onnx, a_torch, atol=1e-5, rtol=0)
    # the actions really vary with the observation (the comparison is not between two constants)
    assert a_torch.std() > 0.05
    with th.no_grad():
        assert not np.allclose(torch_policy.actions(obs[:, ::-1].copy()), a_torch)


def test_metadata_describes_the_observation(onnx_file):
    meta = export.read_metadata(onnx_file)
    layout = meta["observation_layout"]
    assert [e["index"] for e in layout] == list(range(N_POLICY_OBS))
    assert layout[0]["entry"] == "AV speed" and layout[0]["scale"] == 40.0 and layout[2]["unit"] == "m"
    assert meta["speed_planner"] is True and meta["action"]["unit"] == "m/s^2"
    assert len(meta["source_model_sha256"]) == 64 and meta["training_parameters"]["seed"] == 0


def test_onnx_controller_gives_the_torch_table1_cell(onnx_file):
    drive = load_drive(eval_drive(6))
    by_torch = compare(drive, 60, 25, make_controller("rl", str(MODEL)), n_steps=1500)
    by_onnx = compare(drive, 60, 25, make_controller("onnx", str(onnx_file)), n_steps=1500)
    assert by_onnx["mpg_gain_pct"] == pytest.approx(by_torch["mpg_gain_pct"], abs=1e-3)
    assert by_onnx["throughput_change_pct"] == pytest.approx(by_torch["throughput_change_pct"], abs=1e-3)


def test_export_command(tmp_path, capsys):
    out = tmp_path / "p.onnx"
    assert cli.run(export.main, [str(MODEL), "--out", str(out)]) == 0
    assert out.is_file() and "wrote" in capsys.readouterr().out
    assert not list(tmp_path.glob(".p.onnx.*")), "a temporary file was left behind"


@pytest.mark.parametrize(("argv", "words"), [
    (["/no/model.zip", "--out", "x.onnx"], "no trained model"),
    ([str(MODEL), "--out", "policy.txt"], "must end in .onnx"),
])
def test_export_errors(tmp_path, capsys, argv, words):
    argv = [a if a != "x.onnx" else str(tmp_path / a) for a in argv]
    assert cli.run(export.main, argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and words in err
    assert not (tmp_path / "x.onnx").exists()


def test_a_file_that_is_not_onnx(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not a readable ONNX model"):
        export.OnnxController(bad)
