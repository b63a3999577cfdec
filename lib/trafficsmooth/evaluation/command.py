"""The ``evaluate`` command (``trafficsmooth evaluate``): whole-drive evaluation of a controller, one job of the
evaluation engine per drive (:func:`~trafficsmooth.evaluation.jobs.run_job`), so that the command and every study
run the same code. Its helpers (argument types, the JSON record, the emissions file) are in
:mod:`trafficsmooth.evaluation.evaluate`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..common import cli, portable
from ..controllers import acc
from ..controllers import base as controllers
from ..data.drives import load_drive
from ..sim.idm import DEFAULT_IDM, IDM_SETS
from ..sim.simulator import SPAWN_RULES
from .evaluate import (
    MAX_VEHICLES,
    MIN_STEPS,
    _check_run,
    _drives_from_args,
    _eval_index,
    _human_accel,
    _public,
    _set_speed,
    _write_emissions,
    emissions_path,
    json_record,
)
from .jobs import ControllerSpec, Job, controller_of, keep_record, run_job


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=cli.prog_name("trafficsmooth.evaluate"), description=__doc__.splitlines()[0])
    cli.add_debug_flag(ap)
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--drive", help="drive name in the data folder, or path of a trajectory.csv")
    src.add_argument("--eval-index", default=None, type=_eval_index,
                     help="evaluation drive 1..6 (data/splits.json), or 'all'")
    ap.add_argument("--data-root", default=None, help="I-24 data folder (default: $I24_DATA or ../shared/data/i24)")
    ap.add_argument("--vehicles", type=cli.int_arg(1, MAX_VEHICLES), default=200,
                    help=f"followers behind the trajectory leader (1..{MAX_VEHICLES})")
    ap.add_argument("--av-every", type=cli.int_arg(1), default=25,
                    help="one AV every N vehicles (25 = 4%%, 10 = 10%%)")
    ap.add_argument("--controller", default="idm", choices=controllers.names(),
                    help="idm (all humans), rl (trained policy), onnx (exported policy), fs (FollowerStopper), "
                         "pi (PI with saturation), acc (adaptive cruise control as sold)")
    ap.add_argument("--model", default=None, help="policy file: .zip for --controller rl, .onnx for onnx")
    ap.add_argument("--set-speed", default=None, type=_set_speed,
                    help=f"--controller acc: its set speed, 'limit' ({acc.SPEED_LIMIT} m/s, the default), 'planner' "
                         f"(the speed planner's target) or m/s in [0, {acc.MAX_SET_SPEED}]")
    ap.add_argument("--time-gap", default=None, type=float, choices=acc.TIME_GAP_SETTINGS,
                    help=f"--controller acc: its gap setting (s), one of {acc.TIME_GAP_SETTINGS} (default "
                         f"{acc.TIME_GAP_SETTINGS[0]})")
    ap.add_argument("--idm", default=DEFAULT_IDM, choices=sorted(IDM_SETS), help="IDM parameter set of the humans")
    ap.add_argument("--spawn", default="equilibrium", choices=SPAWN_RULES,
                    help="start gaps: equilibrium (the IDM equilibrium gap at the drive's first speed, the default) "
                         "or authors (3 s / 1.1 s headways; for an IDM set without equilibrium at that speed)")
    ap.add_argument("--lane-changes", default="none", choices=["none", "paper", "calibrated"],
                    help="cut-in / cut-out model: none, the authors' coefficients (paper) or ours (calibrated)")
    ap.add_argument("--seed", type=cli.int_arg(0), default=0, help="seed of the lane-change model (>= 0)")
    steps = cli.int_arg(MIN_STEPS, hint="steps of 0.1 s; leave --steps out for the whole drive")
    ap.add_argument("--steps", type=steps, default=None,
                    help=f"simulate only the first N steps (N >= {MIN_STEPS}; default: the whole drive)")
    ap.add_argument("--emissions", default=None,
                    help="write the emissions table (.parquet or .csv); with several drives one file each, "
                         "<stem>_<drive><suffix>")
    ap.add_argument("--human-safe-speed", default="on", choices=["on", "off"],
                    help="on (the default): the humans obey the safe-speed bound, as the authors' do; off: pure IDM, "
                         "as SUMO's humans")
    ap.add_argument("--human-accel", default="none", type=_human_accel,
                    help="bounds of every follower's acceleration after the safe-speed bound: none (the default), "
                         "authors ([-4, 1.5] m/s^2, the authors' simulator) or LOWER,UPPER in m/s^2")
    ap.add_argument("--json", action="store_true", help="print one JSON object per drive as the last line(s)")
    ap.add_argument(portable.PORTABLE_FLAG, action="store_true",
                    help="portable mode, as train's: kernels pinned to AVX2, one thread, deterministic torch (restarts "
                         "itself with them; or TRAFFICSMOOTH_PORTABLE=1)")
    args = ap.parse_args(argv)
    with portable.pinned(args.portable or portable.requested()):
        return _evaluate(ap, args)


def _evaluate(ap: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """The command line's run, once parsed (:func:`main`)."""
    if args.drive is None and args.eval_index is None:
        ap.error("give --drive NAME_OR_PATH or --eval-index 1..6|all")
    if args.emissions and Path(args.emissions).suffix not in (".parquet", ".csv"):
        raise ValueError(f"--emissions must end in .parquet or .csv, got {args.emissions}")
    lane = None if args.lane_changes == "none" else args.lane_changes
    options = []  # the engine gives every controller the data folder (the planner reads INRIX there)
    for flag, value, key in (("--set-speed", args.set_speed, "set_speed"), ("--time-gap", args.time_gap, "time_gap")):
        if value is not None:
            if args.controller != "acc":
                ap.error(f"{flag} is a setting of --controller acc, not of {args.controller}")
            options.append((key, value))
    spec = ControllerSpec(args.controller, args.model, options=tuple(options))
    controller = controller_of(spec, args.data_root)  # built (and its model checked) before any drive runs
    drives = [load_drive(name, args.data_root) for name in _drives_from_args(args)]
    for drive in drives:
        _check_run(drive, args)
    for drive in drives:
        for note in drive.repairs:
            print(f"warning: {drive.path}: {note}", file=sys.stderr)
        job = Job(str(drive.path), spec, args.av_every, args.vehicles, args.steps, data_root=args.data_root,
                  lane_changes=lane, lc_seed=args.seed, idm=args.idm, spawn=args.spawn,
                  human_safe_speed=args.human_safe_speed == "on", human_accel=args.human_accel,
                  record_hook=keep_record if args.emissions else None,
                  baseline=args.controller != "idm")  # all humans: the run is its own baseline
        result = run_job(job, progress=not args.json)
        metrics = dict(_public(result.metrics), drive=drive.name, controller=controller.name, vehicles=args.vehicles,
                       av_every=args.av_every, idm=args.idm, spawn=args.spawn, lane_changes=args.lane_changes,
                       seed=args.seed, drive_sha256=drive.sha256, repairs=list(drive.repairs))
        if args.emissions:
            _write_emissions(result.extra, emissions_path(Path(args.emissions), drive.name, len(drives)))
        if args.json:
            print(json_record(metrics))
        else:
            print(f"{drive.name}: system MPG {metrics['system_mpg']:.2f}, throughput "
                  f"{metrics['throughput_veh_per_h']:.0f} veh/h, collisions {metrics['collisions']}, "
                  f"min gap {metrics['min_gap_m']:.2f} m"
                  + (f", MPG gain {metrics['mpg_gain_pct']:+.2f} %" if "mpg_gain_pct" in metrics else ""))
    return 0
