"""A fused numba kernel for the training environment: the simulation steps of
:class:`trafficsmooth.rl.env.PlatoonBatch`.

:func:`substep` does, for every platoon, one simulation step and its bookkeeping in one compiled call: the
IDM of the humans, the safe-speed bound of every follower, the AV wrappers, the ballistic update, the
trajectory leader's next row, the fuel rate of every follower, the four reward terms, the cumulative miles
and gallons and the AV's speed. ``PlatoonBatch`` calls it ``action_repeat`` times per action. It repeats
the numpy reference path (:meth:`trafficsmooth.sim.simulator.Simulator.step`,
:func:`trafficsmooth.rl.reward.reward_terms`, :meth:`trafficsmooth.sim.fuel.FuelModel.gallons_per_hour`) operation
by operation, in the same order, and sums
means in numpy's pairwise order, so both paths agree bit for bit.

The one operation left to numpy is the IDM free-road term ``(v / v0) ** delta``
(:func:`trafficsmooth.sim.idm.free_road_term`), passed in as an array: numpy's ``pow`` on arrays may be a SIMD
routine (SVML on AVX-512 machines) that differs from the C library's ``pow`` in the last bit, and only
numpy itself reproduces it.

It covers the training case only: every row holds the same platoon with no empty slot (no lane changes),
one AV per row, whose commanded acceleration is ``cmd[row]``. ``PlatoonBatch`` uses the numpy path when
numba is missing or ``TRAFFICSMOOTH_FAST=0`` is set (see :func:`enabled`).
"""

from __future__ import annotations

import os

import numpy as np

from ..sim.fuel import METERS_PER_MILE, SECONDS_PER_HOUR, FuelModel
from ..sim.idm import IDMParams
from ..sim.safety import (
    AV_MAX_ACCEL,
    AV_MAX_DECEL,
    AV_MAX_SPEED,
    GAP_CLOSING_MIN,
    GAP_CLOSING_TIME,
    HARD_MIN_GAP,
    MIN_SAFE_GAP,
    SAFE_DECEL,
    TTC_SPEED_FACTOR,
    TTC_SPEED_MARGIN,
    TTC_THRESHOLD,
)
from ..sim.simulator import AV, VEHICLE_LENGTH

try:
    import numba
except ImportError:  # pragma: no cover - numba is in environment.lock
    numba = None  # type: ignore[assignment]  # no numba: the numpy reference path runs

FAST_ENV_VAR = "TRAFFICSMOOTH_FAST"
"""Set to 0 to force the numpy reference path of the training environment."""
PAIRWISE_BLOCK = 8
"""Unrolling of numpy's pairwise summation (``pairwise_sum`` in numpy's ``loops_utils.h``)."""
PAIRWISE_MAX = 128
"""Longest run numpy sums without splitting (``PW_BLOCKSIZE``); the kernel supports rows up to this."""
TERM_NAMES = ("energy", "accel", "gap_band", "time_gap")
"""The reward terms, in the order of the rows of :func:`substep`'s ``terms`` output."""

# Physical constants reach the kernel as an array argument, not as globals: numba's cache would keep a
# global's compiled value after it changed in safety.py, sim.py or fuel.py. Indices into that array:
(C_LENGTH, C_MAX_DECEL, C_MAX_ACCEL, C_MAX_SPEED, C_TTC, C_TTC_FACTOR, C_TTC_MARGIN, C_CLOSE_MIN, C_CLOSE_TIME,
 C_SAFE_DECEL, C_MIN_SAFE_GAP, C_HARD_MIN_GAP, C_MILE, C_HOUR, C_HUMAN_SAFE_SPEED, C_FAILSAFE_DECEL,
 C_FOLLOWER_MIN_ACCEL, C_FOLLOWER_MAX_ACCEL) = range(18)
# C_HUMAN_SAFE_SPEED is the simulator's human_safe_speed setting, 1.0 (on, the default) or 0.0 (off: pure IDM humans);
# C_FAILSAFE_DECEL the AV failsafe's braking (GapClosing.failsafe_decel); C_FOLLOWER_MIN_ACCEL and _MAX_ACCEL the
# simulator's human_accel bounds of every follower (-inf and +inf: none, the default)


def available() -> bool:
    """Whether numba could be imported."""
    return numba is not None


def enabled() -> bool:
    """Whether the training environment uses the kernel: numba present and ``TRAFFICSMOOTH_FAST`` not 0."""
    return available() and os.environ.get(FAST_ENV_VAR, "1").strip().lower() not in ("0", "false", "no", "off")


