"""The one evaluation engine: a :class:`Job` describes one whole-drive comparison of a controller against the
all-IDM platoon, :func:`run_job` runs it, :func:`run_jobs` runs a list of them (in worker processes when asked,
with a progress bar, reusing loaded controllers and all-IDM baselines). Table I
(:func:`trafficsmooth.studies.table1.table1`), the fidelity runs
(:func:`trafficsmooth.studies.fidelity.evaluate_models`) and the studies (:mod:`trafficsmooth.studies.studies`)
are lists of jobs plus the shaping of their tables.

Example::

    jobs = [Job(eval_drive(6), ControllerSpec("fs"), av_every=25), Job(eval_drive(6), ControllerSpec("pi"), 25)]
    for result in run_jobs(jobs, workers=2):
        print(result.job.controller.name, result.metrics["mpg_gain_pct"])
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from tqdm.auto import tqdm

from ..common.caches import BoundedCache
from ..common.outputs import KERNEL_ENV
from ..controllers.base import Controller
from ..data.drives import load_drive
from ..rl.sidecars import read_sidecar
from ..sim.idm import DEFAULT_IDM
from ..sim.safety import GapClosing
from ..sim.simulator import Platoon
from .evaluate import baseline_metrics, compare_runs, gap_closing_of, make_controller, simulate
from .metrics import Recorder


@dataclass(frozen=True)
class ControllerSpec:
    """What drives the AVs of a run: ``name`` a registered controller (:mod:`trafficsmooth.controllers.base`:
    "rl", "onnx", "fs", "pi", "idm"), built by :func:`~trafficsmooth.evaluation.evaluate.make_controller`;
    ``model`` the policy file of "rl" and "onnx"; ``model_seed`` the seed it was trained with (-1: none);
    ``options`` its other settings."""

    name: str
    model: str | None = None
    model_seed: int = -1
    options: tuple[tuple[str, Any], ...] = ()
    """Keyword arguments of the controller, as (name, value) pairs (e.g. ``(("set_speed", "planner"),)`` for
    "acc")."""


@dataclass(frozen=True)
class Job:
    """One whole-drive comparison: ``controller`` driving an AV every ``av_every`` of ``n_vehicles`` followers
    behind the trajectory leader of ``drive`` (a drive name or file), against the all-IDM platoon of the same
    size under the same settings. ``tags`` are copied into the result row as they are."""

    drive: str
    controller: ControllerSpec
    av_every: int
    n_vehicles: int = 200
    n_steps: int | None = None
    """Steps of 0.1 s to simulate; None: the whole drive."""
    gap_closing: GapClosing | None = None
    """The AV wrapper's gap closing (forced acceleration, g and τ of h_max = max(g, τ v)); None: the controller's
    own (a policy's training settings, else the paper's)."""
    data_root: str | None = None
    tags: tuple = field(default_factory=tuple)
    lane_changes: str | None = None
    """Lane-change parameter set (:func:`trafficsmooth.sim.lanes.load_lane_change_params`); None: one lane, none."""
    lc_seed: int = 0
    """Seed of the lane-change draws, the same in the controlled and the all-IDM run."""
    idm: str = DEFAULT_IDM
    """IDM parameter set of the humans (:data:`trafficsmooth.sim.idm.IDM_SETS`)."""
    spawn: str = "equilibrium"
    """Start-gap rule (:func:`trafficsmooth.sim.simulator.spawn_gaps`)."""
    human_safe_speed: bool = True
    """The humans' safe-speed clip (the authors' humans have it); False: pure IDM humans, as SUMO's."""
    human_accel: str | None = None
    """Bounds of every follower's acceleration (:func:`~trafficsmooth.sim.safety.human_accel_bounds`)."""
    baseline: bool = True
    """Compare with the all-IDM platoon (the gains); False: the run's own metrics alone (an all-IDM run is its own
    baseline: ``evaluate --controller idm``)."""
    record_hook: Callable[[Recorder], Any] | None = None
    """Called with the controlled run's :class:`~trafficsmooth.evaluation.metrics.Recorder`; what it returns is the
    result's ``extra`` (None: no hook, the record is dropped). In worker processes it must be picklable (a
    module-level function) and so must what it returns."""


@dataclass
class JobResult:
    """What one job gave: the metrics of the controlled run with the changes against the all-IDM run
    (:func:`~trafficsmooth.evaluation.evaluate.compare_runs`), the drive's name, the gap closing it used, how
    many steps were simulated, and what the job's ``record_hook`` returned."""

    job: Job
    drive: str
    """The drive's name."""
    metrics: dict
    gap_closing: GapClosing
    n_steps: int
    extra: Any = None


