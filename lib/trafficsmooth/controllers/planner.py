"""The speed planner: downstream target speeds from INRIX segment speeds (paper §II-B).

After Fu et al. (2023, the paper's reference for the planner), as the paper authors' public simulator code
implements it:

1. **Latest broadcast.** At simulation time ``t`` the planner uses the update with the largest update
   time ``u_k <= t`` (INRIX's delay is already in the data). Before the first update, or without data,
   every target is ``default_speed`` (33 m/s).
2. **Continuous profile.** The segment speeds ``z_i`` are placed at the segment *centres* ``c_i`` and
   interpolated **linearly** between centres; before the first centre (back to the first segment start)
   and after the last centre (up to the end of the last segment) the profile is constant. Linear between
   nodes is what Fu et al.'s trapezoidal integration does; centres (rather than starts) are where a
   segment average is representative.
3. **Target.** The target at ``x`` is the mean of the profile over ``[x, x_end]`` with
   ``x_end = min(x + window, road end, c_j*)``, where ``j*`` is the first node downstream of ``x`` whose
   speed exceeds the running mean of the node speeds from the first node at or after ``x`` up to (not
   including) ``j*`` by more than ``cutoff`` (15 m/s): the boundary out of a congested zone. As in Fu et al.'s
   code the test starts at the third node at or after ``x`` (so the running mean has at least two
   values), and only nodes with ``c_j < x + window`` count. The mean is the exact integral of the
   piecewise-linear profile divided by the window length (where the window is empty, the profile value).
4. **Grid.** For each update, targets are computed at ``n_points`` (100) uniformly spaced positions from
   the first segment start to the end of the last segment; a query interpolates linearly between them
   (positions outside the grid take the end value, as ``np.interp``).
5. **Field-style shift (option, off by default).** With ``field_shift=True`` a query at ``x`` with a plan
   of age ``t - u_k`` reads the plan at ``x + shift_speed * (t - u_k)``: congestion travels upstream at
   about 15 km/h (4.2 m/s), so what is now at ``x`` was ``4.2 * age`` further downstream when the plan
   was made. (INRIX's own 3-minute delay is not added to the age.)

Queries are vectorised: the per-update target tables of one or several drives are stacked into one
array, so :meth:`SpeedPlanner.targets` does a comparison with the update times and a linear
interpolation by index arithmetic, for all AVs of all environments at once (no Python loop).

Public API::

    PlannerParams(window=5000.0, cutoff=15.0, default_speed=33.0, n_points=100,
                  field_shift=False, shift_speed=4.2)
    OBSERVATION_OFFSETS = (0.0, 200.0, 500.0, 1000.0)
    SpeedPlanner.from_segments(seg: SegmentSpeeds, params=PlannerParams()) -> SpeedPlanner
    SpeedPlanner.empty(params=PlannerParams()) -> SpeedPlanner          # no data: default speed
    SpeedPlanner.stack(planners) -> SpeedPlanner                         # several drives, one array
    planner.targets(t, x, offsets=OBSERVATION_OFFSETS, drive=0) -> np.ndarray  # shape x.shape + (n_off,)
    planner.target_profile(k, positions, drive=0) -> np.ndarray          # targets of update k
    segments_for_drive(drive, root=None, synthetic_if_missing=True, seed=0) -> SegmentSpeeds | None
    planner_for_drive(drive, root=None, synthetic_if_missing=True, seed=0, params=PlannerParams())

Example: 100 environments at their own times ``t`` (100,), each with AVs at ``x`` (100, n_avs), drawn
from a stack of planners for several drives with ``drive_idx`` (100,)::

    planner = SpeedPlanner.stack([planner_for_drive(name) for name in names])
    obs = planner.targets(t, x, drive=drive_idx)      # (100, n_avs, 4), m/s
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, overload

import numpy as np

from ..data.drives import Drive, load_drive
from ..data.inrix import SegmentSpeeds, has_inrix, load_inrix
from ..data.synthetic_inrix import synthetic_inrix

DEFAULT_TARGET_SPEED = 33.0
"""Target speed (m/s) before the planner's first update or without data, and the constant target the policy
sees when the planner is switched off (the paper's ablation)."""

OBSERVATION_OFFSETS = (0.0, 200.0, 500.0, 1000.0)
"""Positions ahead of the AV (m) at which the policy observes the target speed (paper §III-A)."""
TIME_EPS = 1e-9
"""Tolerance (s) on ``t >= u_k``, so that a clock built by repeated 0.1 s steps meets an update on time."""


@dataclass(frozen=True)
class PlannerParams:
    """Parameters of the speed planner (defaults: the values of the paper authors' public code).

    Attributes:
        window: length of the downstream averaging window (m).
        cutoff: a node whose speed exceeds the running mean of the window by more than this (m/s) ends
            the window (leaving a congested zone).
        default_speed: target (m/s) before the first update or without data.
        n_points: number of positions per update at which the target is computed (then interpolated).
        field_shift: read an old plan at ``x + shift_speed * age`` (the field deployment's correction).
        shift_speed: upstream speed of congestion used by ``field_shift`` (m/s; 15 km/h = 4.2 m/s).
    """

    window: float = 5000.0
    cutoff: float = 15.0
    default_speed: float = DEFAULT_TARGET_SPEED
    n_points: int = 100
    field_shift: bool = False
    shift_speed: float = 4.2

    def __post_init__(self) -> None:
        checks = {
            "window": self.window > 0,
            "cutoff": self.cutoff > 0,
            "default_speed": 0 <= self.default_speed <= 45,
            "n_points": isinstance(self.n_points, (int, np.integer)) and self.n_points >= 2,
            "shift_speed": np.isfinite(self.shift_speed),
        }
        allowed = {"window": "> 0 m", "cutoff": "> 0 m/s", "default_speed": "in [0, 45] m/s",
                   "n_points": "an integer >= 2", "shift_speed": "finite (m/s)"}
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"PlannerParams.{name} must be {allowed[name]}, got {getattr(self, name)!r}")


