"""A policy that drives through adaptive cruise control: its action sets the ACC's set speed (the paper's future
work, §V), and the ACC (:mod:`trafficsmooth.controllers.acc`) turns it into an acceleration at every 0.1 s step.

Action types (:data:`ACTION_TYPES`), a training setting (``action``) recorded in every sidecar:

* ``accel`` - the paper's: the action is the AV's acceleration (m/s^2), held for ``action_repeat`` steps.
* ``acc_set_speed`` - the action u in [-1, 1] (continuous) sets the ACC's set speed to
  ``clip(v + span u, 0, MAX_SET_SPEED)`` (``span``: the setting ``acc_set_speed_span``, :data:`SET_SPEED_SPAN` =
  5 m/s by default) where v is the AV's speed when it decides, so that u = 0 means
  "hold the current speed" (what a driver's resume button does) and PPO's first, untrained actions sit near the
  traffic's speed. The set speed is held for ``action_repeat`` steps (1 s); the gap setting is ``acc_time_gap``.
* ``acc_set_speed_planner`` - as ``acc_set_speed``, but around the speed planner's target at the AV (the first
  planner entry of the observation, unscaled): set speed = ``clip(target + span u, 0, MAX_SET_SPEED)``.
  u = 0 means "drive at the planner's speed", which the set-speed action around v cannot say (there u = 0 leaves
  the ACC's gap law in charge at the AV's own speed, and a set speed near it never takes over from the gap law);
  the ACC's gap law still keeps the gap, so the policy only has to learn the deviations from the plan. Without
  the planner (``speed_planner=False``) the target is its constant 33 m/s.
* ``acc_set_speed_gap`` - two actions (u_speed, u_gap), each in [-1, 1]: the set speed from u_speed as
  ``acc_set_speed``, and the gap setting from u_gap by thirds of [-1, 1] (:func:`gap_setting`: below -1/3 the
  shortest of :data:`~trafficsmooth.controllers.acc.TIME_GAP_SETTINGS`, up to 1/3 the middle one, above it the
  longest), changeable at every decision (1 s), as the authors' ACC-wrapped vehicle had three gap settings. The
  action space is Box(-1, 1, (2,)); ``acc_time_gap`` is unused (the first decision precedes the first ACC step).
* ``acc_set_speed_planner_gap`` - both: the set speed from u_speed around the planner's target, as
  ``acc_set_speed_planner``, and the gap setting from u_gap, as ``acc_set_speed_gap``.

The reward is the paper's, unchanged: its acceleration term penalises the acceleration the AV applies (after
the ACC and the wrappers), which for the acceleration policy is its action and here the ACC's response. The
AV wrappers (gap closing, TTC failsafe, safe speed) remain the last layer, as for every controller.

:class:`ACCActuator` is the one place that maps actions to set speeds (and gap settings) and runs the ACC: the
training environments (:class:`trafficsmooth.rl.env.PlatoonBatch`, both its numpy and numba paths, which take
the ACC's accelerations as the AV's command, and :class:`trafficsmooth.rl.multiagent.MultiAgentPlatoonBatch`)
and the evaluation controllers (:class:`trafficsmooth.rl.policy.BasePolicyController`) all use it.
"""

from __future__ import annotations

import numpy as np

from ..controllers.acc import ACC_PARAMS, MAX_SET_SPEED, TIME_GAP_SETTINGS, ACCParams, acc_accel, check_time_gap
from . import fast as fast_kernel

ACTION_TYPES = ("accel", "acc_set_speed", "acc_set_speed_planner", "acc_set_speed_gap", "acc_set_speed_planner_gap")
"""What a policy's action is (module docstring)."""
ACTION_DIMS = {"accel": 1, "acc_set_speed": 1, "acc_set_speed_planner": 1, "acc_set_speed_gap": 2,
               "acc_set_speed_planner_gap": 2}