CONTROLLER_CACHE_SIZE = 32
"""Most controllers a process keeps loaded (least recently used dropped): a study uses a handful (the classic
controllers and one RL policy per model seed), and a policy with its torch modules is a few MB. A controller
is reset at the start of every run (:func:`~trafficsmooth.evaluation.evaluate.simulate`), so a reloaded one
gives the same numbers."""
_CONTROLLERS: BoundedCache[Controller] = BoundedCache(CONTROLLER_CACHE_SIZE)


def controller_of(spec: ControllerSpec, data_root: str | None) -> Controller:
    """The controller of ``spec`` (loaded once per process, :data:`CONTROLLER_CACHE_SIZE` at most)."""
    return _CONTROLLERS.get_or_make((spec, data_root),
                                    lambda: make_controller(spec.name, spec.model, data_root=data_root,
                                                            **dict(spec.options)))


def run_job(job: Job, progress: bool = False) -> JobResult:
    """Simulate ``job``'s controlled platoon and its all-IDM baseline (memoised,
    :func:`~trafficsmooth.evaluation.evaluate.baseline_metrics`) and compare them (the run's metrics alone where
    ``job.baseline`` is False); ``progress``: a progress bar over the run's steps."""
    drive = load_drive(job.drive, job.data_root)
    controller = controller_of(job.controller, job.data_root)
    gap_closing = gap_closing_of(controller, job.gap_closing)
    kw: dict[str, Any] = dict(lane_changes=job.lane_changes, seed=job.lc_seed, n_steps=job.n_steps, idm=job.idm,
                              spawn=job.spawn, gap_closing=gap_closing, human_safe_speed=job.human_safe_speed,
                              human_accel=job.human_accel)
    run = simulate(drive, Platoon.build(job.n_vehicles, av_every=job.av_every), controller, progress=progress, **kw)
    if job.baseline:
        metrics = compare_runs(baseline_metrics(drive, job.n_vehicles, job.av_every, **kw).metrics, run)
    else:
        metrics = dict(run.metrics)
    assert run.recorder is not None  # simulate always records
    extra = job.record_hook(run.recorder) if job.record_hook is not None else None
    return JobResult(job, drive.name, metrics, gap_closing, run.recorder.n - 1, extra)


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)


BACKEND_VAR = "TRAFFICSMOOTH_JOBS_BACKEND"
"""Where :func:`run_jobs` runs its jobs when its caller does not say: ``process`` (the default: a local process
pool of ``workers``) or ``ray`` (a Ray cluster: ``RAY_ADDRESS``, else a local Ray of ``workers`` CPUs). Set in the
environment, it reaches every study and notebook (``make figures JOBS_BACKEND=ray RAY_ADDRESS=host:port``)."""
BACKENDS = ("process", "ray")


def _chunk_size(n_jobs: int, workers: int) -> int:
    """Consecutive jobs one worker takes at a time (about 4 chunks per worker), so that it runs the jobs of one
    drive together and reuses their baseline: the process pool's ``chunksize`` and the Ray tasks' length."""
    return max(1, n_jobs // (4 * workers))


def _chunks(jobs: Sequence[Job], workers: int) -> list[list[Job]]:
    """``jobs`` cut into consecutive chunks of :func:`_chunk_size`."""
    size = _chunk_size(len(jobs), workers)
    return [list(jobs[i:i + size]) for i in range(0, len(jobs), size)]


def _run_chunk(jobs: list[Job]) -> list[JobResult]:
    """One worker's chunk, on one torch thread (the Ray task; a worker process keeps its caches between tasks)."""
    _init_worker()
    return [run_job(job) for job in jobs]


def _run_on_ray(jobs: Sequence[Job], workers: int, address: str | None, bar: Any) -> list[JobResult]:
    """The chunks of ``jobs`` as Ray tasks of one CPU each, on the cluster at ``address`` (or ``RAY_ADDRESS``), else
    on a local Ray of ``workers`` CPUs started and stopped here; the results in the order of ``jobs``."""
    try:
        import ray
    except ImportError as e:
        raise ValueError(f"{BACKEND_VAR}=ray needs Ray (pip install -e .[sweep])") from e
    from ..common.ray_local import init_local_ray

    started = not ray.is_initialized()
    address = address or os.environ.get("RAY_ADDRESS") or None
    if started and address:
        # the cluster's workers get this process's kernel and thread settings (numpy's AVX2 pin above all: without
        # it a worker on an AVX-512 machine moves the last bits, and a throughput count, of a run)
        kernels = {k: os.environ[k] for k in KERNEL_ENV if k in os.environ}
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False,
                 runtime_env={"env_vars": kernels})
    elif started:
        init_local_ray(workers, verbose=0)
    try:
        task = ray.remote(num_cpus=1)(_run_chunk)
        chunks = _chunks(jobs, workers)
        refs = [task.remote(chunk) for chunk in chunks]
        order = {ref: i for i, ref in enumerate(refs)}
        done: list[list[JobResult] | None] = [None] * len(refs)
        waiting = list(refs)
        while waiting:
            ready, waiting = ray.wait(waiting, num_returns=1)
            for ref in ready:
                done[order[ref]] = ray.get(ref)
                bar.update(len(chunks[order[ref]]))
    finally:
        if started:
            ray.shutdown()
    return [result for chunk in done if chunk is not None for result in chunk]


