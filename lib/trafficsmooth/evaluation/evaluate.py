"""Whole-drive evaluation of a controller, and the evaluation command line.

A run places ``n_vehicles`` followers behind the trajectory leader of one drive (an AV every
``av_every``), simulates the whole drive, and scores it with :func:`trafficsmooth.evaluation.metrics.score`.
Every AV drives as a human (IDM) while its position is negative (the warm-up of the paper's Fig. 4);
nothing is scored there either. ``compare`` runs the same platoon with every vehicle an IDM human
(same lane-change seed) and reports the MPG and throughput changes.

Example::

    python -m trafficsmooth.evaluate --drive 2021-04-22-12-47-13_2T3MWRFVXLW056972_masterArray_0_7050 \\
        --vehicles 200 --av-every 25 --controller idm --json
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ..common.caches import BoundedCache
from ..common.outputs import atomic_path
from ..controllers import acc, classic  # noqa: F401 (register "acc", "fs" and "pi")
from ..controllers import base as controllers
from ..controllers.base import Controller, IDMController
from ..data.drives import Drive, eval_drive, load_splits
from ..rl import export, policy  # noqa: F401 (register "onnx" and "rl")
from ..sim.idm import DEFAULT_IDM
from ..sim.lanes import LaneChanger
from ..sim.safety import GapClosing, human_accel_bounds
from ..sim.simulator import LeaderSchedule, Platoon, Simulator
from .metrics import MPG_DEFINITIONS, WARMUP_END, Recorder, emissions_table, score


@dataclass
class RunResult:
    drive: str
    metrics: dict
    recorder: Recorder | None
    lane_change_counts: tuple[int, int] = (0, 0)


def make_controller(name: str, model: str | None = None, **kwargs) -> Controller:
    """Controller by its registered name (:func:`trafficsmooth.controllers.base.register`): all-human "idm", a
    trained policy "rl" (SB3 ``.zip``) or its ONNX export "onnx", which need ``model``, the policy file, the
    FollowerStopper "fs" and the PI controller with saturation "pi" (:mod:`trafficsmooth.controllers.classic`).

    ``kwargs`` go to the controller's ``make``: ``data_root`` (where the speed planner reads INRIX) for rl, onnx
    and fs; idm and pi ignore it.
    """
    return controllers.make(name, model, **kwargs)


MAX_VEHICLES = 2000
"""Largest platoon of the evaluation command (``--vehicles``), as the notebooks' ``n_vehicles``."""
MIN_STEPS = 1
"""Fewest steps a run may simulate (``--steps``): one step of 0.1 s; a run that short has a system MPG but no
throughput (its JSON record says why a value is missing)."""
RUN_BYTES_PER_SAMPLE = 128
"""Peak memory of one run per recorded sample (one step x one vehicle slot), bytes: the :class:`Recorder`'s x, v,
a (float64), kind (int8) and vehicle id (int32), 29 B, and what :func:`~trafficsmooth.evaluation.metrics.score`
allocates beside it (the by-vehicle copies and the fuel temporaries); 111-114 B measured with tracemalloc on 200-400
vehicles, with and without lane changes, rounded up. The simulator's own state is one row per vehicle."""
EMISSIONS_BYTES_PER_SAMPLE = 300
"""Memory of the emissions table (``--emissions``) per sample, bytes, on top of the run: 155 B measured
with tracemalloc, which does not see the Parquet writer's buffers."""


class RunTooLargeError(ValueError):
    """A run whose estimated memory (:func:`run_memory_bytes`) exceeds the memory available now."""


def lane_change_capacity(n_slots: int) -> int:
    """Slots per row of a run with lane changes, for a platoon of ``n_slots`` (leader included): room for cut-ins."""
    return int(n_slots * 1.6) + 10


