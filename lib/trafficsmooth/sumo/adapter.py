"""The project's simulator interface on a running SUMO simulation: :class:`SumoSimulator`.

It is a :class:`~trafficsmooth.sim.simulator.Simulator` whose :meth:`~SumoSimulator.step` lets SUMO move the
vehicles: the project's controllers read it as they read the project's simulator (``state``, ``av_view()``,
``av_rows``/``av_cols``, ``k``, ``dt``, ``n_avs``, the gap-closing settings), and the project's
:class:`~trafficsmooth.evaluation.metrics.Recorder` records it. The start state is the project's
(:func:`~trafficsmooth.sim.simulator.initial_state`, every spawn rule), so both engines start identical.

Each step:

1. the AVs' next speeds are computed in Python exactly as ``Simulator.step`` computes them (the AV wrappers of
   :mod:`trafficsmooth.sim.safety`: clip, gap closing, TTC failsafe, the safe-speed bound and 35 m/s; an AV in
   its warm-up, or under a controller that returns None, drives as a project human) and sent with ``setSpeed``
   (speedMode 0: SUMO neither caps nor smooths them);
2. the trajectory leader gets its next recorded speed with ``setSpeed`` (speedMode 0);
3. SUMO steps: the humans follow SUMO's IDM;
4. positions and speeds come back through subscriptions (one call per step), and every collision SUMO reports
   (``simulation.getCollisions()``, which holds the last step's only) is kept.

Lane position = project position + ``offset`` (:func:`~trafficsmooth.sumo.network.road_layout`); the state holds
project positions.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from ..data.drives import DT
from ..sim.idm import DEFAULT_IDM, IDMParams, idm_accel
from ..sim.safety import AV_MAX_SPEED, PAPER_GAP_CLOSING, GapClosing, av_wrapped_accel, safe_speed
from ..sim.simulator import VEHICLE_LENGTH, LeaderSchedule, Platoon, Simulator
from . import SumoError
from .network import check_fits, require_sumo, road_layout, sumo_arguments, vehicle_ids, write_network, write_routes

SPEED_MODE_RAW = 0
"""speedMode 0: a setSpeed is applied as given (no car-following cap, no acceleration limits)."""


class SumoSimulator(Simulator):
    """A platoon behind a trajectory leader on SUMO's one-lane road, with :class:`Simulator`'s interface.

    Args: as :class:`Simulator` (no capacity: SUMO has no lane changes here), plus ``workdir``, a folder for the
    network and route files (a temporary one by default), and ``road_length`` (m), the road's length (default:
    :func:`~trafficsmooth.sumo.network.road_layout`, just long enough for the drive). Call :meth:`close` at the
    end (:meth:`__exit__` does). libsumo runs one simulation per process (:mod:`trafficsmooth.sumo.runner`).
    """

    def __init__(self, platoon: Platoon, leader: LeaderSchedule, idm: IDMParams | str = DEFAULT_IDM,
                 dt: float = DT, spawn: str = "equilibrium", gap_closing: GapClosing = PAPER_GAP_CLOSING,
                 human_safe_speed: bool = True, workdir: str | Path | None = None, road_length: float | None = None):
        if leader.x.shape[0] != 1:
            raise SumoError(f"SUMO runs one platoon at a time, got a leader schedule of {leader.x.shape[0]} rows")
        super().__init__(platoon, leader, idm=idm, dt=dt, spawn=spawn, gap_closing=gap_closing,
                         human_safe_speed=human_safe_speed)
        require_sumo()
        import libsumo

        self._sumo = libsumo
        self.offset, length = road_layout(self.state.x[0], float(leader.x[0].max()))
        self.road_length = length if road_length is None else float(road_length)
        check_fits(self.road_length, self.offset, float(leader.x[0].max()))
        self._tmp = None
        if workdir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="trafficsmooth-sumo-")
            workdir = self._tmp.name
        workdir = Path(workdir)
        n = len(platoon.kinds)
        self.ids = vehicle_ids(n)
        net = write_network(workdir, self.road_length)
        routes = write_routes(workdir, platoon.kinds, self.state.x[0] + self.offset, self.state.v[0], self.idm, dt)
        self.collisions: list[tuple[float, str, str, str]] = []
        """Every collision SUMO reported: (time s, collider, victim, type), the vehicles by SUMO id (``v<slot>``)."""
        self.wall = {"start": 0.0, "step": 0.0, "read": 0.0, "control": 0.0}
        """Wall time (s) spent starting SUMO, in ``simulationStep``, reading the state back, and in the AV and
        leader commands."""
        t0 = time.perf_counter()
        try:
            libsumo.start(sumo_arguments(net, routes, dt))
        except Exception as e:  # libsumo raises its own TraCIException / FatalTraCIError
            raise SumoError(f"SUMO did not start on {net}: {e}") from None
        self._running = True
        libsumo.simulationStep()  # vehicles departing at t = 0 are inserted during the first step (it only inserts)
        present = set(libsumo.vehicle.getIDList())
        missing = [i for i in self.ids if i not in present]
        if missing:
            self.close()
            raise SumoError(f"SUMO did not insert {len(missing)} of the {n} vehicles (first: {missing[:3]})")
        self._leader_id = self.ids[0]
        self._av_ids = [self.ids[c] for c in self.av_cols]
        for vid in [self._leader_id, *self._av_ids]:
            libsumo.vehicle.setSpeedMode(vid, SPEED_MODE_RAW)
        variables = (libsumo.constants.VAR_LANEPOSITION, libsumo.constants.VAR_SPEED)
        for vid in self.ids:
            libsumo.vehicle.subscribe(vid, variables)
        self._vars = variables
        self.wall["start"] = time.perf_counter() - t0
        self._read()

    def _read(self) -> None:
        """Positions (project frame) and speeds of every vehicle from the step's subscription results."""
        t0 = time.perf_counter()
        res = self._sumo.vehicle.getAllSubscriptionResults()
        lp, sp = self._vars
        try:
            rows = [res[i] for i in self.ids]
        except KeyError as e:
            raise SumoError(f"vehicle {e.args[0]} left SUMO's road at step {self.k}: the road is too short") from None
        self.state.x[0] = np.fromiter((r[lp] for r in rows), float, len(rows)) - self.offset
        self.state.v[0] = np.fromiter((r[sp] for r in rows), float, len(rows))
        self.wall["read"] += time.perf_counter() - t0

    def av_speeds(self, av_accel: np.ndarray | None, av_as_human: np.ndarray | None) -> np.ndarray:
        """The AVs' next speeds (m/s), (n_avs,): the operations of :meth:`Simulator.step` for the AV slots."""
        s, p, dt = self.state, self.idm, self.dt
        r, c = self.av_rows, self.av_cols
        v, v_lead = s.v[r, c], s.v[r, c - 1]
        gap = s.x[r, c - 1] - s.x[r, c] - VEHICLE_LENGTH
        acc = idm_accel(v, v_lead, gap, p)
        safe = safe_speed(gap, v, v_lead, dt)
        v_cap = safe if self.human_safe_speed else np.full_like(safe, np.inf)
        if av_accel is not None:
            av_accel = np.asarray(av_accel, dtype=float)
            if not np.isfinite(av_accel).all():
                raise ValueError(f"the AV command is not finite: {av_accel[~np.isfinite(av_accel)][:3]} "
                                 "(expected accelerations in m/s^2)")
            wrapped = av_wrapped_accel(av_accel, v, v_lead, gap, self.gap_closing)
            av_cap = np.minimum(safe, AV_MAX_SPEED)
            if av_as_human is not None:
                wrapped = np.where(av_as_human, acc, wrapped)
                v_cap = np.where(av_as_human, v_cap, av_cap)
            else:
                v_cap = av_cap
            acc = wrapped
        v_new = v + acc * dt
        np.minimum(v_new, v_cap, out=v_new)
        np.maximum(v_new, 0.0, out=v_new)
        return v_new

    def step(self, av_accel: np.ndarray | None = None, av_as_human: np.ndarray | None = None) -> None:
        """One SUMO step of ``dt`` (module docstring), with :meth:`Simulator.step`'s arguments."""
        if self.done:
            raise SumoError(f"the run is over: the leader schedule has {self.leader.n_steps} steps")
        sumo, s = self._sumo, self.state
        t0 = time.perf_counter()
        v_old = s.v[0].copy()
        if self.n_avs:
            for vid, speed in zip(self._av_ids, self.av_speeds(av_accel, av_as_human).tolist(), strict=True):
                sumo.vehicle.setSpeed(vid, speed)
        sumo.vehicle.setSpeed(self._leader_id, float(self.leader.v[0, self.k + 1]))
        t1 = time.perf_counter()
        sumo.simulationStep()
        t2 = time.perf_counter()
        self.wall["control"] += t1 - t0
        self.wall["step"] += t2 - t1
        for c in sumo.simulation.getCollisions():
            self.collisions.append((float(sumo.simulation.getTime()), c.collider, c.victim, c.type))
        self.k += 1
        self._read()
        s.a[0, 1:] = (s.v[0, 1:] - v_old[1:]) / self.dt
        s.a[0, 0] = self.leader.accel[0, self.k - 1]

    def close(self) -> None:
        """End the SUMO simulation and remove the temporary files."""
        if getattr(self, "_running", False):
            self._sumo.close()
            self._running = False
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> SumoSimulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
