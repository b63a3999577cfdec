"""SUMO as a referee of the one-lane simulator and on a 3-lane highway: ``trafficsmooth sumo <subcommand>``.

Subcommands crosscheck, table, multilane and calibrate-lc (``python -m trafficsmooth.sumo`` is the same). Example
(all-IDM, pure IDM humans in both engines, the six evaluation drives)::

    trafficsmooth sumo crosscheck --eval-index all --controller idm --human-safe-speed off --json
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

from ..common import cli, paths
from ..controllers import base as controllers
from ..data.drives import load_drive
from ..evaluation import evaluate
from ..evaluation.evaluate import MAX_VEHICLES, MIN_STEPS, json_record
from ..sim.idm import DEFAULT_IDM, IDM_SETS
from ..sim.simulator import SPAWN_RULES
from .network import require_sumo


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=cli.prog_name("trafficsmooth.sumo"), description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    cc = sub.add_parser("crosscheck", help="a platoon in both engines, side by side, per drive")
    cli.add_debug_flag(cc)
    src = cc.add_mutually_exclusive_group(required=True)
    src.add_argument("--drive", help="drive name in the data folder, or path of a trajectory.csv")
    src.add_argument("--eval-index", type=evaluate._eval_index,
                     help="evaluation drive 1..6 (data/splits.json), or 'all'")
    cc.add_argument("--data-root", default=None, help="I-24 data folder (default: $I24_DATA or ../shared/data/i24)")
    cc.add_argument("--controller", default="idm", choices=controllers.names(),
                    help="idm (all humans), rl (trained policy), onnx (exported policy), fs, pi")
    cc.add_argument("--model", default=None, help="policy file: .zip for --controller rl, .onnx for onnx")
    cc.add_argument("--av-every", type=cli.int_arg(1), default=25, help="one AV every N vehicles (25 = 4%%)")
    cc.add_argument("--vehicles", type=cli.int_arg(1, MAX_VEHICLES), default=200,
                    help=f"followers behind the trajectory leader (1..{MAX_VEHICLES})")
    cc.add_argument("--steps", type=cli.int_arg(MIN_STEPS), default=None,
                    help="simulate only the first N steps of 0.1 s (default: the whole drive)")
    cc.add_argument("--human-safe-speed", default="on", choices=["on", "off"],
                    help="the project's humans obey the safe-speed bound (on, the default) or follow pure IDM (off, "
                         "as SUMO's)")
    cc.add_argument("--idm", default=DEFAULT_IDM, choices=sorted(IDM_SETS), help="IDM parameter set of the humans")
    cc.add_argument("--spawn", default="equilibrium", choices=SPAWN_RULES, help="start-gap rule")
    cc.add_argument("--jobs", type=cli.int_arg(1, 64), default=1, help="SUMO runs at once (one process each)")
    cc.add_argument("--json", action="store_true", help="one JSON object per drive")
    _table_parser(sub)
    _multilane_parser(sub)
    lc = sub.add_parser("calibrate-lc", help="fit the SUMO humans' LC2013 parameters to the project's "
                                             "calibrated lane-change model on the training drives "
                                             "(data/sumo_lc2013_calibrated.json)")
    cli.add_debug_flag(lc)
    lc.add_argument("--data-root", default=None, help="I-24 data folder (default: $I24_DATA or ../shared/data/i24)")
    lc.add_argument("--jobs", type=cli.int_arg(1, 64), default=1, help="SUMO runs at once (one process each)")
    return ap


def _common_table_flags(p, seeds, classic, av_every) -> None:
    cli.add_debug_flag(p)
    p.add_argument("--eval-index", type=cli.int_arg(1, 6), nargs="+", default=[1, 2, 3, 4, 5, 6],
                   help="evaluation drives 1..6 (default: all six)")
    p.add_argument("--seeds", type=cli.int_arg(0), nargs="*", default=list(seeds),
                   help=f"RL model seeds: models/planner_seed<s>/model.zip (default {' '.join(map(str, seeds))})")
    p.add_argument("--classic", nargs="*", default=list(classic), choices=["fs", "pi"],
                   help=f"classic controllers (default: {' '.join(classic)})")
    p.add_argument("--av-every", type=cli.int_arg(1), nargs="+", default=list(av_every),
                   help="AV spacings (default: 25 10, i.e. 4 %% and 10 %%)")
    p.add_argument("--steps", type=cli.int_arg(MIN_STEPS), default=None, help="only the first N steps of 0.1 s")
    p.add_argument("--models-dir", default=str(paths.MODELS_DIR), help="folder of planner_seed<s>/ (default: models/)")
    p.add_argument("--data-root", default=None, help="I-24 data folder (default: $I24_DATA or ../shared/data/i24)")
    p.add_argument("--out", default=None, help="output stem (default: figures/<table> for the default settings, "
                                                "figures/variants/<table>/<settings>/<table> for others)")
    p.add_argument("--overwrite", action="store_true", help="replace a finished table of other settings")
    p.add_argument("--jobs", type=cli.int_arg(1, 64), default=1, help="runs at once (one process each)")


def _multilane_parser(sub) -> None:
    from .highway import LEADER_MODES
    from .multilane import MultilaneSpec

    d = MultilaneSpec()
    ml = sub.add_parser("multilane", help="RL seeds and FS on a 3-lane SUMO highway with SUMO's lane changes: "
                                          "figures/sumo_multilane.csv (+ _summary)")
    _common_table_flags(ml, d.seeds, d.classic, d.av_every)
    ml.add_argument("--per-lane", type=cli.int_arg(1, MAX_VEHICLES), default=d.n_per_lane,
                    help=f"followers per lane (default {d.n_per_lane})")
    ml.add_argument("--lanes", type=cli.int_arg(2, 6), default=d.lanes, help=f"lanes (default {d.lanes})")
    ml.add_argument("--leaders", choices=LEADER_MODES, default=d.leaders,
                    help="the other lanes' leaders: the drive delayed by lane x --shift s (shifted), or other "
                         "drives of the same direction (drives)")
    ml.add_argument("--shift", type=float, default=d.shift_s, help=f"delay per lane (s, default {d.shift_s})")
    ml.add_argument("--smoke", action="store_true",
                    help="drive 6, seed 0, 4 %%, 20 per lane, 600 steps, into output/smoke/sumo_multilane/")


def _table_parser(sub) -> None:
    from .table import TableSpec

    d = TableSpec()
    tb = sub.add_parser("table", help="RL seeds, FS and PI in both engines on the evaluation drives: "
                                      "figures/sumo_crosscheck.csv (+ _summary)")
    _common_table_flags(tb, d.seeds, d.classic, d.av_every)
    tb.add_argument("--vehicles", type=cli.int_arg(1, MAX_VEHICLES), default=d.n_vehicles, help="followers")
    tb.add_argument("--human-safe-speed", default="on", choices=["on", "off"],
                    help="the project's humans obey the safe-speed bound (on, the default) or not (off, as SUMO's)")
    tb.add_argument("--smoke", action="store_true",
                    help="drive 6, seed 0, 4 %%, 20 vehicles, 600 steps, into output/smoke/sumo_crosscheck/")


def _line(r: dict) -> str:
    gain = ""
    if "sumo_mpg_gain_pct" in r:
        gain = f", MPG gain project {r['project_mpg_gain_pct']:+.2f} % / SUMO {r['sumo_mpg_gain_pct']:+.2f} %"
    return (f"{r['drive']}: system MPG project {r['project_mpg']:.3f}, SUMO {r['sumo_mpg']:.3f} "
            f"({r['mpg_diff_pct']:+.3f} %){gain}; max |dv| {r['max_dv_followers']:.2e} m/s "
            f"(AVs {r.get('max_dv_avs', float('nan')):.2e}, humans {r.get('max_dv_humans', float('nan')):.2e}); "
            f"min gap {r['project_min_gap_m']:.2f} / {r['sumo_min_gap_m']:.2f} m; collisions "
            f"{r['project_collisions']} / {r['sumo_collisions']} (SUMO reported {r['sumo_reported_collisions']}); "
            f"wall {r['project_wall_s']:.1f} s / {r['sumo_wall_s']:.1f} s")


def write_table(stem, record: dict, build, summarise, overwrite: bool, data_root: str | None) -> int:
    """Run ``build()`` into ``stem`` (.csv, .md, .json) and ``summarise(table)`` into ``<stem>_summary``, unless a
    finished table of the same settings ``record`` is there (nothing to do) or of other settings (an error unless
    ``overwrite``); the partial file of the drive-by-drive resume is removed at the end."""
    import json

    from ..common.outputs import provenance, save_table
    from .table import partial_path

    sidecar = stem.with_suffix(".json")
    if stem.with_suffix(".csv").exists() and not overwrite:
        there = json.loads(sidecar.read_text()).get("parameters") if sidecar.is_file() else None
        if there == record:
            print(f"{stem}.csv is up to date (same settings): nothing to do")
            return 0
        raise ValueError(f"{stem}.csv holds a table of other settings; pass --overwrite to replace it, or --out")
    table = build()
    prov = provenance(record, data_root=data_root)
    save_table(table, stem, prov)
    save_table(summarise(table), stem.with_name(stem.name + "_summary"), prov)
    partial_path(stem).unlink(missing_ok=True)
    print(f"wrote {stem}.csv ({len(table)} rows) and {stem.name}_summary.csv")
    return 0


def table_main(args) -> int:
    """``table``: build the spec, choose where it goes, refuse to overwrite other work, run, save."""
    from .table import TableSpec, crosscheck_table, output_stem, summary

    spec = TableSpec(drives=tuple(args.eval_index), av_every=tuple(args.av_every), seeds=tuple(args.seeds),
                     classic=tuple(args.classic), n_vehicles=args.vehicles, n_steps=args.steps,
                     human_safe_speed=args.human_safe_speed == "on", models_dir=args.models_dir,
                     data_root=args.data_root)
    if args.smoke:
        spec = TableSpec(drives=(6,), av_every=(25,), seeds=(0,), classic=("fs",), n_vehicles=20, n_steps=600,
                         human_safe_speed=spec.human_safe_speed, models_dir=spec.models_dir,
                         data_root=spec.data_root)
    spec.models()  # every model file exists, before anything runs
    stem = output_stem(spec, args.out, args.smoke)
    return write_table(stem, spec.record(), lambda: crosscheck_table(spec, stem, workers=args.jobs), summary,
                       args.overwrite, args.data_root)


def multilane_main(args) -> int:
    """``multilane``: as ``table``, on the multi-lane highway."""
    from .multilane import MultilaneSpec, multilane_summary, multilane_table
    from .table import stem_for

    spec = MultilaneSpec(drives=tuple(args.eval_index), av_every=tuple(args.av_every), seeds=tuple(args.seeds),
                         classic=tuple(args.classic), n_per_lane=args.per_lane, lanes=args.lanes,
                         leaders=args.leaders, shift_s=args.shift, n_steps=args.steps, models_dir=args.models_dir,
                         data_root=args.data_root)
    if args.smoke:
        spec = replace(spec, drives=(6,), av_every=(25,), seeds=(0,), n_per_lane=20, n_steps=600)
    spec.models()
    stem = stem_for("sumo_multilane", spec.record(), MultilaneSpec().record(), args.out, args.smoke)
    return write_table(stem, spec.record(), lambda: multilane_table(spec, stem, workers=args.jobs),
                       multilane_summary, args.overwrite, args.data_root)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    require_sumo()
    if args.command == "table":
        return table_main(args)
    if args.command == "multilane":
        return multilane_main(args)
    if args.command == "calibrate-lc":
        from .lc_calibration import CALIBRATED_FILE, calibrate

        best = calibrate(workers=args.jobs, data_root=args.data_root)
        print(f"wrote {CALIBRATED_FILE}: best {best['lane_change']}, residual {best['residual']}")
        return 0
    if args.controller in ("rl", "onnx") and not args.model:
        raise ValueError(f"--controller {args.controller} needs --model (the policy file)")
    from .crosscheck import crosscheck

    names = [args.drive] if args.drive else evaluate._drives_from_args(args)
    drives = [load_drive(name, args.data_root) for name in names]
    for drive in drives:
        if args.steps is not None and args.steps > drive.n_steps - 1:
            raise ValueError(f"--steps {args.steps}: drive {drive.name} has {drive.n_steps - 1} steps of 0.1 s")
    records = crosscheck(drives, args.vehicles, args.controller, args.av_every, n_workers=args.jobs,
                         model=args.model, data_root=args.data_root, n_steps=args.steps, idm=args.idm,
                         spawn=args.spawn, human_safe_speed=args.human_safe_speed == "on")
    for r in records:
        print(json_record(r) if args.json else _line(r))
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
