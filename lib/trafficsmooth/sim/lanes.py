"""Cut-ins and cut-outs in the one-lane simulator (paper §II-E; evaluation only).

At every 0.1 s step, for every follower (the *ego*, slot j >= 1) with space gap ``h`` (m) behind a leader
at speed ``v_lead`` (m/s):

* with probability ``P_in(h, v_lead) * exp(-10 (N - N0) / N0)`` a human vehicle cuts in between the ego and
  its leader;
* with probability ``P_out(v_lead) * exp(-10 (N0 - N) / N0)`` the ego's leader leaves the lane, but only when
  that leader is a human (never the trajectory leader in slot 0, never an AV).

``N`` is the current number of followers in the row and ``N0`` the initial one, so the balancing factors
keep the platoon size near ``N0``. ``P_in`` is piecewise in ``v_lead``, each piece a second-order polynomial
in ``h``; ``P_out`` is a second-order polynomial in ``v_lead``; both divided by a constant and clipped to
[0, 1] (the ``poly_form`` of the JSON files).

A cut-in is tried only when ``h > L + 2 min_gap``. The inserted vehicle drives at a speed drawn uniformly
between the ego's and the leader's, at gap ``g = g_lo + r (g_hi - g_lo)`` ahead of the ego, with
``r ~ Normal(mean, std)`` clipped to [0, 1], ``g_lo = max(min_gap, 0.5 s * v_ego)`` and
``g_hi = h - L - max(min_gap, 0.5 s * v_ins)``; it is skipped when ``g_lo >= g_hi`` or when the ego's speed
exceeds its safe speed (:func:`trafficsmooth.sim.safety.safe_speed`) behind the inserted vehicle.

Coefficients are read from JSON files of one schema (see ``lane_change_paper.json``): ``"paper"`` is the
paper's authors' set, ``"calibrated"`` ours from :mod:`trafficsmooth.studies.lane_calibration`.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..common.paths import DATA_DIR
from .safety import safe_speed
from .simulator import EMPTY, HUMAN, VEHICLE_LENGTH, Simulator, insert_vehicle, remove_vehicle

MIN_GAP = 1.0
"""Smallest gap (m) of the inserted vehicle to either neighbour (``min_gap`` of the model)."""
PLACEMENT_HEADWAY = 0.5
"""Time headway (s) that, times the speed, bounds the inserted vehicle's gaps from below."""
BALANCE_RATE = 10.0
"""Rate of the balancing factors ``exp(-BALANCE_RATE (N - N0) / N0)``."""

PARAM_FILES: dict[str, Path] = {
    "paper": Path(__file__).resolve().parent / "lane_change_paper.json",
    "calibrated": DATA_DIR / "lane_change_calibrated.json",
}
"""Named coefficient sets and the files they are read from."""

_WHEN = re.compile(r"^\s*v_lead\s*(<=|>)\s*([-+0-9.eE]+)\s*$")


class LaneChangeParamsError(ValueError):
    """A lane-change coefficient file is missing, unknown or malformed; the message names file and field."""


