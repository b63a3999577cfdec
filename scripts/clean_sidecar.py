"""Give a committed model whose sidecar says it was trained from a dirty tree the sidecar of a clean retraining,
when the retraining reproduces its weights bit for bit (issue 37).

    python scripts/clean_sidecar.py models/multiagent/sub_platoon/seed0 RETRAINED_DIR

``RETRAINED_DIR`` is a finished training of the model's own settings from a clean commit (``TrainSettings.of_model``,
e.g. ``trafficsmooth train`` or ``rl.train.train``). Every tensor of the two models is compared (the policy, the
optimiser's state, SB3's other variables). Identical: the committed ``model.zip`` is kept (its bytes are the ones
the figures' records name; a zip of the same tensors differs only in SB3's timestamps) and the retraining's
``model.json`` and ``progress.csv`` replace the committed ones, the sidecar's ``model_sha256`` being the kept zip's
and ``retrained_identical`` saying from which commit. Not identical: nothing changes, the first difference is
printed, exit 1. Bad arguments: exit 2.
"""

from __future__ import annotations

import io
import shutil
import sys
import zipfile
from pathlib import Path

import torch

from trafficsmooth.common.outputs import json_text, write_text
from trafficsmooth.data.drives import file_sha256
from trafficsmooth.rl.sidecars import read_sidecar

TENSOR_ENTRIES = ("policy.pth", "policy.optimizer.pth", "pytorch_variables.pth")


def _flat(obj, prefix: str = ""):
    """(path, value) of every leaf of a loaded state (dicts, lists, tensors, numbers)."""
    if isinstance(obj, dict):
        for key in sorted(obj, key=str):
            yield from _flat(obj[key], f"{prefix}/{key}")
    elif isinstance(obj, list | tuple):
        for i, value in enumerate(obj):
            yield from _flat(value, f"{prefix}[{i}]")
    else:
        yield prefix, obj


def first_difference(a: Path, b: Path) -> str | None:
    """Where the tensors of two ``model.zip`` differ first, or None if every one is bit-identical."""
    with zipfile.ZipFile(a) as za, zipfile.ZipFile(b) as zb:
        for entry in TENSOR_ENTRIES:
            x = torch.load(io.BytesIO(za.read(entry)), map_location="cpu", weights_only=False)
            y = torch.load(io.BytesIO(zb.read(entry)), map_location="cpu", weights_only=False)
            fx, fy = list(_flat(x)), list(_flat(y))
            if [p for p, _ in fx] != [p for p, _ in fy]:
                return f"{entry}: other entries"
            for (path, u), (_, v) in zip(fx, fy, strict=True):
                same = torch.equal(u, v) if isinstance(u, torch.Tensor) and isinstance(v, torch.Tensor) else u == v
                if not same:
                    return f"{entry}{path}"
    return None


def main(argv: list[str]) -> int:
    if len(argv) != 2 or not all((Path(p) / "model.zip").is_file() for p in argv):
        print("error: give the committed model's folder and the retrained one, each holding model.zip",
              file=sys.stderr)
        return 2
    committed, retrained = (Path(p) for p in argv)
    diff = first_difference(committed / "model.zip", retrained / "model.zip")
    if diff is not None:
        print(f"{committed}: the retraining differs ({diff}); kept as it was")
        return 1
    sidecar = read_sidecar(retrained / "model.zip")
    if str(sidecar.get("git_commit", "")).endswith("-dirty"):
        print(f"error: {retrained} was trained from a dirty tree too", file=sys.stderr)
        return 2
    sidecar["model_sha256"] = file_sha256(committed / "model.zip")
    sidecar["retrained_identical"] = {"git_commit": sidecar.get("git_commit"),
                                      "previous_git_commit": read_sidecar(committed / "model.zip").get("git_commit")}
    write_text(committed / "model.json", json_text(sidecar))
    shutil.copyfile(retrained / "progress.csv", committed / "progress.csv")
    print(f"{committed}: weights identical to a retraining at {sidecar.get('git_commit')}; clean sidecar written")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
