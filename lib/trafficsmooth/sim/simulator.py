"""The one-lane simulator: platoons behind a trajectory leader, batched over environments and vehicles.

State lives in arrays shaped ``(n_envs, capacity)``; slot 0 of every row is the trajectory leader, which
replays a real drive. Slots behind it are followers in platoon order (slot j follows slot j - 1). Every
follower reads its leader's state from the previous step before anyone moves (a synchronous update),
with dt = 0.1 s and a ballistic position update::

    a_k      = IDM(v, v_lead, gap)  (humans)   or   AV wrappers(commanded a)  (AVs)
    v_{k+1}  = clip(v_k + a_k dt, 0, v_safe)   (AVs also at most 35 m/s)
    x_{k+1}  = x_k + (v_k + v_{k+1}) dt / 2

``v_safe`` is the safe-speed bound of :func:`~trafficsmooth.sim.safety.safe_speed`. The humans obey it too
(the authors' humans do) unless the simulator's ``human_safe_speed`` setting is off: then a human (and an AV
while it drives as one) follows pure IDM, clipped only at 0, as SUMO's IDM does; a commanded AV keeps the
bound either way (it is part of the AV's safety layer).

Lane changes (evaluation only) insert and remove vehicles, so a row may hold fewer vehicles than its
capacity: the empty slots are at the tail, with kind ``EMPTY`` and vehicle id -1, and are parked far
behind. :func:`insert_vehicle` and :func:`remove_vehicle` shift one row; they are called only on events.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..data.drives import DT, Drive
from .idm import DEFAULT_IDM, IDMParams, equilibrium_gap, idm_accel, idm_params
from .safety import AV_MAX_SPEED, PAPER_GAP_CLOSING, GapClosing, av_wrapped_accel, human_accel_bounds, safe_speed

LEADER, HUMAN, AV, EMPTY = 0, 1, 2, -1
VEHICLE_LENGTH = 5.0
"""Length of every vehicle (m); space gap = leader position - follower position - VEHICLE_LENGTH."""
PARK_POSITION = -1e7
"""Position of empty slots (m): far behind everything, so they influence no one."""


@dataclass(frozen=True)
class Platoon:
    """The kinds of the vehicles of one platoon, leader first: ``kinds[0] == LEADER``. ``start_kinds``, when
    set, are the kinds whose start gaps the platoon takes (:func:`spawn_gaps`): an all-IDM baseline of a
    controlled platoon starts where that platoon starts (:meth:`start_from`)."""

    kinds: tuple[int, ...]
    start_kinds: tuple[int, ...] | None = None

    def start_from(self, other: Platoon) -> Platoon:
        """This platoon, starting at the start gaps of ``other`` (a platoon of the same size)."""
        if len(other.kinds) != len(self.kinds):
            raise ValueError(f"a platoon of {len(self.kinds)} vehicles cannot start as one of {len(other.kinds)}")
        return Platoon(self.kinds, start_kinds=tuple(other.kinds))

    @property
    def n_followers(self) -> int:
        return len(self.kinds) - 1

    @property
    def n_avs(self) -> int:
        return sum(k == AV for k in self.kinds)

    @classmethod
    def build(cls, n_followers: int, av_every: int | None = None, n_avs: int | None = None) -> Platoon:
        """``n_followers`` vehicles behind the leader; an AV at followers 0, av_every, 2 av_every, ...

        With ``n_avs`` set, only the first ``n_avs`` of those are AVs. ``av_every=None`` means all humans.
        """
        if n_followers < 1:
            raise ValueError(f"a platoon needs at least one follower, got n_followers={n_followers}")
        kinds = [HUMAN] * n_followers
        if av_every is not None:
            if av_every < 1:
                raise ValueError(f"av_every must be >= 1, got {av_every}")
            slots = list(range(0, n_followers, av_every))[: n_avs if n_avs is not None else None]
            for s in slots:
                kinds[s] = AV
        return cls((LEADER, *kinds))

    @classmethod
    def from_spec(cls, spec: str) -> Platoon:
        """Parse "1 AV + 24 humans", "200 vehicles, an AV every 25", "200 every 10" or "25 humans"."""
        s = spec.strip().lower()
        m = re.fullmatch(r"(\d+)\s*avs?\s*\+\s*(\d+)\s*humans?", s)
        if m:
            n_av, n_h = int(m[1]), int(m[2])
            return cls((LEADER, *([AV] * n_av), *([HUMAN] * n_h)))
        m = re.fullmatch(r"(\d+)(?:\s*vehicles)?\s*,?\s*(?:an?\s*av\s*)?every\s*(\d+)", s)
        if m:
            return cls.build(int(m[1]), av_every=int(m[2]))
        m = re.fullmatch(r"(\d+)\s*(?:humans?|vehicles)(?:\s*,?\s*all\s*(?:idm|humans?))?", s)
        if m:
            return cls.build(int(m[1]))
        raise ValueError(
            f"cannot read platoon spec {spec!r}; expected e.g. '1 AV + 24 humans', "
            "'200 vehicles, an AV every 25' or '200 humans'"
        )


@dataclass
class State:
    """Positions (m), speeds (m/s), accelerations (m/s^2), kinds and vehicle ids, each (n_envs, capacity).

    ``a`` holds the acceleration applied during the last step, ``(v_new - v_old) / dt``.
    """

    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    kind: np.ndarray
    vid: np.ndarray
    next_vid: np.ndarray = field(default=None)  # type: ignore[arg-type]  # (n_envs,) next unused id per row; always given

    @property
    def n_envs(self) -> int:
        return self.x.shape[0]

    @property
    def capacity(self) -> int:
        return self.x.shape[1]

    def gaps(self) -> np.ndarray:
        """Space gap of every slot to the slot ahead (m), (n_envs, capacity); +inf for the leader."""
        g = np.full(self.x.shape, np.inf)
        g[:, 1:] = self.x[:, :-1] - self.x[:, 1:] - VEHICLE_LENGTH
        g[self.kind == EMPTY] = np.inf
        return g

    def copy(self) -> State:
        return State(self.x.copy(), self.v.copy(), self.a.copy(), self.kind.copy(), self.vid.copy(),
                     self.next_vid.copy())


@dataclass
class LeaderSchedule:
    """The trajectory leader of each environment over the run: x, v, accel, each (n_envs, n_steps + 1)."""

    x: np.ndarray
    v: np.ndarray
    accel: np.ndarray

    @property
    def n_steps(self) -> int:
        return self.x.shape[1] - 1

    @classmethod
    def from_drive(cls, drive: Drive, start: int = 0, n_steps: int | None = None) -> LeaderSchedule:
        """One environment replaying ``drive`` from row ``start`` for ``n_steps`` steps (default: to the end)."""
        return cls.from_chunks(drive, np.array([start]), drive.n_steps - 1 - start if n_steps is None else n_steps)

    @classmethod
    def from_chunks(cls, drive: Drive, starts: np.ndarray, n_steps: int) -> LeaderSchedule:
        """One environment per entry of ``starts`` (row indices into ``drive``), each ``n_steps`` long."""
        starts = np.asarray(starts, dtype=np.int64)
        if n_steps < 1:
            raise ValueError(f"a leader schedule needs at least 1 step, got n_steps={n_steps}")
        if starts.min() < 0 or starts.max() + n_steps > drive.n_steps - 1:
            raise ValueError(
                f"chunk of {n_steps} steps from row {int(starts.max())} runs past the end of drive "
                f"{drive.name} ({drive.n_steps} rows)"
            )
        idx = starts[:, None] + np.arange(n_steps + 1)[None, :]
        return cls(drive.x[idx], drive.v[idx], drive.accel[idx])

    @classmethod
    def stack(cls, schedules: list[LeaderSchedule]) -> LeaderSchedule:
        return cls(*(np.concatenate([getattr(s, f) for s in schedules]) for f in ("x", "v", "accel")))


SPAWN_RULES = ("equilibrium", "authors")
"""How followers are placed at the start (:func:`initial_state`)."""
AUTHORS_SPAWN_HEADWAY = {AV: 3.0, HUMAN: 1.1}
"""Time headway (s) of the authors' spawn rule, by vehicle kind (their code at the ITSC commit)."""
AUTHORS_SPAWN_MIN_GAP = 5.0
"""Smallest start gap of the authors' spawn rule (m)."""