@dataclass(frozen=True)
class LaneChangeParams:
    """Coefficients of the cut-in / cut-out model.

    Attributes:
        in_breaks: upper v_lead bounds (m/s) of the cut-in pieces but the last, increasing; piece i applies
            for ``in_breaks[i-1] < v_lead <= in_breaks[i]`` (the last piece: above the last bound).
        in_coeffs: per piece ``(c0, c1, c2)`` of ``c0 + c1 h + c2 h^2`` (h in m).
        in_divisors: per piece, the divisor applied after the polynomial.
        out_coeffs: ``(c0, c1, c2)`` of ``c0 + c1 v + c2 v^2`` for the cut-out (v = v_lead in m/s).
        out_divisor: divisor of the cut-out polynomial.
        ratio_mean, ratio_std: normal law of the gap ratio r of an inserted vehicle (dimensionless).
        ratio_clip: interval r is clipped to.
        name: the set's name or the file's stem; source: the file read.
    """

    in_breaks: tuple[float, ...]
    in_coeffs: tuple[tuple[float, float, float], ...]
    in_divisors: tuple[float, ...]
    out_coeffs: tuple[float, float, float]
    out_divisor: float
    ratio_mean: float
    ratio_std: float
    ratio_clip: tuple[float, float] = (0.0, 1.0)
    name: str = "custom"
    source: str = ""

    def __post_init__(self) -> None:
        n = len(self.in_coeffs)
        if n < 1 or len(self.in_divisors) != n or len(self.in_breaks) != n - 1:
            raise LaneChangeParamsError(
                f"{self.name}: {n} cut-in piece(s) need {n} divisors and {n - 1} breakpoint(s), got "
                f"{len(self.in_divisors)} and {len(self.in_breaks)}"
            )
        if any(b2 <= b1 for b1, b2 in zip(self.in_breaks, self.in_breaks[1:], strict=False)):
            raise LaneChangeParamsError(
                f"{self.name}: cut-in breakpoints must increase, got {self.in_breaks}")
        if any(len(c) != 3 for c in self.in_coeffs) or len(self.out_coeffs) != 3:
            raise LaneChangeParamsError(f"{self.name}: every polynomial needs 3 coefficients (c0, c1, c2)")
        if any(d <= 0 for d in self.in_divisors) or self.out_divisor <= 0:
            raise LaneChangeParamsError(f"{self.name}: divisors must be positive")
        if not self.ratio_std >= 0 or not self.ratio_clip[0] <= self.ratio_clip[1]:
            raise LaneChangeParamsError(
                f"{self.name}: gap ratio needs std >= 0 and clip lo <= hi, got std={self.ratio_std}, "
                f"clip={self.ratio_clip}"
            )


