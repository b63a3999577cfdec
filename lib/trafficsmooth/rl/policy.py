"""The augmented-value-function actor-critic (§III-B) and the controller that drives AVs with a trained policy.

:class:`AugmentedValuePolicy` is an SB3 ``ActorCriticPolicy`` whose policy network reads only the first
``n_policy_obs`` entries of the observation, while the value network reads all of them (the policy
entries plus the value-only ones of :mod:`trafficsmooth.rl.env`). Both are 4 hidden layers of 64, tanh.

:class:`PolicyController` runs a trained policy on every AV of an evaluation platoon, all AVs in one
batched forward pass, holding each action for ``action_repeat`` steps as in training (what it shares with the
ONNX controller of :mod:`trafficsmooth.rl.export` is :class:`BasePolicyController`).
"""

from __future__ import annotations

import json
import pickle
import zipfile
from abc import abstractmethod
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

from ..controllers.acc import TIME_GAP_SETTINGS, check_time_gap
from ..controllers.base import Controller, register
from ..controllers.planner import ConstantPlanner, make_planner
from ..data.drives import load_drive
from ..sim.safety import GapClosing
from ..sim.simulator import Simulator
from . import fast as fast_kernel
from .acc_action import SET_SPEED_SPAN, ACCActuator, action_dim, check_action_type, check_span, chooses_gap
from .env import ACTION_REPEAT
from .multiagent import OTHER_AV_ENTRIES, other_av_slots
from .observation import HISTORY, N_POLICY_OBS, N_VALUE_ONLY_OBS, PLANNER_OFFSETS, observe_av
from .sidecars import read_sidecar

if TYPE_CHECKING:
    from gymnasium import spaces

NET_ARCH = dict(pi=[64, 64, 64, 64], vf=[64, 64, 64, 64])
ACTION_MEANS = ("linear", "tanh")
"""The Gaussian policy's mean: ``linear`` (SB3's, unbounded: the paper's) or ``tanh`` (squashed into (-1, 1), the
range of the ACC actions; the sampled action is still Gaussian around it, clipped to the action space)."""


def _mlp(n_in: int, sizes: list[int], activation: type[nn.Module]) -> tuple[nn.Sequential, int]:
    layers: list[nn.Module] = []
    for n_out in sizes:
        layers += [nn.Linear(n_in, n_out), activation()]
        n_in = n_out
    return nn.Sequential(*layers), n_in


class AugmentedValueExtractor(nn.Module):
    """Policy MLP on ``features[..., :n_policy_obs]``; value MLP on all features."""

    def __init__(self, feature_dim: int, n_policy_obs: int, net_arch: dict, activation_fn: type[nn.Module]):
        super().__init__()
        if n_policy_obs > feature_dim:
            raise ValueError(f"n_policy_obs={n_policy_obs} exceeds the observation size {feature_dim}")
        self.n_policy_obs = n_policy_obs
        self.policy_net, self.latent_dim_pi = _mlp(n_policy_obs, list(net_arch["pi"]), activation_fn)
        self.value_net, self.latent_dim_vf = _mlp(feature_dim, list(net_arch["vf"]), activation_fn)

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features[..., : self.n_policy_obs])

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)


class AugmentedValuePolicy(ActorCriticPolicy):
    """Actor-critic whose actor sees only the policy observations (SB3 custom policy); ``action_mean``
    (:data:`ACTION_MEANS`) "tanh" ends the action head with a tanh, so that the mean (the deterministic action)
    stays inside (-1, 1)."""

    def __init__(self, *args, n_policy_obs: int = N_POLICY_OBS, action_mean: str = "linear", **kwargs):
        if action_mean not in ACTION_MEANS:
            raise ValueError(f"action_mean must be one of {ACTION_MEANS}, got {action_mean!r}")
        self.n_policy_obs = n_policy_obs
        self.action_mean = action_mean
        kwargs.setdefault("net_arch", NET_ARCH)
        kwargs.setdefault("activation_fn", nn.Tanh)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        if self.action_mean == "tanh":
            # the optimizer already holds the linear head's parameters; the tanh adds none
            self.action_net = nn.Sequential(self.action_net, nn.Tanh())

    def _build_mlp_extractor(self) -> None:
        arch = self.net_arch if isinstance(self.net_arch, dict) else dict(pi=self.net_arch, vf=self.net_arch)
        # SB3 annotates mlp_extractor as its MlpExtractor; it calls only what AugmentedValueExtractor has too
        # (forward_actor, forward_critic, latent_dim_pi, latent_dim_vf)
        extractor = AugmentedValueExtractor(self.features_dim, self.n_policy_obs, arch, self.activation_fn)
        self.mlp_extractor = extractor  # type: ignore[assignment]

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data["n_policy_obs"] = self.n_policy_obs
        data["action_mean"] = self.action_mean
        return data


