"""Multi-agent training platoons (issue 23, the environment): several AVs per platoon, every AV an agent, all
sharing one policy by parameter sharing. Each AV is one row of the VecEnv, so SB3's PPO runs unchanged.

A platoon is ``n_vehicles`` followers behind the trajectory leader, an AV at followers 0, k, 2k, ... for a
penetration "an AV every k" (:meth:`~trafficsmooth.sim.simulator.Platoon.build`); k is drawn per platoon and
per episode from :attr:`MultiAgentConfig.av_every`. Start state, chunks of the training drives and episode end
are the single-agent training's (:class:`~trafficsmooth.rl.env.EnvConfig`: its spawn rule, terminal chunks, ...).

Agent rows (the choice of this module). A VecEnv needs a fixed number of rows, but the number of AVs of a platoon
depends on its penetration. So the penetrations are drawn per *group of platoons*: ``n_platoons`` must be a
multiple of the number of choices, each episode exactly ``n_platoons / len(av_every)`` platoons get each choice,
and which platoons get which is a fresh random permutation (the batch's seeded generator). The total AV count,
hence ``num_envs``, is then the same in every episode. The agents are the simulator's AVs in row-major order
(:attr:`Simulator.av_rows`, :attr:`Simulator.av_cols`): the platoons' rows, each from its front AV to its last.
Between episodes a row may belong to another platoon and position; all episodes start and end together, so a row
never changes hands within an episode.

Per agent, with its own leader, gap and speed history and the planner's targets at its own position:

* observation: :func:`~trafficsmooth.rl.observation.observe_av`'s 14 entries (no communication);
* value-only entries (augmented value): those of :class:`~trafficsmooth.rl.env.PlatoonBatch`, each the agent's
  own: its progress since its start, and the cumulative miles and gallons of its energy scope (below);
* reward: :func:`~trafficsmooth.rl.reward.reward_terms` with the agent's acceleration, gap band and time gap,
  and the energy term c1 times the mean fuel rate (gal/h) over the agent's *energy scope*: ``sub_platoon``
  (default: the AV and the humans behind it up to the next AV) or ``whole_platoon`` (every follower of its
  platoon, the variant). With one AV per platoon both are the single-agent reward.

Only the numpy path exists here (no numba kernel); the single-agent environment of :mod:`trafficsmooth.rl.env`
is untouched.

Training (``--agents multi`` of :class:`~trafficsmooth.rl.train.TrainSettings`). :func:`trafficsmooth.rl.train.train`
builds ``MultiAgentVecEnv(settings.n_envs, settings.multi_agent_config(data_root), ...)``: ``n_envs`` is the number
of platoons, and a rollout is ``num_envs`` (the agents) x ``n_steps`` steps, which ``batch_size`` must divide
(grids/multiagent.toml: 14 platoons, 98 agents, 8,820 steps). The sidecar records ``ma_n_vehicles``,
``ma_av_every`` and ``ma_energy_scope``; the trainer's per-step logging reads :attr:`MultiAgentVecEnv.last_info`,
which has the same keys (plus ``av_every`` and, at the end, ``platoon_mpg``, logged too); checkpoints save
:meth:`MultiAgentVecEnv.episode_state` for a bit-for-bit resume.

What the numba kernel (:func:`trafficsmooth.rl.fast.substep`) would need for several AVs per row: the commanded
accelerations as a flat (n_agents,) array with a per-row offset into it (or one AV column table per row), the
per-AV wrappers and reward terms in a loop over a row's AVs, per-AV speed outputs, and the energy and miles sums
per sub-platoon in numpy's pairwise order over each slice (bit equality with this module); rows stay at most
:data:`~trafficsmooth.rl.fast.PAIRWISE_MAX` followers, which :class:`MultiAgentConfig` already enforces.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..controllers.planner import make_planner_stack
from ..data.drives import load_drive
from ..sim.fuel import METERS_PER_MILE, SECONDS_PER_HOUR, load_fuel_model
from ..sim.safety import AV_MAX_ACCEL, AV_MAX_DECEL
from ..sim.simulator import AV, LeaderSchedule, Platoon, Simulator, initial_state
from . import fast as fast_kernel
from .acc_action import ACCActuator, around_planner, batch_actions
from .env import BatchVecEnv, EnvConfig, EpisodeState
from .observation import HISTORY, N_POLICY_OBS, PLANNER_OFFSETS, observe_av, observe_value_only
from .reward import REWARD_TERMS, reward_terms

ENERGY_SCOPES = ("sub_platoon", "whole_platoon")
"""Over which vehicles an agent's energy term averages (module docstring)."""
CRITICS = ("own", "centralised")
"""What the augmented value function sees: ``own`` (each agent's own value-only entries, the default) or
``centralised`` (also the other AVs of its platoon: :data:`OTHER_AV_ENTRIES` per other AV)."""
OTHER_AV_ENTRIES = ("speed / 40 m/s", "gap / 200 m", "leader speed / 40 m/s", "rank offset / slots")
"""The centralised critic's entries per other AV of the agent's platoon, ordered by rank (front first), the slots
of absent AVs (a platoon of fewer AVs) at 0; the rank offset is (its rank - the agent's) / the number of slots."""