def run_memory_bytes(n_vehicles: int, n_steps: int, lane_changes: str | None = None, emissions: bool = False) -> int:
    """Estimated peak memory (bytes) of :func:`simulate` for ``n_vehicles`` followers over ``n_steps`` steps: the
    record (n_steps + 1) x slots and its scoring (:data:`RUN_BYTES_PER_SAMPLE`), plus the emissions table."""
    slots = n_vehicles + 1
    if lane_changes is not None:
        slots = lane_change_capacity(slots)
    per_sample = RUN_BYTES_PER_SAMPLE + (EMISSIONS_BYTES_PER_SAMPLE if emissions else 0)
    return (n_steps + 1) * slots * per_sample


def available_memory_bytes(meminfo: Path = Path("/proc/meminfo"), cgroup: Path = Path("/sys/fs/cgroup")
                           ) -> int | None:
    """Memory this process can have now (bytes): ``MemAvailable`` of /proc/meminfo (else the free physical pages
    of ``os.sysconf``), lowered to what the cgroup (v2) limit leaves (its inactive page cache counted as free, as
    the kernel reclaims it first); None where none of them can be read."""
    found = []
    try:
        with open(meminfo) as f:
            found += [int(line.split()[1]) * 1024 for line in f if line.startswith("MemAvailable:")]
    except (OSError, ValueError, IndexError):
        pass
    if not found:
        try:
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            pass
    try:
        limit = (cgroup / "memory.max").read_text().strip()
        if limit != "max":
            # memory.current counts the page cache too; its inactive part is reclaimed before anything is refused
            stat = dict(line.split() for line in (cgroup / "memory.stat").read_text().splitlines())
            used = int((cgroup / "memory.current").read_text()) - int(stat.get("inactive_file", 0))
            found.append(int(limit) - used)
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def check_memory(n_vehicles: int, n_steps: int, lane_changes: str | None = None, emissions: bool = False) -> None:
    """Raise :class:`RunTooLargeError`, giving the estimate, when a run would not fit in the available memory."""
    need = run_memory_bytes(n_vehicles, n_steps, lane_changes, emissions)
    have = available_memory_bytes()
    if have is not None and need > have:
        what = " with lane changes" if lane_changes is not None else ""
        what += " and its emissions table" if emissions else ""
        raise RunTooLargeError(
            f"a run of {n_vehicles} vehicles over {n_steps} steps{what} needs about {need / 1e9:.2f} GB of memory "
            f"(record and scoring, {RUN_BYTES_PER_SAMPLE} B per vehicle and step), but {have / 1e9:.2f} GB is "
            "available: use fewer vehicles (--vehicles) or steps (--steps)")


def gap_closing_of(controller: Controller, gap_closing: GapClosing | None = None) -> GapClosing:
    """The gap closing a run uses: ``gap_closing`` when given, else the controller's own (a policy's training
    settings; the paper's for the others)."""
    return controller.gap_closing if gap_closing is None else gap_closing


