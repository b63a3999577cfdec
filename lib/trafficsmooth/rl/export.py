"""ONNX export of a trained policy: the deployed form, the policy network only (observation in, action out).

The graph maps ``obs`` (batch, n_obs) float32, the observation of :mod:`trafficsmooth.rl.env` (scaled and
clipped to [-1, 1]; with a value-augmented model only its first ``n_policy_obs`` entries are read) to
``accel`` (batch, 1) float32, the mean commanded acceleration in m/s^2 before the AV wrappers (for a policy
trained with an ACC action, ``acc_set_speed`` or ``acc_set_speed_planner``, the ACC set-speed action in [-1, 1];
for ``acc_set_speed_gap`` (batch, 2), the set-speed and gap-setting actions; ``action_type`` says which, and the
output keeps its name ``accel`` for every type so that existing readers find it). The ONNX
metadata carries what a car needs to build the input and interpret the output (JSON strings):
``observation_layout`` (index, entry, unit, scale), ``action`` (what the output is, its unit and bounds; for
the ACC action the ACC's model, constants and gap setting), ``action_type``, ``acc_time_gap``, ``speed_planner``,
``gap_closing_accel``, ``gap_closing_min`` and ``gap_closing_time`` (h_max), ``action_repeat``, the source
model's SHA-256 and its training parameters.

Command line::

    python -m trafficsmooth.export models/planner_seed0/model.zip --out policy.onnx

:class:`OnnxController` runs such a file in the evaluation (``--controller onnx --model policy.onnx``).
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch as th

from ..common import cli
from ..common.outputs import atomic_path, blocking_file
from ..controllers.acc import ACC_PARAMS, MAX_SET_SPEED, TIME_GAP_SETTINGS
from ..controllers.base import register
from ..data.drives import file_sha256
from ..sim.safety import AV_MAX_ACCEL, AV_MAX_DECEL, GapClosing
from .acc_action import GAP_THIRDS, SET_SPEED_SPAN, action_dim, around_planner, chooses_gap
from .env import ACTION_REPEAT
from .observation import GAP_SCALE, HISTORY, N_POLICY_OBS, PLANNER_OFFSETS, SPEED_SCALE
from .policy import BasePolicyController, PolicyController
from .sidecars import read_sidecar

OPSET = 17
INPUT_NAME = "obs"
OUTPUT_NAME = "accel"


def observation_layout() -> list[dict]:
    """The policy observation entries in order: index, entry, unit, scale (the value is entry / scale)."""
    rows = [("AV speed", "m/s", SPEED_SCALE), ("leader speed", "m/s", SPEED_SCALE), ("space gap", "m", GAP_SCALE),
            ("failsafe threshold h_min = 6 v_diff", "m", GAP_SCALE),
            ("gap-closing threshold h_max = max(120, 6 v)", "m", GAP_SCALE)]
    rows += [(f"AV speed {0.1 * (k + 1):.1f} s ago", "m/s", SPEED_SCALE) for k in range(HISTORY)]
    rows += [(f"planner target {int(d)} m downstream", "m/s", SPEED_SCALE) for d in PLANNER_OFFSETS]
    assert len(rows) == N_POLICY_OBS
    return [dict(index=i, entry=e, unit=u, scale=s, clip=[-1.0, 1.0]) for i, (e, u, s) in enumerate(rows)]


class _Actor(th.nn.Module):
    """The deterministic actor of an SB3 policy: mean action of the policy network."""

    def __init__(self, policy):
        super().__init__()
        self.policy_net = policy.mlp_extractor.policy_net
        self.action_net = policy.action_net
        self.n_policy_obs = int(getattr(policy.mlp_extractor, "n_policy_obs", policy.observation_space.shape[0]))

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return self.action_net(self.policy_net(obs[..., : self.n_policy_obs]))


def export_onnx(model_path: str | Path, out: str | Path) -> Path:
    """Export the policy of ``model_path`` (a model saved by :mod:`trafficsmooth.train`) to ``out``."""
    import onnx

    out = Path(out)
    if out.suffix != ".onnx":
        raise ValueError(f"--out must end in .onnx, got {out}")
    if (blocker := blocking_file(out.parent)) is not None:
        raise NotADirectoryError(f"--out {out}: {blocker} is a file, not a folder")
    controller = PolicyController.load(model_path)
    actor = _Actor(controller.policy).eval()
    n_obs = controller.n_obs
    with atomic_path(out) as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
        th.onnx.export(actor, (th.zeros(1, n_obs),), str(tmp), dynamo=False, opset_version=OPSET,
                       input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
                       dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}})
        graph = onnx.load(str(tmp))
        record = read_sidecar(Path(model_path))
        meta = dict(
            observation_layout=observation_layout(), n_obs=n_obs, n_policy_obs=actor.n_policy_obs,
            action=action_metadata(controller), action_type=controller.action_type,
            acc_time_gap=controller.acc_time_gap,
            speed_planner=controller.speed_planner, **controller.gap_closing.to_params(),
            action_repeat=controller.action_repeat, source_model=Path(model_path).name,
            source_model_sha256=file_sha256(model_path), training_parameters=record.get("parameters", {}),
        )
        for key, value in meta.items():
            entry = graph.metadata_props.add()
            entry.key, entry.value = key, json.dumps(value)
        onnx.save(graph, str(tmp))
    return out


def action_metadata(controller: BasePolicyController) -> dict:
    """What the graph's output is: the commanded acceleration, or the ACC action with the ACC's model, constants,
    gap setting (or the rule choosing it) and the set-speed rule (:mod:`trafficsmooth.rl.acc_action`); ``shape``
    is one AV's output."""
    action = controller.action_type
    if action == "accel":
        return dict(entry="commanded acceleration (mean of the policy), before the AV wrappers", unit="m/s^2",
                    shape=[1], wrapper_clip=[AV_MAX_DECEL, AV_MAX_ACCEL])
    base = ("the speed planner's target at the AV (observation entry 10, unscaled: times 40 m/s) when it decides"
            if around_planner(action) else "v the AV's speed when it decides")
    meta = dict(entry=f"ACC set-speed action u (mean of the policy): set speed = clip(base + span u, 0, "
                      f"max_set_speed) with base {base}, held for action_repeat steps",
                unit="1", shape=[action_dim(action)], clip=[-1.0, 1.0], span_m_s=controller.acc_set_speed_span,
                max_set_speed_m_s=MAX_SET_SPEED,
                acc_model="Xiao, Wang & van Arem 2017 (TRR 2623), trafficsmooth.controllers.acc",
                acc_time_gap_s=controller.acc_time_gap, acc_parameters=asdict(ACC_PARAMS),
                acc_output_clip=[AV_MAX_DECEL, AV_MAX_ACCEL])
    if chooses_gap(action):
        meta.update(entry="[u_speed, u_gap] (mean of the policy), held for action_repeat steps: set speed = "
                          f"clip(base + span u_speed, 0, max_set_speed) with base {base}; gap "
                          "setting (time gap, s) = gap_settings_s[0] if u_gap < gap_thirds[0], gap_settings_s[1] "
                          "if u_gap <= gap_thirds[1], else gap_settings_s[2]",
                    gap_settings_s=list(TIME_GAP_SETTINGS), gap_thirds=list(GAP_THIRDS), acc_time_gap_s=None)
    return meta


