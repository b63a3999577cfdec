"""Safety layers: the AV's gap-closing and TTC failsafe wrappers (paper §III-A.2) and the safe-speed bound
that every follower (human or AV) obeys so that no vehicle ever collides.

AV acceleration path, with space gap h (m), AV speed v and leader speed v_lead (m/s)::

    v_diff = v (1 + 4/30) + 1 - v_lead          h_min = 6 v_diff          h_max = max(120, 6 v)
    a_out  = -3                  if h <= h_min   (time to collision h / v_diff <= 6 s)
             +1.5                if h >= h_max   (and h > h_min)
             clip(a, -3, 1.5)    otherwise

and the resulting speed is kept within [0, 35] m/s.

Safe-speed bound (all followers): the next speed may not exceed the speed from which the follower can
still stop ``MIN_SAFE_GAP`` behind a leader that brakes at ``SAFE_DECEL`` (one step of reaction), nor
the speed at which it would cover more than ``gap - HARD_MIN_GAP`` in one step (the leader never
moves backwards, so this alone rules out a collision).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

AV_MAX_ACCEL = 1.5
AV_MAX_DECEL = -3.0
AV_MAX_SPEED = 35.0
TTC_THRESHOLD = 6.0
TTC_SPEED_FACTOR = 1.0 + 4.0 / 30.0
TTC_SPEED_MARGIN = 1.0
GAP_CLOSING_MIN = 120.0
GAP_CLOSING_TIME = 6.0
GAP_CLOSING_ACCEL = 1.5
"""Acceleration forced when the gap reaches h_max (m/s^2), the paper's value (§III-A.2)."""

SAFE_DECEL = 3.0
"""Deceleration assumed of the leader and available to the follower in the safe-speed bound (m/s^2)."""
MIN_SAFE_GAP = 2.5
"""Gap the safe-speed bound keeps after a full stop (m), as in the authors' code."""
HARD_MIN_GAP = 0.5
"""Gap no step may cross (m)."""


GAP_CLOSING_PARAMS = ("gap_closing_accel", "gap_closing_min", "gap_closing_time", "failsafe_decel")
"""The names :class:`GapClosing`'s fields (accel, min_gap, time_gap, failsafe_decel) have wherever they are written
out: a model's sidecar parameters, training flags (``--gap-closing-min``), grid files, ONNX metadata."""


@dataclass(frozen=True)
class GapClosing:
    """The AV wrappers' settings: the gap closing's ``accel`` (m/s^2) forced at or beyond h_max = max(``min_gap``,
    ``time_gap`` v), ``min_gap`` g (m), ``time_gap`` τ (s), the paper's (1.5 m/s^2, 120 m, 6 s) by default; and the
    TTC failsafe's braking ``failsafe_decel`` (m/s^2) at or below h_min, the paper's -3 (the authors' vehicles
    brake at -4: a named variant). Every controller holds one
    (:attr:`trafficsmooth.controllers.base.Controller.gap_closing`): a policy's are those it was trained with (its
    sidecar). g and τ must be > 0, the failsafe's braking finite and < 0 (ValueError otherwise).

    Written out under the names of :data:`GAP_CLOSING_PARAMS` (:meth:`to_params`, :meth:`from_params`)."""

    accel: float = GAP_CLOSING_ACCEL
    min_gap: float = GAP_CLOSING_MIN
    time_gap: float = GAP_CLOSING_TIME
    failsafe_decel: float = AV_MAX_DECEL

    def __post_init__(self) -> None:
        if not (self.min_gap > 0 and self.time_gap > 0):
            raise ValueError(f"h_max = max(g, τ v) needs g > 0 m and τ > 0 s, got g={self.min_gap}, "
                             f"τ={self.time_gap}")
        if not (np.isfinite(self.failsafe_decel) and self.failsafe_decel < 0):
            raise ValueError(f"the failsafe's braking failsafe_decel must be a finite number < 0 m/s^2, got "
                             f"{self.failsafe_decel}")

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> GapClosing:
        """The settings written under :data:`GAP_CLOSING_PARAMS` in ``params`` (a sidecar's parameters, ONNX
        metadata), as floats; a name ``params`` lacks gets the paper's value (a model trained before it was a
        setting). Other keys are ignored."""
        return cls(accel=float(params.get("gap_closing_accel", GAP_CLOSING_ACCEL)),
                   min_gap=float(params.get("gap_closing_min", GAP_CLOSING_MIN)),
                   time_gap=float(params.get("gap_closing_time", GAP_CLOSING_TIME)),
                   failsafe_decel=float(params.get("failsafe_decel", AV_MAX_DECEL)))

    def to_params(self) -> dict[str, float]:
        """These settings under the names of :data:`GAP_CLOSING_PARAMS`, in that order."""
        return {"gap_closing_accel": self.accel, "gap_closing_min": self.min_gap, "gap_closing_time": self.time_gap,
                "failsafe_decel": self.failsafe_decel}


