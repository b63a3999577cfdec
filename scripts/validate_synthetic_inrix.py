"""Compare synthetic INRIX (trafficsmooth.data.synthetic_inrix) with the real INRIX of the 11 drives that have it.

For each drive with real INRIX, the synthetic segment speeds are evaluated at the real (update time,
segment centre) cells, i.e. what the planner would read there, and compared with the real broadcast:

- ``rmse_synthetic``: the synthetic data as the planner gets it (seeded random segments and update phase);
- ``rmse_aligned``: synthetic values computed directly on the real segments and update times;
- ``rmse_textbook``: as aligned, with the method's usual parameters (``TEXTBOOK_PARAMS``), uncalibrated;
- ``rmse_constant``: a constant field at the drive's mean speed (baseline).

Only cells whose segment centre lies in the synthetic coverage (-2.5 km to the drive's end + 2 km) count:
the two night drives have real segments from -18 km to +20 km (and updates every 300 s). Prints the table
and writes ``figures/synthetic_inrix_rmse.csv`` (+ ``.md`` and a ``.json`` provenance record) atomically.

``--tune`` reruns the coordinate search behind the defaults of ``SyntheticParams`` (from the textbook values
and from the current defaults; the affine calibration is fitted by least squares on the tuning drives at
each step; the search is local, so the two starts can end in different optima). ``--loo`` repeats the
search from the textbook values on all drives but one, in turn, and reports the held-out RMSE: an
estimate for unseen drives that does not use the held-out drive at all.

Usage: ``python scripts/validate_synthetic_inrix.py [--seed 0] [--out figures/synthetic_inrix_rmse]
[--tune] [--loo]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from trafficsmooth.common.outputs import provenance, save_table
from trafficsmooth.common.paths import REPO_ROOT
from trafficsmooth.data.drives import data_root, load_drive
from trafficsmooth.data.inrix import INRIX_DIR, has_inrix, load_inrix
from trafficsmooth.data.synthetic_inrix import (
    KMH,
    TEXTBOOK_PARAMS,
    SyntheticParams,
    covered_cells,
    rmse,
    segment_field,
    speeds_at_real_cells,
    synthetic_inrix,
)

DEFAULT_OUT = REPO_ROOT / "figures" / "synthetic_inrix_rmse"
TUNING_GRID = {
    "sigma": [200.0, 300.0, 450.0, 600.0, 800.0, 1200.0, 2000.0],
    "tau": [10.0, 20.0, 30.0, 45.0, 66.0, 120.0, 240.0],
    "c_free": [v * KMH for v in (40, 45, 50, 60, 70, 80, 100)],
    "c_cong": [v * KMH for v in (-10, -12, -15, -18, -22, -26)],
    "v_crit": [v * KMH for v in (30, 40, 50, 60, 70, 80)],
    "dv": [v * KMH for v in (5, 10, 15, 25, 35)],
    "averaging": [0.0, 60.0, 120.0, 240.0, 360.0, 480.0, 600.0],
}
TUNING_SAMPLING = {"n_x": 3, "dt_avg": 90.0, "sample_dt": 4.0}
"""Coarser sampling used while tuning (defaults: n_x 8, dt_avg 30 s, sample_dt 2 s; same score within 0.01 m/s)."""


def inrix_drives(root=None) -> list[str]:
    folder = data_root(root) / INRIX_DIR
    return sorted(p.name for p in folder.iterdir() if has_inrix(p.name, root))


def evaluate_drive(name: str, seed: int, params: SyntheticParams, root=None) -> tuple[dict, dict]:
    """Per-drive RMSEs (m/s) and the error arrays behind them (for the pooled row)."""
    drive = load_drive(name, root)
    real = load_inrix(name, root)
    syn = synthetic_inrix(drive, seed=seed, params=params)
    seen = speeds_at_real_cells(syn, real)
    cells = covered_cells(real, drive, params) & np.isfinite(seen)
    kw = dict(segment_starts=real.segment_starts, road_end=float(real.segment_ends[-1]),
              update_times=real.update_times)
    aligned = synthetic_inrix(drive, seed=seed, params=params, **kw).speeds
    textbook = synthetic_inrix(drive, seed=seed, params=TEXTBOOK_PARAMS, **kw).speeds
    truth = real.speeds[cells]
    errs = {
        "synthetic": seen[cells] - truth,
        "aligned": aligned[cells] - truth,
        "textbook": textbook[cells] - truth,
        "constant": np.full(truth.shape, drive.v.mean()) - truth,
    }
    row = {"drive": name, "n_cells": int(cells.sum()), "n_updates": real.n_updates,
           "n_segments": real.n_segments}
    row.update({f"rmse_{k}": rmse(v) for k, v in errs.items()})
    row["bias_synthetic"] = float(np.mean(errs["synthetic"]))
    row["real_mean_speed"] = float(truth.mean())
    return row, errs


# -- tuning -----------------------------------------------------------------------------------------

class _Tuner:
    """Coordinate search of the smoothing parameters on the real layout of a set of drives."""

    def __init__(self, names, root=None):
        self.cases = {}
        for n in names:
            real = load_inrix(n, root)
            self.cases[n] = (load_drive(n, root), real)

    def raw(self, names, params):
        p = dataclasses.replace(params, calib_offset=0.0, calib_gain=1.0, quantize_mph=False, **TUNING_SAMPLING)
        out = {}
        for n in names:
            drive, real = self.cases[n]
            cells = covered_cells(real, drive, p)
            field = segment_field(drive, real.segment_starts, float(real.segment_ends[-1]), real.update_times, p)
            out[n] = (field[cells], real.speeds[cells])
        return out

    @staticmethod
    def calibrate(pairs) -> tuple[float, float]:
        v = np.concatenate([a for a, _ in pairs])
        r = np.concatenate([b for _, b in pairs])
        gain, offset = np.polyfit(v, r, 1)
        return float(offset), float(gain)

    def score(self, train, params, test=None) -> tuple[float, float, float]:
        test = train if test is None else test
        raw = self.raw(sorted(set(train) | set(test)), params)
        offset, gain = self.calibrate([raw[n] for n in train])
        err = np.concatenate([offset + gain * raw[n][0] - raw[n][1] for n in test])
        return rmse(err), offset, gain

    def tune(self, train, start: SyntheticParams, verbose=False, max_rounds=5) -> SyntheticParams:
        best = start
        best_score = self.score(train, best)[0]
        for rnd in range(max_rounds):
            changed = False
            for key, values in TUNING_GRID.items():
                for value in values:
                    cand = dataclasses.replace(best, **{key: value})
                    sc = self.score(train, cand)[0]
                    if sc < best_score - 1e-4:
                        best, best_score, changed = cand, sc, True
                        if verbose:
                            print(f"  round {rnd}: {key} = {value:.4g} -> {sc:.4f} m/s", flush=True)
            if not changed:
                break
        _, offset, gain = self.score(train, best)
        return dataclasses.replace(best, calib_offset=round(offset, 2), calib_gain=round(gain, 3))


def describe(p: SyntheticParams) -> str:
    return (f"sigma={p.sigma:g} m, tau={p.tau:g} s, c_free={p.c_free:.2f} m/s ({p.c_free / KMH:.0f} km/h), "
            f"c_cong={p.c_cong:.2f} m/s ({p.c_cong / KMH:.0f} km/h), v_crit={p.v_crit:.2f} m/s "
            f"({p.v_crit / KMH:.0f} km/h), dv={p.dv:.2f} m/s ({p.dv / KMH:.0f} km/h), "
            f"averaging={p.averaging:g} s, calibration {p.calib_offset:g} + {p.calib_gain:g} v")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="seed of the synthetic segments / update phase")
    ap.add_argument("--out", default=str(DEFAULT_OUT), help="output stem (.csv, .md, .json)")
    ap.add_argument("--root", default=None, help="I-24 data folder (default $I24_DATA)")
    ap.add_argument("--tune", action="store_true", help="rerun the parameter search on all drives")
    ap.add_argument("--loo", action="store_true", help="leave-one-drive-out tuning and held-out RMSE")
    args = ap.parse_args(argv)

    names = inrix_drives(args.root)
    params = SyntheticParams()
    print(f"{len(names)} drives with real INRIX; synthetic parameters: {describe(params)}")
    rows, pooled = [], {}
    start = time.perf_counter()
    for name in names:
        row, errs = evaluate_drive(name, args.seed, params, args.root)
        rows.append(row)
        for k, v in errs.items():
            pooled.setdefault(k, []).append(v)
    total = {"drive": "ALL (pooled cells)", "n_cells": sum(r["n_cells"] for r in rows),
             "n_updates": sum(r["n_updates"] for r in rows), "n_segments": 0}
    total.update({f"rmse_{k}": rmse(np.concatenate(v)) for k, v in pooled.items()})
    total["bias_synthetic"] = float(np.mean(np.concatenate(pooled["synthetic"])))
    total["real_mean_speed"] = float(np.mean([r["real_mean_speed"] for r in rows]))

    if args.tune or args.loo:
        tuner = _Tuner(names, args.root)
    if args.tune:
        found = []
        for label, start_params in (("the textbook values", TEXTBOOK_PARAMS), ("the current defaults", params)):
            print(f"tuning on all drives, from {label}:")
            tuned = tuner.tune(names, start_params, verbose=True)
            found.append((tuner.score(names, tuned)[0], label, tuned))
            print(f"  -> {describe(tuned)}; score {found[-1][0]:.3f} m/s (tuning sampling)")
        score, label, tuned = min(found, key=lambda item: item[0])
        print(f"best (from {label}): {describe(tuned)}; score {score:.3f} m/s")
    if args.loo:
        print("leave-one-drive-out (tuning from the textbook values on the other drives):")
        held = []
        for row in rows:
            train = [n for n in names if n != row["drive"]]
            p = tuner.tune(train, TEXTBOOK_PARAMS)
            v, truth = tuner.raw([row["drive"]], p)[row["drive"]]
            held.append(p.calib_offset + p.calib_gain * v - truth)
            row["rmse_loo"] = sc = rmse(held[-1])
            print(f"  {row['drive']}: held-out {sc:.3f} m/s with {describe(p)}", flush=True)
        total["rmse_loo"] = rmse(np.concatenate(held))

    frame = pd.DataFrame([*rows, total])
    short = frame.assign(drive=[d if d.startswith("ALL") else d[:19] + "_" + d.split("_")[-2] + "_" + d.split("_")[-1]
                                for d in frame["drive"]])
    cols = ["drive", "n_cells"] + [c for c in frame.columns if c.startswith("rmse_")] + ["bias_synthetic"]
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(short[cols].to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    sha = {}
    for name in names:
        sha.update(load_inrix(name, args.root).sha256)
        drive = load_drive(name, args.root)
        sha[str(Path(drive.path).resolve().relative_to(data_root(args.root).resolve()))] = drive.sha256
    record = provenance({"seed": args.seed, "synthetic_params": dataclasses.asdict(params),
                         "textbook_params": dataclasses.asdict(TEXTBOOK_PARAMS), "loo": args.loo,
                         "metric": "RMSE (m/s) over real (update time, segment centre) cells"},
                        data_checksums=sha, seed=args.seed)
    written = save_table(frame, args.out, record=record)
    print(f"wrote {', '.join(os.path.relpath(p) for p in written)} in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
