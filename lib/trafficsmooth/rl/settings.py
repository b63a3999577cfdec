"""The settings of one training (:class:`TrainSettings`): the episode's (:class:`~trafficsmooth.rl.env.EpisodeSettings`)
plus PPO's, the networks', the action's and the multi-agent variant's, with their checks (:class:`SettingError`).

Its own module (issue 37) so that the checkpoints, the sidecars and the policy name a training's settings without
importing the training loop (:mod:`trafficsmooth.rl.train`, which re-exports these names).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, fields

from ..sim.safety import (
    AV_MAX_DECEL,
    GAP_CLOSING_ACCEL,
    GAP_CLOSING_MIN,
    GAP_CLOSING_TIME,
    GapClosing,
    human_accel_bounds,
)
from . import fast as fast_kernel
from .acc_action import SET_SPEED_SPAN, check_span
from .env import EPISODE_CHOICES, EnvConfig, EpisodeSettings
from .multiagent import CRITICS, ENERGY_SCOPES, MultiAgentConfig
from .policy import ACTION_MEANS
from .reward import REWARD_SETS
from .sidecars import read_sidecar


@dataclass(frozen=True)
class TrainSettings(EpisodeSettings):
    """Everything that defines a training run: the episode's settings (:class:`~trafficsmooth.rl.env.EpisodeSettings`,
    shared with the environment's :class:`~trafficsmooth.rl.env.EnvConfig`), the AV wrapper's gap closing and
    PPO's. Written to the model's sidecar flat: its keys are the settings of grid and sweep files, so the gap
    closing is its three written-out settings here (:data:`~trafficsmooth.sim.safety.GAP_CLOSING_PARAMS`), one
    :class:`~trafficsmooth.sim.safety.GapClosing` as :attr:`gap_closing`. Each field's docstring is its
    ``--help`` text."""

    gap_closing_accel: float = GAP_CLOSING_ACCEL
    """Acceleration the AV wrapper forces at or beyond h_max (m/s^2): 1.5 in the paper, 1.0 in the authors'
    code."""
    gap_closing_min: float = GAP_CLOSING_MIN
    """g of the AV wrapper's h_max = max(g, τ v) (m); the paper's 120 m."""
    gap_closing_time: float = GAP_CLOSING_TIME
    """τ of the AV wrapper's h_max = max(g, τ v) (s); the paper's 6 s."""
    failsafe_decel: float = AV_MAX_DECEL
    """Braking of the AV's TTC failsafe at or below h_min (m/s^2, < 0): -3 in the paper, -4 in the authors' code."""
    seed: int = 0
    """Seed of the policy's initial weights, SB3's sampling and the environment's random stream."""
    iterations: int = 2500
    """PPO iterations (rollout + update); the paper's 2,500."""
    n_envs: int = 100
    """Parallel platoons per rollout (the paper's "100 simulation rollouts" per batch)."""
    n_steps: int = 90
    """Policy steps per platoon (agents=multi: per AV) per rollout: a batch is n_envs x n_steps = 9,000 steps
    (agents=multi: the AVs of the n_envs platoons x n_steps)."""
    batch_size: int = 3000
    """PPO minibatch size (the paper's 3,000)."""
    n_epochs: int = 5
    """PPO epochs over each batch (the paper's 5)."""
    learning_rate: float = 3e-4
    """Adam learning rate (the paper's 3e-4)."""
    gamma: float = 0.999
    """Discount factor (the paper's 0.999)."""
    gae_lambda: float = 0.99
    """GAE lambda (the paper's 0.99)."""
    reward: str = "paper"
    """Reward weight set (rl.reward.REWARD_SETS)."""
    checkpoint_every: int = 100
    """Save a checkpoint every N iterations (a killed run resumes from the last one)."""
    torch_threads: int = 1
    """torch threads of the PPO update (one: the networks are small)."""
    action_mean: str = "linear"
    """The Gaussian policy's mean: linear (unbounded, the paper's) or tanh (squashed into (-1, 1); ACC actions only,
    whose range it is: the variant against bang-bang set speeds, rl.policy.ACTION_MEANS)."""
    agents: str = "single"
    """Training platoons: single (one AV + n_humans humans per platoon, the paper's) or multi (several AVs per
    platoon of ma_n_vehicles, each AV an agent with the one shared policy, rl.multiagent; n_envs is then the
    number of platoons)."""
    ma_n_vehicles: int = 100
    """agents=multi: followers (AVs and humans) per training platoon, at most 128."""
    ma_av_every: str = "25,10"
    """agents=multi: the penetrations drawn per platoon and episode, "an AV every k followers", comma-separated
    (25: 4 %, 10: 10 %), each on n_envs / (number of them) platoons."""
    ma_energy_scope: str = "sub_platoon"
    """agents=multi: the vehicles of an agent's energy term: sub_platoon (the AV and the humans behind it up to
    the next AV) or whole_platoon (its platoon's every follower) (rl.multiagent.ENERGY_SCOPES)."""
    ma_critic: str = "own"
    """agents=multi: what the augmented value function sees: own (each agent's own value-only entries) or
    centralised (also the other AVs of its platoon: speed, gap, leader speed, rank; rl.multiagent.CRITICS). The
    policy sees neither (no communication)."""
    ma_chained_episodes: int = 1
    """agents=multi: episodes a platoon drives in a row on one chunk before it is spawned anew: 1, every episode
    spawns (the authors' rule, the default); k > 1 chains k episodes on one continuous chunk of k x horizon, each
    still an episode to the learner, so that later episodes start inside the waves the platoon has built
    (rl.multiagent.MultiAgentConfig.chained_episodes)."""

    @property
    def n_rows(self) -> int:
        """Rows of the training VecEnv: n_envs platoons (agents=single), or the AVs of n_envs platoons
        (agents=multi: :meth:`MultiAgentConfig.n_agents <trafficsmooth.rl.multiagent.MultiAgentConfig.n_agents>`,
        the same in every episode)."""
        if self.agents == "multi":
            return self.multi_agent_config().n_agents(self.n_envs)
        return self.n_envs

    @property
    def steps_per_iteration(self) -> int:
        """Environment steps of one rollout: VecEnv rows x n_steps."""
        return self.n_rows * self.n_steps

    @property
    def av_every(self) -> tuple[int, ...]:
        """:attr:`ma_av_every` as integers (ValueError if it is not a comma-separated list of integers)."""
        return tuple(int(k) for k in self.ma_av_every.split(","))

    @property
    def gap_closing(self) -> GapClosing:
        """The gap-closing settings as one value (ValueError where g or τ is not > 0: see :meth:`validate`)."""
        return GapClosing.from_params(asdict(self))

    @classmethod
    def of_model(cls, model_path: str | os.PathLike) -> TrainSettings:
        """The settings a model (``model.zip``) was trained with, from its sidecar (upgraded: a setting it lacks
        gets the value such a model was trained with, :data:`~trafficsmooth.rl.sidecars.LEGACY_DEFAULTS`); its
        entries that are no setting (seed bookkeeping of older versions) are left out."""
        params = read_sidecar(model_path).get("parameters", {})
        return cls(**{f.name: params[f.name] for f in fields(cls) if f.name in params})

    def env_config(self, data_root: str | None = None) -> EnvConfig:
        """The environment of this run: its episode settings, its gap closing, the weights of its reward set and
        the data folder."""
        return EnvConfig(**{f.name: getattr(self, f.name) for f in fields(EpisodeSettings)},
                         gap_closing=self.gap_closing, reward=REWARD_SETS[self.reward], data_root=data_root)

    def multi_agent_config(self, data_root: str | None = None) -> MultiAgentConfig:
        """The multi-agent environment of this run (agents=multi): :meth:`env_config` in platoons of
        :attr:`ma_n_vehicles` with the penetrations :attr:`ma_av_every` and the energy scope
        :attr:`ma_energy_scope`."""
        return MultiAgentConfig(env=self.env_config(data_root), n_vehicles=self.ma_n_vehicles,
                                av_every=self.av_every, energy_scope=self.ma_energy_scope, critic=self.ma_critic,
                                chained_episodes=self.ma_chained_episodes)

    def validate(self) -> None:
        """Raise :class:`SettingError` naming the first setting that is out of range, and its flag."""
        for f in ("iterations", "n_envs", "n_steps", "batch_size", "n_epochs", "horizon", "action_repeat",
                  "n_humans", "checkpoint_every", "torch_threads"):
            if getattr(self, f) < 1:
                raise SettingError(f, f"must be an integer >= 1, got {getattr(self, f)}")
        if self.seed < 0:
            raise SettingError("seed", f"must be an integer >= 0, got {self.seed}")
        for f, allowed in SETTING_CHOICES.items():
            if getattr(self, f) not in allowed:
                raise SettingError(f, f"must be one of {allowed}, got {getattr(self, f)!r}")
        self._validate_agents()
        self._validate_action()
        if self.steps_per_iteration % self.batch_size:
            rows = "n_envs" if self.agents == "single" else f"the agents of {self.n_envs} platoons ({self.n_rows})"
            raise SettingError("batch_size", f"{self.batch_size} must divide {rows} * n_steps = "
                                             f"{self.steps_per_iteration}")
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise SettingError("learning_rate", f"must be a finite number > 0, got {self.learning_rate}")
        if not 0 < self.gamma <= 1:
            raise SettingError("gamma", f"must be in (0, 1], got {self.gamma}")
        if not 0 <= self.gae_lambda <= 1:
            raise SettingError("gae_lambda", f"must be in [0, 1], got {self.gae_lambda}")
        for f, unit in (("gap_closing_accel", "m/s^2"), ("gap_closing_min", "m"), ("gap_closing_time", "s")):
            if not (math.isfinite(getattr(self, f)) and getattr(self, f) > 0):
                raise SettingError(f, f"must be a finite number > 0 {unit}, got {getattr(self, f)}")
        if not (math.isfinite(self.failsafe_decel) and self.failsafe_decel < 0):
            raise SettingError("failsafe_decel", f"must be a finite number < 0 m/s^2, got {self.failsafe_decel}")
        try:
            human_accel_bounds(self.human_accel)
        except ValueError as e:
            raise SettingError("human_accel", f"is not valid: {e}") from None

    def _validate_action(self) -> None:
        """The settings of the ACC actions: the set-speed span in range, and neither it nor the tanh mean set away
        from its default under the acceleration action (which has no span and spans [-3, 1.5] m/s^2)."""
        try:
            check_span(self.acc_set_speed_span)
        except ValueError as e:
            raise SettingError("acc_set_speed_span", f"is not valid: {e}") from None
        if self.action != "accel":
            return
        if self.action_mean == "tanh":
            raise SettingError("action_mean", "tanh squashes the mean into (-1, 1), the ACC actions' range; the "
                                              "acceleration action spans [-3, 1.5] m/s^2: use an acc_* --action, "
                                              "or --action-mean linear")
        if self.acc_set_speed_span != SET_SPEED_SPAN:
            raise SettingError("acc_set_speed_span", f"{self.acc_set_speed_span} m/s sets the ACC actions' set-speed "
                                                     "span; the acceleration action has none: use an acc_* --action, "
                                                     f"or leave it at {SET_SPEED_SPAN}")

    def _validate_agents(self) -> None:
        """The multi-agent settings: in range under agents=multi, at their defaults under agents=single (where
        they would change nothing but the sidecar), and n_humans at its default under agents=multi."""
        defaults = TrainSettings()
        if self.agents == "single":
            for f in MULTI_AGENT_SETTINGS:
                if getattr(self, f) != getattr(defaults, f):
                    raise SettingError(f, f"applies to --agents multi only; with --agents single leave it at "
                                          f"{getattr(defaults, f)!r}, got {getattr(self, f)!r}")
            return
        if self.n_humans != defaults.n_humans:
            raise SettingError("n_humans", f"is the single-agent platoon's; with --agents multi a platoon is "
                                           f"--ma-n-vehicles followers: leave it at {defaults.n_humans}, got "
                                           f"{self.n_humans}")
        if not 1 <= self.ma_n_vehicles <= fast_kernel.PAIRWISE_MAX:
            raise SettingError("ma_n_vehicles", f"must be an integer in [1, {fast_kernel.PAIRWISE_MAX}], got "
                                                f"{self.ma_n_vehicles}")
        try:
            every = self.av_every
        except ValueError:
            every = ()
        if not every or min(every) < 1:
            raise SettingError("ma_av_every", f"must be comma-separated integers >= 1 (e.g. 25,10), got "
                                              f"{self.ma_av_every!r}")
        if self.n_envs % len(every):
            raise SettingError("n_envs", f"with --agents multi is the number of platoons, a multiple of the "
                                         f"{len(every)} penetrations of --ma-av-every {self.ma_av_every} (each on "
                                         f"as many platoons), got {self.n_envs}")
        if self.ma_chained_episodes < 1:
            raise SettingError("ma_chained_episodes", f"must be an integer >= 1, got {self.ma_chained_episodes}")
        if self.ma_critic == "centralised" and not self.augmented_value:
            raise SettingError("ma_critic", "centralised adds entries only the augmented value function sees: it "
                                            "needs --augmented-value True")


MULTI_AGENT_SETTINGS = ("ma_n_vehicles", "ma_av_every", "ma_energy_scope", "ma_critic", "ma_chained_episodes")
"""The settings of agents=multi (:class:`~trafficsmooth.rl.multiagent.MultiAgentConfig`)."""


class SettingError(ValueError):
    """A training setting out of range; the message names the setting and its command-line flag."""

    def __init__(self, setting: str, problem: str):
        self.setting = setting
        super().__init__(f"{setting} (--{setting.replace('_', '-')}) {problem}")


AGENT_MODES = ("single", "multi")
"""The values of :attr:`TrainSettings.agents`."""

SETTING_CHOICES = {**EPISODE_CHOICES, "reward": tuple(REWARD_SETS), "agents": AGENT_MODES,
                   "ma_energy_scope": ENERGY_SCOPES, "ma_critic": CRITICS, "action_mean": ACTION_MEANS}
"""The allowed values of the enumerated settings (the CLI's ``choices``)."""