def _njit(func):
    """``numba.njit(cache=True)`` when numba is present, else the plain Python function."""
    return numba.njit(cache=True)(func) if numba is not None else func


def constants_array() -> np.ndarray:
    """The constants of safety.py, sim.py and fuel.py that the kernel uses, shape (18,), indexed by ``C_*``, with the
    simulator's defaults in its settings' entries: ``C_HUMAN_SAFE_SPEED`` 1.0 (the humans obey the safe-speed
    bound), ``C_FAILSAFE_DECEL`` the paper's -3 m/s^2, ``C_FOLLOWER_MIN_ACCEL`` / ``_MAX_ACCEL`` -inf / +inf (no
    bound)."""
    return np.array([VEHICLE_LENGTH, AV_MAX_DECEL, AV_MAX_ACCEL, AV_MAX_SPEED, TTC_THRESHOLD, TTC_SPEED_FACTOR,
                     TTC_SPEED_MARGIN, GAP_CLOSING_MIN, GAP_CLOSING_TIME, SAFE_DECEL, MIN_SAFE_GAP, HARD_MIN_GAP,
                     METERS_PER_MILE, SECONDS_PER_HOUR, 1.0, AV_MAX_DECEL, -np.inf, np.inf])


def is_av_array(kinds) -> np.ndarray:
    """Whether each slot of the platoon ``kinds`` (n_slots,) is an AV, as the kernel's bool array."""
    return np.asarray(kinds) == AV


def idm_array(p: IDMParams) -> np.ndarray:
    """IDM parameters packed for the kernel: (a, T, 0.5 / sqrt(a b), s0), shape (4,)."""
    return np.array([p.a, p.T, 0.5 / np.sqrt(p.a * p.b), p.s0])


def fuel_array(m: FuelModel) -> np.ndarray:
    """Fuel coefficients packed for the kernel, shape (14,), in the order of :class:`FuelModel`'s fields."""
    return np.array([m.C0, m.C1, m.C2, m.C3, m.p0, m.p1, m.p2, m.q0, m.q1, m.z0, m.z1, m.beta0, m.vc,
                     m.gal_per_hour_per_gram_per_s])


@_njit
def pairwise_sum(buf, n):
    """Sum of ``buf[:n]`` (n <= PAIRWISE_MAX) in numpy's pairwise order, so it equals ``buf[:n].sum()``."""
    if n < PAIRWISE_BLOCK:
        res = 0.0
        for i in range(n):
            res += buf[i]
        return res
    r0, r1, r2, r3 = buf[0], buf[1], buf[2], buf[3]
    r4, r5, r6, r7 = buf[4], buf[5], buf[6], buf[7]
    i = PAIRWISE_BLOCK
    end = n - n % PAIRWISE_BLOCK
    while i < end:
        r0 += buf[i]
        r1 += buf[i + 1]
        r2 += buf[i + 2]
        r3 += buf[i + 3]
        r4 += buf[i + 4]
        r5 += buf[i + 5]
        r6 += buf[i + 6]
        r7 += buf[i + 7]
        i += PAIRWISE_BLOCK
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += buf[i]
        i += 1
    return res


@_njit
def idm_accel(v, v_lead, gap, free_road, idm):
    """Copy of :func:`trafficsmooth.sim.idm.idm_accel` (the reference, which ``Simulator.step`` calls) for one
    follower (m/s^2), in its operation order, given the free-road term ``(v / v0) ** delta``. Checked against
    it by tests/test_idm.py::test_kernel_idm_agrees_with_the_reference."""
    s_star = v * idm[1] + v * (v - v_lead) * idm[2]
    if s_star < 0.0:
        s_star = 0.0
    s_star += idm[3]
    s_star /= gap
    acc = free_road + s_star * s_star
    return idm[0] - idm[0] * acc


@_njit
def safe_speed(gap, v, v_lead, dt, c):
    """Copy of :func:`trafficsmooth.sim.safety.safe_speed` (the reference) for one follower (m/s); ``c`` from
    :func:`constants_array`. Checked by tests/test_idm.py::test_kernel_safe_speed_agrees_with_the_reference."""
    bdt = c[C_SAFE_DECEL] * dt
    room = max(gap - c[C_MIN_SAFE_GAP], 0.0)
    stopping = np.sqrt(bdt * bdt + v_lead * v_lead + 2.0 * c[C_SAFE_DECEL] * room) - bdt
    crossing = 2.0 * (gap - c[C_HARD_MIN_GAP]) / dt - v
    return min(stopping, crossing)