def run_jobs(jobs: Sequence[Job], workers: int = 1, progress: bool = True, desc: str = "runs",
             backend: str | None = None, address: str | None = None) -> list[JobResult]:
    """Run ``jobs`` (in ``workers`` processes when > 1, one torch thread each) and return their results in the
    order of ``jobs``.

    ``backend`` (default :data:`BACKEND_VAR` in the environment, else ``process``): ``process``, a local pool of
    ``workers`` processes, started with "spawn" (a script that calls this with ``workers > 1`` needs the usual
    ``if __name__ == "__main__":`` guard; notebooks do not); or ``ray``, Ray tasks on the cluster at ``address``
    (default ``RAY_ADDRESS``; its machines need this package and the data at the jobs' ``data_root``), else on a
    local Ray of ``workers`` CPUs. Either way list the jobs of one drive together: each worker then reuses its
    all-IDM baselines.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    backend = backend or os.environ.get(BACKEND_VAR) or "process"
    if backend not in BACKENDS:
        raise ValueError(f"the jobs' backend must be one of {BACKENDS} ({BACKEND_VAR}), got {backend!r}")
    bar = tqdm(total=len(jobs), desc=desc, unit="run", disable=not progress)
    results: list[JobResult] = []
    if backend == "ray" and jobs:
        results = _run_on_ray(jobs, workers, address, bar)
    elif workers == 1 or len(jobs) < 2:
        for job in jobs:
            results.append(run_job(job))
            bar.update()
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init_worker) as pool:
            for result in pool.map(run_job, jobs, chunksize=_chunk_size(len(jobs), workers)):
                results.append(result)
                bar.update()
    bar.close()
    return results


def keep_record(rec: Recorder) -> Recorder:
    """A ``record_hook`` that keeps the whole record (memory: see
    :data:`~trafficsmooth.evaluation.evaluate.RUN_BYTES_PER_SAMPLE`)."""
    return rec


def models_idm_set(models: Mapping[Any, str | os.PathLike]) -> str:
    """The IDM set the policies ``models`` (``{seed: model.zip}``) were trained with, from their sidecars: the
    one set they share; :data:`~trafficsmooth.sim.idm.DEFAULT_IDM` for no models (or sidecars that name none).
    ValueError when they were trained with different sets (pass the humans' set explicitly then)."""
    sets = {read_sidecar(p).get("parameters", {}).get("idm", DEFAULT_IDM) for p in models.values()}
    if len(sets) > 1:
        raise ValueError(f"the models were trained with different IDM sets {sorted(sets)}; pass idm=")
    return sets.pop() if sets else DEFAULT_IDM


def models_human_accel(models: Mapping[Any, str | os.PathLike]) -> str:
    """The followers' acceleration bounds the policies ``models`` were trained with (their sidecars' ``human_accel``,
    :func:`~trafficsmooth.sim.safety.human_accel_bounds`): the one setting they share; "none" for no models (or
    sidecars that name none). ValueError when they differ (pass ``human_accel`` explicitly then)."""
    found = {read_sidecar(p).get("parameters", {}).get("human_accel", "none") for p in models.values()}
    if len(found) > 1:
        raise ValueError(f"the models were trained with different human_accel bounds {sorted(found)}; "
                         "pass human_accel=")
    return found.pop() if found else "none"


def rl_specs(models: Mapping[int, str | os.PathLike]) -> list[ControllerSpec]:
    """One "rl" spec per model seed of ``{seed: model.zip}``."""
    return [ControllerSpec("rl", str(p), int(s)) for s, p in models.items()]