def spawn_gaps(platoon: Platoon, leader_v0: np.ndarray, idm: IDMParams, rule: str = "equilibrium") -> np.ndarray:
    """Start space gap (m) of every follower to the vehicle ahead, (n_envs, n_followers).

    ``equilibrium``: the IDM equilibrium gap at the leader's first speed (every follower the same).
    ``authors``: ``max(v0 * headway, 5 m)`` with a 3 s headway for AVs and 1.1 s for humans (the authors'
    code); it needs no equilibrium, so it works for any IDM set and any start speed. The kinds are the
    platoon's ``start_kinds`` where set (a baseline starting as its controlled platoon).
    """
    leader_v0 = np.asarray(leader_v0, dtype=float)
    kinds = np.asarray((platoon.start_kinds or platoon.kinds)[1:])
    if rule == "equilibrium":
        if np.any(leader_v0 >= idm.v0):
            bad = float(leader_v0[leader_v0 >= idm.v0].max())
            raise ValueError(
                f"no IDM equilibrium gap at the leader's first speed {bad:.2f} m/s: it is not below the IDM "
                f"set's v0 = {idm.v0} m/s; use the spawn rule 'authors' (--spawn authors) or an IDM set with a "
                "larger v0")
        gap = equilibrium_gap(leader_v0, idm)
        return np.broadcast_to(gap[:, None], (len(leader_v0), len(kinds))).copy()
    if rule == "authors":
        headway = np.where(kinds == AV, AUTHORS_SPAWN_HEADWAY[AV], AUTHORS_SPAWN_HEADWAY[HUMAN])
        return np.maximum(leader_v0[:, None] * headway[None, :], AUTHORS_SPAWN_MIN_GAP)
    raise ValueError(f"unknown spawn rule {rule!r}; choose one of {SPAWN_RULES}")


