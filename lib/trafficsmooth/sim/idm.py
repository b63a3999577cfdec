"""The Intelligent Driver Model (IDM) of the human drivers, and its string stability.

Acceleration of a follower at speed ``v`` (m/s), space gap ``s`` (m) behind a leader at ``v_lead``::

    s*(v, dv) = s0 + max(0, v T + v (v - v_lead) / (2 sqrt(a b)))
    dv/dt     = a (1 - (v / v0)^delta - (s* / s)^2)

Three named parameter sets, :data:`IDM_SETS` (select with :func:`idm_params`):

==========  =====  =====  ===  =====  ====  ====================================================================
name        a      b      δ    v0     T     string-unstable below (linear criterion)
==========  =====  =====  ===  =====  ====  ====================================================================
authors     1.3    2.0    4    45     1.0   27.1 m/s (the authors' public code, 2021 and from May 2023)
paper18     1.3    1.3343 4    45     1.0   18.0 m/s (the paper's claim, §II-D)
itsc        1.3    2.0    4    35     1.24  20.0 m/s (the authors' public code, its ITSC commit of May 2023)
==========  =====  =====  ===  =====  ====  ====================================================================

``s0`` = 2 m for all. The paper says its IDM is unstable below 18 m/s; the authors' set is not (its
boundary is 27.1 m/s), so ``paper18`` lowers the comfortable deceleration b to put the boundary at 18 m/s,
keeping v0 = 45 m/s above the fastest drive's 36 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class IDMParams:
    """IDM parameters. Units: m/s^2 (a, b), m/s (v0), s (T), m (s0)."""

    a: float = 1.3
    b: float = 2.0
    delta: float = 4.0
    s0: float = 2.0
    v0: float = 45.0
    T: float = 1.0


IDM_SETS: dict[str, IDMParams] = {
    "authors": IDMParams(),
    "paper18": IDMParams(b=1.3343),
    "itsc": IDMParams(v0=35.0, T=1.24),
}
DEFAULT_IDM = "authors"


def idm_params(name: str | IDMParams = DEFAULT_IDM) -> IDMParams:
    """The named parameter set (a key of :data:`IDM_SETS`), or ``name`` itself if already parameters."""
    if isinstance(name, IDMParams):
        return name
    try:
        return IDM_SETS[name]
    except KeyError:
        raise ValueError(f"unknown IDM parameter set {name!r}; choose one of {sorted(IDM_SETS)}") from None


def free_road_term(v, p: IDMParams):
    """The IDM's free-road term ``(v / v0) ** delta`` (dimensionless) for an array of speeds (m/s).

    The simulator and the fused kernel of :mod:`trafficsmooth.rl.fast` both take it from here, so both use
    the same ``pow``.
    """
    return (v / p.v0) ** p.delta


def idm_accel(v, v_lead, gap, p: IDMParams):
    """IDM acceleration (m/s^2) for arrays of speeds (m/s) and space gaps (m), broadcast together.

    The one definition of the formula above: :meth:`trafficsmooth.sim.simulator.Simulator.step` calls it,
    and the numba kernel's copy (:func:`trafficsmooth.rl.fast.idm_accel`) repeats its operations in this
    order, ``a - a ((v / v0)^delta + (s* / s)^2)``, so that both agree bit for bit (tests/test_idm.py).
    """
    v = np.asarray(v, dtype=float)
    s_star = np.maximum(v * p.T + v * (v - v_lead) * (0.5 / np.sqrt(p.a * p.b)), 0.0)
    s_star = (s_star + p.s0) / gap
    return p.a - p.a * (free_road_term(v, p) + s_star * s_star)


def equilibrium_gap(v, p: IDMParams):
    """Space gap (m) at which an IDM follower at constant speed ``v`` (m/s) behind a leader at ``v`` has no
    acceleration: ``(s0 + v T) / sqrt(1 - (v / v0)^delta)``."""
    v = np.asarray(v, dtype=float)
    return (p.s0 + v * p.T) / np.sqrt(1.0 - (v / p.v0) ** p.delta)


def partial_derivatives(v, p: IDMParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Partial derivatives of the IDM at equilibrium speed ``v``: (f_s, f_dv, f_v).

    ``f(s, dv, v)`` with ``dv = v_lead - v`` (so f_dv > 0); evaluated analytically at s = s_e(v), dv = 0.
    """
    v = np.asarray(v, dtype=float)
    s_e = equilibrium_gap(v, p)
    s_star = p.s0 + v * p.T
    f_s = 2.0 * p.a * s_star**2 / s_e**3
    # d s*/d(dv) with dv = v_lead - v: s* contains -v * dv / (2 sqrt(ab))
    f_dv = 2.0 * p.a * (s_star / s_e**2) * v / (2.0 * np.sqrt(p.a * p.b))
    f_v = -p.a * (p.delta * v ** (p.delta - 1) / p.v0**p.delta + 2.0 * s_star * p.T / s_e**2)
    return f_s, f_dv, f_v


def string_stability(v, p: IDMParams):
    """Linear string-stability criterion ``f_v^2 - 2 f_v f_dv - 2 f_s`` (Wilson & Ward 2011) at speed ``v``.

    Positive means string-stable at that equilibrium speed, negative unstable.
    """
    f_s, f_dv, f_v = partial_derivatives(v, p)
    return f_v**2 - 2.0 * f_v * f_dv - 2.0 * f_s


def instability_boundary(p: IDMParams, v_max: float | None = None) -> float:
    """Speed (m/s) below which the IDM ``p`` is string-unstable: root of :func:`string_stability`.

    Found by bisection between 0.1 m/s (unstable for these sets) and ``v_max`` (default 0.99 v0).
    """
    lo, hi = 0.1, (0.99 * p.v0 if v_max is None else v_max)
    if string_stability(lo, p) >= 0:
        return 0.0
    if string_stability(hi, p) < 0:
        return hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if string_stability(mid, p) < 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
