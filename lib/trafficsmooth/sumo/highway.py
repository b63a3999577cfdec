"""A multi-lane SUMO highway: a trajectory leader per lane, SUMO humans that change lanes by LC2013, and AVs that
keep their lane and are driven by the project's controllers (issue 21, the multi-lane half).

The road is SUMO's straight edge of ``lanes`` lanes (:func:`~trafficsmooth.sumo.network.write_network`). Lane 0's
leader replays the drive; the data hold one probe vehicle per drive, so the other lanes' leaders are, by
``leaders`` (:func:`lane_leaders`):

* ``"shifted"`` (default): the same drive delayed by ``lane * shift_s`` seconds (the leader holds the drive's
  first speed until its replay starts), so every lane meets the same waves at other times;
* ``"drives"``: other drives of the same direction (the next ones in the data folder, never an evaluation
  drive), their speed profiles held at their last speed if shorter than the drive.

Every leader starts at the drive's first position, side by side; each lane's ``n_per_lane`` followers start behind
it at the project's start gaps (:func:`~trafficsmooth.sim.simulator.initial_state`, every spawn rule), an AV
every ``av_every`` of them. Humans are SUMO's IDM with the project's parameters and LC2013 with ``lane_change``
parameters (:data:`DEFAULT_LC2013`, calibrated by :mod:`trafficsmooth.sumo.lc_calibration`); leaders and AVs keep
their lane (laneChangeMode 0) and are driven with ``setSpeed`` under speedMode 0, the AVs through the same
controller interface as on the project's simulator (:class:`HighwayView`) and the same wrappers
(:func:`~trafficsmooth.sim.safety.av_wrapped_accel`, the safe-speed bound, 35 m/s). The leaders replay their
drives blind, so no human may move in front of one: a human whose front is past another lane's leader keeps its
lane until it is behind it again; one that still gets ahead of its own lane's leader has left the platoon, and
is removed and counted as escaped. The run is recorded by
vehicle (:class:`HighwayRecord`); SUMO's collisions
are collected every step (never teleported).
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..data.drives import DT, Drive, list_drives, load_drive, load_splits
from ..sim.idm import DEFAULT_IDM, IDMParams, idm_accel, idm_params
from ..sim.safety import AV_MAX_SPEED, GapClosing, av_wrapped_accel, safe_speed
from ..sim.simulator import AV, HUMAN, LEADER, VEHICLE_LENGTH, Platoon, Simulator, initial_state
from . import SumoError
from .network import ROAD_MARGIN, require_sumo, sumo_arguments, write_network, write_routes

LEADER_MODES = ("shifted", "drives")
DEFAULT_LC2013: dict[str, float] = {"lcStrategic": 1.0, "lcCooperative": 1.0, "lcSpeedGain": 1.0,
                                    "lcKeepRight": 1.0, "lcAssertive": 1.0}
"""LC2013 parameters of the humans before calibration (SUMO's defaults)."""
LEADER_RANGE = 500.0
"""How far ahead (m) a vehicle's leader is looked for; beyond, the gap counts as open road."""
OPEN_ROAD_GAP = 1000.0
"""Space gap (m) reported to a controller whose AV has no vehicle within :data:`LEADER_RANGE` ahead."""
LANE_CHANGE_MODE_NONE = 0
LANE_CHANGE_MODE_DEFAULT = 1621
"""SUMO's default laneChangeMode (every lane-change reason, respecting safety), the humans' own."""
SPEED_MODE_RAW = 0


@dataclass(frozen=True)
class HighwayJob:
    """One multi-lane run (module docstring). ``controller`` a registered name (``model`` its policy file,
    ``data_root`` the data folder), ``av_every`` None for all humans; ``lane_change`` LC2013 parameters of the
    humans as (name, value) pairs; ``seed`` SUMO's random seed."""

    drive: Drive
    n_per_lane: int = 200
    lanes: int = 3
    av_every: int | None = None
    controller: str = "idm"
    model: str | None = None
    data_root: str | None = None
    n_steps: int | None = None
    idm: str = DEFAULT_IDM
    spawn: str = "equilibrium"
    leaders: str = "shifted"
    shift_s: float = 60.0
    lane_change: tuple[tuple[str, float], ...] = tuple(DEFAULT_LC2013.items())
    seed: int = 0
    warmup_end: float = 0.0
    label: str = ""

    def __post_init__(self):
        if self.leaders not in LEADER_MODES:
            raise ValueError(f"leaders must be one of {LEADER_MODES}, got {self.leaders!r}")
        if not 1 <= self.lanes <= 6:
            raise ValueError(f"lanes must be in 1..6, got {self.lanes}")
        if not self.shift_s >= 0:
            raise ValueError(f"shift_s must be >= 0 s, got {self.shift_s}")


def lane_leaders(job: HighwayJob) -> np.ndarray:
    """Speeds (m/s) of each lane's leader at every step, (lanes, n_steps + 1) (module docstring)."""
    d = job.drive
    n = (d.n_steps - 1 if job.n_steps is None else int(job.n_steps)) + 1
    base = d.v[:n]
    out = np.empty((job.lanes, n))
    if job.leaders == "shifted":
        for lane in range(job.lanes):
            delay = min(round(lane * job.shift_s / DT), n)
            out[lane, :delay] = base[0]
            out[lane, delay:] = base[: n - delay]
        return out
    evaluation = set(load_splits()["eval"])
    direction = "east" if "east" in str(d.path).lower().split("/")[-3:-1] else "west"
    others = [name for name in list_drives(direction, job.data_root) if name != d.name and name not in evaluation]
    if len(others) < job.lanes - 1:
        raise ValueError(f"leaders='drives' needs {job.lanes - 1} other {direction} drives, found {len(others)}")
    out[0] = base
    for lane, name in enumerate(others[: job.lanes - 1], start=1):
        v = load_drive(name, job.data_root).v[:n]
        out[lane, : len(v)] = v
        out[lane, len(v):] = v[-1]
    return out


def leader_positions(v: np.ndarray, x0: float, dt: float = DT) -> np.ndarray:
    """Positions (m) of leaders driven at speeds ``v`` (lanes, n + 1) from ``x0``: SUMO's ballistic update."""
    x = np.empty_like(v)
    x[:, 0] = x0
    x[:, 1:] = x0 + np.cumsum((v[:, :-1] + v[:, 1:]) * 0.5 * dt, axis=1)
    return x


@dataclass
class HighwayRecord:
    """The run by vehicle: ``x`` (m, project frame), ``v`` (m/s), ``a`` (m/s^2), ``lane``, ``leader`` (index of
    the vehicle ahead in the same lane, -1 none), ``gap`` (m, NaN without a leader), each (n_steps + 1, n_ids)
    (NaN / -1 once removed); ``kind`` (n_ids,); ``escaped`` the ids removed ahead of their lane's leader;
    ``collisions`` (time s, collider, victim, type) as SUMO reported them; ``wall`` (s)."""

    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    lane: np.ndarray
    leader: np.ndarray
    gap: np.ndarray
    kind: np.ndarray
    dt: float
    escaped: list[int] = field(default_factory=list)
    collisions: list[tuple[float, int, int, str]] = field(default_factory=list)
    wall: dict[str, float] = field(default_factory=dict)
    commanded: bool = False

    @property
    def present(self) -> np.ndarray:
        return np.isfinite(self.x)


class HighwayView:
    """What a project controller reads from a simulator (:meth:`Simulator.av_view`, ``state``, ``av_rows``,
    ``av_cols``, ``n_avs``, ``k``, ``dt``, ``idm``, ``gap_closing``), filled from SUMO each step for the
    AVs of every lane (in id order): the AVs' own speeds sit in ``state.v[0]`` (``av_rows`` 0, ``av_cols``
    0..n_avs-1)."""

    def __init__(self, n_avs: int, idm: IDMParams, dt: float, gap_closing: GapClosing):
        self.n_avs, self.idm, self.dt, self.k = n_avs, idm, dt, 0
        self.gap_closing = gap_closing
        self.av_rows = np.zeros(n_avs, dtype=np.int64)
        self.av_cols = np.arange(n_avs)
        self.state = _AVState(np.zeros((1, n_avs)), np.zeros((1, n_avs)))
        self._view = (np.zeros(n_avs), np.zeros(n_avs), np.zeros(n_avs), np.zeros(n_avs))

    def update(self, v: np.ndarray, v_lead: np.ndarray, gap: np.ndarray, x: np.ndarray) -> None:
        self.state.v[0], self.state.x[0] = v, x
        self._view = (v, v_lead, gap, x)

    def av_view(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self._view


@dataclass
class _AVState:
    x: np.ndarray
    v: np.ndarray


def av_next_speeds(view: HighwayView, accel: np.ndarray | None, as_human: np.ndarray) -> np.ndarray:
    """The AVs' next speeds (m/s), as :meth:`Simulator.step` computes them: wrapped commands under the safe-speed
    bound and 35 m/s; IDM (with the bound) for an AV in its warm-up or when ``accel`` is None."""
    v, v_lead, gap, _ = view.av_view()
    acc = idm_accel(v, v_lead, gap, view.idm)
    safe = safe_speed(gap, v, v_lead, view.dt)
    if accel is not None:
        accel = np.asarray(accel, dtype=float)
        if not np.isfinite(accel).all():
            raise ValueError(f"the AV command is not finite: {accel[~np.isfinite(accel)][:3]} (m/s^2 expected)")
        wrapped = av_wrapped_accel(accel, v, v_lead, gap, view.gap_closing)
        acc = np.where(as_human, acc, wrapped)
        safe = np.where(as_human, safe, np.minimum(safe, AV_MAX_SPEED))
    return np.maximum(np.minimum(v + acc * view.dt, safe), 0.0)


def start_layout(job: HighwayJob, idm: IDMParams, leader_v0: np.ndarray, x0: float):
    """(kinds, lanes, x, v) of every vehicle id: each lane's leader then its followers, lane by lane."""
    platoon = Platoon.build(job.n_per_lane, av_every=job.av_every)
    kinds, lanes, xs, vs = [], [], [], []
    for lane in range(job.lanes):
        s = initial_state(platoon, np.array([x0]), np.array([leader_v0[lane]]), idm, spawn=job.spawn)
        kinds.append(np.asarray(platoon.kinds))
        lanes.append(np.full(len(platoon.kinds), lane))
        xs.append(s.x[0])
        vs.append(s.v[0])
    return np.concatenate(kinds), np.concatenate(lanes), np.concatenate(xs), np.concatenate(vs)


def run_highway(job: HighwayJob, controller: Any) -> HighwayRecord:
    """Run ``job`` in SUMO (this process must hold no other SUMO simulation) with ``controller`` (a project
    :class:`~trafficsmooth.controllers.base.Controller`) driving the AVs."""
    require_sumo()
    import libsumo

    idm = idm_params(job.idm)
    lv = lane_leaders(job)
    n = lv.shape[1]
    x0 = float(job.drive.x[0])
    lx = leader_positions(lv, x0)
    kinds, lanes0, xs, vs = start_layout(job, idm, lv[:, 0], x0)
    n_ids = len(kinds)
    offset = ROAD_MARGIN + VEHICLE_LENGTH - float(xs.min())
    length = offset + float(lx.max()) + ROAD_MARGIN
    tmp = tempfile.TemporaryDirectory(prefix="trafficsmooth-highway-")
    try:
        net = write_network(Path(tmp.name), length, lanes=job.lanes)
        routes = write_routes(Path(tmp.name), kinds, xs + offset, vs, idm, DT, lanes=lanes0,
                              lane_change=dict(job.lane_change), name="highway.rou.xml")
        args = sumo_arguments(net, routes, DT)
        args[args.index("--seed") + 1] = str(int(job.seed))
        args += ["--lanechange.duration", "0"]
        libsumo.start(args)
        try:
            return _drive(libsumo, job, controller, idm, lv, kinds, offset, n, n_ids)
        finally:
            libsumo.close()
    except SumoError:
        raise
    except Exception as e:  # libsumo's own exceptions, a controller failing: one message
        raise SumoError(f"the multi-lane {job.controller} run on {job.drive.name} failed: {type(e).__name__}: {e}") \
            from None
    finally:
        tmp.cleanup()


def _drive(sumo, job: HighwayJob, controller, idm: IDMParams, lv: np.ndarray, kinds: np.ndarray, offset: float,
           n: int, n_ids: int) -> HighwayRecord:
    c = sumo.constants
    t0 = time.perf_counter()
    sumo.simulationStep()  # vehicles departing at t = 0 are inserted during the first step
    ids = [f"v{i}" for i in range(n_ids)]
    present = set(sumo.vehicle.getIDList())
    if len(present) != n_ids:
        raise SumoError(f"SUMO inserted {len(present)} of the {n_ids} vehicles")
    leaders = np.flatnonzero(kinds == LEADER)
    avs = np.flatnonzero(kinds == AV)
    for i in [*leaders, *avs]:
        sumo.vehicle.setSpeedMode(ids[i], SPEED_MODE_RAW)
        sumo.vehicle.setLaneChangeMode(ids[i], LANE_CHANGE_MODE_NONE)
    variables = (c.VAR_LANEPOSITION, c.VAR_SPEED, c.VAR_LANE_INDEX, c.VAR_LEADER)
    for vid in ids:
        sumo.vehicle.subscribe(vid, variables, 0, 1e9, {c.VAR_LEADER: LEADER_RANGE})
    held = np.zeros(n_ids, dtype=bool)
    rec = HighwayRecord(x=np.full((n, n_ids), np.nan), v=np.full((n, n_ids), np.nan), a=np.full((n, n_ids), np.nan),
                        lane=np.full((n, n_ids), -1), leader=np.full((n, n_ids), -1),
                        gap=np.full((n, n_ids), np.nan), kind=kinds, dt=DT)
    alive = np.ones(n_ids, dtype=bool)
    min_gap = idm.s0
    view = HighwayView(len(avs), idm, DT, getattr(controller, "gap_closing", GapClosing()))
    index = {vid: i for i, vid in enumerate(ids)}
    wall = {"step": 0.0, "read": 0.0, "control": 0.0}

    def read(k: int) -> None:
        t = time.perf_counter()
        res = sumo.vehicle.getAllSubscriptionResults()
        for vid, r in res.items():
            i = index[vid]
            rec.x[k, i] = r[c.VAR_LANEPOSITION] - offset
            rec.v[k, i] = r[c.VAR_SPEED]
            rec.lane[k, i] = r[c.VAR_LANE_INDEX]
            lead = r[c.VAR_LEADER]
            if lead and lead[0]:
                rec.leader[k, i] = index[lead[0]]
                rec.gap[k, i] = lead[1] + min_gap  # SUMO's leader gap leaves out the ego's minGap
        wall["read"] += time.perf_counter() - t

    read(0)
    rec.a[0] = 0.0
    _update_view(view, rec, 0, avs)
    controller.reset(cast(Simulator, view), job.drive)
    for k in range(n - 1):
        t = time.perf_counter()
        view.k = k
        if len(avs):
            cmd = controller.act(cast(Simulator, view))
            if cmd is not None:
                rec.commanded = True
            as_human = rec.x[k, avs] < job.warmup_end
            speeds = av_next_speeds(view, cmd, as_human)
            for i, s in zip(avs, speeds.tolist(), strict=True):
                if alive[i]:
                    sumo.vehicle.setSpeed(ids[i], s)
        for lane, i in enumerate(leaders):
            sumo.vehicle.setSpeed(ids[i], float(lv[lane, k + 1]))
        t1 = time.perf_counter()
        sumo.simulationStep()
        wall["control"] += t1 - t
        wall["step"] += time.perf_counter() - t1
        for col in sumo.simulation.getCollisions():
            rec.collisions.append((round((k + 1) * DT, 6), index.get(col.collider, -1), index.get(col.victim, -1),
                                   str(col.type)))
        read(k + 1)
        rec.a[k + 1] = (rec.v[k + 1] - rec.v[k]) / DT
        _remove_escaped(sumo, rec, k + 1, alive, leaders, ids)
        _hold_lanes_ahead_of_leaders(sumo, rec, k + 1, alive, leaders, ids, held)
        _update_view(view, rec, k + 1, avs)
    rec.wall = dict(wall, total=time.perf_counter() - t0)
    return rec


def _remove_escaped(sumo, rec: HighwayRecord, k: int, alive: np.ndarray, leaders: np.ndarray, ids: list[str]) -> None:
    """Remove from SUMO (and from step ``k`` of the record) every follower ahead of its lane's leader: it has left
    the platoon of that lane (and would otherwise be rear-ended by a leader that replays its drive blind)."""
    lane = rec.lane[k]
    front = np.full(len(lane), np.inf)
    on = lane >= 0
    front[on] = rec.x[k, leaders][lane[on]]  # leaders are in lane order (start_layout)
    for i in np.flatnonzero(alive & (rec.kind != LEADER) & (rec.x[k] > front)):
        sumo.vehicle.unsubscribe(ids[i])  # a subscription of a removed vehicle fails the next step
        sumo.vehicle.remove(ids[i])
        alive[i] = False
        rec.escaped.append(int(i))
        for arr in (rec.x, rec.v, rec.a, rec.gap):
            arr[k, i] = np.nan
        rec.lane[k, i] = rec.leader[k, i] = -1


def ahead_of_other_leaders(x: np.ndarray, lane: np.ndarray, leader_x: np.ndarray) -> np.ndarray:
    """(n_ids,) bool: the vehicle's front is past the rear of the leader of some other lane (m, positions ``x``,
    lanes ``lane``, the leaders' positions ``leader_x`` by lane): a change into that lane would put it ahead of
    that lane's leader."""
    past = x[:, None] > leader_x[None, :] - VEHICLE_LENGTH
    other = lane[:, None] != np.arange(len(leader_x))[None, :]
    return (past & other).any(axis=1) & (lane >= 0)


def _hold_lanes_ahead_of_leaders(sumo, rec: HighwayRecord, k: int, alive: np.ndarray, leaders: np.ndarray,
                                 ids: list[str], held: np.ndarray) -> None:
    """A human whose front is past another lane's leader keeps its lane (laneChangeMode 0) until it is behind every
    other leader again: the leaders replay their drives blind, so no vehicle may move in front of one. Only the
    vehicles whose state changes are sent to SUMO."""
    hold = ahead_of_other_leaders(rec.x[k], rec.lane[k], rec.x[k, leaders]) & alive & (rec.kind == HUMAN)
    for i in np.flatnonzero(hold != held):
        if alive[i]:
            sumo.vehicle.setLaneChangeMode(ids[i], LANE_CHANGE_MODE_NONE if hold[i] else LANE_CHANGE_MODE_DEFAULT)
    held[:] = hold


def _update_view(view: HighwayView, rec: HighwayRecord, k: int, avs: np.ndarray) -> None:
    v = rec.v[k, avs]
    lead = rec.leader[k, avs]
    has = lead >= 0
    v_lead = np.where(has, rec.v[k, np.maximum(lead, 0)], v)
    gap = np.where(has, rec.gap[k, avs], OPEN_ROAD_GAP)
    view.update(v, v_lead, gap, rec.x[k, avs])