def stored_policy_module(path: str | Path) -> str | None:
    """The module that ``path`` (an SB3 zip) names for its policy class, or None if it cannot say."""
    try:
        with zipfile.ZipFile(path) as z:
            return json.loads(z.read("data"))["policy_class"]["__module__"]
    except (OSError, KeyError, TypeError, ValueError, zipfile.BadZipFile):
        return None


def load_ppo(path: str | Path, env=None, device: str = "cpu", **kwargs) -> PPO:
    """``PPO.load`` of a model saved by :mod:`trafficsmooth.rl.train`; the only way the package loads a model.

    A model stores its policy class by the import path it had when it was trained (the committed ones store
    ``trafficsmooth.policy.AugmentedValuePolicy``, a module this package does not have): one whose class comes from
    this package gets :class:`AugmentedValuePolicy` instead of unpickling it; any other keeps its own class (and
    :func:`check_policy` then says why it is not a policy of ours). ``env`` and ``kwargs`` go to ``PPO.load``."""
    module = stored_policy_module(path)
    if module is not None and (module == "trafficsmooth" or module.startswith("trafficsmooth.")):
        kwargs["custom_objects"] = {"policy_class": AugmentedValuePolicy, **kwargs.get("custom_objects", {})}
    return PPO.load(path, env=env, device=device, **kwargs)


def n_observations(space: spaces.Space) -> int:
    """Entries of a flat observation space (an AV policy's is a Box vector, :func:`check_policy`)."""
    if space.shape is None:
        raise ValueError(f"the observation space {space} has no shape; expected a Box vector")
    return int(np.prod(space.shape))


def check_policy(policy, path: str | Path, action: str = "accel") -> None:
    """Raise ValueError naming ``path`` unless ``policy`` can drive an AV: a Box observation of at least the
    :data:`~trafficsmooth.rl.observation.N_POLICY_OBS` policy entries and a continuous action of the entries
    ``action`` has (:data:`~trafficsmooth.rl.acc_action.ACTION_DIMS`: one, an acceleration in m/s^2 or a set-speed
    action; two under ``acc_set_speed_gap``)."""
    from gymnasium import spaces

    obs, act = policy.observation_space, policy.action_space
    if not isinstance(obs, spaces.Box) or len(obs.shape) != 1 or obs.shape[0] < N_POLICY_OBS:
        raise ValueError(f"{path}: the policy observes {obs}; an AV policy observes a vector of at least "
                         f"{N_POLICY_OBS} entries (trafficsmooth.rl.env)")
    dim = action_dim(action)
    if not isinstance(act, spaces.Box) or act.shape != (dim,):
        what = ("one acceleration" if action == "accel" else "two actions (set speed, gap setting)"
                if chooses_gap(action) else "one set-speed action")
        raise ValueError(f"{path}: the policy acts in {act}; an AV policy of action={action!r} gives {what}, "
                         f"Box shape ({dim},)")


