"""The whole data: detection over every drive, the calibration of the coefficients and its bootstrap."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import cast

import numpy as np
import pandas as pd

from ...data.drives import data_root, list_drives
from .detector import Detection, detect_lane_changes
from .fits import (
    ClippedNormalFit,
    PiecewiseFit,
    PolyFit,
    breakpoint_cv,
    fit_clipped_normal,
    fit_piecewise_cut_in,
    fit_poly_rate,
)
from .radar import CV_FOLDS, DEFAULT_BREAKPOINTS, DEFAULT_DETECTOR, MIN_PIECE_EVENTS, DetectorConfig, read_radar


@dataclass
class Calibration:
    """Detections over a set of drives and the fits made on them."""

    direction: str
    config: DetectorConfig
    detections: list[Detection]
    cut_in: PiecewiseFit
    cut_out: PolyFit
    gap_ratio: ClippedNormalFit
    checksums: dict[str, str] = field(default_factory=dict)

    @property
    def events(self) -> pd.DataFrame:
        frames = [d.events for d in self.detections if len(d.events)]
        return pd.concat(frames, ignore_index=True) if frames else self.detections[0].events.iloc[:0]

    @property
    def candidates(self) -> pd.DataFrame:
        frames = [d.candidates for d in self.detections if len(d.candidates)]
        return pd.concat(frames, ignore_index=True) if frames else self.detections[0].candidates.iloc[:0]

    @property
    def exposure_gap(self) -> np.ndarray:
        return np.concatenate([d.exposure_gap for d in self.detections])

    @property
    def exposure_v_lead(self) -> np.ndarray:
        return np.concatenate([d.exposure_v_lead for d in self.detections])

    @property
    def drives_used(self) -> list[str]:
        return [d.name for d in self.detections if not d.skipped]

    @property
    def drives_skipped(self) -> dict[str, str]:
        return {d.name: d.skipped for d in self.detections if d.skipped}

    def to_json(self) -> dict:
        """The fitted model in the schema of ``lane_change_paper.json``, plus counts and provenance."""
        ev = self.events
        cut_ins, cut_outs = ev[ev["kind"] == "in"], ev[ev["kind"] == "out"]
        b = self.cut_in.breakpoint
        pieces = []
        for when, f in ((f"v_lead <= {b:g}", self.cut_in.low), (f"v_lead > {b:g}", self.cut_in.high)):
            pieces.append({"when": when, "poly_in_h": list(f.coeffs), "divide_by": 1.0,
                           "events": f.n_events, "exposure_steps": f.exposure,
                           "h_range_m": list(f.x_range)})
        cand = self.candidates
        return {
            "name": "I-24 cut-in / cut-out model calibrated on the published I-24 radar data (this project)",
            "note": ("Per 0.1 s step, per ego vehicle. h = ego space gap (m), v_lead = leader speed (m/s). "
                     "Fitted by maximum likelihood by trafficsmooth.studies.lane_calibration; the polynomials hold "
                     "within h_range_m / v_lead_range_m_s and are clipped to [0, 1] outside."),
            "cut_in": {
                "pieces": pieces,
                "poly_form": "c0 + c1*h + c2*h^2, then divided by divide_by, then clipped to [0, 1]",
                "breakpoint_method": self.cut_in.method,
                "breakpoint_scan": self.cut_in.scan.to_dict(orient="list"),
            },
            "cut_out": {
                "poly_in_v_lead": list(self.cut_out.coeffs), "divide_by": 1.0,
                "poly_form": "c0 + c1*v + c2*v^2, divided, clipped to [0, 1]",
                "events": self.cut_out.n_events, "exposure_steps": self.cut_out.exposure,
                "v_lead_range_m_s": list(self.cut_out.x_range),
            },
            "inserted_vehicle": {
                "gap_ratio": {"distribution": "normal", "mean": self.gap_ratio.mean,
                              "std": self.gap_ratio.std, "clip": [self.gap_ratio.lo, self.gap_ratio.hi],
                              "n": self.gap_ratio.n,
                              "definition": "ego's space gap after the cut-in / before it"},
                "room_needed": "as lane_change_paper.json (L = 5 m, min_gap = 1 m)",
                "speed": "uniform between ego speed and leader speed",
                "controller": "IDM",
            },
            "balancing": ("as lane_change_paper.json: exp(-10*(N-N0)/N0) on cut-ins, "
                          "exp(-10*(N0-N)/N0) on cut-outs"),
            "counts": {
                "cut_ins": len(cut_ins), "cut_outs": len(cut_outs),
                "exposure_steps": int(self.exposure_gap.size),
                "valid_rows": int(sum(d.valid_rows for d in self.detections)),
                "candidates_by_reason": {str(k): int(v) for k, v in cand["reason"].value_counts().items()},
                "cut_ins_with_track_change": int(cut_ins["track_changed"].sum()),
                "cut_outs_with_track_change": int(cut_outs["track_changed"].sum()),
            },
            "data": {
                "direction": self.direction, "drives_used": self.drives_used,
                "drives_skipped": self.drives_skipped, "sha256": self.checksums,
            },
            "detector": asdict(self.config),
        }


def directions(direction: str) -> tuple[str, ...]:
    """``"east"``, ``"west"`` or ``"both"`` as a tuple of data folders."""
    allowed = {"east": ("east",), "west": ("west",), "both": ("east", "west")}
    if direction not in allowed:
        raise ValueError(f"direction must be one of {sorted(allowed)}, got {direction!r}")
    return allowed[direction]


def detect_drives(direction: str = "east", root: str | os.PathLike | None = None,
                  config: DetectorConfig = DEFAULT_DETECTOR, limit: int | None = None
                  ) -> tuple[list[Detection], dict[str, str]]:
    """Run the detector on every drive of ``direction`` (the first ``limit`` ones of each folder if given).

    Returns the detections and the drives' file checksums.
    """
    dets, sums = [], {}
    for d in directions(direction):
        names = list_drives(d, root)
        for name in names[:limit] if limit is not None else names:
            series = read_radar(data_root(root) / d / name / "trajectory.csv")
            sums[f"{d}/{name}"] = series.sha256
            dets.append(detect_lane_changes(series, config))
    return dets, sums


def calibrate(detections: list[Detection], direction: str, config: DetectorConfig,
              checksums: dict[str, str] | None = None, breakpoints: Sequence[float] = DEFAULT_BREAKPOINTS,
              min_events: int = MIN_PIECE_EVENTS, breakpoint_method: str = "cv",
              seed: int = 0) -> Calibration:
    """Fit the three parts of the model to the events and exposure of ``detections``.

    ``breakpoint_method``: "cv" picks the v_lead breakpoint of largest held-out likelihood
    (:func:`breakpoint_cv`, ``CV_FOLDS`` folds of drives, seeded by ``seed``); "ml" the one of largest
    in-sample likelihood (which tends to the edges, where a piece has few events to overfit).
    """
    if breakpoint_method not in ("cv", "ml"):
        raise ValueError(f"breakpoint_method must be 'cv' or 'ml', got {breakpoint_method!r}")
    frames = [d.events for d in detections if len(d.events)]
    if not frames:
        raise ValueError("calibrate: the detector found no events; nothing to fit")
    ev = pd.concat(frames, ignore_index=True)
    xh = np.concatenate([d.exposure_gap for d in detections])
    xv = np.concatenate([d.exposure_v_lead for d in detections])
    ins, outs = ev[ev["kind"] == "in"], ev[ev["kind"] == "out"]
    args = (ins["gap_before"], ins["v_lead_before"], xh, xv, breakpoints, min_events)
    cut_in = fit_piecewise_cut_in(*args)
    if breakpoint_method == "cv":
        cv = breakpoint_cv(detections, breakpoints, CV_FOLDS, seed, min_events)
        scan = cut_in.scan.merge(cv, on="breakpoint", how="left")
        valid = scan.dropna(subset=["loglik", "cv_loglik"])
        if valid.empty:
            raise ValueError("calibrate: no candidate breakpoint is valid in every cross-validation fold; "
                             "lower min_events or use breakpoint_method='ml'")
        chosen = float(cast(float, valid.loc[cast(int, valid["cv_loglik"].idxmax()), "breakpoint"]))
        fit = fit_piecewise_cut_in(*args, choose=chosen)
        cut_in = PiecewiseFit(fit.breakpoint, fit.low, fit.high, scan, "cv")
    cut_out = fit_poly_rate(outs["v_lead_before"], xv, resolution=0.25)
    ratio = fit_clipped_normal(np.clip(ins["ratio"].to_numpy(), 0.0, 1.0))
    return Calibration(direction, config, detections, cut_in, cut_out, ratio, dict(checksums or {}))


def bootstrap_coefficients(detections: list[Detection], breakpoint: float, n_boot: int,
                           rng: np.random.Generator) -> pd.DataFrame:
    """Coefficients refitted on ``n_boot`` resamples of the drives (with replacement), breakpoint fixed (m/s).

    One row per resample: ``in_low_c0..c2``, ``in_high_c0..c2``, ``out_c0..c2``, ``ratio_mean``, ``ratio_std``
    (NaN where a resample has no events of a part). Drives are the resampling unit, so the spread includes
    the drive-to-drive variation of traffic.
    """
    used = [d for d in detections if not d.skipped and d.n_exposure > 0]
    if not used:
        raise ValueError("bootstrap_coefficients: no detections with exposure")
    rows = []
    for _ in range(n_boot):
        pick = [used[i] for i in rng.integers(0, len(used), len(used))]
        frames = [d.events for d in pick if len(d.events)]
        ev = pd.concat(frames, ignore_index=True) if frames else used[0].events.iloc[:0]
        xh = np.concatenate([d.exposure_gap for d in pick])
        xv = np.concatenate([d.exposure_v_lead for d in pick])
        ins, outs = ev[ev["kind"] == "in"], ev[ev["kind"] == "out"]
        row: dict[str, float] = {}
        lo_e, lo_x = ins["v_lead_before"].to_numpy() <= breakpoint, xv <= breakpoint
        for part, e_mask, x_mask in (("in_low", lo_e, lo_x), ("in_high", ~lo_e, ~lo_x)):
            ok = e_mask.sum() > 0 and x_mask.sum() > 0
            gaps = ins["gap_before"].to_numpy()[e_mask]
            c = fit_poly_rate(gaps, xh[x_mask]).coeffs if ok else (np.nan,) * 3
            row.update({f"{part}_c{i}": c[i] for i in range(3)})
        c = fit_poly_rate(outs["v_lead_before"], xv, resolution=0.25).coeffs if len(outs) else (np.nan,) * 3
        row.update({f"out_c{i}": c[i] for i in range(3)})
        if len(ins) >= 2:
            r = fit_clipped_normal(np.clip(ins["ratio"].to_numpy(), 0.0, 1.0))
            row.update(ratio_mean=r.mean, ratio_std=r.std)
        else:
            row.update(ratio_mean=np.nan, ratio_std=np.nan)
        rows.append(row)
    return pd.DataFrame(rows)
