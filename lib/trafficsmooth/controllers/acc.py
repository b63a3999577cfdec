"""Adaptive cruise control (ACC) as sold, as an AV controller: a set speed and a time-gap setting.

The model is the ACC of Xiao, Wang and van Arem, "Realistic car-following models for microscopic simulation of
adaptive and cooperative adaptive cruise control vehicles", Transportation Research Record 2623 (2017) 1-9,
built on the controller that Milanés and Shladover identified on production cars ("Modeling cooperative and
autonomous adaptive cruise control dynamic responses using experimental data", Transportation Research Part C
48 (2014) 285-300). It is also the model behind Eclipse SUMO's ``carFollowModel="ACC"`` (``MSCFModel_ACC``),
whose default gains are the same. With space gap s (m), speed v, leader speed v_l, Δv = v_l - v, set speed
v_set and time gap t_h::

    speed control  a_sc = k_1 (v_set - v)                                        k_1 = 0.4 s^-1
    gap control    e = s - t_h v
                   a_gc = k_3 Δv + k_2 e     if |e| < 0.2 m and |Δv| < 0.1 m/s     k_2 = 0.23 s^-2, k_3 = 0.07 s^-1
                          0.23 Δv + 0.8 e    elif e < 0   (collision avoidance)
                          0.8 Δv + 0.04 e    otherwise    (gap closing)
    mode           speed control while s > 120 m, gap control while s < 100 m, and in between the mode of
                   the previous step (hysteresis; a run starts in gap control below 120 m).

Two conventions of this implementation, which the sources leave open: in gap control the command is
``min(a_gc, a_sc)``, so that the car never accelerates past its set speed (as every ACC sold behaves; the
pure gap law would follow a faster leader past it); and the gap-regulation band tests the speed difference to
the leader, Δv (SUMO's code tests the deviation from the set speed there). The command is clipped to the
car's limits, the AV's [-3, 1.5] m/s^2 of the paper (:data:`trafficsmooth.sim.safety.AV_MAX_DECEL`,
``AV_MAX_ACCEL``), and then passes through the same AV wrappers as every controller (gap closing at h_max, the
TTC failsafe, the safe-speed bound).

Gap settings: :data:`TIME_GAP_SETTINGS` (s), three as on the production cars of Milanés and Shladover
(2014), the shortest of which (1.1 s) is the one they and Xiao et al. (2017) simulate. Set speeds are bounded
by :data:`MAX_SET_SPEED`, 35.76 m/s (80 mph), the cap of the authors' ACC-wrapped RL vehicle.

String stability (linear criterion f_v^2 - 2 f_v f_Δv - 2 f_s >= 0 of Wilson and Ward 2011, the one used for
IDM in :func:`trafficsmooth.sim.idm.string_stability`): a law a = k_Δv Δv + k_e (s - t_h v) has f_s = k_e,
f_v = -k_e t_h, f_Δv = k_Δv, so the criterion is k_e^2 t_h^2 + 2 k_e k_Δv t_h - 2 k_e, the same at every
speed, and the law is string-stable iff t_h >= (sqrt(k_Δv^2 + 2 k_e) - k_Δv) / k_e
(:func:`acc_stability_boundary`): 2.66 s for gap regulation, 1.21 s for gap closing, 1.32 s for collision
avoidance. At the shortest setting (1.1 s) every law is string-unstable, as Milanés and Shladover found
for the production ACC.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..sim.safety import AV_MAX_ACCEL, AV_MAX_DECEL
from ..sim.simulator import Simulator
from .base import Controller, register
from .planner import OBSERVATION_OFFSETS, make_planner

TIME_GAP_SETTINGS = (1.1, 1.6, 2.2)
"""The ACC's gap settings, time gaps t_h (s), shortest first."""
MAX_SET_SPEED = 35.76
"""Highest set speed (m/s): 80 mph."""
SPEED_LIMIT = 35.0
"""The set speed of ``set_speed="limit"`` (m/s): the paper's upper bound on the AV's speed, "the speed limit"
at which the gap-closing wrapper drives in the absence of a leader (§III-B)."""


