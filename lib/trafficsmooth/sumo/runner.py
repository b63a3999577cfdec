"""One run of a platoon in either engine, and SUMO runs in their own processes.

:class:`Job` says everything a run needs (picklable: it crosses to a worker process); :func:`run_job` runs it in
this process, in the project's simulator (through :func:`trafficsmooth.evaluation.evaluate.simulate`, the
project's own evaluation) or in SUMO (:class:`~trafficsmooth.sumo.adapter.SumoSimulator`, stepped by the same loop
as ``simulate``: the controller acts, an AV behind ``warmup_end`` drives as a human, the run is recorded each
step). libsumo runs one simulation per process at a time, so :func:`run_sumo_jobs` runs the SUMO jobs in
``spawn`` worker processes, one job at a time in each (a worker closes its simulation before it starts the
next: libsumo starts again in the same process, bit for bit the same, which tests/test_sumo.py checks), several
workers at once with ``n_workers`` > 1.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from ..data.drives import Drive
from ..evaluation.evaluate import control_step, make_controller, simulate
from ..evaluation.metrics import WARMUP_END, Recorder
from ..sim.idm import DEFAULT_IDM
from ..sim.simulator import LeaderSchedule, Platoon
from . import SumoError
from .network import require_sumo

ENGINES = ("project", "sumo")
T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class Job:
    """One run: ``n_vehicles`` followers (an AV every ``av_every``, None = all humans) behind ``drive`` for
    ``n_steps`` steps (None: the whole drive), driven by ``controller`` (a registered name; ``model`` its policy
    file, ``data_root`` the data folder of its speed planner), in ``engine`` ("project" or "sumo")."""

    engine: str
    drive: Drive
    n_vehicles: int
    controller: str = "idm"
    av_every: int | None = None
    model: str | None = None
    data_root: str | None = None
    n_steps: int | None = None
    idm: str = DEFAULT_IDM
    spawn: str = "equilibrium"
    human_safe_speed: bool = True
    warmup_end: float = WARMUP_END
    label: str = ""
    """What the job is for (the cross-check's "run" or "baseline"); carried into the result."""

    @property
    def platoon(self) -> Platoon:
        return Platoon.build(self.n_vehicles, av_every=self.av_every)


@dataclass
class EngineRun:
    """The record of one run, whether the controller ever commanded the AVs, the collisions the engine itself
    reported (SUMO's, (time s, collider, victim, type); none from the project's simulator, which has no such
    report: :func:`~trafficsmooth.evaluation.metrics.score` counts gaps <= 0 in both), and wall times (s):
    ``total`` (the run, the controller included, scoring excluded) and SUMO's parts (adapter ``wall``)."""

    job: Job
    recorder: Recorder
    commanded: bool | None
    wall: dict = field(default_factory=dict)
    collisions: list = field(default_factory=list)
    metrics: dict | None = None
    """The project's run comes scored by ``simulate`` (``commanded`` None); a SUMO run is scored by the caller with
    :func:`~trafficsmooth.evaluation.metrics.score` (``av_controlled=commanded``), the same function."""


def controller_of(job: Job):
    extra = {"data_root": job.data_root} if job.controller != "idm" else {}
    return make_controller(job.controller, job.model, **extra)


def drive_loop(sim, controller, n_steps: int, warmup_end: float) -> tuple[Recorder, bool]:
    """Step ``sim`` ``n_steps`` times under ``controller`` as :func:`~trafficsmooth.evaluation.evaluate.simulate` does
    (without lane changes): the record and whether the controller ever commanded the AVs."""
    rec = Recorder(sim, n_steps)
    commanded = False
    for _ in range(n_steps):
        commanded |= control_step(sim, controller, warmup_end)
        rec.record(sim)
    return rec, commanded


def run_job(job: Job) -> EngineRun:
    """Run ``job`` in this process (a SUMO job needs a process without another SUMO simulation)."""
    if job.engine not in ENGINES:
        raise ValueError(f"unknown engine {job.engine!r}; choose one of {ENGINES}")
    controller = controller_of(job)
    t0 = time.perf_counter()
    if job.engine == "project":
        run = simulate(job.drive, job.platoon, controller, idm=job.idm, n_steps=job.n_steps,
                       warmup_end=job.warmup_end, spawn=job.spawn, human_safe_speed=job.human_safe_speed)
        assert run.recorder is not None  # simulate always returns its record
        return EngineRun(job, run.recorder, None, {"total": time.perf_counter() - t0}, metrics=run.metrics)
    from .adapter import SumoSimulator

    leader = LeaderSchedule.from_drive(job.drive, 0, job.n_steps)
    with SumoSimulator(job.platoon, leader, idm=job.idm, spawn=job.spawn, gap_closing=controller.gap_closing,
                       human_safe_speed=job.human_safe_speed) as sim:
        controller.reset(sim, job.drive)
        rec, commanded = drive_loop(sim, controller, leader.n_steps, job.warmup_end)
        wall = dict(sim.wall, total=time.perf_counter() - t0)
        return EngineRun(job, rec, commanded, wall, list(sim.collisions))


def _worker(job: Job) -> EngineRun:
    try:
        return run_job(job)
    except SumoError:
        raise
    except Exception as e:  # a controller that crashes in SUMO: one message, not a remote traceback
        raise SumoError(f"the {job.controller} run on {job.drive.name} failed in SUMO: "
                        f"{type(e).__name__}: {e}") from None


def in_processes(fn: Callable[[T], R], items: Sequence[T], n_workers: int = 1) -> Iterator[R]:
    """``fn`` of every item in ``n_workers`` spawn processes (libsumo holds one simulation per process, so each
    SUMO run needs its own); the results in the items' order."""
    if not items:
        return
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=max(1, min(int(n_workers), len(items))), mp_context=context) as pool:
        yield from pool.map(fn, items)


def run_sumo_jobs(jobs: Sequence[Job], n_workers: int = 1) -> Iterator[EngineRun]:
    """Run every job in ``n_workers`` spawn processes (one simulation at a time in each); yield the results in the
    jobs' order."""
    if jobs:
        require_sumo()
    yield from in_processes(_worker, jobs, n_workers)


def max_abs(a: np.ndarray) -> float:
    """max |a| over the finite entries (0.0 for none)."""
    a = np.abs(a[np.isfinite(a)])
    return float(a.max()) if a.size else 0.0