def initial_state(platoon: Platoon, leader_x0: np.ndarray, leader_v0: np.ndarray, idm: IDMParams,
                  capacity: int | None = None, spawn: str = "equilibrium") -> State:
    """Every follower at the leader's first speed, at the start gap of the ``spawn`` rule (:func:`spawn_gaps`).

    ``leader_x0`` and ``leader_v0`` are (n_envs,). ``capacity`` >= platoon size leaves empty tail slots.
    """
    n_envs = len(leader_x0)
    n = len(platoon.kinds)
    cap = n if capacity is None else capacity
    if cap < n:
        raise ValueError(f"capacity {cap} is smaller than the platoon ({n} vehicles)")
    gaps = spawn_gaps(platoon, leader_v0, idm, spawn)  # (n_envs, n - 1)
    offsets = np.zeros((n_envs, n))
    offsets[:, 1:] = np.cumsum(gaps + VEHICLE_LENGTH, axis=1)
    x = np.full((n_envs, cap), PARK_POSITION)
    v = np.zeros((n_envs, cap))
    x[:, :n] = leader_x0[:, None] - offsets
    v[:, :n] = leader_v0[:, None]
    kind = np.full((n_envs, cap), EMPTY, dtype=np.int8)
    kind[:, :n] = np.asarray(platoon.kinds, dtype=np.int8)
    vid = np.full((n_envs, cap), -1, dtype=np.int32)
    vid[:, :n] = np.arange(n, dtype=np.int32)
    return State(x, v, np.zeros((n_envs, cap)), kind, vid, np.full(n_envs, n, dtype=np.int64))


