"""What an episode of the training environment is (:class:`EpisodeSettings`, :class:`EnvConfig`): the platoon, the
horizon, the observation switches, the humans, the spawn rule, the action, the gap closing, the drives and the
reward weights, with their checks. Its own module (issue 37: no module over 500 lines); :mod:`trafficsmooth.rl.env`
re-exports every name.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..controllers.acc import TIME_GAP_SETTINGS, check_time_gap
from ..data.drives import load_splits
from ..sim.idm import DEFAULT_IDM, IDM_SETS
from ..sim.safety import PAPER_GAP_CLOSING, GapClosing, human_accel_bounds
from ..sim.simulator import SPAWN_RULES
from .acc_action import ACTION_TYPES, SET_SPEED_SPAN, check_action_type, check_span
from .observation import N_POLICY_OBS, N_VALUE_ONLY_OBS
from .reward import RewardWeights

ACTION_REPEAT = 10
HORIZON = 50
EPISODE_ENDS = ("terminal", "time_limit", "continuing")
"""What the horizon is to the learner. ``terminal``: a true end, no value bootstrap (the paper's
finite-horizon POMDP). ``time_limit``: a truncation (SB3 bootstraps V(s_T)). ``continuing``: not signalled
at all, as in the authors' code; the platoon jumps to a new chunk and the value targets run across it."""
EPISODE_CHOICES: dict[str, tuple] = {"episode_end": EPISODE_ENDS, "spawn": SPAWN_RULES, "idm": tuple(IDM_SETS),
                                     "action": ACTION_TYPES, "acc_time_gap": TIME_GAP_SETTINGS}
"""The allowed values of the enumerated episode settings."""


@dataclass(frozen=True)
class EpisodeSettings:
    """The settings of a training episode that a run chooses: platoon, horizon, observation switches, IDM
    set, spawn rule and action. Declared once, here: :class:`EnvConfig` and
    :class:`~trafficsmooth.rl.train.TrainSettings` both derive from it. Each field's docstring is its
    ``--help`` text. The AV wrapper's gap closing is a setting of both too: one
    :class:`~trafficsmooth.sim.safety.GapClosing` in :class:`EnvConfig`, its three written-out names
    (:data:`~trafficsmooth.sim.safety.GAP_CLOSING_PARAMS`) in ``TrainSettings``."""

    n_humans: int = 24
    """IDM humans behind the AV in each training platoon."""
    horizon: int = HORIZON
    """Policy steps per episode (the paper's 50, i.e. 50 s at action_repeat 10)."""
    action_repeat: int = ACTION_REPEAT
    """Simulation steps of 0.1 s per policy action."""
    speed_planner: bool = True
    """Feed the speed planner's targets; false: the constant DEFAULT_TARGET_SPEED (the paper's ablation)."""
    augmented_value: bool = True
    """The value function also sees the value-only observations (§III-B, the augmented value function)."""
    episode_end: str = "terminal"
    """What the horizon is to the learner: terminal, time_limit or continuing (env.EPISODE_ENDS)."""
    idm: str = DEFAULT_IDM
    """IDM set of the humans (idm.IDM_SETS)."""
    spawn: str = "authors"
    """Start gaps of each training chunk: authors (3 s / 1.1 s headways, the default: see README, "Choices")
    or equilibrium (the IDM equilibrium gap; the setting of a model whose sidecar names none,
    sidecars.LEGACY_DEFAULTS) (sim.SPAWN_RULES)."""
    action: str = "accel"
    """What the policy's action is: accel (the paper's acceleration), or the set speed of an ACC that drives the AV:
    acc_set_speed (around the AV's speed), acc_set_speed_planner (around the planner's target), acc_set_speed_gap
    (around the AV's speed, and the gap setting as a second action) or acc_set_speed_planner_gap (around the
    planner's target, and the gap setting) (rl.acc_action.ACTION_TYPES)."""
    acc_time_gap: float = TIME_GAP_SETTINGS[0]
    """The ACC's gap setting (s) under action=acc_set_speed and acc_set_speed_planner: one of
    controllers.acc.TIME_GAP_SETTINGS (the gap-choosing actions choose their own)."""
    acc_set_speed_span: float = SET_SPEED_SPAN
    """Under the ACC actions: the set speed's change (m/s) from its base (the AV's speed or the planner's target) at
    u = -1 and +1, in (0, 35.76] (rl.acc_action.SET_SPEED_SPAN, 5 m/s, by default)."""
    human_accel: str = "none"
    """Bounds of every follower's acceleration, applied after the safe-speed bound: none (the paper's, the default),
    authors ([-4, 1.5] m/s^2, the authors' simulator) or LOWER,UPPER in m/s^2 (sim.safety.human_accel_bounds)."""


@dataclass(frozen=True)
class EnvConfig(EpisodeSettings):
    """What an episode is: the :class:`EpisodeSettings`, plus the AV wrapper's gap closing, the drives, the
    reward weights and the data folder."""

    gap_closing: GapClosing = PAPER_GAP_CLOSING
    """The AV wrapper's gap closing: forced acceleration (m/s^2) at or beyond h_max = max(g, τ v), g (m), τ (s);
    the paper's 1.5 m/s^2, 120 m and 6 s."""

    drives: tuple[str, ...] = ()
    """Training drives by name; empty = the four of data/splits.json."""
    reward: RewardWeights = RewardWeights()
    """Weights c1..c4 of the reward terms (:data:`REWARD_SETS` names some)."""
    data_root: str | None = None
    """I-24 data folder; None: ``$I24_DATA``, else ../shared/data/i24."""

    def __post_init__(self) -> None:
        if self.episode_end not in EPISODE_ENDS:
            raise ValueError(f"episode_end must be one of {EPISODE_ENDS}, got {self.episode_end!r}")
        if self.spawn not in SPAWN_RULES:
            raise ValueError(f"spawn must be one of {SPAWN_RULES}, got {self.spawn!r}")
        check_action_type(self.action)
        check_time_gap(self.acc_time_gap, "acc_time_gap")
        check_span(self.acc_set_speed_span)
        human_accel_bounds(self.human_accel)

    @property
    def n_obs(self) -> int:
        return N_POLICY_OBS + (N_VALUE_ONLY_OBS if self.augmented_value else 0)

    def drive_names(self) -> tuple[str, ...]:
        return self.drives or tuple(load_splits()["train"])