def simulate(drive: Drive, platoon: Platoon, controller: Controller, idm: str = DEFAULT_IDM,
             lane_changes: str | None = None, seed: int = 0, n_steps: int | None = None,
             warmup_end: float = WARMUP_END, progress: bool = False, spawn: str = "equilibrium",
             gap_closing: GapClosing | None = None, human_safe_speed: bool = True,
             human_accel: str | None = None,
             on_step: Callable[[Simulator, Controller], None] | None = None) -> RunResult:
    """Run one platoon behind ``drive`` (from its first row, ``n_steps`` steps or to the end) and score it.

    ``spawn`` is the start-gap rule (:func:`trafficsmooth.sim.simulator.spawn_gaps`): the IDM equilibrium by default;
    "authors" for an IDM set that has no equilibrium at the drive's first speed. ``gap_closing`` is the AV
    wrapper's (its forced acceleration and its h_max = max(g, τ v)); None takes the controller's (a policy's
    training settings, else the paper's 1.5 m/s^2, 120 m and 6 s). A run that would not fit in the available memory is
    refused before anything is allocated (:func:`check_memory`). ``av_failsafe_share`` is NaN when the
    controller never commands the AVs (all-IDM: they have no failsafe). ``human_safe_speed=False`` lets the humans
    follow pure IDM (no safe-speed bound; :class:`~trafficsmooth.sim.simulator.Simulator`), as SUMO's do.
    ``human_accel`` bounds every follower's acceleration after the safe-speed bound ("none", the default;
    "authors" [-4, 1.5] m/s^2; "LOWER,UPPER"): :func:`~trafficsmooth.sim.safety.human_accel_bounds`.
    ``on_step`` is called with the simulator and the controller after every step (e.g. to record a controller's
    internal state, such as an ACC's set speed).
    """
    leader = LeaderSchedule.from_drive(drive, 0, n_steps)
    check_memory(platoon.n_followers, leader.n_steps, lane_changes)
    changer = None
    capacity = None
    if lane_changes is not None:
        capacity = lane_change_capacity(len(platoon.kinds))
    sim = Simulator(platoon, leader, idm=idm, capacity=capacity, spawn=spawn,
                    gap_closing=gap_closing_of(controller, gap_closing), human_safe_speed=human_safe_speed,
                    human_accel=human_accel)
    if lane_changes is not None:
        changer = LaneChanger.for_simulator(sim, lane_changes, seed)
    controller.reset(sim, drive)
    rec = Recorder(sim, leader.n_steps)
    cuts = np.zeros(2, dtype=np.int64)
    commanded = False
    for _ in tqdm(range(leader.n_steps), disable=not progress, desc=f"{controller.name} {drive.name[:19]}",
                  unit="step", mininterval=1.0):
        commanded |= control_step(sim, controller, warmup_end)
        if changer is not None:
            cuts += np.asarray(changer.apply(sim))
        rec.record(sim)
        if on_step is not None:
            on_step(sim, controller)
    metrics = score(rec, warmup_end=warmup_end, av_controlled=commanded, gap_closing=sim.gap_closing)
    metrics.update(cut_ins=int(cuts[0]), cut_outs=int(cuts[1]))
    return RunResult(drive.name, metrics, rec, (int(cuts[0]), int(cuts[1])))


def control_step(sim: Simulator, controller: Controller, warmup_end: float) -> bool:
    """One step of ``sim`` under ``controller``: an AV behind ``warmup_end`` (m) drives as a human; whether the
    controller commanded the AVs."""
    cmd = controller.act(sim)
    as_human = None if cmd is None else sim.state.x[sim.av_rows, sim.av_cols] < warmup_end
    sim.step(cmd, as_human)
    return cmd is not None


BASELINE_CACHE_SIZE = 256
"""Most all-IDM runs :func:`baseline_metrics` keeps (least recently used dropped). An entry is a run's metrics
only (no recorder), a few kB, so the cache stays near 1 MB; 256 exceeds the distinct baselines of every study
here (evaluation drives x platoon sizes x run settings), so none is simulated twice within a study."""
_BASELINES: BoundedCache[RunResult] = BoundedCache(BASELINE_CACHE_SIZE)
BASELINE_NEUTRAL_ARGUMENTS = frozenset({"progress", "gap_closing"})
"""Arguments of :func:`simulate` that cannot change an all-IDM run (no AV is commanded, so no gap closing):
left out of the baseline cache's key, so that a study of gap-closing thresholds simulates each baseline once."""


def baseline_metrics(drive: Drive, n_vehicles: int, start_av_every: int | None = None, **kwargs) -> RunResult:
    """The all-IDM run of ``n_vehicles`` behind ``drive`` (metrics only; memoised in a cache of at most
    :data:`BASELINE_CACHE_SIZE` runs, it is deterministic). It starts where the controlled platoon with an AV
    every ``start_av_every`` starts (its start gaps, :meth:`~trafficsmooth.sim.simulator.Platoon.start_from`):
    the same positions under every spawn rule (under "equilibrium" every slot has the same gap, so the AV
    spacing changes nothing there and is left out of the cache key)."""
    if kwargs.get("spawn", "equilibrium") == "equilibrium":
        start_av_every = None
    key = (drive.sha256, n_vehicles, start_av_every,
           tuple(sorted((k, v) for k, v in kwargs.items() if k not in BASELINE_NEUTRAL_ARGUMENTS)))

    def run_baseline() -> RunResult:
        platoon = Platoon.build(n_vehicles)
        if start_av_every is not None:
            platoon = platoon.start_from(Platoon.build(n_vehicles, av_every=start_av_every))
        run = simulate(drive, platoon, IDMController(), **kwargs)
        return RunResult(run.drive, run.metrics, None, run.lane_change_counts)

    return _BASELINES.get_or_make(key, run_baseline)


