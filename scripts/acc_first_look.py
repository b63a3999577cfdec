"""A first look at the ACC controllers (issue 22) on the six evaluation drives, without lane changes.

Runs, through the evaluation engine (:mod:`trafficsmooth.evaluation.jobs`, 200 vehicles, whole drives, the
paper's MPG definition, at 4 % and 10 %): the set-speed policy ``models/acc_set_speed_seed0``, the acceleration
policy ``models/planner_seed0``, the ACC alone at the 35 m/s set speed and at the speed planner's target (both at
1.1 s), and the FollowerStopper. Writes ``output/acc_first_look.csv`` (one row per drive, penetration and
controller: MPG gain, throughput change, collisions, failsafe share) and prints the gains side by side. Not
Table I's protocol for issue 22 (4 seeds, lane changes, a notebook): one seed, a first measurement.

    .venv/bin/python scripts/acc_first_look.py [--workers 2]
"""

import argparse

import pandas as pd

from trafficsmooth.common.outputs import atomic_path
from trafficsmooth.common.paths import OUTPUT_DIR
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.evaluation.jobs import ControllerSpec, Job, run_jobs

CONTROLLERS = {
    "rl_set_speed_seed0": ControllerSpec("rl", "models/acc_set_speed_seed0/model.zip", 0),
    "rl_accel_seed0": ControllerSpec("rl", "models/planner_seed0/model.zip", 0),
    "acc_limit_1.1s": ControllerSpec("acc"),
    "acc_planner_1.1s": ControllerSpec("acc", options=(("set_speed", "planner"),)),
    "fs": ControllerSpec("fs"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    args = ap.parse_args()
    jobs = [Job(eval_drive(i), spec, k, 200, tags=(("index", i), ("penetration_pct", 100 / k), ("controller", name)))
            for i in range(1, 7) for k in (25, 10) for name, spec in CONTROLLERS.items()]
    rows = [{**dict(r.job.tags), **{m: r.metrics[m] for m in ("mpg_gain_pct", "throughput_change_pct", "collisions",
                                                              "av_failsafe_share")}}
            for r in run_jobs(jobs, workers=args.workers)]
    table = pd.DataFrame(rows)
    out = OUTPUT_DIR / "acc_first_look.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        table.to_csv(tmp, index=False)
    pd.set_option("display.width", 200)
    print(table.pivot_table(index=["penetration_pct", "index"], columns="controller", values="mpg_gain_pct").round(2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