def read_metadata(path: str | Path) -> dict:
    """The metadata of an exported policy, JSON-decoded."""
    import onnxruntime as ort

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no ONNX policy at {path}; export one with python -m trafficsmooth.export")
    try:
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises its own exception types for bad files
        raise ValueError(f"{path}: not a readable ONNX model ({e})") from None
    raw = session.get_modelmeta().custom_metadata_map
    return {k: json.loads(v) for k, v in raw.items()}


def metadata_gap_closing(meta: dict) -> GapClosing:
    """The gap closing an exported policy was trained with, from its metadata (the paper's where it says none)."""
    return GapClosing.from_params(meta)


@register("onnx")
class OnnxController(BasePolicyController):
    """Runs an exported policy (``path``, .onnx) with ONNX Runtime, as
    :class:`~trafficsmooth.rl.policy.PolicyController` runs the SB3 one; ``speed_planner``, ``action_repeat`` and
    ``gap_closing`` default to its metadata's."""

    def __init__(self, path: str | Path, data_root: str | None = None, *, speed_planner: bool | None = None,
                 action_repeat: int | None = None, gap_closing: GapClosing | None = None):
        import onnxruntime as ort

        meta = read_metadata(path)
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        super().__init__(
            n_obs=int(meta.get("n_obs", self.session.get_inputs()[0].shape[1])),
            speed_planner=bool(meta.get("speed_planner", True) if speed_planner is None else speed_planner),
            action_repeat=int(meta.get("action_repeat", ACTION_REPEAT) if action_repeat is None else action_repeat),
            data_root=data_root,
            gap_closing=metadata_gap_closing(meta) if gap_closing is None else gap_closing,
            action=str(meta.get("action_type", "accel")),
            acc_time_gap=float(meta.get("acc_time_gap", TIME_GAP_SETTINGS[0])),
            acc_set_speed_span=float(meta.get("action", {}).get("span_m_s", SET_SPEED_SPAN)))
        width = self.session.get_outputs()[0].shape[-1]
        if width != action_dim(self.action_type):
            raise ValueError(f"{path}: the graph's output has {width} entries per AV, its action_type "
                             f"{self.action_type!r} {action_dim(self.action_type)}: not an export of this package")

    @classmethod
    def make(cls, model: str | None = None, **kwargs) -> OnnxController:
        """``--controller onnx --model PATH``: the controller of ``model``, which it needs."""
        if model is None:
            raise ValueError(f"--controller {cls.name} needs --model PATH (an ONNX export (trafficsmooth.export))")
        return cls(model, **kwargs)

    def actions(self, obs: np.ndarray) -> np.ndarray:
        return self.shape_actions(self.session.run(None, {INPUT_NAME: obs})[0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=cli.prog_name("trafficsmooth.export"), description=__doc__.splitlines()[0])
    cli.add_debug_flag(ap)
    ap.add_argument("model", help="trained model (.zip saved by trafficsmooth.train)")
    ap.add_argument("--out", required=True, help="the ONNX file to write (.onnx)")
    args = ap.parse_args(argv)
    path = export_onnx(args.model, args.out)
    print(f"wrote {path} ({path.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