@dataclass(frozen=True)
class ACCParams:
    """Gains (s^-1 on speeds, s^-2 on gaps), mode thresholds (m) and regulation band of the ACC (module
    docstring); Xiao et al. (2017) by default."""

    speed_gain: float = 0.4
    """k_1 (s^-1): speed control toward the set speed."""
    regulation_speed_gain: float = 0.07
    """k_3 (s^-1): gap regulation, on Δv."""
    regulation_gap_gain: float = 0.23
    """k_2 (s^-2): gap regulation, on the gap error e."""
    avoidance_speed_gain: float = 0.23
    """Collision avoidance (e < 0), on Δv (s^-1)."""
    avoidance_gap_gain: float = 0.8
    """Collision avoidance, on e (s^-2)."""
    closing_speed_gain: float = 0.8
    """Gap closing (e > 0 outside the regulation band), on Δv (s^-1)."""
    closing_gap_gain: float = 0.04
    """Gap closing, on e (s^-2)."""
    speed_mode_above: float = 120.0
    """Speed control while the gap exceeds this (m)."""
    gap_mode_below: float = 100.0
    """Gap control while the gap is below this (m)."""
    regulation_gap_band: float = 0.2
    """|e| below which gap regulation applies (m)."""
    regulation_speed_band: float = 0.1
    """|Δv| below which gap regulation applies (m/s)."""

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"ACC parameter {f.name} must be a positive finite number, got {value!r}")
        if not self.gap_mode_below < self.speed_mode_above:
            raise ValueError(f"ACC parameters: gap_mode_below ({self.gap_mode_below} m) must be below "
                             f"speed_mode_above ({self.speed_mode_above} m)")


ACC_PARAMS = ACCParams()


def check_set_speed(set_speed, name: str = "set_speed") -> np.ndarray:
    """``set_speed`` (m/s) as an array, ValueError naming ``name`` unless every value is in [0, MAX_SET_SPEED]."""
    s = np.asarray(set_speed, dtype=float)
    if not np.all(np.isfinite(s) & (s >= 0.0) & (s <= MAX_SET_SPEED)):
        raise ValueError(f"{name} must lie in [0, {MAX_SET_SPEED}] m/s (the ACC's set speeds), got "
                         f"{s if s.ndim == 0 else s[~((s >= 0) & (s <= MAX_SET_SPEED))][:3]}")
    return s


def check_time_gap(time_gap, name: str = "time_gap") -> np.ndarray:
    """``time_gap`` (s) as an array, ValueError naming ``name`` unless every value is one of the gap settings."""
    t = np.asarray(time_gap, dtype=float)
    if not np.all(np.isin(t, TIME_GAP_SETTINGS)):
        raise ValueError(f"{name} must be one of the ACC's gap settings {TIME_GAP_SETTINGS} s, got {time_gap!r}")
    return t


def gap_control_accel(v, v_lead, gap, time_gap, p: ACCParams = ACC_PARAMS) -> np.ndarray:
    """a_gc (m/s^2): gap regulation, collision avoidance or gap closing by the gap error and Δv (module docstring)."""
    e = gap - time_gap * v
    dv = v_lead - v
    regulating = (np.abs(e) < p.regulation_gap_band) & (np.abs(dv) < p.regulation_speed_band)
    return np.select([regulating, e < 0.0],
                     [p.regulation_speed_gain * dv + p.regulation_gap_gain * e,
                      p.avoidance_speed_gain * dv + p.avoidance_gap_gain * e],
                     default=p.closing_speed_gain * dv + p.closing_gap_gain * e)


def acc_accel(v, v_lead, gap, set_speed, time_gap, gap_mode, p: ACCParams = ACC_PARAMS
              ) -> tuple[np.ndarray, np.ndarray]:
    """One ACC step for (n,) AVs: the commanded acceleration (m/s^2, clipped to the car's limits) and the mode
    after it (True: gap control), from speed v, leader speed, space gap (m), set speed (m/s), time gap (s) and
    the previous step's mode ``gap_mode`` (bool, (n,))."""
    v, v_lead, gap, set_speed, time_gap, gap_mode = np.broadcast_arrays(
        *(np.asarray(z, dtype=float) for z in (v, v_lead, gap, set_speed, time_gap)), np.asarray(gap_mode, dtype=bool))
    mode = np.where(gap > p.speed_mode_above, False, np.where(gap < p.gap_mode_below, True, gap_mode))
    a_speed = p.speed_gain * (set_speed - v)
    a = np.where(mode, np.minimum(gap_control_accel(v, v_lead, gap, time_gap, p), a_speed), a_speed)
    return np.clip(a, AV_MAX_DECEL, AV_MAX_ACCEL), mode