def _num(value, path: str, field_name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise LaneChangeParamsError(f"{path}: field {field_name!r} must be a finite number, got {value!r}")
    return float(value)


def _get(obj, key: str, path: str, where: str):
    if not isinstance(obj, dict) or key not in obj:
        raise LaneChangeParamsError(f"{path}: missing field {where + key!r}")
    return obj[key]


def _coeffs(value, path: str, field_name: str) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise LaneChangeParamsError(f"{path}: field {field_name!r} must be a list of 3 numbers [c0, c1, c2]")
    c0, c1, c2 = (_num(c, path, field_name) for c in value)
    return c0, c1, c2


def params_from_dict(obj: dict, path: str = "<dict>", name: str = "custom") -> LaneChangeParams:
    """Read the JSON schema of ``lane_change_paper.json`` (``path`` only names the source in errors)."""
    pieces = _get(_get(obj, "cut_in", path, ""), "pieces", path, "cut_in.")
    if not isinstance(pieces, list) or not pieces:
        raise LaneChangeParamsError(f"{path}: field 'cut_in.pieces' must be a non-empty list")
    breaks, coeffs, divisors = [], [], []
    for i, piece in enumerate(pieces):
        where = f"cut_in.pieces[{i}]."
        last = i == len(pieces) - 1
        if len(pieces) > 1:
            when = _get(piece, "when", path, where)
            m = _WHEN.match(str(when))
            if m is None or (m[1] == ">") != last:
                raise LaneChangeParamsError(
                    f"{path}: field {where + 'when'!r} = {when!r}: expected 'v_lead <= B' for every "
                    "piece but the last, and 'v_lead > B' (B = the previous bound) for the last"
                )
            bound = _num(float(m[2]), path, where + "when")
            if not last:
                breaks.append(bound)
            elif bound != breaks[-1]:
                raise LaneChangeParamsError(
                    f"{path}: field {where + 'when'!r}: the last piece must start at the previous bound "
                    f"{breaks[-1]}, got {bound}"
                )
        coeffs.append(_coeffs(_get(piece, "poly_in_h", path, where), path, where + "poly_in_h"))
        divisors.append(_num(_get(piece, "divide_by", path, where), path, where + "divide_by"))
    out = _get(obj, "cut_out", path, "")
    ratio = _get(_get(obj, "inserted_vehicle", path, ""), "gap_ratio", path, "inserted_vehicle.")
    clip = ratio.get("clip", [0.0, 1.0]) if isinstance(ratio, dict) else None
    if not isinstance(clip, list) or len(clip) != 2:
        raise LaneChangeParamsError(f"{path}: field 'inserted_vehicle.gap_ratio.clip' must be [lo, hi]")
    where = "inserted_vehicle.gap_ratio."
    return LaneChangeParams(
        in_breaks=tuple(breaks),
        in_coeffs=tuple(coeffs),
        in_divisors=tuple(divisors),
        out_coeffs=_coeffs(_get(out, "poly_in_v_lead", path, "cut_out."), path, "cut_out.poly_in_v_lead"),
        out_divisor=_num(_get(out, "divide_by", path, "cut_out."), path, "cut_out.divide_by"),
        ratio_mean=_num(_get(ratio, "mean", path, where), path, where + "mean"),
        ratio_std=_num(_get(ratio, "std", path, where), path, where + "std"),
        ratio_clip=(_num(clip[0], path, where + "clip"), _num(clip[1], path, where + "clip")),
        name=name,
        source=str(path),
    )


def load_lane_change_params(name_or_path: str | os.PathLike | LaneChangeParams = "paper") -> LaneChangeParams:
    """The coefficient set ``"paper"`` or ``"calibrated"``, or the one in a JSON file at that path."""
    if isinstance(name_or_path, LaneChangeParams):
        return name_or_path
    key = str(name_or_path)
    if key in PARAM_FILES:
        path, name = PARAM_FILES[key], key
        if not path.is_file():
            hint = " (run notebooks/lane_change_calibration.ipynb)" if key == "calibrated" else ""
            raise LaneChangeParamsError(f"lane-change set {key!r}: file {path} does not exist{hint}")
    else:
        path, name = Path(name_or_path), Path(name_or_path).stem
        if not path.is_file():
            raise LaneChangeParamsError(
                f"unknown lane-change set {key!r}: choose one of {sorted(PARAM_FILES)} "
                "or give a JSON file path"
            )
    try:
        obj = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise LaneChangeParamsError(
            f"{path}: not valid JSON (line {e.lineno}, column {e.colno}): {e.msg}") from None
    if not isinstance(obj, dict):
        raise LaneChangeParamsError(f"{path}: expected a JSON object at the top level")
    return params_from_dict(obj, str(path), name)


def _poly(c: tuple[float, float, float], x: np.ndarray) -> np.ndarray:
    return c[0] + x * (c[1] + x * c[2])


def p_cut_in(h, v_lead, params: LaneChangeParams) -> np.ndarray:
    """Per-step cut-in probability ``P_in(h, v_lead)`` in [0, 1], before balancing.

    ``h`` is the ego's space gap (m), ``v_lead`` its leader's speed (m/s); any broadcastable shapes.
    """
    h = np.asarray(h, dtype=float)
    v_lead = np.asarray(v_lead, dtype=float)
    piece = np.searchsorted(np.asarray(params.in_breaks, dtype=float), v_lead, side="left")
    if len(params.in_coeffs) == 1:
        p = _poly(params.in_coeffs[0], h) / params.in_divisors[0]
    else:
        p = np.zeros(np.broadcast_shapes(h.shape, v_lead.shape))
        for i, (c, d) in enumerate(zip(params.in_coeffs, params.in_divisors, strict=True)):
            p = np.where(piece == i, _poly(c, h) / d, p)
    return np.clip(p, 0.0, 1.0)


def p_cut_out(v_lead, params: LaneChangeParams) -> np.ndarray:
    """Per-step probability ``P_out(v_lead)`` in [0, 1] that the ego's leader (at ``v_lead`` m/s) cuts out."""
    v_lead = np.asarray(v_lead, dtype=float)
    return np.clip(_poly(params.out_coeffs, v_lead) / params.out_divisor, 0.0, 1.0)


def balancing_factors(n: np.ndarray, n0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cut-in, cut-out) factors ``exp(-10 (N - N0) / N0)``, ``exp(-10 (N0 - N) / N0)``, each (n_envs,)."""
    rel = (np.asarray(n, dtype=float) - n0) / n0
    return np.exp(-BALANCE_RATE * rel), np.exp(BALANCE_RATE * rel)


@dataclass
class LaneEvent:
    """One lane change: step index, row, ego slot at decision time, "in" or "out", and vehicle ids."""

    step: int
    env: int
    slot: int
    kind: str
    ego_vid: int
    other_vid: int


@dataclass
class LaneChanger:
    """Draws and applies cut-ins and cut-outs on a :class:`~trafficsmooth.sim.simulator.Simulator` after each step.

    Args:
        params: the model's coefficients (:func:`load_lane_change_params`).
        rng: the random generator (seed it for reproducible events).
        n0: (n_envs,) initial number of followers of each row (or a scalar for all rows).

    Attributes (all (n_envs,) int64 totals since creation): ``cut_ins``, ``cut_outs``; the cut-ins drawn but
    not made: ``skipped_room`` (h <= L + 2 min_gap), ``skipped_placement`` (g_lo >= g_hi), ``skipped_safety``
    (ego above its safe speed), ``skipped_full`` (no empty slot left); ``skipped_conflict``: events of a
    vehicle removed earlier in the same step. ``events``: every applied event, in order.
    """

    params: LaneChangeParams
    rng: np.random.Generator
    n0: np.ndarray
    events: list[LaneEvent] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.n0 = np.atleast_1d(np.asarray(self.n0, dtype=float))
        if (self.n0 <= 0).any():
            raise ValueError(f"n0 (initial follower counts) must be positive, got {self.n0}")
        z = np.zeros(len(self.n0), dtype=np.int64)
        self.cut_ins, self.cut_outs = z.copy(), z.copy()
        self.skipped_room, self.skipped_placement, self.skipped_safety = z.copy(), z.copy(), z.copy()
        self.skipped_full, self.skipped_conflict = z.copy(), z.copy()
        self.n_calls = 0

    @classmethod
    def for_simulator(cls, sim: Simulator, params: LaneChangeParams | str = "paper",
                      seed: int | np.random.Generator = 0) -> LaneChanger:
        """A changer whose ``n0`` is the simulator's current follower count per row."""
        n0 = (sim.state.kind[:, 1:] != EMPTY).sum(axis=1)
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        return cls(load_lane_change_params(params), rng, n0)

    def probabilities(self, sim: Simulator) -> tuple[np.ndarray, np.ndarray]:
        """Balanced per-step (P_in, P_out) of every follower slot, each (n_envs, capacity - 1).

        Column ``j - 1`` is slot ``j``. ``P_in`` is zero for empty slots; ``P_out`` is zero unless the slot is
        a follower whose leader is a human. The room/placement/safety checks are not included.
        """
        s = sim.state
        if s.n_envs != len(self.n0):
            raise ValueError(f"n0 has {len(self.n0)} entries but the simulator has {s.n_envs} environments")
        alive = s.kind[:, 1:] != EMPTY
        gap = s.x[:, :-1] - s.x[:, 1:] - VEHICLE_LENGTH
        v_lead = s.v[:, :-1]
        f_in, f_out = balancing_factors(alive.sum(axis=1), self.n0)
        p_in = np.minimum(p_cut_in(gap, v_lead, self.params) * f_in[:, None], 1.0)
        p_in[~alive] = 0.0
        p_out = np.minimum(p_cut_out(v_lead, self.params) * f_out[:, None], 1.0)
        p_out[~(alive & (s.kind[:, :-1] == HUMAN))] = 0.0
        return p_in, p_out

    def apply(self, sim: Simulator) -> tuple[int, int]:
        """Draw this step's events for every follower and apply them; returns (cut-ins, cut-outs) made.

        One uniform number per follower slot per kind of event is drawn (for every slot, empty or not, so
        the random stream does not depend on the layout). Events are applied from the back of each row
        forward, so that an insertion or removal never shifts a slot that is still to be processed.
        """
        self.n_calls += 1
        p_in, p_out = self.probabilities(sim)
        u = self.rng.random((2, *p_in.shape))
        hit_in = u[0] < p_in
        hit_out = u[1] < p_out
        if not (hit_in.any() or hit_out.any()):
            return 0, 0
        s = sim.state
        step = sim.k
        # (env, slot, kind) with kind 0 = cut-out before 1 = cut-in at the same slot; back of the row first.
        r_out, c_out = np.nonzero(hit_out)
        r_in, c_in = np.nonzero(hit_in)
        envs = np.concatenate([r_out, r_in])
        slots = np.concatenate([c_out, c_in]) + 1
        kinds = np.concatenate([np.zeros(len(r_out), int), np.ones(len(r_in), int)])
        ego_vids = s.vid[envs, slots].copy()
        order = np.lexsort((kinds, -slots, envs))
        n_in = n_out = 0
        for i in order:
            env, slot, kind, ego = int(envs[i]), int(slots[i]), int(kinds[i]), int(ego_vids[i])
            if s.vid[env, slot] != ego:  # the ego was removed by an event behind it in this step
                self.skipped_conflict[env] += 1
                continue
            if kind == 0:
                if s.kind[env, slot - 1] != HUMAN:  # the leader changed in this step
                    self.skipped_conflict[env] += 1
                    continue
                gone = remove_vehicle(s, env, slot - 1)
                self.cut_outs[env] += 1
                n_out += 1
                self.events.append(LaneEvent(step, env, slot, "out", ego, gone))
            else:
                new = self._cut_in(sim, env, slot)
                if new is not None:
                    n_in += 1
                    self.events.append(LaneEvent(step, env, slot, "in", ego, new))
        if n_in or n_out:
            sim.refresh_layout()
        return n_in, n_out

    def _cut_in(self, sim: Simulator, env: int, slot: int) -> int | None:
        """Try to insert a human ahead of ``slot`` of row ``env``; its id, or None when a check fails."""
        s, p = sim.state, self.params
        x_ego, v_ego = float(s.x[env, slot]), float(s.v[env, slot])
        x_lead, v_lead = float(s.x[env, slot - 1]), float(s.v[env, slot - 1])
        h = x_lead - x_ego - VEHICLE_LENGTH
        if h <= VEHICLE_LENGTH + 2.0 * MIN_GAP:
            self.skipped_room[env] += 1
            return None
        if s.kind[env, -1] != EMPTY:
            self.skipped_full[env] += 1
            return None
        v_ins = float(self.rng.uniform(min(v_ego, v_lead), max(v_ego, v_lead)))
        ratio = float(np.clip(self.rng.normal(p.ratio_mean, p.ratio_std), *p.ratio_clip))
        g_lo = max(MIN_GAP, PLACEMENT_HEADWAY * v_ego)
        g_hi = h - VEHICLE_LENGTH - max(MIN_GAP, PLACEMENT_HEADWAY * v_ins)
        if g_lo >= g_hi:
            self.skipped_placement[env] += 1
            return None
        g = g_lo + ratio * (g_hi - g_lo)
        if v_ego > float(safe_speed(g, v_ego, v_ins, sim.dt)):
            self.skipped_safety[env] += 1
            return None
        new = insert_vehicle(s, env, slot, x_ego + VEHICLE_LENGTH + g, v_ins, HUMAN)
        self.cut_ins[env] += 1
        return new
