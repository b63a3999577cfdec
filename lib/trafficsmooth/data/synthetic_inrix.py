"""Synthetic INRIX segment speeds for drives that have no real INRIX data.

The paper (§II-B) notes that without historical INRIX data one can build synthetic data from the drive
itself. Here the drive's own samples ``(t, x, v)`` are turned into a space-time speed field with the
*adaptive smoothing method* of Treiber & Helbing (2002), then aggregated and delayed as INRIX does:

1. **Field.** Two kernel smoothings of the samples along characteristic lines: a free-flow one, whose
   information travels downstream at ``c_free``, and a congested one, travelling upstream at ``c_cong``,
   each with the kernel ``exp(-|dx| / sigma - |dt - dx / c| / tau)`` (``dx = x - x_i``,
   ``dt = t - t_i``), normalised. They are blended with the weight
   ``w = (1 + tanh((v_crit - min(V_free, V_cong)) / dv)) / 2`` on the congested one. Far from the drive the
   normalised kernels extrapolate from the nearest samples in the kernel metric.
2. **Segments.** Random segments (seeded ``numpy.random.Generator``) of mean length ``segment_mean``
   (0.5 mile) with a coefficient of variation ``segment_cv``, clipped to ``[segment_min, segment_max]``,
   covering from about ``upstream`` m before the drive's start to ``downstream`` m after its end.
3. **Updates.** One update every ``update_period`` (60 s) with a random phase, the first between
   ``first_update - update_period`` and ``first_update`` (-360..-300 s), the last at or before the drive's end.
   The value broadcast at update ``u`` for a segment is the field averaged over the segment (``n_x``
   points) and over the times ``[u - delay - averaging, u - delay]`` (``delay`` = 3 min, INRIX's delay;
   ``averaging`` stands for INRIX's own temporal smoothing), then mapped through the affine calibration
   ``calib_offset + calib_gain * v`` (INRIX reads higher than a single probe vehicle in slow traffic),
   clipped to [0, 45] m/s and, optionally, rounded to whole mph as INRIX broadcasts.

The defaults of :class:`SyntheticParams` were tuned on the 11 drives with real INRIX data to minimise
the RMSE of the segment speeds (``scripts/validate_synthetic_inrix.py`` measures it; the numbers are in
the docstring of :class:`SyntheticParams`: about 5.3 m/s, against 7.6 m/s for a constant speed).

The field uses the whole drive, later samples included: it is a reconstruction of the traffic state at
``u - delay`` (which the drive reveals as it meets it), not a causal filter.

Public API::

    SyntheticParams(...)                                     # frozen; see the attributes
    TEXTBOOK_PARAMS                                          # the method's usual values, for comparison
    adaptive_smoothing(t_s, x_s, v_s, t, x, params) -> (V,)  # the field at query points
    random_segments(rng, x_lo, x_hi, params) -> (starts, road_end)
    synthetic_inrix(drive, seed=0, params=SyntheticParams(), segment_starts=None, road_end=None,
                    update_times=None) -> SegmentSpeeds
    speeds_at_real_cells(synthetic, real) -> (n_upd, n_seg)  # what the planner reads at real INRIX's cells
    covered_cells(real, drive, params) -> (n_upd, n_seg) bool # the real cells inside the synthetic coverage
    rmse(errors) -> float                                     # m/s; NaN without errors
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .drives import MAX_SPEED, Drive
from .inrix import SegmentSpeeds

KMH = 1.0 / 3.6
"""One km/h in m/s."""
MPH = 0.44704
"""One mile per hour in m/s (INRIX broadcasts whole mph)."""
_CHUNK_ELEMENTS = 2_000_000
"""Largest (query points x samples) block evaluated at once by :func:`adaptive_smoothing`."""


@dataclass(frozen=True)
class SyntheticParams:
    """Parameters of the synthetic INRIX generator (SI units).

    The defaults were tuned by a coordinate search over the 11 drives with real INRIX, minimising the pooled
    RMSE of the segment speeds at the real (update, segment) cells (``scripts/validate_synthetic_inrix.py``).
    Measured there (seed 0, 3171 cells): 5.25 m/s as the planner reads it (random segments), 5.22 m/s on
    the real layout, against 6.67 m/s with :data:`TEXTBOOK_PARAMS` and 7.58 m/s for a constant field at
    the drive's mean speed; leave-one-drive-out (the search rerun from the textbook values without the
    held-out drive; real layout) 5.45 m/s. The fit prefers slower characteristics (+50 / -18 km/h) and a lower
    critical speed (40 km/h) than the textbook values, a 6-minute averaging window, and the calibration
    3.5 + 0.89 v (INRIX reads 2-5 m/s above a single probe vehicle in slow traffic).


    Attributes:
        sigma: spatial kernel width (m).
        tau: temporal kernel width (s).
        c_free: speed of the free-flow characteristics (m/s, downstream, > 0).
        c_cong: speed of the congested characteristics (m/s, upstream, < 0).
        v_crit: speed at which the two fields have equal weight (m/s).
        dv: width of the transition between them (m/s).
        sample_dt: the drive is subsampled every ``sample_dt`` seconds before smoothing (s).
        delay: INRIX's broadcast delay (s).
        averaging: length of the time window averaged into one broadcast value (s).
        n_x: points per segment at which the field is averaged.
        dt_avg: time spacing of the points averaged over ``averaging`` (s).
        calib_offset, calib_gain: affine map applied to the averaged field (m/s, -).
        quantize_mph: round the broadcast speeds to whole mph, as INRIX does.
        update_period: time between updates (s).
        first_update: the first update lies in ``[first_update - update_period, first_update)`` (s).
        segment_mean, segment_cv, segment_min, segment_max: segment length distribution (m, -, m, m);
            a gamma law clipped to [min, max] (real I-24 segments: mean 805 m, CV 0.34, 25 to 1485 m).
        upstream: the segments start about this far upstream of the drive's start (m).
        downstream: and end at least this far downstream of the drive's end (m).
    """

    sigma: float = 600.0
    tau: float = 30.0
    c_free: float = 14.0
    c_cong: float = -5.0
    v_crit: float = 11.1
    dv: float = 7.0
    sample_dt: float = 2.0
    delay: float = 180.0
    averaging: float = 360.0
    n_x: int = 8
    dt_avg: float = 30.0
    calib_offset: float = 3.5
    calib_gain: float = 0.89
    quantize_mph: bool = True
    update_period: float = 60.0
    first_update: float = -300.0
    segment_mean: float = 804.672
    segment_cv: float = 0.35
    segment_min: float = 100.0
    segment_max: float = 1600.0
    upstream: float = 2500.0
    downstream: float = 2000.0

    def __post_init__(self) -> None:
        rules = {
            "sigma": (self.sigma > 0, "> 0 m"), "tau": (self.tau > 0, "> 0 s"),
            "c_free": (self.c_free > 0, "> 0 m/s (downstream)"),
            "c_cong": (self.c_cong < 0, "< 0 m/s (upstream)"), "dv": (self.dv > 0, "> 0 m/s"),
            "sample_dt": (self.sample_dt > 0, "> 0 s"), "delay": (self.delay >= 0, ">= 0 s"),
            "averaging": (self.averaging >= 0, ">= 0 s"), "n_x": (self.n_x >= 1, ">= 1"),
            "dt_avg": (self.dt_avg > 0, "> 0 s"), "calib_gain": (self.calib_gain > 0, "> 0"),
            "update_period": (self.update_period > 0, "> 0 s"),
            "segment_mean": (self.segment_mean > 0, "> 0 m"), "segment_cv": (self.segment_cv > 0, "> 0"),
            "segment_min": (0 < self.segment_min <= self.segment_max, "in (0, segment_max] m"),
            "upstream": (self.upstream >= 0, ">= 0 m"), "downstream": (self.downstream >= 0, ">= 0 m"),
        }
        for name, (ok, allowed) in rules.items():
            if not ok:
                raise ValueError(f"SyntheticParams.{name} must be {allowed}, got {getattr(self, name)!r}")


TEXTBOOK_PARAMS = dataclasses.replace(
    SyntheticParams(), sigma=600.0, tau=66.0, c_free=80 * KMH, c_cong=-15 * KMH, v_crit=80 * KMH,
    dv=10 * KMH, averaging=60.0, calib_offset=0.0, calib_gain=1.0,
)
"""The method's usual parameter values (sigma 0.6 km, tau 1.1 min, +80 / -15 km/h, V_c 80 km/h,
dV 10 km/h), no calibration and a one-update averaging window: the starting point of the tuning."""


def _smooth(t_s, x_s, v_s, t, x, c, params: SyntheticParams) -> np.ndarray:
    """One kernel smoothing along characteristics of speed ``c`` (m/s); chunked over query points."""
    out = np.empty(t.size)
    step = max(1, _CHUNK_ELEMENTS // max(1, t_s.size))
    for lo in range(0, t.size, step):
        tq, xq = t[lo:lo + step, None], x[lo:lo + step, None]
        dx = xq - x_s[None, :]
        dt = tq - t_s[None, :] - dx / c
        logw = -np.abs(dx) / params.sigma - np.abs(dt) / params.tau
        w = np.exp(logw - logw.max(axis=1, keepdims=True))
        out[lo:lo + step] = (w @ v_s) / w.sum(axis=1)
    return out


def adaptive_smoothing(t_s, x_s, v_s, t, x, params: SyntheticParams = SyntheticParams()) -> np.ndarray:
    """The adaptive-smoothing speed field (m/s) at query points ``(t, x)`` (s, m; any equal shapes).

    ``t_s``, ``x_s``, ``v_s`` (n,) are the samples (s, m, m/s). Returns an array of ``t``'s shape.
    """
    t_s, x_s, v_s = (np.asarray(a, dtype=float).reshape(-1) for a in (t_s, x_s, v_s))
    if not t_s.size == x_s.size == v_s.size or t_s.size == 0:
        raise ValueError(f"samples must be non-empty and of equal length, got {t_s.size}, {x_s.size}, {v_s.size}")
    t, x = np.broadcast_arrays(np.asarray(t, dtype=float), np.asarray(x, dtype=float))
    shape = t.shape
    t, x = t.reshape(-1), x.reshape(-1)
    v_free = _smooth(t_s, x_s, v_s, t, x, params.c_free, params)
    v_cong = _smooth(t_s, x_s, v_s, t, x, params.c_cong, params)
    w = 0.5 * (1.0 + np.tanh((params.v_crit - np.minimum(v_free, v_cong)) / params.dv))
    return (w * v_cong + (1.0 - w) * v_free).reshape(shape)


def random_segments(rng: np.random.Generator, x_lo: float, x_hi: float,
                    params: SyntheticParams = SyntheticParams()) -> tuple[np.ndarray, float]:
    """Segment starts (m) and the end of the last one: from about ``x_lo`` to at least ``x_hi``.

    The first segment starts a random fraction of its length before ``x_lo``.
    """
    shape = 1.0 / params.segment_cv**2
    scale = params.segment_mean / shape
    n_draw = int(np.ceil((x_hi - x_lo) / params.segment_min)) + 2
    lengths = np.clip(rng.gamma(shape, scale, size=n_draw), params.segment_min, params.segment_max)
    first = x_lo - rng.uniform(0.0, 1.0) * lengths[0]
    edges = first + np.concatenate([[0.0], np.cumsum(lengths)])
    n = int(np.searchsorted(edges, x_hi, side="left"))  # edges[n] >= x_hi
    return edges[:n], float(edges[n])


def _update_times(rng: np.random.Generator, duration: float, params: SyntheticParams) -> np.ndarray:
    first = params.first_update - rng.uniform(0.0, params.update_period)
    n = int(np.floor((duration - first) / params.update_period)) + 1
    return first + params.update_period * np.arange(n)


def synthetic_inrix(drive: Drive, seed: int = 0, params: SyntheticParams = SyntheticParams(),
                    segment_starts=None, road_end: float | None = None, update_times=None) -> SegmentSpeeds:
    """Synthetic INRIX segment speeds of one drive (see the module docstring).

    Args:
        drive: the drive (its ``t``, ``x``, ``v`` are the samples).
        seed: seed of the ``numpy.random.Generator`` drawing the segments and the update phase.
        params: generator parameters.
        segment_starts, road_end: impose a segment layout (m) instead of drawing one (e.g. the real
            INRIX layout, to compare cell by cell); ``road_end`` None = last start + median length.
        update_times: impose the update times (s) instead of drawing them.

    Returns:
        a :class:`SegmentSpeeds` with ``confidence`` and ``cvalue`` None.
    """
    rng = np.random.default_rng(seed)
    if segment_starts is None:
        starts, end = random_segments(rng, -params.upstream, float(drive.x[-1]) + params.downstream, params)
    else:
        starts = np.asarray(segment_starts, dtype=float)
        if road_end is not None:
            end = float(road_end)
        else:
            end = float(starts[-1] + (np.median(np.diff(starts)) if starts.size > 1 else params.segment_mean))
    times = _update_times(rng, drive.duration, params) if update_times is None else np.asarray(update_times, float)
    speeds = segment_field(drive, starts, end, times, params)
    return SegmentSpeeds(
        segment_starts=starts, update_times=times, speeds=speeds, road_end=end,
        source=f"synthetic INRIX (adaptive smoothing, seed {seed}) of drive {drive.name}",
        sha256={str(drive.path): drive.sha256},
    )


def segment_field(drive: Drive, starts: np.ndarray, end: float, times: np.ndarray,
                  params: SyntheticParams = SyntheticParams()) -> np.ndarray:
    """Broadcast speeds (m/s), shape (len(times), len(starts)), of segments ``[starts, end]`` at ``times``.

    The field is averaged over each segment and over ``[u - delay - averaging, u - delay]``, then
    calibrated, clipped and (optionally) rounded to mph.
    """
    starts = np.asarray(starts, dtype=float)
    times = np.asarray(times, dtype=float)
    ends = np.append(starts[1:], end)
    sub = max(1, round(params.sample_dt / (drive.t[1] - drive.t[0]))) if drive.n_steps > 1 else 1
    t_s, x_s, v_s = drive.t[::sub], drive.x[::sub], drive.v[::sub]
    fx = (np.arange(params.n_x) + 0.5) / params.n_x
    n_t = max(1, round(params.averaging / params.dt_avg))
    ft = (np.arange(n_t) + 0.5) / n_t
    xq = starts[:, None] + (ends - starts)[:, None] * fx[None, :]                  # (S, n_x)
    tq = times[:, None] - params.delay - params.averaging * (1.0 - ft[None, :])   # (U, n_t)
    shape = (times.size, starts.size, n_t, params.n_x)
    tt = np.broadcast_to(tq[:, None, :, None], shape)
    xx = np.broadcast_to(xq[None, :, None, :], shape)
    field = adaptive_smoothing(t_s, x_s, v_s, tt, xx, params).mean(axis=(2, 3))
    speeds = np.clip(params.calib_offset + params.calib_gain * field, 0.0, MAX_SPEED)
    if params.quantize_mph:
        speeds = np.clip(np.round(speeds / MPH) * MPH, 0.0, MAX_SPEED)
    return speeds


def speeds_at_real_cells(synthetic: SegmentSpeeds, real: SegmentSpeeds) -> np.ndarray:
    """The synthetic speed (m/s) the planner would read at each real INRIX cell (update time, segment centre):
    the latest synthetic update, the segment containing the centre; shape (real updates, real segments)."""
    tt, xx = np.meshgrid(real.update_times, real.segment_centres, indexing="ij")
    return synthetic.speed_at(tt, xx)


def covered_cells(real: SegmentSpeeds, drive: Drive, params: SyntheticParams = SyntheticParams()) -> np.ndarray:
    """(real updates, real segments) mask of the real cells whose segment centre lies in the synthetic coverage
    ``[-upstream, drive end + downstream]`` (real INRIX of the night drives reaches 18 km further)."""
    c = real.segment_centres
    inside = (c >= -params.upstream) & (c <= drive.x[-1] + params.downstream)
    return np.broadcast_to(inside, real.speeds.shape)


def rmse(errors: np.ndarray) -> float:
    """Root mean square of ``errors`` (m/s); NaN when there are none."""
    errors = np.asarray(errors, dtype=float)
    return float(np.sqrt(np.mean(np.square(errors)))) if errors.size else float("nan")