class BasePolicyController(Controller):
    """Drives every AV of a simulator with a policy that maps observations to actions (:meth:`actions`), all AVs
    in one batch, each action held for ``action_repeat`` steps: the trained policy and its ONNX export.

    Args:
        n_obs: entries of the observation the policy reads (the policy entries first, then any value-only ones,
            left at 0).
        speed_planner: whether the policy was trained with the planner (else it sees 33 m/s targets).
        action_repeat: simulation steps per decision (10, as in training).
        data_root: I-24 data folder, where the planner reads the drive's INRIX speeds.
        gap_closing: the gap closing the policy was trained with (the simulator applies its acceleration; its
            h_max = max(g, τ v) is the evaluation's default); the paper's by default.
        action: what the policy's action is (:data:`trafficsmooth.rl.acc_action.ACTION_TYPES`): an acceleration,
            or the set speed (and under ``acc_set_speed_gap`` the gap setting) of an ACC
            (:class:`~trafficsmooth.rl.acc_action.ACCActuator`) with gap setting ``acc_time_gap`` (s), which then
            drives the AV at every step.
        acc_set_speed_span: under the ACC actions, the set speed's change (m/s) at u = -1 and +1 (the training
            setting of the same name).
        targets_from: where a planner policy's targets come from: None, the run's drive (the paper's);
            "constant", the constant 33 m/s a policy trained without the planner sees; or another drive (a name or
            a trajectory.csv), whose planner then gives the targets (a test of whether the policy uses them).
    """

    def __init__(self, n_obs: int, speed_planner: bool = True, action_repeat: int = ACTION_REPEAT,
                 data_root: str | None = None, gap_closing: GapClosing | None = None, action: str = "accel",
                 acc_time_gap: float = TIME_GAP_SETTINGS[0], targets_from: str | None = None,
                 acc_set_speed_span: float = SET_SPEED_SPAN):
        super().__init__(gap_closing)
        self.targets_from = targets_from
        self.n_obs = n_obs
        self.speed_planner = speed_planner
        self.action_repeat = action_repeat
        self.data_root = data_root
        self.action_type = check_action_type(action)
        self.acc_time_gap = float(check_time_gap(acc_time_gap, "acc_time_gap"))
        self.acc_set_speed_span = check_span(acc_set_speed_span)
        self.acc: ACCActuator | None = None

    @abstractmethod
    def actions(self, obs: np.ndarray) -> np.ndarray:
        """Mean actions of the policy for observations (n_avs, n_obs) float32 (:meth:`shape_actions`):
        accelerations (m/s^2), or ACC actions in [-1, 1]."""

    def shape_actions(self, raw: np.ndarray) -> np.ndarray:
        """A policy's output (n_avs, action_dim) as floats: (n_avs,) accelerations or set-speed actions, or
        (n_avs, 2) (u_speed, u_gap) under ``acc_set_speed_gap``."""
        a = np.asarray(raw, dtype=float)
        return a.reshape(len(a), -1) if action_dim(self.action_type) > 1 else a.reshape(-1)

    def reset(self, sim: Simulator, drive=None) -> None:
        """Start a run on ``sim`` behind ``drive``. A policy trained with the speed planner needs the drive (the
        planner's targets come from its INRIX, real or synthetic): without one it is a ValueError, as for the
        FollowerStopper with the planner's U; a policy trained without the planner needs none."""
        if drive is None and self.speed_planner:
            raise ValueError("this policy was trained with the speed planner, whose targets come from the drive: "
                             "pass the drive to reset (or load a policy trained with speed_planner=False)")
        self.planner = planner_of(drive, self.speed_planner, self.data_root, self.targets_from)
        v = sim.state.v[sim.av_rows, sim.av_cols]
        self.recent = np.repeat(v[:, None], HISTORY + 1, axis=1)
        self.action = np.zeros(sim.n_avs)
        self.steps = 0
        self.acc = None
        if self.action_type != "accel":
            _, _, gap, _ = sim.av_view()
            self.acc = ACCActuator(self.acc_time_gap, action=self.action_type, fast=fast_kernel.enabled(),
                                   span=self.acc_set_speed_span)
            self.acc.reset(v, gap)

    def targets(self, sim: Simulator) -> np.ndarray:
        """The planner targets (m/s) the AVs observe, (n_avs, len(PLANNER_OFFSETS)); column 0 is at the AV."""
        x = sim.av_view()[3]
        return self.planner.targets(np.full(len(x), sim.k * sim.dt), x, PLANNER_OFFSETS)

    def observe(self, sim: Simulator, targets: np.ndarray | None = None) -> np.ndarray:
        """The observations (n_avs, n_obs) float32, value-only entries at 0; ``targets``: :meth:`targets`'s."""
        v, v_lead, gap, _ = sim.av_view()
        targets = self.targets(sim) if targets is None else targets
        obs = np.zeros((len(v), self.n_obs), dtype=np.float32)
        obs[:, :N_POLICY_OBS] = observe_av(v, v_lead, gap, self.recent[:, -2::-1], targets, gap_closing=sim.gap_closing)
        return obs

    def act(self, sim: Simulator) -> np.ndarray:
        v = sim.state.v[sim.av_rows, sim.av_cols]
        if self.steps > 0:
            self.recent = np.concatenate([self.recent[:, 1:], v[:, None]], axis=1)
        if self.steps % self.action_repeat == 0:
            targets = self.targets(sim)
            self.action = self.actions(self.observe(sim, targets))
            if self.acc is not None:
                self.acc.decide(self.action, v, targets[:, 0])
        self.steps += 1
        if self.acc is not None:
            return self.acc.accel(*sim.av_view()[:3])
        return self.action


TARGET_SOURCES = ("constant",)
"""Named sources of a policy's planner targets besides the run's drive (None) and another drive's name."""