"""Entries of one AV's action under each action type."""
SET_SPEED_SPAN = 5.0
"""Set-speed change (m/s) from the base speed (the AV's own, or the planner's target) at u = -1 and +1: the
default of the setting ``acc_set_speed_span`` (and the span of every model whose sidecar names none)."""
GAP_THIRDS = (-1.0 / 3.0, 1.0 / 3.0)
"""Bounds of u_gap between the gap settings under ``acc_set_speed_gap`` (:func:`gap_setting`)."""


def check_span(span: float, name: str = "acc_set_speed_span") -> float:
    """``span`` (m/s) as a float, or ValueError naming ``name``: the set-speed span must be in (0, MAX_SET_SPEED]."""
    value = float(span)
    if not 0.0 < value <= MAX_SET_SPEED:  # also refuses NaN
        raise ValueError(f"{name} must be in (0, {MAX_SET_SPEED}] m/s (the set speed's change at u = +-1), "
                         f"got {span!r}")
    return value


def check_action_type(action: str) -> str:
    if action not in ACTION_TYPES:
        raise ValueError(f"action must be one of {ACTION_TYPES}, got {action!r}")
    return action


def around_planner(action: str) -> bool:
    """Whether the set speed of ``action`` is set around the speed planner's target (else around the AV's speed)."""
    return check_action_type(action) in ("acc_set_speed_planner", "acc_set_speed_planner_gap")


def chooses_gap(action: str) -> bool:
    """Whether ``action`` chooses the ACC's gap setting too (a second action entry, u_gap)."""
    return action_dim(action) == 2


def action_dim(action: str) -> int:
    """Entries of one AV's action under ``action`` (:data:`ACTION_DIMS`)."""
    return ACTION_DIMS[check_action_type(action)]


def action_description(action: str) -> str:
    """What the actions of ``action`` are, in words (for error messages)."""
    if check_action_type(action) == "accel":
        return "accelerations in m/s^2"
    return "(set-speed, gap-setting) actions in [-1, 1]" if chooses_gap(action) else "set-speed actions in [-1, 1]"


def batch_actions(actions, n: int, action: str, row: str = "environment") -> np.ndarray:
    """``actions`` as floats shaped (n,) (one entry per AV) or (n, 2) (:func:`chooses_gap`), from anything of n
    times :func:`action_dim` values (SB3 gives (n, 1) and (n, 2)). ValueError where the count is wrong, or where
    an entry is NaN or infinite (it would reach the planner's index arithmetic and the reward), naming the first
    ``row`` (environment or agent) with one."""
    dim = action_dim(action)
    a = np.asarray(actions, dtype=float)
    if a.size != n * dim:
        raise ValueError(f"actions: {a.size} values (shape {a.shape}) for {n} {row}s under action={action!r}; "
                         f"expected {n * dim} ({dim} per {row})")
    a = a.reshape((n, dim) if dim > 1 else (n,))
    finite = np.isfinite(a).reshape(n, dim).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise ValueError(f"the action is not finite: {a[bad[0]]} for {row} {int(bad[0])} ({bad.size} of {n}); "
                         f"expected {action_description(action)}")
    return a


def gap_setting(u_gap) -> np.ndarray:
    """The gap setting (s) of each action u_gap (any shape): thirds of [-1, 1], u_gap < -1/3 the shortest of
    TIME_GAP_SETTINGS (1.1 s), -1/3 <= u_gap <= 1/3 the middle one (1.6 s), u_gap > 1/3 the longest (2.2 s); values
    outside [-1, 1] count as their end's third."""
    u = np.asarray(u_gap, dtype=float)
    short, middle, long = TIME_GAP_SETTINGS
    return np.where(u < GAP_THIRDS[0], short, np.where(u <= GAP_THIRDS[1], middle, long))


