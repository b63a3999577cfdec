"""The RL environment (paper §III-A): one AV behind the trajectory leader, 24 IDM humans behind it.

Each episode replays a random 500-step (50 s) chunk of one of the training drives. One action is held
for ``ACTION_REPEAT`` = 10 simulation steps, so an episode has ``HORIZON`` = 50 actions. The batched
core :class:`PlatoonBatch` steps many platoons in one array call; :class:`TrafficSmoothingVecEnv`
exposes it as a Stable-Baselines3 ``VecEnv`` and :class:`TrafficSmoothingEnv` as one gymnasium ``Env``.

The observation is :mod:`trafficsmooth.rl.observation`'s (its table of entries and scales), the reward
:mod:`trafficsmooth.rl.reward`'s (§III-A.3).

Action: commanded acceleration in [-3, 1.5] m/s^2, then the gap-closing and failsafe wrappers; or an ACC action
(``action``, :mod:`trafficsmooth.rl.acc_action`): a set speed, around the AV's speed or the planner's target, and
under ``acc_set_speed_gap`` also the gap setting (two entries per environment).

Settings the paper leaves open, each a named variant of :class:`EnvConfig` (see the fidelity grid):
``spawn`` (start gaps, :func:`trafficsmooth.sim.simulator.spawn_gaps`), ``idm`` (the humans' parameter set),
``reward`` (the weight set), ``episode_end`` (what the horizon means to the learner) and ``gap_closing`` (the
AV wrapper's :class:`~trafficsmooth.sim.safety.GapClosing`: its forced acceleration at h_max, its g and τ).
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from ..controllers.planner import make_planner_stack
from ..data.drives import load_drive
from ..sim.fuel import METERS_PER_MILE, SECONDS_PER_HOUR, load_fuel_model
from ..sim.idm import free_road_term
from ..sim.safety import (
    AV_MAX_ACCEL,
    AV_MAX_DECEL,
    GAP_CLOSING_PARAMS,
    GapClosing,
)
from ..sim.simulator import VEHICLE_LENGTH, LeaderSchedule, Platoon, Simulator
from . import fast as fast_kernel
from .acc_action import (
    SET_SPEED_SPAN,
    ACCActuator,
    action_dim,
    around_planner,
    batch_actions,
    check_action_type,
)
from .episode import (  # noqa: F401  (the names other modules import from here)
    ACTION_REPEAT,
    EPISODE_CHOICES,
    EPISODE_ENDS,
    HORIZON,
    EnvConfig,
    EpisodeSettings,
)
from .observation import (
    HISTORY,
    N_POLICY_OBS,
    PLANNER_OFFSETS,
    observe_av,
    observe_value_only,
)
from .reward import REWARD_TERMS, reward_terms


class EpisodeState:
    """Checkpointing of a batch of platoons: every attribute but the ones in ``_FIXED`` (set once from the config and
    the data) is episode state."""

    _FIXED: frozenset[str] = frozenset()

    def episode_state(self) -> dict[str, Any]:
        """A deep copy of everything that changes while the platoons drive (the random generator, the chunks,
        the simulator with its vehicles, the AVs' speed histories, the episode's miles and gallons): what a
        checkpoint needs to resume mid-episode bit for bit. About 1.3 MB for 100 single-agent platoons."""
        return copy.deepcopy({k: v for k, v in self.__dict__.items() if k not in self._FIXED})

    def restore_episode_state(self, state: dict[str, Any]) -> None:
        """Put back what :meth:`episode_state` returned (on a batch built with the same config)."""
        unknown = set(state) & self._FIXED
        if unknown:
            raise ValueError(f"episode state holds settings, not state: {sorted(unknown)}")
        self.__dict__.update(copy.deepcopy(state))


class PlatoonBatch(EpisodeState):
    """``n_envs`` training platoons (leader, 1 AV, ``n_humans`` humans) stepped together.

    All episodes have the same horizon and start together, so they also end together; ``reset`` draws
    new chunks for every environment. ``fast`` selects the fused numba kernel of :mod:`trafficsmooth.rl.fast`
    (default: when numba imports and ``TRAFFICSMOOTH_FAST`` is not 0) or the numpy reference path
    (``fast=False``); both give the same results.
    """

    def __init__(self, n_envs: int, config: EnvConfig = EnvConfig(), seed: int | None = None,
                 fast: bool | None = None):
        self.n_envs = n_envs
        self.config = config
        # The fused numba kernel (trafficsmooth.rl.fast) or the numpy reference path; both give the same results.
        self.fast = fast_kernel.enabled() if fast is None else bool(fast)
        if self.fast and not fast_kernel.available():
            raise RuntimeError("fast=True needs numba; install it or pass fast=False")
        self.rng = np.random.default_rng(seed)
        self.drives = [load_drive(n, config.data_root) for n in config.drive_names()]
        self.planner = make_planner_stack(self.drives, config.speed_planner, config.data_root)
        self.platoon = Platoon.from_spec(f"1 AV + {config.n_humans} humans")
        if self.fast and self.platoon.n_followers > fast_kernel.PAIRWISE_MAX:
            if fast:
                warnings.warn(f"fast=True: the numba kernel takes at most {fast_kernel.PAIRWISE_MAX} followers, this "
                              f"platoon has {self.platoon.n_followers}; using the numpy path (same results, slower)",
                              RuntimeWarning, stacklevel=2)
            self.fast = False
        self.chunk_steps = config.horizon * config.action_repeat
        for d in self.drives:
            if d.n_steps <= self.chunk_steps + 1:
                raise ValueError(f"drive {d.name} ({d.n_steps} rows) is shorter than a chunk of {self.chunk_steps}")
        self.fuel = load_fuel_model()
        self._fuel_coeffs = fast_kernel.fuel_array(self.fuel)
        self._constants = fast_kernel.constants_array()  # the gap-closing entries are set at each reset
        self._drive_rows = np.array([d.n_steps for d in self.drives])
        self._scratch = (np.empty(self.platoon.n_followers), np.empty(self.platoon.n_followers))
        self.sim: Simulator = None  # type: ignore[assignment]  # made by reset(), which every step follows
        self.acc: ACCActuator | None = None  # the ACC of an ACC action (episode state: its set speeds, mode, gap)
        self.t_action = 0

    def seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    _FIXED = frozenset({"n_envs", "config", "fast", "drives", "planner", "platoon", "chunk_steps", "fuel",
                        "_fuel_coeffs", "_drive_rows", "_scratch"})
    """Attributes set once by ``__init__`` from the config and the data; everything else is episode state (the
    numba kernel's constants too: their gap-closing entries are the episode's, set at each reset)."""

    def restore_episode_state(self, state: dict[str, Any]) -> None:
        """:meth:`EpisodeState.restore_episode_state`, then the defaults of what an older checkpoint lacks."""
        super().restore_episode_state(state)
        # a checkpoint written before the kernel's later constants (14: the clip always on; 15: the failsafe at -3 and
        # no follower bounds) gets their defaults, which are what that version simulated
        if self._constants.size < fast_kernel.constants_array().size:
            self._constants = np.r_[self._constants, fast_kernel.constants_array()[self._constants.size:]]
        if self.acc is not None and "action" not in vars(self.acc):  # an actuator of before the other ACC actions
            self.acc.action = "acc_set_speed"
        if self.acc is not None and "span" not in vars(self.acc):  # an actuator of before acc_set_speed_span
            self.acc.span = SET_SPEED_SPAN
        if self.sim is not None and "human_safe_speed" not in vars(self.sim):
            self.sim.human_safe_speed = True
        if self.sim is not None and "human_accel" not in vars(self.sim):  # before the followers' bounds existed
            self.sim.human_accel = None
        if self.sim is not None and "gap_closing" not in vars(self.sim):  # a simulator of three loose settings
            loose = {name: vars(self.sim).pop(name) for name in GAP_CLOSING_PARAMS if name in vars(self.sim)}
            self.sim.gap_closing = GapClosing.from_params(loose)

    def reset(self) -> np.ndarray:
        """New chunks for all environments; returns the observations (n_envs, n_obs)."""
        self.drive_idx = self.rng.integers(0, len(self.drives), size=self.n_envs)
        self.starts = np.empty(self.n_envs, dtype=np.int64)
        order = np.argsort(self.drive_idx, kind="stable")
        schedules = []
        for i, d in enumerate(self.drives):
            envs = order[self.drive_idx[order] == i]
            if envs.size == 0:
                continue
            self.starts[envs] = self.rng.integers(0, d.n_steps - self.chunk_steps - 1, size=len(envs))
            schedules.append(LeaderSchedule.from_chunks(d, self.starts[envs], self.chunk_steps))
        leader = LeaderSchedule.stack(schedules)
        self._order = order  # row r of the simulator is environment order[r]
        self._rows = np.empty(self.n_envs, dtype=np.int64)
        self._rows[order] = np.arange(self.n_envs)
        gap_closing = self.config.gap_closing
        self._constants[fast_kernel.C_CLOSE_MIN] = gap_closing.min_gap  # as the simulator's, below
        self._constants[fast_kernel.C_CLOSE_TIME] = gap_closing.time_gap
        self._constants[fast_kernel.C_FAILSAFE_DECEL] = gap_closing.failsafe_decel
        self.sim = Simulator(self.platoon, leader, idm=self.config.idm, spawn=self.config.spawn,
                             gap_closing=gap_closing, human_accel=self.config.human_accel)
        bounds = self.sim.human_accel or (-np.inf, np.inf)
        self._constants[fast_kernel.C_FOLLOWER_MIN_ACCEL], self._constants[fast_kernel.C_FOLLOWER_MAX_ACCEL] = bounds
        self.t_action = 0
        v0 = self.sim.state.v[self._rows, 1]
        self.recent = np.repeat(v0[:, None], HISTORY + 1, axis=1)  # AV speeds, oldest first, current last
        self.cum_miles = np.zeros(self.n_envs)
        self.cum_gallons = np.zeros(self.n_envs)
        self.x_start = self.sim.state.x[self._rows, 1].copy()
        self.leader_span = leader.x[self._rows, -1] - leader.x[self._rows, 0]
        self._constants[fast_kernel.C_HUMAN_SAFE_SPEED] = 1.0 if self.sim.human_safe_speed else 0.0
        self._is_av = fast_kernel.is_av_array(self.platoon.kinds)
        self._idm_coeffs = fast_kernel.idm_array(self.sim.idm)
        self.acc = None
        if self.config.action != "accel":
            v, _, gap, _ = self._av_state()
            self.acc = ACCActuator(self.config.acc_time_gap, action=self.config.action, fast=self.fast,
                                   span=self.config.acc_set_speed_span)
            self.acc.reset(v, gap)
        return self.observe()

    def _av_state(self):
        s, rows = self.sim.state, self._rows
        v, v_lead = s.v[rows, 1], s.v[rows, 0]
        gap = s.x[rows, 0] - s.x[rows, 1] - VEHICLE_LENGTH
        return v, v_lead, gap, s.x[rows, 1]

    def _targets(self, x_av: np.ndarray) -> np.ndarray:
        t = (self.starts + self.sim.k) * self.sim.dt
        return self.planner.targets(t, x_av, PLANNER_OFFSETS, drive=self.drive_idx)

    def observe(self) -> np.ndarray:
        """The observations (n_envs, n_obs), float32; see the module docstring."""
        v, v_lead, gap, x = self._av_state()
        obs = np.empty((self.n_envs, self.config.n_obs))
        observe_av(v, v_lead, gap, self.recent[:, -2::-1], self._targets(x), out=obs[:, :N_POLICY_OBS],
                   gap_closing=self.sim.gap_closing)  # the episode's (a set_attr applies from the next reset)
        if self.config.augmented_value:
            observe_value_only(obs[:, N_POLICY_OBS:], self.t_action, self.config.horizon,
                               self.drive_idx / max(len(self.drives), 1),
                               self.starts / self._drive_rows[self.drive_idx],
                               (x - self.x_start) / np.maximum(self.leader_span, 1.0), self.cum_miles,
                               self.cum_gallons, v_lead, v)
        return obs.astype(np.float32)

    def _repeat_numpy(self, cmd_rows: np.ndarray | Callable[[], np.ndarray]
                      ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """The reference path: ``action_repeat`` simulator steps under the AV commands ``cmd_rows`` (m/s^2,
        (n_envs,) in simulator-row order; or a function giving them before each step). Returns the mean reward
        terms, each (n_envs,), and the AV speed after each step (m/s, (n_envs, action_repeat)); accumulates the
        platoon's miles and gallons."""
        sim, rows, w = self.sim, self._rows, self.config.reward
        terms = {k: np.zeros(self.n_envs) for k in REWARD_TERMS}
        n_rep = self.config.action_repeat
        speeds = np.empty((self.n_envs, n_rep))
        for j in range(n_rep):
            v_before, v_lead_before, gap_before, _ = self._av_state()
            sim.step(cmd_rows() if callable(cmd_rows) else cmd_rows)
            s = sim.state
            vf, af = s.v[rows, 1:], s.a[rows, 1:]
            energy = self.fuel.gallons_per_hour(vf, af)
            step_terms = reward_terms(energy, af[:, 0], gap_before, v_before, v_lead_before, w, sim.gap_closing)
            for k in terms:
                terms[k] += step_terms[k] / n_rep
            self.cum_miles += vf.mean(axis=1) * sim.dt / METERS_PER_MILE
            self.cum_gallons += energy.mean(axis=1) * sim.dt / SECONDS_PER_HOUR
            speeds[:, j] = vf[:, 0]
        return terms, speeds

    def _repeat_fast(self, cmd_rows: np.ndarray | Callable[[], np.ndarray]
                     ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """:meth:`_repeat_numpy` with the fused kernel :func:`trafficsmooth.rl.fast.substep`, one call per step."""
        sim, s, w, n_rep = self.sim, self.sim.state, self.config.reward, self.config.action_repeat
        lead = sim.leader
        terms = np.zeros((len(REWARD_TERMS), self.n_envs))
        speeds = np.empty((self.n_envs, n_rep))
        weights = np.array([w.c1, w.c2, w.c3, w.c4])
        gca = float(sim.gap_closing.accel)
        for j in range(n_rep):
            free_road = free_road_term(s.v[:, 1:], sim.idm)
            cmd = cmd_rows() if callable(cmd_rows) else cmd_rows
            fast_kernel.substep(s.x, s.v, s.a, self._is_av, lead.x, lead.v, lead.accel, sim.k, sim.dt, cmd,
                                free_road, self._idm_coeffs, gca, self._fuel_coeffs, weights, self._constants, n_rep,
                                j, self._order, terms, self.cum_miles, self.cum_gallons, speeds, *self._scratch)
            sim.k += 1
        return dict(zip(REWARD_TERMS, terms, strict=True)), speeds

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, dict[str, np.ndarray]]:
        """Apply one action per environment for ``action_repeat`` steps.

        ``actions``: (n_envs,) or (n_envs, 1), or (n_envs, 2) under ``acc_set_speed_gap``. Returns observations
        (n_envs, n_obs), rewards (n_envs,), whether the episodes ended, and the reward terms and episode metrics
        (each (n_envs,)). A NaN or infinite action is a ValueError (it would reach the planner's index arithmetic
        and the reward), checked once here for both paths.
        """
        # the episode's action type (a set_attr applies from the next reset, as for the other settings)
        action = "accel" if self.acc is None else self.acc.action
        actions = batch_actions(actions, self.n_envs, action)
        repeat = self._repeat_fast if self.fast else self._repeat_numpy
        if self.acc is None:
            terms, speeds = repeat(np.clip(actions, AV_MAX_DECEL, AV_MAX_ACCEL)[self._order])
        else:
            acc = self.acc
            v, _, _, x = self._av_state()
            # the planner's target at the AV: the observation's first planner entry, where the policy decided
            acc.decide(actions, v, self._targets(x)[:, 0] if around_planner(action) else None)
            # both paths take the ACC's accelerations as the AV's command (the numba kernel needs no ACC of its own)
            terms, speeds = repeat(lambda: acc.accel(*self._av_state()[:3])[self._order])
        self.recent = np.concatenate([self.recent, speeds], axis=1)[:, -(HISTORY + 1):]
        self.t_action += 1
        reward = -(terms["energy"] + terms["accel"] + terms["gap_band"] + terms["time_gap"])
        done = self.t_action >= self.config.horizon
        info = dict(terms)
        v, _, gap, _ = self._av_state()
        info.update(av_speed=v, av_gap=gap)
        if done:
            info.update(episode_mpg=self.cum_miles / np.maximum(self.cum_gallons, 1e-12))
        return self.observe(), reward, done, info