@dataclass(frozen=True)
class MultiAgentConfig:
    """A multi-agent training episode: the single-agent :class:`EnvConfig` it wraps (horizon, action repeat, IDM
    set, spawn rule, reward weights, gap closing, speed planner, augmented value, episode end, drives; its
    ``n_humans`` is not used) and the platoon's size, penetrations and energy scope."""

    env: EnvConfig = field(default_factory=EnvConfig)
    """Everything of the episode but the platoon (see the class docstring)."""
    n_vehicles: int = 100
    """Followers (AVs and humans) behind the trajectory leader in each platoon; at most
    :data:`~trafficsmooth.rl.fast.PAIRWISE_MAX` (128), the rows the numba kernel can take."""
    av_every: tuple[int, ...] = (25, 10)
    """Penetrations to draw from, as "an AV every k followers" (25: 4 %, 10: 10 %); one per platoon and episode,
    each on the same number of platoons (module docstring). A k >= n_vehicles is one AV, at the front."""
    energy_scope: str = "sub_platoon"
    """Vehicles of an agent's energy term: sub_platoon (the AV and the humans behind it up to the next AV) or
    whole_platoon (every follower of its platoon)."""
    critic: str = "own"
    """What the augmented value function sees (:data:`CRITICS`): own, or centralised (the other AVs too)."""
    chained_episodes: int = 1
    """Episodes a platoon drives in a row before it is spawned anew on a new chunk: 1, every episode (the authors'
    spawn rule); k > 1, k episodes on one continuous chunk of k x horizon (:meth:`MultiAgentPlatoonBatch.reset`):
    each is an episode to the learner (its end, reward accounting and value-only entries start over), but the
    platoon, its waves and the ACC's state carry over, so that the AVs further back meet waves in training."""

    def __post_init__(self) -> None:
        if not 1 <= self.n_vehicles <= fast_kernel.PAIRWISE_MAX:
            raise ValueError(f"n_vehicles must be in [1, {fast_kernel.PAIRWISE_MAX}], got {self.n_vehicles}")
        if not self.av_every or any(int(k) != k or k < 1 for k in self.av_every):
            raise ValueError(f"av_every must be a non-empty tuple of integers >= 1, got {self.av_every!r}")
        if self.energy_scope not in ENERGY_SCOPES:
            raise ValueError(f"energy_scope must be one of {ENERGY_SCOPES}, got {self.energy_scope!r}")
        if self.critic not in CRITICS:
            raise ValueError(f"critic must be one of {CRITICS}, got {self.critic!r}")
        if int(self.chained_episodes) != self.chained_episodes or self.chained_episodes < 1:
            raise ValueError(f"chained_episodes must be an integer >= 1, got {self.chained_episodes!r}")
        if self.critic == "centralised" and not self.env.augmented_value:
            raise ValueError("critic='centralised' adds value-only entries: it needs the augmented value function "
                             "(env.augmented_value=True)")

    def platoons(self) -> tuple[Platoon, ...]:
        """The platoon of each penetration choice, in the order of :attr:`av_every`."""
        return tuple(Platoon.build(self.n_vehicles, av_every=int(k)) for k in self.av_every)

    @property
    def other_av_slots(self) -> int:
        """Slots of the centralised critic (:func:`other_av_slots`)."""
        return other_av_slots(self.n_vehicles, self.av_every, self.critic)

    @property
    def n_obs(self) -> int:
        """Entries of an agent's observation: the single-agent environment's, then the centralised critic's
        (:data:`OTHER_AV_ENTRIES` per slot of :attr:`other_av_slots`)."""
        return self.env.n_obs + len(OTHER_AV_ENTRIES) * self.other_av_slots

    def n_agents(self, n_platoons: int) -> int:
        """Agents (VecEnv rows) of ``n_platoons`` platoons, the same in every episode."""
        check_n_platoons(n_platoons, self)
        return n_platoons // len(self.av_every) * sum(p.n_avs for p in self.platoons())