class ACCActuator:
    """Set speeds (and gap settings) from actions and the ACC's accelerations for ``n`` AVs (module docstring).

    Args:
        time_gap: the ACC's gap setting (s), one of :data:`trafficsmooth.controllers.acc.TIME_GAP_SETTINGS`
            (under ``acc_set_speed_gap``, the setting until the first decision).
        params: the ACC's gains and thresholds.
        action: the ACC action type (:data:`ACTION_TYPES` but ``accel``).
        span: the set speed's change (m/s) from its base at u = -1 and +1 (the setting ``acc_set_speed_span``).
        fast: run the ACC step in the numba kernel :func:`trafficsmooth.rl.fast.acc_accel` (the same floats as the
            numpy reference :func:`trafficsmooth.controllers.acc.acc_accel`, about 50 times faster on 100 AVs).
    """

    def __init__(self, time_gap: float, params: ACCParams = ACC_PARAMS, action: str = "acc_set_speed",
                 fast: bool = False, span: float = SET_SPEED_SPAN):
        check_time_gap(time_gap, "acc_time_gap")
        self.span = check_span(span)
        if check_action_type(action) == "accel":
            raise ValueError(f"ACCActuator: action must be an ACC action type {ACTION_TYPES[1:]}, got 'accel'")
        self.action = action
        self.params = params
        # the gap setting (s) in force: a float, or (n,) under acc_set_speed_gap once it has decided
        self.time_gap: float | np.ndarray = float(time_gap)
        self.set_speed = np.zeros(0)
        self.gap_mode = np.zeros(0, dtype=bool)
        self.fast = bool(fast) and fast_kernel.available()
        self._params = fast_kernel.acc_params_array(params)

    def reset(self, v: np.ndarray, gap: np.ndarray) -> None:
        """Start ``len(v)`` AVs: set speed = their speed (m/s), gap control where the gap (m) is below 120 m."""
        self.set_speed = np.asarray(v, dtype=float).copy()
        self.gap_mode = np.asarray(gap, dtype=float) < self.params.speed_mode_above

    def decide(self, actions: np.ndarray, v: np.ndarray, target: np.ndarray | None = None) -> np.ndarray:
        """New set speeds (m/s), (n,), from the actions and the AVs' speeds ``v`` (m/s, (n,)).

        ``actions``: u (n,) clipped to [-1, 1]; where the action chooses the gap (:func:`chooses_gap`) (n, 2),
        u_speed and u_gap, the latter setting :attr:`time_gap` to (n,) gap settings (:func:`gap_setting`).
        ``target``: the speed planner's target at each AV (m/s, (n,)), the base of the set speed around the planner
        (:func:`around_planner`, which needs it)."""
        a = np.asarray(actions, dtype=float)
        if chooses_gap(self.action):
            if a.ndim != 2 or a.shape[1] != 2:
                raise ValueError(f"{self.action}: actions must be (n, 2) (u_speed, u_gap), got shape {a.shape}")
            u, self.time_gap = a[:, 0], gap_setting(a[:, 1])
        else:
            u = a
        if around_planner(self.action):
            if target is None:
                raise ValueError(f"{self.action}: decide needs the planner's target at each AV (m/s)")
            base = np.asarray(target, dtype=float)
        else:
            base = np.asarray(v, dtype=float)
        self.set_speed = np.clip(base + self.span * np.clip(u, -1.0, 1.0), 0.0, MAX_SET_SPEED)
        return self.set_speed

    def accel(self, v: np.ndarray, v_lead: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """The ACC's commanded accelerations (m/s^2), (n,), toward the current set speeds; advances its mode."""
        if self.fast:
            n = len(v)
            out = np.empty(n)
            gap_mode = self.gap_mode.astype(bool)  # a copy: a snapshot of the episode may hold the old one
            time_gap = self.time_gap if isinstance(self.time_gap, np.ndarray) else np.full(n, self.time_gap)
            fast_kernel.acc_accel(np.asarray(v, dtype=float), np.asarray(v_lead, dtype=float),
                                  np.asarray(gap, dtype=float), np.asarray(self.set_speed, dtype=float),
                                  np.asarray(time_gap, dtype=float), gap_mode, self._params, out)
            self.gap_mode = gap_mode
            return out
        a, self.gap_mode = acc_accel(v, v_lead, gap, self.set_speed, self.time_gap, self.gap_mode, self.params)
        return a
