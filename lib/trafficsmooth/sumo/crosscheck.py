"""Both engines side by side: the same platoon, drive and controller in the project's simulator and in SUMO.

:func:`crosscheck` runs every drive in both engines (and, for a controller other than the all-IDM one, the
all-IDM baseline in both, so that each engine's MPG gain is its own) and :func:`compare_runs` puts the numbers
beside each other: system MPG by the paper's definition and the x >= 0 one
(:func:`~trafficsmooth.evaluation.metrics.score` scores both records), their difference, the largest speed
difference over the followers (all of them, the AVs, the humans, and each quarter of the platoon by slot), the
largest position difference, the leader's replay error, the minimum gap and the collisions of each engine, and
each engine's wall time and vehicle-steps per second.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from ..data.drives import Drive
from ..evaluation.metrics import MPG_DEFINITIONS, score
from ..sim.idm import idm_accel, idm_params
from ..sim.safety import safe_speed
from ..sim.simulator import AV, HUMAN, VEHICLE_LENGTH
from .runner import EngineRun, Job, max_abs, run_job, run_sumo_jobs

SLOT_GROUPS = 4
"""The followers are also compared in this many groups of consecutive slots (the platoon's quarters)."""


def metrics_of(run: EngineRun) -> dict:
    """The run's metrics by :func:`~trafficsmooth.evaluation.metrics.score` (the project's come scored by simulate)."""
    if run.metrics is not None:
        return run.metrics
    return score(run.recorder, warmup_end=run.job.warmup_end, av_controlled=bool(run.commanded))


def slot_groups(kinds: np.ndarray, n_groups: int = SLOT_GROUPS) -> dict[str, np.ndarray]:
    """Follower slot masks (over all slots, leader at 0): "avs", "humans" and ``n_groups`` runs of slots."""
    n = len(kinds)
    slots = np.arange(n)
    groups = {"avs": kinds == AV, "humans": kinds == HUMAN}
    edges = np.linspace(1, n, n_groups + 1).round().astype(int)
    for lo, hi in itertools.pairwise(edges):
        if hi > lo:
            groups[f"slots {lo}-{hi - 1}"] = (slots >= lo) & (slots < hi)
    return groups


def clip_binding_pct(run: EngineRun) -> float:
    """Share (%) of the human follower-steps of a project run at which the safe-speed bound is below the IDM's
    next speed, i.e. where the bound binds (or would, with the bound off)."""
    rec = run.recorder
    n = rec.n
    x, v, kind = rec.x[: n - 1], rec.v[: n - 1], rec.kind[0]
    gap = x[:, :-1] - x[:, 1:] - VEHICLE_LENGTH
    vf, vl = v[:, 1:], v[:, :-1]
    idm_next = vf + idm_accel(vf, vl, gap, idm_params(run.job.idm)) * rec.dt
    humans = kind[1:] == HUMAN
    binds = (idm_next > safe_speed(gap, vf, vl, rec.dt))[:, humans]
    return float(100.0 * binds.mean()) if binds.size else float("nan")


def _pct(new: float, old: float) -> float:
    return float(100.0 * (new / old - 1.0)) if old and math.isfinite(old) and math.isfinite(new) else float("nan")


def compare_runs(project: EngineRun, sumo: EngineRun) -> dict:
    """The numbers of one drive in both engines (module docstring): a flat dict, JSON-ready."""
    a, b = project.recorder, sumo.recorder
    if a.n != b.n or a.x.shape != b.x.shape:
        raise ValueError(f"the records differ in shape: {a.x[:a.n].shape} and {b.x[:b.n].shape}")
    ma, mb = metrics_of(project), metrics_of(sumo)
    dv = a.v[: a.n] - b.v[: b.n]
    kinds = a.kind[0]
    out = {f"max_dv_{name}": max_abs(dv[:, mask]) for name, mask in slot_groups(kinds).items() if mask.any()}
    out = dict(max_dv_followers=max_abs(dv[:, 1:]), max_dv_first_follower=max_abs(dv[:, 1]), **out,
               max_dx_followers=max_abs(a.x[: a.n, 1:] - b.x[: b.n, 1:]),
               leader_max_dx=max_abs(a.x[: a.n, 0] - b.x[: b.n, 0]))
    for d in MPG_DEFINITIONS:
        out[f"project_mpg_{d}"] = ma[f"system_mpg_{d}"]
        out[f"sumo_mpg_{d}"] = mb[f"system_mpg_{d}"]
        out[f"mpg_diff_pct_{d}"] = _pct(mb[f"system_mpg_{d}"], ma[f"system_mpg_{d}"])
    steps = a.n - 1
    vehicle_steps = steps * a.x.shape[1]
    out.update(
        project_mpg=ma["system_mpg"], sumo_mpg=mb["system_mpg"], mpg_diff_pct=_pct(mb["system_mpg"], ma["system_mpg"]),
        project_min_gap_m=ma["min_gap_m"], sumo_min_gap_m=mb["min_gap_m"],
        project_collisions=ma["collisions"], sumo_collisions=mb["collisions"],
        sumo_reported_collisions=len(sumo.collisions),
        steps=steps,
        project_wall_s=project.wall["total"], sumo_wall_s=sumo.wall["total"],
        sumo_step_s=sumo.wall.get("step", float("nan")), sumo_read_s=sumo.wall.get("read", float("nan")),
        project_vehicle_steps_per_s=vehicle_steps / project.wall["total"],
        sumo_vehicle_steps_per_s=vehicle_steps / sumo.wall["total"],
    )
    if project.job.human_safe_speed:
        out["project_clip_binds_pct"] = clip_binding_pct(project)
    return out


def jobs_for(drive: Drive, n_vehicles: int, controller: str, av_every: int | None, **settings) -> list[Job]:
    """The jobs of one drive, (engine, label) in order: the run in both engines, then (a controller other than
    idm) the all-IDM baseline in both."""
    jobs = []
    labels = [("run", controller, av_every)] + ([("baseline", "idm", None)] if controller != "idm" else [])
    for label, name, every in labels:
        for engine in ("project", "sumo"):
            jobs.append(Job(engine, drive, n_vehicles, controller=name, av_every=every if name != "idm" else None,
                            label=label, **settings))
    return jobs


def crosscheck(drives: Sequence[Drive], n_vehicles: int, controller: str = "idm", av_every: int | None = 25,
               n_workers: int = 1, **settings) -> list[dict]:
    """One record per drive (:func:`compare_runs`, plus each engine's MPG gain over its own all-IDM baseline for a
    controller other than idm). ``settings``: the :class:`~trafficsmooth.sumo.runner.Job` fields model, data_root,
    n_steps, idm, spawn, human_safe_speed. The project's runs go first, here, then the SUMO runs, in ``n_workers``
    processes (so that neither engine's wall time includes the other's load)."""
    per_drive = [jobs_for(d, n_vehicles, controller, av_every, **settings) for d in drives]
    everything = [j for jobs in per_drive for j in jobs]
    project_runs: dict[int, EngineRun] = {}

    def run_project() -> None:
        for i, job in enumerate(everything):
            if job.engine == "project":
                project_runs[i] = run_job(job)

    run_project()  # first, so that neither engine's wall time includes the other's load
    sumo_jobs = [(i, j) for i, j in enumerate(everything) if j.engine == "sumo"]
    sumo_runs = dict(zip([i for i, _ in sumo_jobs], run_sumo_jobs([j for _, j in sumo_jobs], n_workers),
                         strict=True))
    runs = {**project_runs, **sumo_runs}
    records, i = [], 0
    for drive, jobs in zip(drives, per_drive, strict=True):
        mine = {(j.label, j.engine): runs[i + n] for n, j in enumerate(jobs)}
        i += len(jobs)
        rec = dict(drive=drive.name, controller=controller, av_every=av_every if controller != "idm" else None,
                   vehicles=n_vehicles, human_safe_speed=settings.get("human_safe_speed", True),
                   **compare_runs(mine[("run", "project")], mine[("run", "sumo")]))
        if controller != "idm":
            base = {e: metrics_of(mine[("baseline", e)])["system_mpg"] for e in ("project", "sumo")}
            rec.update(project_baseline_mpg=base["project"], sumo_baseline_mpg=base["sumo"],
                       project_mpg_gain_pct=_pct(rec["project_mpg"], base["project"]),
                       sumo_mpg_gain_pct=_pct(rec["sumo_mpg"], base["sumo"]),
                       sumo_collisions_baseline=metrics_of(mine[("baseline", "sumo")])["collisions"])
        records.append(rec)
    return records