def _profile_nodes(seg: SegmentSpeeds) -> tuple[np.ndarray, np.ndarray]:
    """Nodes of the piecewise-linear profile: positions (N+2,) and speeds (n_upd, N+2).

    Nodes are the first segment start, the segment centres, and the end of the last segment; the speed
    at the two ends repeats the first / last segment's speed (constant extension).
    """
    centres = seg.segment_centres
    pos = np.concatenate([[seg.segment_starts[0]], centres, [seg.segment_ends[-1]]])
    z = seg.speeds
    vals = np.concatenate([z[:, :1], z, z[:, -1:]], axis=1)
    return pos, vals


def _integral(pos: np.ndarray, vals: np.ndarray, cum: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Integral of the piecewise-linear profile from ``pos[0]`` to ``y`` (m²/s), per update.

    ``pos`` (M,), ``vals`` and ``cum`` (U, M) (``cum`` = integral up to each node), ``y`` (U, P) within
    ``[pos[0], pos[-1]]``. Returns (U, P).
    """
    i = np.clip(np.searchsorted(pos, y, side="right") - 1, 0, pos.size - 2)
    dy = y - pos[i]
    z0 = np.take_along_axis(vals, i, axis=1)
    z1 = np.take_along_axis(vals, i + 1, axis=1)
    slope = (z1 - z0) / (pos[i + 1] - pos[i])
    return np.take_along_axis(cum, i, axis=1) + z0 * dy + 0.5 * slope * dy * dy


def target_table(seg: SegmentSpeeds, params: PlannerParams = PlannerParams()) -> tuple[np.ndarray, np.ndarray]:
    """Targets of every update on the planner grid: (grid (P,) in m, table (n_upd, P) in m/s).

    See the module docstring for the definition; this is computed once per drive.
    """
    pos, vals = _profile_nodes(seg)
    grid = np.linspace(pos[0], pos[-1], params.n_points)
    n_upd = seg.n_updates
    if n_upd == 0:
        return grid, np.empty((0, grid.size))
    cum = np.concatenate(
        [np.zeros((n_upd, 1)), np.cumsum(0.5 * (vals[:, 1:] + vals[:, :-1]) * np.diff(pos), axis=1)], axis=1
    )
    # Congestion boundary on the segment nodes (centres c_j, speeds z_j).
    c = seg.segment_centres
    z = seg.speeds                                              # (U, N)
    n_seg = c.size
    i0 = np.searchsorted(c, grid, side="left")                  # (P,) first node at or after x
    j = np.arange(n_seg)
    csum = np.concatenate([np.zeros((n_upd, 1)), np.cumsum(z, axis=1)], axis=1)   # (U, N+1)
    count = j[None, :] - i0[:, None]                            # (P, N): nodes i0..j-1
    with np.errstate(invalid="ignore", divide="ignore"):
        running = (csum[:, None, :n_seg] - csum[:, i0][:, :, None]) / count[None, :, :]   # (U, P, N)
    eligible = (count >= 2) & (c[None, :] < grid[:, None] + params.window)             # (P, N)
    cut = eligible[None] & (z[:, None, :] - running > params.cutoff)                  # (U, P, N)
    has_cut = cut.any(axis=2)
    cut_pos = np.where(has_cut, c[np.argmax(cut, axis=2)], np.inf)                     # (U, P)
    x0 = np.broadcast_to(grid, (n_upd, grid.size))
    x1 = np.minimum(np.minimum(x0 + params.window, pos[-1]), cut_pos)
    width = x1 - x0
    mean = (_integral(pos, vals, cum, x1) - _integral(pos, vals, cum, x0)) / np.where(width > 0, width, 1.0)
    point = np.stack([np.interp(grid, pos, v) for v in vals])
    return grid, np.where(width > 1e-9, mean, point)


@dataclass(frozen=True)
class SpeedPlanner:
    """Precomputed target-speed tables of one or several drives, queried in one vectorised call.

    Attributes:
        update_times: (D, U) update times (s) of each drive, padded with +inf to the longest.
        tables: (D, max(U, 1), P) targets (m/s) at the grid positions, per drive and update.
        grid_start: (D,) first grid position of each drive (m).
        grid_step: (D,) grid spacing of each drive (m).
        params: the :class:`PlannerParams` (shared by all drives).
        sources: description of each drive's data (empty string = no data).
        sha256: checksums of the data behind all drives.
    """

    update_times: np.ndarray
    tables: np.ndarray
    grid_start: np.ndarray
    grid_step: np.ndarray
    params: PlannerParams = PlannerParams()
    sources: tuple[str, ...] = ()
    sha256: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("update_times", "tables", "grid_start", "grid_step"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    # -- construction -----------------------------------------------------------------------------
    @classmethod
    def from_segments(cls, seg: SegmentSpeeds, params: PlannerParams = PlannerParams()) -> SpeedPlanner:
        """The planner of one drive's segment speeds (real or synthetic)."""
        grid, table = target_table(seg, params)
        if table.shape[0] == 0:
            return cls.empty(params)
        return cls(update_times=seg.update_times[None, :], tables=table[None], grid_start=grid[:1],
                   grid_step=np.array([grid[1] - grid[0]]), params=params, sources=(seg.source,),
                   sha256=dict(seg.sha256))

    @classmethod
    def empty(cls, params: PlannerParams = PlannerParams()) -> SpeedPlanner:
        """A planner without data: every target is ``params.default_speed``."""
        return cls(update_times=np.full((1, 1), np.inf),
                   tables=np.full((1, 1, params.n_points), params.default_speed),
                   grid_start=np.zeros(1), grid_step=np.ones(1), params=params, sources=("",))

    @classmethod
    def stack(cls, planners: Sequence[SpeedPlanner]) -> SpeedPlanner:
        """One planner holding all drives of ``planners`` (in order); query with ``drive=index``."""
        if not planners:
            raise ValueError("SpeedPlanner.stack needs at least one planner")
        params = planners[0].params
        for i, p in enumerate(planners):
            if p.params != params:
                raise ValueError(f"SpeedPlanner.stack: planner {i} has params {p.params}, planner 0 has {params}")
        n_upd = max(p.tables.shape[1] for p in planners)
        times = np.full((sum(p.n_drives for p in planners), n_upd), np.inf)
        tables = np.zeros((times.shape[0], n_upd, params.n_points))
        row = 0
        for p in planners:
            d, u = p.n_drives, p.tables.shape[1]
            times[row:row + d, :p.update_times.shape[1]] = p.update_times
            tables[row:row + d, :u] = p.tables
            tables[row:row + d, u:] = p.tables[:, -1:]
            row += d
        sha = {}
        for p in planners:
            sha.update(p.sha256)
        return cls(update_times=times, tables=tables,
                   grid_start=np.concatenate([p.grid_start for p in planners]),
                   grid_step=np.concatenate([p.grid_step for p in planners]), params=params,
                   sources=tuple(s for p in planners for s in p.sources), sha256=sha)

    @property
    def n_drives(self) -> int:
        return int(self.tables.shape[0])

    @property
    def grid(self) -> np.ndarray:
        """Grid positions (m), shape (D, P)."""
        return self.grid_start[:, None] + self.grid_step[:, None] * np.arange(self.params.n_points)

    # -- queries -----------------------------------------------------------------------------------
    def targets(self, t, x, offsets: Sequence[float] = OBSERVATION_OFFSETS, drive=0) -> np.ndarray:
        """Target speeds (m/s) at ``x + offset`` for each offset, from the plan valid at time ``t``.

        Args:
            t: simulation time(s) (s): a scalar, or an array whose shape is a leading part of ``x``'s
                (e.g. (n_envs,) with ``x`` of shape (n_envs, n_avs)), or ``x``'s shape.
            x: positions (m) of the vehicles, any shape, e.g. (n_envs, n_avs) or (n,).
            offsets: distances ahead of ``x`` (m); default (0, 200, 500, 1000) as the policy observes.
            drive: index of the drive in a stacked planner: a scalar or an array shaped like ``t``.

        Returns:
            array of shape ``x.shape + (len(offsets),)``.
        """
        x = np.asarray(x, dtype=float)
        shape = x.shape
        t = np.asarray(t, dtype=float)
        d = np.asarray(drive)
        _check_lead(t, shape, "t")
        _check_lead(d, shape, "drive")
        # Per environment (the leading dimensions shared by t and drive): which row of which table.
        nd = max(t.ndim, d.ndim)
        lead = shape[:nd]
        t_e = _env_flat(t, nd, lead)
        d_e = _env_flat(d, nd, lead).astype(np.intp, copy=False)
        if self.n_drives > 1 or d_e.any():
            if d_e.min() < 0 or d_e.max() >= self.n_drives:
                raise ValueError(f"drive index out of range 0..{self.n_drives - 1}, got {d_e.min()}..{d_e.max()}")
        if self.n_drives == 1:
            k = np.searchsorted(self.update_times[0], t_e + TIME_EPS, side="right") - 1
        else:
            k = np.count_nonzero(self.update_times[d_e] <= (t_e + TIME_EPS)[:, None], axis=1) - 1
        have = k >= 0
        k = np.maximum(k, 0)
        n_upd, n_pts = self.tables.shape[1], self.params.n_points
        origin = self.grid_start[d_e]
        if self.params.field_shift:
            age = np.where(have, t_e - self.update_times[d_e, np.minimum(k, self.update_times.shape[1] - 1)], 0.0)
            origin = origin - self.params.shift_speed * age
        step = self.grid_step[d_e]
        # Per vehicle and offset: linear interpolation on the uniform grid by index arithmetic.
        off = np.asarray(offsets, dtype=float).reshape(-1)
        n_env = t_e.size
        if x.size == 0:
            return np.empty((*shape, off.size))
        f = (x.reshape(n_env, -1, 1) + off - origin[:, None, None]) / step[:, None, None]
        np.maximum(f, 0.0, out=f)
        np.minimum(f, n_pts - 1.0, out=f)
        i = f.astype(np.intp)
        np.minimum(i, n_pts - 2, out=i)
        f -= i
        base = ((d_e * n_upd + k) * n_pts)[:, None, None] + i
        flat = self.tables.reshape(-1)
        lo = flat.take(base)
        val = lo + (flat.take(base + 1) - lo) * f
        if not have.all():
            val[~have] = self.params.default_speed
        return val.reshape((*shape, off.size))

    def target_profile(self, k: int, positions, drive: int = 0) -> np.ndarray:
        """Targets (m/s) of update ``k`` of drive ``drive`` at ``positions`` (m), without any shift."""
        return np.interp(np.asarray(positions, dtype=float), self.grid[drive], self.tables[drive, k])


def _env_flat(a: np.ndarray, nd: int, lead: tuple[int, ...]) -> np.ndarray:
    """``a`` (a leading part of ``lead``) broadcast to ``lead`` and flattened; cheap in the common cases."""
    if a.ndim == nd:
        return a.reshape(-1)
    if a.ndim == 0:
        return np.full(int(np.prod(lead)), a.item(), dtype=a.dtype)
    return np.broadcast_to(a.reshape(a.shape + (1,) * (nd - a.ndim)), lead).reshape(-1)


def _check_lead(a: np.ndarray, shape: tuple[int, ...], name: str) -> None:
    """``a`` must be a scalar or have a leading part of ``shape`` as its shape."""
    if a.ndim > len(shape) or a.shape != shape[:a.ndim]:
        raise ValueError(f"{name} has shape {a.shape}; expected a scalar or a leading part of x's shape {shape}")


@overload
def segments_for_drive(drive, root: str | os.PathLike | None = None, synthetic_if_missing: Literal[True] = True,
                       seed: int = 0) -> SegmentSpeeds: ...


@overload
def segments_for_drive(drive, root: str | os.PathLike | None = None, synthetic_if_missing: bool = True,
                       seed: int = 0) -> SegmentSpeeds | None: ...


def segments_for_drive(drive, root: str | os.PathLike | None = None, synthetic_if_missing: bool = True,
                       seed: int = 0) -> SegmentSpeeds | None:
    """The drive's real INRIX data if it exists, else synthetic (seeded) if allowed, else None.

    ``drive`` is a :class:`~trafficsmooth.data.drives.Drive` or a drive name.
    """
    name = drive.name if isinstance(drive, Drive) else str(drive)
    if has_inrix(name, root):
        return load_inrix(name, root)
    if not synthetic_if_missing:
        return None
    if not isinstance(drive, Drive):
        drive = load_drive(drive, root)
    return synthetic_inrix(drive, seed=seed)


def planner_for_drive(drive, root: str | os.PathLike | None = None, synthetic_if_missing: bool = True,
                      seed: int = 0, params: PlannerParams = PlannerParams()) -> SpeedPlanner:
    """The planner of one drive: real INRIX when available, else synthetic (or the default speed)."""
    seg = segments_for_drive(drive, root, synthetic_if_missing, seed)
    return SpeedPlanner.empty(params) if seg is None else SpeedPlanner.from_segments(seg, params)


class ConstantPlanner:
    """Stand-in used when the speed planner is switched off: the same target everywhere, always."""

    def __init__(self, speed: float = DEFAULT_TARGET_SPEED):
        self.speed = speed

    def targets(self, t, x, offsets: Sequence[float] = OBSERVATION_OFFSETS, drive=0) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.full((*x.shape, len(offsets)), self.speed)


def make_planner(drive: Drive, enabled: bool, data_root: str | None = None, seed: int = 0):
    """The drive's speed planner (real INRIX when available, else synthetic), or a constant when disabled."""
    if not enabled:
        return ConstantPlanner()
    return planner_for_drive(drive, root=data_root, synthetic_if_missing=True, seed=seed)


def make_planner_stack(drives: Sequence[Drive], enabled: bool, data_root: str | None = None):
    """One planner for several drives (query with ``drive=index``), or a constant when disabled."""
    if not enabled:
        return ConstantPlanner()
    return SpeedPlanner.stack([make_planner(d, True, data_root, seed=i) for i, d in enumerate(drives)])