PAPER_GAP_CLOSING = GapClosing()
"""The paper's gap closing (1.5 m/s^2 at or beyond h_max = max(120 m, 6 s v)), the default of every function and
simulator that takes one."""


def failsafe_threshold(v, v_lead):
    """h_min = 6 v_diff (m), the gap at or below which the AV brakes (at -3 m/s^2 in the paper; may be negative)."""
    return TTC_THRESHOLD * (v * TTC_SPEED_FACTOR + TTC_SPEED_MARGIN - v_lead)


def gap_closing_threshold(v, gap_closing: GapClosing = PAPER_GAP_CLOSING):
    """h_max = max(g, τ v) (m), the gap at or above which the AV is forced to accelerate, g and τ those of
    ``gap_closing``: the paper's (120 m, 6 s) by default (other values: the evaluation-time threshold sweep)."""
    return np.maximum(gap_closing.min_gap, gap_closing.time_gap * v)


def av_wrapped_accel(a_cmd, v, v_lead, gap, gap_closing: GapClosing = PAPER_GAP_CLOSING):
    """The AV's acceleration (m/s^2) after the gap-closing and failsafe wrappers, before speed clipping.

    ``gap_closing.accel`` is the acceleration forced at or beyond h_max: 1.5 m/s^2 in the paper, 1.0 in the
    authors' code (a named variant of the fidelity grid); its ``min_gap`` and ``time_gap`` are g and τ of
    h_max = max(g, τ v); its ``failsafe_decel`` the braking at or below h_min (-3 m/s^2 in the paper).
    """
    h_min = failsafe_threshold(v, v_lead)
    h_max = gap_closing_threshold(v, gap_closing)
    a = np.clip(a_cmd, AV_MAX_DECEL, AV_MAX_ACCEL)
    a = np.where(gap >= h_max, gap_closing.accel, a)
    return np.where(gap <= h_min, gap_closing.failsafe_decel, a)


def safe_speed(gap, v, v_lead, dt: float):
    """Largest speed (m/s) a follower may have after the next step of ``dt`` seconds.

    ``gap`` is the current space gap (m), ``v`` and ``v_lead`` the current speeds (m/s). The bound is the
    lower of a stopping-distance bound (Krauss form with one step of reaction) and the no-crossing bound
    ``2 (gap - HARD_MIN_GAP) / dt - v`` of the ballistic update.
    """
    bdt = SAFE_DECEL * dt
    room = np.maximum(gap - MIN_SAFE_GAP, 0.0)
    stopping = np.sqrt(bdt * bdt + v_lead * v_lead + 2.0 * SAFE_DECEL * room) - bdt
    crossing = 2.0 * (gap - HARD_MIN_GAP) / dt - v
    return np.minimum(stopping, crossing)


HUMAN_ACCEL_BOUNDS: dict[str, tuple[float, float] | None] = {"none": None, "authors": (-4.0, 1.5)}
"""Named bounds of every follower's acceleration (m/s^2), applied last (after the safe-speed bound): none (the
paper says nothing of one; our default) and the authors' simulator's [-4, 1.5] (``max_decel`` 4.0 at the ITSC-era
commits; 1.5 the AVs' own upper bound)."""


def human_accel_bounds(setting: str | tuple[float, float] | None) -> tuple[float, float] | None:
    """(lower, upper) acceleration bound (m/s^2) of a setting: a name of :data:`HUMAN_ACCEL_BOUNDS`, a pair
    ``(lower, upper)`` with lower < 0 < upper, or None (no bound). ValueError naming what was expected."""
    if setting is None:
        return None
    if isinstance(setting, str):
        if setting in HUMAN_ACCEL_BOUNDS:
            return HUMAN_ACCEL_BOUNDS[setting]
        try:
            lo, hi = (float(t) for t in setting.split(","))
        except ValueError:
            raise ValueError(f"human acceleration bounds {setting!r}: expected one of {sorted(HUMAN_ACCEL_BOUNDS)} "
                             "or 'LOWER,UPPER' in m/s^2 (e.g. -4,1.5)") from None
    else:
        lo, hi = (float(t) for t in setting)
    if not (lo < 0.0 < hi):
        raise ValueError(f"human acceleration bounds ({lo}, {hi}) m/s^2: expected lower < 0 < upper")
    return lo, hi