def _observation_space(config: EnvConfig, n_obs: int | None = None) -> spaces.Box:
    """Observations in [-1, 1]: ``config``'s entries, or ``n_obs`` (a batch with value-only entries of its own)."""
    return spaces.Box(-1.0, 1.0, shape=(config.n_obs if n_obs is None else n_obs,), dtype=np.float32)


def _action_space(config: EnvConfig) -> spaces.Box:
    """The acceleration (m/s^2) within the AV's limits, or the ACC action in [-1, 1]: shape (1,), or (2,) under
    ``acc_set_speed_gap`` (set speed, gap setting)."""
    if config.action == "accel":
        return spaces.Box(AV_MAX_DECEL, AV_MAX_ACCEL, shape=(1,), dtype=np.float32)
    return spaces.Box(-1.0, 1.0, shape=(action_dim(config.action),), dtype=np.float32)


def per_env_infos(info: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """SB3's per-environment info dicts from batched arrays (each (n_envs,)): Python floats, one dict per
    environment, built column-wise (``tolist``) rather than element by element."""
    keys = list(info)
    return [dict(zip(keys, row, strict=True)) for row in zip(*(np.asarray(info[k], dtype=float).tolist()
                                                               for k in keys), strict=True)]


STRUCTURAL_SETTINGS = frozenset({"drives", "data_root", "speed_planner", "n_humans", "horizon", "action_repeat"})
"""Settings of :class:`EnvConfig` that :class:`PlatoonBatch` is built from (its drives, planner, platoon and
chunk length): they cannot change on a built environment."""


def check_setting_change(config: EnvConfig, attr_name: str, value: Any) -> None:
    """ValueError unless a built environment's ``set_attr(attr_name, value)`` may change its config: not a
    :data:`STRUCTURAL_SETTINGS` entry, nor an ``action`` of another action shape (the action space is fixed)."""
    if attr_name in STRUCTURAL_SETTINGS:
        raise ValueError(f"set_attr({attr_name!r}): the environment is built from it (drives, platoon, "
                         "planner, chunk length); make a new environment instead")
    if attr_name == "action" and action_dim(check_action_type(value)) != action_dim(config.action):
        raise ValueError(f"set_attr('action', {value!r}): its actions have {action_dim(value)} entries, this "
                         f"environment's action space ({config.action!r}) {action_dim(config.action)}; make a new "
                         "environment instead")


class BatchVecEnv(VecEnv):
    """Stable-Baselines3 VecEnv over a batch of platoons stepped together (``batch``: :class:`PlatoonBatch`, or the
    multi-agent batch of :mod:`trafficsmooth.rl.multiagent`), one row per agent, all rows sharing one
    :class:`EnvConfig` (``config``) and ending their episodes together.

    Episodes end at the horizon only (the safety layer rules out collisions). With ``episode_end``
    "terminal" or "time_limit", every final step has a ``terminal_observation`` in its info and
    ``TimeLimit.truncated`` = (``episode_end == "time_limit"``): False by default, since the paper's task
    is finite-horizon and SB3 must not bootstrap past its end. With "continuing" the end is not
    signalled (``dones`` stay False). In every case the batch then auto-resets. The seed applies at the first
    reset.

    The step's reward terms and metrics are always in :attr:`last_info` (dict of (n_rows,) arrays). With
    ``per_env_info`` (the default) each per-row info dict holds them too, as SB3's contract suggests; the trainer
    turns it off and reads :attr:`last_info`, which saves building a dict per row and step.
    """

    row_name = "rows"
    """What a row is, in messages."""

    def __init__(self, batch: Any, n_rows: int, config: EnvConfig, seed: int | None, per_env_info: bool,
                 n_obs: int | None = None):
        self.batch = batch
        super().__init__(n_rows, _observation_space(config, n_obs), _action_space(config))
        self._actions = np.zeros(n_rows)
        self._seed = seed
        self.per_env_info = per_env_info
        self.last_info: dict[str, np.ndarray] = {}

    def reset(self) -> np.ndarray:
        if self._seed is not None:
            self.batch.seed(self._seed)
            self._seed = None
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self.batch.reset()

    def episode_state(self) -> dict[str, Any]:
        """The platoons' state (:meth:`PlatoonBatch.episode_state`) and the seed still to apply at the next
        reset: with :meth:`restore_episode_state`, a checkpoint resumes mid-episode bit for bit."""
        return {"batch": self.batch.episode_state(), "pending_seed": self._seed}

    def restore_episode_state(self, state: dict[str, Any]) -> None:
        self.batch.restore_episode_state(state["batch"])
        self._seed = state["pending_seed"]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, reward, done, info = self.batch.step(self._actions)
        n = self.num_envs
        self.last_info = info
        infos = per_env_infos(info) if self.per_env_info else [{} for _ in range(n)]
        end = self.batch.config.episode_end
        dones = np.full(n, done and end != "continuing")
        if done:
            if end != "continuing":
                for i in range(n):
                    infos[i]["terminal_observation"] = obs[i]
                    infos[i]["TimeLimit.truncated"] = end == "time_limit"
            obs = self.batch.reset()
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def seed(self, seed: int | None = None) -> list[int | None]:
        self._seed = seed
        return [seed] * self.num_envs

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.batch.config, attr_name, None) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Change a setting of :class:`EnvConfig` for every row (they share one config), from the next reset on
        (the episodes under way finish with the old one). Settings that the batch is built from
        (:data:`STRUCTURAL_SETTINGS`) and the action's shape cannot change: make a new environment."""
        if indices is not None and sorted(self._indices(indices)) != list(range(self.num_envs)):
            raise ValueError(f"set_attr({attr_name!r}): the {self.num_envs} {self.row_name} share one config; give "
                             "indices=None (all of them)")
        check_setting_change(self.batch.config, attr_name, value)
        self.batch.config = replace(self.batch.config, **{attr_name: value})

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        raise NotImplementedError("the batched environment has no per-environment methods")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)