def other_av_slots(n_vehicles: int, av_every: Sequence[int], critic: str) -> int:
    """Slots of the centralised critic: the most AVs a platoon of ``n_vehicles`` followers with an AV every k of
    ``av_every`` has, minus the agent; 0 for critic="own"."""
    if critic != "centralised":
        return 0
    return max(Platoon.build(n_vehicles, av_every=int(k)).n_avs for k in av_every) - 1


def check_n_platoons(n_platoons: int, config: MultiAgentConfig) -> None:
    n_choices = len(config.av_every)
    if n_platoons < 1 or n_platoons % n_choices:
        raise ValueError(f"n_platoons must be a positive multiple of len(av_every) = {n_choices} (each penetration "
                         f"on as many platoons), got {n_platoons}")


@dataclass(frozen=True)
class AgentLayout:
    """Where the agents are: ``rows``, ``cols`` (n_agents,), the simulator slot of each AV, row-major; ``labels``
    (n_platoons * n_followers,), the agent whose sub-platoon each follower is in (followers row-major); ``counts``
    (n_agents,), the size of each sub-platoon (the AV included)."""

    rows: np.ndarray
    cols: np.ndarray
    labels: np.ndarray
    counts: np.ndarray

    @property
    def n_agents(self) -> int:
        return len(self.rows)


def agent_layout(kind: np.ndarray) -> AgentLayout:
    """The :class:`AgentLayout` of vehicle kinds (n_platoons, 1 + n_followers), leader first. Every platoon's first
    follower must be an AV (as :meth:`Platoon.build` places them), so that every human has an AV ahead of it."""
    is_av = np.asarray(kind)[:, 1:] == AV
    if not is_av[:, 0].all():
        bad = int(np.flatnonzero(~is_av[:, 0])[0])
        raise ValueError(f"kind: the first follower of every platoon must be an AV; platoon {bad} has none there")
    rows, cols = np.nonzero(is_av)
    labels = np.cumsum(is_av.ravel()) - 1
    return AgentLayout(rows, cols + 1, labels, np.bincount(labels, minlength=len(rows)))


def scope_mean(values: np.ndarray, layout: AgentLayout, scope: str) -> np.ndarray:
    """Mean of per-follower ``values`` (n_platoons, n_followers) over each agent's energy scope, (n_agents,):
    its sub-platoon or its whole platoon (:data:`ENERGY_SCOPES`)."""
    if scope == "whole_platoon":
        return values.mean(axis=1)[layout.rows]
    if scope == "sub_platoon":
        return np.bincount(layout.labels, weights=values.ravel(), minlength=layout.n_agents) / layout.counts
    raise ValueError(f"scope must be one of {ENERGY_SCOPES}, got {scope!r}")


def other_av_entries(layout: AgentLayout, v: np.ndarray, gap: np.ndarray, v_lead: np.ndarray, slots: int
                     ) -> np.ndarray:
    """The centralised critic's entries (n_agents, len(OTHER_AV_ENTRIES) * slots): for each agent, the other AVs
    of its platoon in rank order (front first, the agent left out), each :data:`OTHER_AV_ENTRIES` (speed, gap,
    leader speed, rank offset), scaled and clipped to [-1, 1]; the slots beyond its platoon's AVs at 0. ``v``,
    ``gap``, ``v_lead``: the AVs' (n_agents,) in the layout's row-major order."""
    from .observation import GAP_SCALE, SPEED_SCALE

    n = layout.n_agents
    first = np.searchsorted(layout.rows, layout.rows)  # each agent's platoon's first agent (rows are sorted)
    rank = np.arange(n) - first  # 0 = the platoon's front AV
    n_avs = np.bincount(layout.rows)[layout.rows]  # AVs of each agent's platoon
    k = np.arange(slots)[None, :]
    other_rank = k + (k >= rank[:, None])  # the ranks of the others, the agent's own skipped
    present = other_rank < n_avs[:, None]
    idx = np.where(present, first[:, None] + other_rank, 0)
    entries = np.stack([v[idx] / SPEED_SCALE, gap[idx] / GAP_SCALE, v_lead[idx] / SPEED_SCALE,
                        (other_rank - rank[:, None]) / max(slots, 1)], axis=-1)
    entries = np.where(present[..., None], np.clip(entries, -1.0, 1.0), 0.0)
    return entries.reshape(n, -1)