def compare_runs(base: dict, run: RunResult) -> dict:
    """The metrics of ``run`` with the MPG and throughput changes against the all-IDM metrics ``base`` (the
    engine's comparison: :func:`trafficsmooth.evaluation.jobs.run_job`).

    Throughput is compared at the positions of the baseline run (where every follower passed in both).
    ``mpg_gain_pct`` is by the run's MPG definition (the paper's by default); ``mpg_gain_pct_<definition>``
    is given for every definition of :data:`~trafficsmooth.evaluation.metrics.MPG_DEFINITIONS`. ``distance_change_pct``
    is the change of the total distance the scored vehicles cover in the same time (a platoon that opens
    gaps drives less far, and slower driving is cheaper per mile in this fuel model)."""
    positions = list(base["throughput_by_position"])
    assert run.recorder is not None  # a simulated run (only baseline_metrics' runs drop their recorder)
    tp_run = score(run.recorder, throughput_positions=positions)["throughput_by_position"]
    common = [p for p in positions if np.isfinite(tp_run[p]) and np.isfinite(base["throughput_by_position"][p])]
    tp_b = np.mean([base["throughput_by_position"][p] for p in common]) if common else np.nan
    tp_r = np.mean([tp_run[p] for p in common]) if common else np.nan
    out = dict(run.metrics)
    for d in MPG_DEFINITIONS:
        out[f"baseline_system_mpg_{d}"] = base[f"system_mpg_{d}"]
        out[f"mpg_gain_pct_{d}"] = 100.0 * (run.metrics[f"system_mpg_{d}"] / base[f"system_mpg_{d}"] - 1.0)
    out.update(
        baseline_system_mpg=base["system_mpg"],
        mpg_gain_pct=100.0 * (run.metrics["system_mpg"] / base["system_mpg"] - 1.0),
        throughput_change_pct=float(100.0 * (tp_r / tp_b - 1.0)),
        distance_change_pct=float(100.0 * (run.metrics["total_miles"] / base["total_miles"] - 1.0)),
        baseline_collisions=base["collisions"],
    )
    return out


def _public(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if not isinstance(v, np.ndarray)}


TOO_SHORT = "the run is too short (--steps) or the platoon too small (--vehicles)"
MISSING_REASONS = {
    "throughput": "fewer than 2 followers crossed a measuring position, or a follower had not reached it at the "
                  f"end (metrics.throughput): {TOO_SHORT} to measure a flow",
    "throughput_change_pct": "no measuring position of the all-IDM run that every follower crossed in both runs: "
                             + TOO_SHORT,
    "x_ge_0": "no follower sample at a position >= 0 m (after the warm-up), which this MPG definition scores: "
              "the run is too short (--steps)",
    "av_failsafe_share_idm": "the AVs drove as IDM humans throughout (--controller idm): they have no failsafe "
                             "and no gap closing",
    "av_failsafe_share": "no AV sample at a position >= 0 m, where AVs are controlled: the run is too short (--steps)",
}
"""Why a metric can be missing (NaN), by metric or family (see :func:`missing_reasons`)."""


def _is_missing(value) -> bool:
    return isinstance(value, float | np.floating) and not math.isfinite(value)