class Simulator:
    """Steps a batch of platoons behind their trajectory leaders.

    Args:
        platoon: the vehicles of every environment (all environments share one platoon layout).
        leader: the leaders' schedules, (n_envs, n_steps + 1).
        idm: IDM parameters of the humans, or the name of a set ("authors", "paper18").
        capacity: slots per row; larger than the platoon only when lane changes insert vehicles.
        dt: time step (s).
        spawn: start-gap rule, "equilibrium" or "authors" (:func:`spawn_gaps`).
        gap_closing: the AV wrapper's gap closing: the acceleration (m/s^2) it forces at or beyond
            h_max = max(g, τ v), g (m) and τ (s) (the paper's 1.5 m/s^2, 120 m, 6 s).
        human_safe_speed: whether the humans obey the safe-speed bound (True, the default and the authors'
            humans) or follow pure IDM (False, as SUMO's IDM); commanded AVs obey it either way.
        human_accel: bounds of every follower's acceleration (m/s^2), applied last, after the safe-speed bound
            (:func:`~trafficsmooth.sim.safety.human_accel_bounds`: "none", the default; "authors", [-4, 1.5] as in the
            authors' simulator; or a pair): with a bound a follower may brake too little and collide, which the
            record then shows (gap <= 0).
    """

    def __init__(self, platoon: Platoon, leader: LeaderSchedule, idm: IDMParams | str = DEFAULT_IDM,
                 capacity: int | None = None, dt: float = DT, spawn: str = "equilibrium",
                 gap_closing: GapClosing = PAPER_GAP_CLOSING, human_safe_speed: bool = True,
                 human_accel: str | tuple[float, float] | None = "none"):
        self.platoon = platoon
        self.human_accel = human_accel_bounds(human_accel)
        self.leader = leader
        self.idm = idm_params(idm)
        self.dt = dt
        self.gap_closing = gap_closing
        self.human_safe_speed = bool(human_safe_speed)
        self.state = initial_state(platoon, leader.x[:, 0], leader.v[:, 0], self.idm, capacity, spawn)
        self.k = 0
        self._has_empty = bool((self.state.kind == EMPTY).any())
        self.refresh_layout()

    @property
    def n_envs(self) -> int:
        return self.state.n_envs

    @property
    def done(self) -> bool:
        return self.k >= self.leader.n_steps

    def refresh_layout(self) -> None:
        """Recompute the AV index arrays after vehicles were inserted or removed."""
        rows, cols = np.nonzero(self.state.kind == AV)
        self.av_rows, self.av_cols = rows, cols
        self._has_empty = bool((self.state.kind == EMPTY).any())

    @property
    def n_avs(self) -> int:
        return len(self.av_rows)

    def av_view(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Speed, leader speed, space gap and position of every AV, each (n_avs,), AVs in row-major order."""
        s, r, c = self.state, self.av_rows, self.av_cols
        gap = s.x[r, c - 1] - s.x[r, c] - VEHICLE_LENGTH
        return s.v[r, c], s.v[r, c - 1], gap, s.x[r, c]

    def step(self, av_accel: np.ndarray | None = None, av_as_human: np.ndarray | None = None) -> None:
        """Advance every environment by one step of ``dt``.

        Args:
            av_accel: commanded accelerations of the AVs (m/s^2), (n_avs,) in :meth:`av_view` order;
                ``None`` makes every AV drive as an IDM human.
            av_as_human: (n_avs,) bool; True makes that AV drive as a human this step (warm-up).
        """
        s, p, dt = self.state, self.idm, self.dt
        x, v = s.x, s.v
        xf, vf, vl = x[:, 1:], v[:, 1:], v[:, :-1]
        gap = x[:, :-1] - xf - VEHICLE_LENGTH
        # IDM for every follower; AV slots are overwritten below.
        acc = idm_accel(vf, vl, gap, p)
        safe = safe_speed(gap, vf, vl, dt)
        # the humans' bound: the safe speed (the same array), or none (pure IDM) with human_safe_speed off
        v_cap = safe if self.human_safe_speed else np.full_like(safe, np.inf)
        if self.n_avs:
            r, c = self.av_rows, self.av_cols - 1
            if av_accel is not None:
                av_accel = np.asarray(av_accel, dtype=float)
                if not np.isfinite(av_accel).all():
                    raise ValueError(f"the AV command is not finite: {av_accel[~np.isfinite(av_accel)][:3]} "
                                     "(expected accelerations in m/s^2)")
                wrapped = av_wrapped_accel(av_accel, vf[r, c], vl[r, c], gap[r, c], self.gap_closing)
                av_cap = np.minimum(safe[r, c], AV_MAX_SPEED)
                if av_as_human is not None:
                    wrapped = np.where(av_as_human, acc[r, c], wrapped)
                    v_cap[r, c] = np.where(av_as_human, v_cap[r, c], av_cap)
                else:
                    v_cap[r, c] = av_cap
                acc[r, c] = wrapped
        v_new = vf + acc * dt
        np.minimum(v_new, v_cap, out=v_new)
        if self.human_accel is not None:  # after the safe-speed bound, as the authors' simulator clips
            np.clip(v_new, vf + self.human_accel[0] * dt, vf + self.human_accel[1] * dt, out=v_new)
        np.maximum(v_new, 0.0, out=v_new)
        s.a[:, 1:] = (v_new - vf) / dt
        xf += (vf + v_new) * (0.5 * dt)
        vf[...] = v_new
        self.k += 1
        k = self.k
        x[:, 0] = self.leader.x[:, k]
        v[:, 0] = self.leader.v[:, k]
        s.a[:, 0] = self.leader.accel[:, k - 1]
        if self._has_empty:
            empty = s.kind == EMPTY
            x[empty] = PARK_POSITION
            v[empty] = 0.0
            s.a[empty] = 0.0


def insert_vehicle(state: State, env: int, slot: int, x: float, v: float, kind: int = HUMAN) -> int:
    """Insert a vehicle at ``slot`` of row ``env`` (it becomes the leader of the vehicle that was there).

    Slots ``slot..`` shift back by one; the row must have an empty tail slot. Returns the new vehicle id.
    """
    row_kind = state.kind[env]
    if row_kind[-1] != EMPTY:
        raise RuntimeError(f"environment {env} is full (capacity {state.capacity}); raise the capacity")
    if slot < 1:
        raise ValueError("nothing can be inserted ahead of the trajectory leader (slot 0)")
    for arr in (state.x, state.v, state.a, state.kind, state.vid):
        arr[env, slot + 1:] = arr[env, slot:-1].copy()
    new_id = int(state.next_vid[env])
    state.x[env, slot], state.v[env, slot], state.a[env, slot] = x, v, 0.0
    state.kind[env, slot], state.vid[env, slot] = kind, new_id
    state.next_vid[env] += 1
    return new_id


def remove_vehicle(state: State, env: int, slot: int) -> int:
    """Remove the vehicle at ``slot`` of row ``env``; the ones behind move up a slot. Returns its id."""
    if slot < 1 or state.kind[env, slot] == EMPTY:
        raise ValueError(f"slot {slot} of environment {env} holds no removable vehicle")
    gone = int(state.vid[env, slot])
    for arr in (state.x, state.v, state.a, state.kind, state.vid):
        arr[env, slot:-1] = arr[env, slot + 1:].copy()
    state.x[env, -1], state.v[env, -1], state.a[env, -1] = PARK_POSITION, 0.0, 0.0
    state.kind[env, -1], state.vid[env, -1] = EMPTY, -1
    return gone