class TrafficSmoothingVecEnv(BatchVecEnv):
    """The single-agent training VecEnv: :class:`BatchVecEnv` over :class:`PlatoonBatch`, ``n_envs`` platoons of
    one AV each in one array call. ``fast`` selects the kernel or the numpy path of :class:`PlatoonBatch` (same
    results)."""

    row_name = "platoons"

    def __init__(self, n_envs: int, config: EnvConfig = EnvConfig(), seed: int | None = None,
                 fast: bool | None = None, per_env_info: bool = True):
        super().__init__(PlatoonBatch(n_envs, config, seed, fast=fast), n_envs, config, seed, per_env_info)


class TrafficSmoothingEnv(gym.Env):
    """One platoon as a gymnasium environment (the batch of one); see the module docstring."""

    metadata = {"render_modes": []}  # noqa: RUF012 (gymnasium.Env declares it an instance attribute)

    def __init__(self, config: EnvConfig | None = None, fast: bool | None = None, **overrides):
        """``config``, or :class:`EnvConfig` fields as keywords (as ``gymnasium.make`` passes them)."""
        config = replace(config or EnvConfig(), **overrides) if overrides else (config or EnvConfig())
        self.batch = PlatoonBatch(1, config, fast=fast)
        self.observation_space = _observation_space(config)
        self.action_space = _action_space(config)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.batch.seed(seed)
        return self.batch.reset()[0], {}

    def step(self, action):
        obs, reward, done, info = self.batch.step(np.asarray(action, dtype=float).reshape(1, -1))
        # A single gymnasium episode always ends at the horizon; "continuing" is a VecEnv-only variant.
        terminal = bool(done) and self.batch.config.episode_end != "time_limit"
        truncated = bool(done) and self.batch.config.episode_end == "time_limit"
        return obs[0], float(reward[0]), terminal, truncated, {k: float(v[0]) for k, v in info.items()}