class MultiAgentPlatoonBatch(EpisodeState):
    """``n_platoons`` multi-agent platoons (:class:`MultiAgentConfig`) in one :class:`Simulator`, numpy path.

    The counterpart of :class:`~trafficsmooth.rl.env.PlatoonBatch` whose environments are the agents (module
    docstring): ``reset`` and ``step`` return (n_agents, n_obs) observations and (n_agents,) rewards. Simulator
    row r is platoon r; its ``platoon`` attribute is the first choice's, its state holds each row's own kinds.
    """

    def __init__(self, n_platoons: int, config: MultiAgentConfig = MultiAgentConfig(), seed: int | None = None):
        self.n_agents = config.n_agents(n_platoons)
        self.n_platoons = n_platoons
        self.ma_config = config
        self.config = config.env  # the single-agent settings under their usual name (VecEnv get_attr/set_attr)
        self.rng = np.random.default_rng(seed)
        self.drives = [load_drive(n, config.env.data_root) for n in config.env.drive_names()]
        self.planner = make_planner_stack(self.drives, config.env.speed_planner, config.env.data_root)
        self.platoons = config.platoons()
        self.episode_steps = config.env.horizon * config.env.action_repeat
        self.chunk_steps = self.episode_steps * config.chained_episodes  # a spawn's chunk: its chained episodes
        for d in self.drives:
            if d.n_steps <= self.chunk_steps + 1:
                raise ValueError(f"drive {d.name} ({d.n_steps} rows) is shorter than a chunk of {self.chunk_steps}")
        self.fuel = load_fuel_model()
        self._drive_rows = np.array([d.n_steps for d in self.drives])
        self.sim: Simulator = None  # type: ignore[assignment]  # made by reset(), which every step follows
        self.layout: AgentLayout = None  # type: ignore[assignment]  # likewise
        self.acc: ACCActuator | None = None
        self.t_action = 0
        self.episodes_left = 0  # chained episodes still to drive on the current spawn (reset)

    def seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    _FIXED = frozenset({"n_agents", "n_platoons", "ma_config", "config", "drives", "planner", "platoons",
                        "chunk_steps", "episode_steps", "fuel", "_drive_rows"})
    """Attributes set once by ``__init__`` from the config and the data; everything else is episode state."""

    def _draw_chunks(self) -> LeaderSchedule:
        """Drive and start row of every platoon, drawn as :class:`PlatoonBatch` draws them (same generator calls,
        so one AV per platoon reproduces its chunks); platoons sorted by drive (simulator row r = platoon r)."""
        drive_idx = self.rng.integers(0, len(self.drives), size=self.n_platoons)
        starts = np.empty(self.n_platoons, dtype=np.int64)
        order = np.argsort(drive_idx, kind="stable")
        schedules = []
        for i, d in enumerate(self.drives):
            envs = order[drive_idx[order] == i]
            if envs.size == 0:
                continue
            starts[envs] = self.rng.integers(0, d.n_steps - self.chunk_steps - 1, size=len(envs))
            schedules.append(LeaderSchedule.from_chunks(d, starts[envs], self.chunk_steps))
        self.drive_idx, self.starts = drive_idx[order], starts[order]
        self.env_order = order  # platoon r drives the chunk PlatoonBatch would give environment order[r]
        return LeaderSchedule.stack(schedules)

    def _draw_penetrations(self) -> np.ndarray:
        """The penetration choice (index into av_every) of every platoon: each choice on n_platoons / n_choices."""
        n_choices = len(self.ma_config.av_every)
        return self.rng.permutation(np.arange(self.n_platoons) % n_choices)

    def reset(self) -> np.ndarray:
        """New chunks and penetrations for every platoon, spawned by the spawn rule; returns the observations
        (n_agents, n_obs). Under ``chained_episodes`` k > 1, only every k-th reset spawns: the others start the next
        episode where the last one ended, on the same chunk (:meth:`_start_episode`)."""
        if self.sim is not None and self.episodes_left > 0:
            self.episodes_left -= 1
            return self._start_episode(continued=True)
        cfg = self.config
        self.episodes_left = self.ma_config.chained_episodes - 1
        leader = self._draw_chunks()
        self.choice = self._draw_penetrations()
        self.sim = Simulator(self.platoons[0], leader, idm=cfg.idm, spawn=cfg.spawn, gap_closing=cfg.gap_closing,
                             human_accel=cfg.human_accel)
        s = self.sim.state
        for c, platoon in enumerate(self.platoons):
            rows = np.flatnonzero(self.choice == c)
            start = initial_state(platoon, leader.x[rows, 0], leader.v[rows, 0], self.sim.idm, spawn=cfg.spawn)
            s.x[rows], s.v[rows], s.kind[rows] = start.x, start.v, start.kind
        self.sim.refresh_layout()
        self.layout = agent_layout(s.kind)
        if self.layout.n_agents != self.n_agents:  # guards the fixed row count the VecEnv relies on
            raise RuntimeError(f"{self.layout.n_agents} AVs, expected {self.n_agents}")
        v0 = self.sim.av_view()[0]
        self.recent = np.repeat(v0[:, None], HISTORY + 1, axis=1)  # each AV's speeds, oldest first, current last
        return self._start_episode(continued=False)

    def _start_episode(self, continued: bool) -> np.ndarray:
        """Start an episode at the simulator's current state: the action count, the reward accounting and the
        progress reference start over; a new spawn (``continued`` False) also gets a new ACC actuator, a continued
        episode keeps the AVs' recent speeds and the ACC's set speeds and modes (the car does not restart)."""
        cfg, leader = self.config, self.sim.leader
        self.t_action = 0
        x0 = self.sim.av_view()[3]
        self.cum_miles = np.zeros(self.n_agents)  # over each agent's energy scope
        self.cum_gallons = np.zeros(self.n_agents)
        self.platoon_miles = np.zeros(self.n_platoons)
        self.platoon_gallons = np.zeros(self.n_platoons)
        self.x_start = x0.copy()
        k = self.sim.k  # the leader's travel over this episode: the progress entry's scale
        self.leader_span = (leader.x[:, k + self.episode_steps] - leader.x[:, k])[self.layout.rows]
        if continued:
            return self.observe()
        self.acc = None
        if cfg.action != "accel":
            v, _, gap, _ = self.sim.av_view()
            self.acc = ACCActuator(cfg.acc_time_gap, action=cfg.action, fast=fast_kernel.enabled(),
                                   span=cfg.acc_set_speed_span)
            self.acc.reset(v, gap)
        return self.observe()

    def _targets(self, x_av: np.ndarray) -> np.ndarray:
        rows = self.layout.rows
        t = (self.starts[rows] + self.sim.k) * self.sim.dt
        return self.planner.targets(t, x_av, PLANNER_OFFSETS, drive=self.drive_idx[rows])

    def observe(self) -> np.ndarray:
        """The observations (n_agents, n_obs), float32: each AV's own (module docstring)."""
        cfg, rows = self.config, self.layout.rows
        v, v_lead, gap, x = self.sim.av_view()
        obs = np.empty((self.n_agents, self.ma_config.n_obs))
        observe_av(v, v_lead, gap, self.recent[:, -2::-1], self._targets(x), out=obs[:, :N_POLICY_OBS],
                   gap_closing=self.sim.gap_closing)
        if cfg.augmented_value:
            observe_value_only(obs[:, N_POLICY_OBS:], self.t_action, cfg.horizon,
                               self.drive_idx[rows] / max(len(self.drives), 1),
                               self.starts[rows] / self._drive_rows[self.drive_idx[rows]],
                               (x - self.x_start) / np.maximum(self.leader_span, 1.0), self.cum_miles,
                               self.cum_gallons, v_lead, v)
        if self.ma_config.other_av_slots:
            obs[:, cfg.n_obs:] = other_av_entries(self.layout, v, gap, v_lead, self.ma_config.other_av_slots)
        return obs.astype(np.float32)

    def _repeat(self, cmd: np.ndarray | Callable[[], np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """``action_repeat`` simulator steps under the AV commands ``cmd`` (m/s^2, (n_agents,), or a function giving
        them before each step). Returns the mean reward terms, each (n_agents,), and each AV's speed after each
        step (m/s, (n_agents, action_repeat)); accumulates the miles and gallons."""
        sim, lay, w, scope = self.sim, self.layout, self.config.reward, self.ma_config.energy_scope
        n_rep = self.config.action_repeat
        terms = {k: np.zeros(self.n_agents) for k in REWARD_TERMS}
        speeds = np.empty((self.n_agents, n_rep))
        for j in range(n_rep):
            v_before, v_lead_before, gap_before, _ = sim.av_view()
            sim.step(cmd() if callable(cmd) else cmd)
            s = sim.state
            vf, af = s.v[:, 1:], s.a[:, 1:]
            energy = self.fuel.gallons_per_hour(vf, af)
            agent_energy = scope_mean(energy, lay, scope)
            # reward_terms averages its energy over axis 1: one column, the scope's mean already
            step_terms = reward_terms(agent_energy[:, None], s.a[lay.rows, lay.cols], gap_before, v_before,
                                      v_lead_before, w, sim.gap_closing)
            for k in terms:
                terms[k] += step_terms[k] / n_rep
            self.cum_miles += scope_mean(vf, lay, scope) * sim.dt / METERS_PER_MILE
            self.cum_gallons += agent_energy * sim.dt / SECONDS_PER_HOUR
            self.platoon_miles += vf.mean(axis=1) * sim.dt / METERS_PER_MILE
            self.platoon_gallons += energy.mean(axis=1) * sim.dt / SECONDS_PER_HOUR
            speeds[:, j] = s.v[lay.rows, lay.cols]
        return terms, speeds

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, dict[str, np.ndarray]]:
        """Apply one action per agent for ``action_repeat`` steps.

        Returns observations (n_agents, n_obs), rewards (n_agents,), whether the episodes ended, and the reward
        terms and metrics (each (n_agents,)): ``av_speed``, ``av_gap``, ``av_every``, and at the end
        ``episode_mpg`` (the agent's energy scope) and ``platoon_mpg`` (its whole platoon).
        """
        action = "accel" if self.acc is None else self.acc.action  # the episode's (set_attr: from the next reset)
        actions = batch_actions(actions, self.n_agents, action, row="agent")
        if self.acc is None:
            terms, speeds = self._repeat(np.clip(actions, AV_MAX_DECEL, AV_MAX_ACCEL))
        else:
            acc = self.acc
            v, _, _, x = self.sim.av_view()
            acc.decide(actions, v, self._targets(x)[:, 0] if around_planner(action) else None)
            terms, speeds = self._repeat(lambda: acc.accel(*self.sim.av_view()[:3]))
        self.recent = np.concatenate([self.recent, speeds], axis=1)[:, -(HISTORY + 1):]
        self.t_action += 1
        reward = -(terms["energy"] + terms["accel"] + terms["gap_band"] + terms["time_gap"])
        done = self.t_action >= self.config.horizon
        info = dict(terms)
        v, _, gap, _ = self.sim.av_view()
        info.update(av_speed=v, av_gap=gap,
                    av_every=np.asarray(self.ma_config.av_every, dtype=float)[self.choice[self.layout.rows]])
        if done:
            rows = self.layout.rows
            info.update(episode_mpg=self.cum_miles / np.maximum(self.cum_gallons, 1e-12),
                        platoon_mpg=(self.platoon_miles / np.maximum(self.platoon_gallons, 1e-12))[rows])
        return self.observe(), reward, done, info


class MultiAgentVecEnv(BatchVecEnv):
    """The multi-agent training VecEnv: :class:`~trafficsmooth.rl.env.BatchVecEnv` (the single-agent VecEnv's
    conventions: spaces, episode end, auto-reset with new chunks and penetrations, :attr:`last_info`) over
    :class:`MultiAgentPlatoonBatch`, one row per AV of ``n_platoons`` platoons."""

    row_name = "agents"

    def __init__(self, n_platoons: int, config: MultiAgentConfig = MultiAgentConfig(), seed: int | None = None,
                 per_env_info: bool = True):
        batch = MultiAgentPlatoonBatch(n_platoons, config, seed)
        super().__init__(batch, batch.n_agents, config.env, seed, per_env_info, n_obs=config.n_obs)