@_njit
def failsafe_threshold(v, v_lead, c):
    """h_min (m): copy of :func:`trafficsmooth.sim.safety.failsafe_threshold` (the reference). Checked by
    tests/test_idm.py::test_kernel_gap_rules_agree_with_the_reference."""
    return c[C_TTC] * (v * c[C_TTC_FACTOR] + c[C_TTC_MARGIN] - v_lead)


@_njit
def gap_closing_threshold(v, c):
    """h_max (m): copy of :func:`trafficsmooth.sim.safety.gap_closing_threshold` (the reference), g and τ
    from ``c``. Checked by tests/test_idm.py::test_kernel_gap_rules_agree_with_the_reference."""
    return max(c[C_CLOSE_MIN], c[C_CLOSE_TIME] * v)


@_njit
def av_wrapped_accel(a_cmd, v, v_lead, gap, gap_closing_accel, c):
    """Copy of :func:`trafficsmooth.sim.safety.av_wrapped_accel` (the reference) for one AV (m/s^2). Checked
    by tests/test_idm.py::test_kernel_av_wrapper_agrees_with_the_reference."""
    a = min(max(a_cmd, c[C_MAX_DECEL]), c[C_MAX_ACCEL])
    if gap >= gap_closing_threshold(v, c):
        a = gap_closing_accel
    if gap <= failsafe_threshold(v, v_lead, c):
        a = c[C_FAILSAFE_DECEL]
    return a


@_njit
def gallons_per_hour(v, a, fuel):
    """:meth:`trafficsmooth.sim.fuel.FuelModel.gallons_per_hour` at grade 0 for one vehicle (gal/h)."""
    a_pos = max(a, 0.0)
    fc = (fuel[0] + v * (fuel[1] + v * (fuel[2] + v * fuel[3]))
          + a * (fuel[4] + v * (fuel[5] + v * fuel[6]))
          + a_pos * a_pos * (fuel[7] + fuel[8] * v)
          + 0.0 * (fuel[9] + fuel[10] * v))
    floor = fuel[11] if v <= fuel[12] else 0.0
    return max(fc, floor) * fuel[13]


@_njit
def substep(x, v, a, is_av, leader_x, leader_v, leader_accel, k, dt, cmd, free_road, idm, gap_closing_accel,
            fuel, weights, c, n_rep, j_rep, env_of_row, terms, cum_miles, cum_gallons, speeds, energy, v_new_buf):
    """Advance every platoon one simulation step of ``dt`` (s), the ``j_rep``-th of ``n_rep`` under one action.

    State (updated in place), rows in simulator order: ``x`` positions (m), ``v`` speeds (m/s), ``a``
    accelerations of the last step (m/s^2), each (n_rows, n_slots), slot 0 the trajectory leader.
    ``is_av`` (n_slots,) whether each slot is the AV (:func:`is_av_array`; shared by all rows: exactly one
    AV, no empty slot).
    ``leader_x``, ``leader_v``, ``leader_accel`` (n_rows, n_steps + 1) the leaders' schedules; the state is
    at step ``k``. ``cmd`` (n_rows,) the AVs' commanded accelerations (m/s^2). ``free_road`` (n_rows,
    n_slots - 1) the IDM term ``(v / v0) ** delta`` of every follower (:func:`trafficsmooth.sim.idm.free_road_term`).
    ``idm`` from :func:`idm_array`, ``fuel`` from :func:`fuel_array`, ``weights`` (c1, c2, c3, c4), ``c``
    from :func:`constants_array` (its ``C_HUMAN_SAFE_SPEED`` entry the simulator's ``human_safe_speed``, its
    ``C_FAILSAFE_DECEL`` the gap closing's ``failsafe_decel``, its ``C_FOLLOWER_*_ACCEL`` the ``human_accel`` bounds).

    Outputs, indexed by environment (``env_of_row`` (n_rows,) maps simulator rows to environments):
    ``terms`` (4, n_envs) reward terms (each step adds its term / ``n_rep``), ``cum_miles`` and
    ``cum_gallons`` (n_envs,) platoon-mean miles and gallons (accumulated), ``speeds[:, j_rep]`` (n_envs,)
    the AV's speed after the step (m/s). ``energy`` and ``v_new_buf`` (n_slots - 1,) are scratch space.
    """
    n_rows, n_slots = x.shape
    n_f = n_slots - 1
    half_dt = 0.5 * dt
    av = 1
    for j in range(1, n_slots):
        if is_av[j]:
            av = j
    for r in range(n_rows):
        # reward inputs: the AV's state before the step
        v_av, v_lead_av = v[r, av], v[r, av - 1]
        gap_av = x[r, av - 1] - x[r, av] - c[C_LENGTH]
        x_ahead, v_ahead = x[r, 0], v[r, 0]  # the state of the vehicle ahead before the step
        for j in range(1, n_slots):
            xj, vj = x[r, j], v[r, j]
            gap = x_ahead - xj - c[C_LENGTH]
            v_cap = safe_speed(gap, vj, v_ahead, dt, c)
            if is_av[j]:
                acc = av_wrapped_accel(cmd[r], vj, v_ahead, gap, gap_closing_accel, c)
                v_cap = min(v_cap, c[C_MAX_SPEED])
            else:
                acc = idm_accel(vj, v_ahead, gap, free_road[r, j - 1], idm)
                if c[C_HUMAN_SAFE_SPEED] == 0.0:  # human_safe_speed off: pure IDM
                    v_cap = np.inf
            v_new = vj + acc * dt
            v_new = min(v_new, v_cap)
            # the followers' acceleration bounds (np.clip's max-then-min; with -inf / +inf the value is unchanged)
            v_new = min(max(v_new, vj + c[C_FOLLOWER_MIN_ACCEL] * dt), vj + c[C_FOLLOWER_MAX_ACCEL] * dt)
            v_new = max(v_new, 0.0)
            a_new = (v_new - vj) / dt
            a[r, j] = a_new
            x[r, j] = xj + (vj + v_new) * half_dt
            v[r, j] = v_new
            x_ahead, v_ahead = xj, vj
            energy[j - 1] = gallons_per_hour(v_new, a_new, fuel)
            v_new_buf[j - 1] = v_new
        x[r, 0] = leader_x[r, k + 1]
        v[r, 0] = leader_v[r, k + 1]
        a[r, 0] = leader_accel[r, k]
        e = env_of_row[r]
        energy_mean = pairwise_sum(energy, n_f) / n_f
        a_out = a[r, av]
        out_of_band = gap_av < failsafe_threshold(v_av, v_lead_av, c) or gap_av > gap_closing_threshold(v_av, c)
        time_gap = gap_av / max(v_av, 1.0) if (gap_av > 10.0 and v_av > 1.0) else 0.0
        terms[0, e] += weights[0] * energy_mean / n_rep
        terms[1, e] += weights[1] * (a_out * a_out) / n_rep
        terms[2, e] += weights[2] * (1.0 if out_of_band else 0.0) / n_rep
        terms[3, e] += weights[3] * time_gap / n_rep
        cum_miles[e] += pairwise_sum(v_new_buf, n_f) / n_f * dt / c[C_MILE]
        cum_gallons[e] += energy_mean * dt / c[C_HOUR]
        speeds[e, j_rep] = v[r, av]


