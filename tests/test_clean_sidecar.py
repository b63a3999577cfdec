"""scripts/clean_sidecar.py: a model's sidecar is replaced only when a retraining reproduces every tensor."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("clean_sidecar", REPO / "scripts" / "clean_sidecar.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_same_weights_are_identical_and_other_seeds_differ(tmp_path, capsys):
    script = _script()
    seed0, seed1 = REPO / "models" / "planner_seed0", REPO / "models" / "planner_seed1"
    assert script.first_difference(seed0 / "model.zip", seed0 / "model.zip") is None
    assert script.first_difference(seed0 / "model.zip", seed1 / "model.zip").startswith("policy.pth/")
    before = (seed0 / "model.json").read_bytes()
    assert script.main([str(seed0), str(seed1)]) == 1  # not the same model: nothing is written
    assert (seed0 / "model.json").read_bytes() == before
    assert script.main([str(seed0), str(tmp_path)]) == 2