def planner_of(drive, speed_planner: bool, data_root: str | None, targets_from: str | None = None):
    """The planner whose targets a policy sees (:class:`BasePolicyController`'s ``targets_from``)."""
    if targets_from is None or not speed_planner:
        return make_planner(drive, speed_planner, data_root)
    if targets_from == "constant":
        return ConstantPlanner()
    return make_planner(load_drive(targets_from, data_root), True, data_root)


@register("rl")
class PolicyController(BasePolicyController):
    """Drives every AV of a simulator with a trained SB3 policy (deterministic: the mean action).

    Args:
        policy: the trained SB3 policy.
        speed_planner, action_repeat, data_root, gap_closing, action, acc_time_gap, acc_set_speed_span: as
            :class:`BasePolicyController`.
    """

    def __init__(self, policy: ActorCriticPolicy, speed_planner: bool = True, action_repeat: int = ACTION_REPEAT,
                 data_root: str | None = None, gap_closing: GapClosing | None = None, action: str = "accel",
                 acc_time_gap: float = TIME_GAP_SETTINGS[0], targets_from: str | None = None,
                 acc_set_speed_span: float = SET_SPEED_SPAN):
        self.policy = policy.eval()
        super().__init__(n_observations(policy.observation_space), speed_planner, action_repeat, data_root,
                         gap_closing, action, acc_time_gap, targets_from, acc_set_speed_span)

    @classmethod
    def make(cls, model: str | None = None, **kwargs) -> PolicyController:
        """``--controller rl --model PATH``: :meth:`load` of ``model``, which it needs."""
        if model is None:
            raise ValueError(f"--controller {cls.name} needs --model PATH (a policy saved by trafficsmooth.train)")
        return cls.load(model, **kwargs)

    @classmethod
    def load(cls, path: str | Path, **kwargs) -> PolicyController:
        """Load ``path`` (a model saved by :mod:`trafficsmooth.train`); its sidecar sets the planner switch
        and the gap closing (acceleration and threshold)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no trained model at {path}; train one with trafficsmooth train")
        record = read_sidecar(path)
        try:
            model = load_ppo(path)
        except (ValueError, KeyError, RuntimeError, EOFError, zipfile.BadZipFile, pickle.UnpicklingError) as e:
            cause = e.__cause__ or e  # SB3 wraps a zipfile error in "Error: the file ... wasn't a zip-file"
            raise ValueError(f"{path}: not a readable trained model ({type(cause).__name__}: {cause}); expected "
                             "a model.zip saved by trafficsmooth train") from None
        check_policy(model.policy, path, kwargs.get("action", record.get("parameters", {}).get("action", "accel")))
        if record:
            params = record["parameters"]
            n_obs = n_observations(model.policy.observation_space)
            expected = N_POLICY_OBS + (N_VALUE_ONLY_OBS if params.get("augmented_value", True) else 0)
            if params.get("agents") == "multi":  # a centralised critic's entries (rl.multiagent)
                every = [int(k) for k in str(params.get("ma_av_every", "25,10")).split(",")]
                expected += len(OTHER_AV_ENTRIES) * other_av_slots(int(params.get("ma_n_vehicles", 100)), every,
                                                                   params.get("ma_critic", "own"))
            if n_obs != expected:
                raise ValueError(f"{path.with_suffix('.json')}: the sidecar describes a model with {expected} "
                                 f"observations (augmented_value={params.get('augmented_value', True)}), but "
                                 f"{path.name} has {n_obs}: the sidecar belongs to another model")
            kwargs.setdefault("speed_planner", bool(params.get("speed_planner", True)))
            kwargs.setdefault("action_repeat", int(params.get("action_repeat", ACTION_REPEAT)))
            kwargs.setdefault("action", params["action"])
            kwargs.setdefault("acc_time_gap", float(params["acc_time_gap"]))
            kwargs.setdefault("acc_set_speed_span", float(params["acc_set_speed_span"]))
            kwargs.setdefault("gap_closing", GapClosing.from_params(params))
        elif "speed_planner" not in kwargs:
            import warnings

            warnings.warn(f"{path}: no sidecar {path.with_suffix('.json').name}; assuming the policy was trained "
                          "with the speed planner (pass speed_planner=False otherwise)", stacklevel=2)
        return cls(model.policy, **kwargs)

    def actions(self, obs: np.ndarray) -> np.ndarray:
        with th.no_grad():
            return self.shape_actions(self.policy._predict(th.as_tensor(obs), deterministic=True).numpy())