def acc_params_array(p) -> np.ndarray:
    """The ACC's parameters (:class:`trafficsmooth.controllers.acc.ACCParams`) packed for :func:`acc_accel`, shape
    (11,), in the order of its fields, then the car's limits [AV_MAX_DECEL, AV_MAX_ACCEL] (13,)."""
    return np.array([p.speed_gain, p.regulation_speed_gain, p.regulation_gap_gain, p.avoidance_speed_gain,
                     p.avoidance_gap_gain, p.closing_speed_gain, p.closing_gap_gain, p.speed_mode_above,
                     p.gap_mode_below, p.regulation_gap_band, p.regulation_speed_band, AV_MAX_DECEL, AV_MAX_ACCEL])


@_njit
def acc_accel(v, v_lead, gap, set_speed, time_gap, gap_mode, p, out):
    """Copy of :func:`trafficsmooth.controllers.acc.acc_accel` (the reference) for (n,) AVs, one scalar loop: writes
    the commanded accelerations (m/s^2) into ``out`` and the new modes into ``gap_mode`` (bool, in place).
    ``time_gap`` (n,) s, ``p`` :func:`acc_params_array`. Same operations in the same order as the reference, so
    the same floats (checked by tests/test_acc_action.py)."""
    for i in range(v.shape[0]):
        g = gap[i]
        if g > p[7]:
            mode = False
        elif g < p[8]:
            mode = True
        else:
            mode = gap_mode[i]
        a_speed = p[0] * (set_speed[i] - v[i])
        a = a_speed
        if mode:
            e = g - time_gap[i] * v[i]
            dv = v_lead[i] - v[i]
            if abs(e) < p[9] and abs(dv) < p[10]:
                a_gc = p[1] * dv + p[2] * e
            elif e < 0.0:
                a_gc = p[3] * dv + p[4] * e
            else:
                a_gc = p[5] * dv + p[6] * e
            a = min(a_gc, a_speed)
        out[i] = min(max(a, p[11]), p[12])
        gap_mode[i] = mode