def missing_reasons(metrics: dict) -> dict[str, str]:
    """Why each missing (non-finite) value of ``metrics`` is missing, by key; a dict value (throughput by
    position) counts as missing where any of its entries is."""
    out = {}
    for key, value in metrics.items():
        if not (_is_missing(value) or (isinstance(value, dict) and any(map(_is_missing, value.values())))):
            continue
        if key in ("av_failsafe_share", "av_gap_closing_share"):
            reason = MISSING_REASONS["av_failsafe_share_idm" if metrics.get("controller") == "idm"
                                     else "av_failsafe_share"]
        elif key in MISSING_REASONS:
            reason = MISSING_REASONS[key]
        elif key.startswith("throughput"):
            reason = MISSING_REASONS["throughput"]
        elif key.endswith("x_ge_0"):
            reason = MISSING_REASONS["x_ge_0"]
        else:
            reason = "not defined for this run"
        out[key] = reason
    return out


def _finite_or_none(value):
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_none(v) for v in value]
    return None if _is_missing(value) else value


def json_record(metrics: dict) -> str:
    """``metrics`` as one line of strict JSON: a missing (NaN or infinite) value is ``null`` and the record's
    ``missing`` maps its key to the reason (:func:`missing_reasons`); ``allow_nan=False`` keeps it so."""
    record = _finite_or_none(metrics)
    reasons = missing_reasons(metrics)
    if reasons:
        record["missing"] = reasons
    return json.dumps(record, allow_nan=False)


def _eval_index(text: str) -> int | str:
    """argparse type of ``--eval-index``: 'all' or an integer (the range is checked against data/splits.json)."""
    if text.strip().lower() == "all":
        return "all"
    try:
        return int(text)
    except ValueError:
        n = len(load_splits()["eval"])
        raise argparse.ArgumentTypeError(f"expected an evaluation drive 1..{n} or 'all', got {text!r}") from None


def _human_accel(text: str) -> str:
    """argparse type of ``--human-accel``: a name or 'LOWER,UPPER' that :func:`human_accel_bounds` accepts."""
    try:
        human_accel_bounds(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def _set_speed(text: str) -> str | float:
    """argparse type of ``--set-speed``: 'limit', 'planner' or a speed (m/s) the ACC accepts."""
    if text in ("limit", "planner"):
        return text
    try:
        return float(acc.check_set_speed(float(text)))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'limit', 'planner' or a speed in [0, {acc.MAX_SET_SPEED}] m/s, "
                                         f"got {text!r}") from None


def _drives_from_args(args) -> list[str]:
    if args.drive:
        return [args.drive]
    if args.eval_index == "all":
        return list(load_splits()["eval"])
    try:
        return [eval_drive(args.eval_index)]
    except ValueError as e:
        raise ValueError(f"--eval-index: {e}") from None


def _check_run(drive: Drive, args) -> None:
    """Refuse, before anything runs, ``--steps`` beyond ``drive`` and a run too large for the memory."""
    if args.steps is not None and args.steps > drive.n_steps - 1:
        raise ValueError(f"--steps {args.steps}: drive {drive.name} has {drive.n_steps - 1} steps of 0.1 s; give "
                         f"--steps {MIN_STEPS}..{drive.n_steps - 1}, or leave it out for the whole drive")
    n_steps = drive.n_steps - 1 if args.steps is None else args.steps
    lane = None if args.lane_changes == "none" else args.lane_changes
    check_memory(args.vehicles, n_steps, lane, emissions=bool(args.emissions))


def emissions_path(path: Path, drive_name: str, n_drives: int) -> Path:
    """The emissions file of one drive: ``--emissions`` itself for a single drive; for several (``--eval-index
    all``), one file each, the drive's name before the suffix (``emissions_<drive>.parquet``)."""
    return path if n_drives == 1 else path.with_name(f"{path.stem}_{drive_name}{path.suffix}")


def _write_emissions(rec: Recorder, path: Path) -> None:
    table = emissions_table(rec)
    with atomic_path(path) as tmp:
        if path.suffix == ".parquet":
            table.to_parquet(tmp, index=False)
        elif path.suffix == ".csv":
            table.to_csv(tmp, index=False)
        else:
            raise ValueError(f"--emissions must end in .parquet or .csv, got {path}")