def linear_law_stability(time_gap, speed_gain: float, gap_gain: float):
    """Linear string-stability criterion (s^-2) of a = speed_gain Δv + gap_gain (s - t_h v) at time gap
    ``time_gap`` (s): positive string-stable, negative unstable (module docstring)."""
    t = np.asarray(time_gap, dtype=float)
    return gap_gain ** 2 * t ** 2 + 2.0 * gap_gain * speed_gain * t - 2.0 * gap_gain


def acc_stability_boundary(speed_gain: float, gap_gain: float) -> float:
    """The time gap (s) at and above which the linear law of :func:`linear_law_stability` is string-stable."""
    return (math.sqrt(speed_gain ** 2 + 2.0 * gap_gain) - speed_gain) / gap_gain


def acc_laws(p: ACCParams = ACC_PARAMS) -> dict[str, tuple[float, float]]:
    """The ACC's three gap-control laws as {name: (gain on Δv s^-1, gain on e s^-2)}."""
    return {"gap regulation": (p.regulation_speed_gain, p.regulation_gap_gain),
            "gap closing": (p.closing_speed_gain, p.closing_gap_gain),
            "collision avoidance": (p.avoidance_speed_gain, p.avoidance_gap_gain)}


@register("acc")
class ACCController(Controller):
    """The ACC on every AV with one set speed and one gap setting (module docstring), with the paper's gap
    closing: the "ACC cars as sold" baseline.

    Args:
        set_speed: "limit" (:data:`SPEED_LIMIT`), "planner" (the speed planner's target at each AV, which needs
            the drive) or a speed in [0, :data:`MAX_SET_SPEED`] m/s.
        time_gap: one of :data:`TIME_GAP_SETTINGS` (s).
        data_root: I-24 data folder, where the planner reads the drive's INRIX speeds.
        params: the ACC's gains and thresholds.
    """

    def __init__(self, set_speed: str | float = "limit", time_gap: float = TIME_GAP_SETTINGS[0],
                 data_root: str | None = None, params: ACCParams = ACC_PARAMS):
        super().__init__()
        if isinstance(set_speed, str):
            if set_speed not in ("limit", "planner"):
                raise ValueError(f"set_speed must be 'limit', 'planner' or a speed in m/s, got {set_speed!r}")
        else:
            check_set_speed(set_speed)
        check_time_gap(time_gap)
        self.set_speed, self.time_gap, self.data_root, self.params = set_speed, float(time_gap), data_root, params

    def reset(self, sim: Simulator, drive=None) -> None:
        self.planner = None
        if self.set_speed == "planner":
            if drive is None:
                raise ValueError("the ACC with the planner's set speed needs the drive; pass set_speed in m/s")
            self.planner = make_planner(drive, True, self.data_root)
        gap = sim.av_view()[2]
        self.gap_mode = gap < self.params.speed_mode_above

    def set_speeds(self, sim: Simulator, x: np.ndarray) -> np.ndarray:
        """The set speed (m/s) of each AV at positions ``x`` (m), within [0, MAX_SET_SPEED]."""
        if self.planner is None:
            speed = SPEED_LIMIT if self.set_speed == "limit" else float(self.set_speed)
            return np.full(len(x), speed)
        target = self.planner.targets(np.full(len(x), sim.k * sim.dt), x, OBSERVATION_OFFSETS[:1])[:, 0]
        return np.clip(target, 0.0, MAX_SET_SPEED)

    def act(self, sim: Simulator) -> np.ndarray:
        v, v_lead, gap, x = sim.av_view()
        a, self.gap_mode = acc_accel(v, v_lead, gap, self.set_speeds(sim, x), self.time_gap, self.gap_mode,
                                     self.params)
        return a
