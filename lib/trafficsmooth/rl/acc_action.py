"""A policy that drives through adaptive cruise control: its action is the ACC's set speed (the paper's future
work, §V), and the ACC (:mod:`trafficsmooth.controllers.acc`) turns it into an acceleration at every 0.1 s step.

Action types (:data:`ACTION_TYPES`), a training setting (``action``) recorded in every sidecar:

* ``accel`` - the paper's: the action is the AV's acceleration (m/s^2), held for ``action_repeat`` steps.
* ``acc_set_speed`` - the action u in [-1, 1] (continuous) sets the ACC's set speed to
  ``clip(v + SET_SPEED_SPAN u, 0, MAX_SET_SPEED)`` where v is the AV's speed when it decides, so that u = 0 means
  "hold the current speed" (what a driver's resume button does) and PPO's first, untrained actions sit near the
  traffic's speed. The set speed is held for ``action_repeat`` steps (1 s); the gap setting is ``acc_time_gap``.

The reward is the paper's, unchanged: its acceleration term penalises the acceleration the AV applies (after
the ACC and the wrappers), which for the acceleration policy is its action and here the ACC's response. The
AV wrappers (gap closing, TTC failsafe, safe speed) remain the last layer, as for every controller.

:class:`ACCActuator` is the one place that maps actions to set speeds and runs the ACC: the training
environment (:class:`trafficsmooth.rl.env.PlatoonBatch`) and the evaluation controllers
(:class:`trafficsmooth.rl.policy.BasePolicyController`) both use it.
"""

from __future__ import annotations

import numpy as np

from ..controllers.acc import ACC_PARAMS, MAX_SET_SPEED, ACCParams, acc_accel, check_time_gap

ACTION_TYPES = ("accel", "acc_set_speed")
"""What a policy's action is (module docstring)."""
SET_SPEED_SPAN = 5.0
"""Set-speed change (m/s) from the AV's current speed at the action's extremes u = -1 and +1."""


def check_action_type(action: str) -> str:
    if action not in ACTION_TYPES:
        raise ValueError(f"action must be one of {ACTION_TYPES}, got {action!r}")
    return action


class ACCActuator:
    """Set speeds from actions and the ACC's accelerations for ``n`` AVs (module docstring).

    Args:
        time_gap: the ACC's gap setting (s), one of :data:`trafficsmooth.controllers.acc.TIME_GAP_SETTINGS`.
        params: the ACC's gains and thresholds.
    """

    def __init__(self, time_gap: float, params: ACCParams = ACC_PARAMS):
        check_time_gap(time_gap, "acc_time_gap")
        self.time_gap, self.params = float(time_gap), params
        self.set_speed = np.zeros(0)
        self.gap_mode = np.zeros(0, dtype=bool)

    def reset(self, v: np.ndarray, gap: np.ndarray) -> None:
        """Start ``len(v)`` AVs: set speed = their speed (m/s), gap control where the gap (m) is below 120 m."""
        self.set_speed = np.asarray(v, dtype=float).copy()
        self.gap_mode = np.asarray(gap, dtype=float) < self.params.speed_mode_above

    def decide(self, actions: np.ndarray, v: np.ndarray) -> np.ndarray:
        """New set speeds (m/s), (n,), from actions u (n,) clipped to [-1, 1] and the AVs' speeds ``v``."""
        u = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0)
        self.set_speed = np.clip(np.asarray(v, dtype=float) + SET_SPEED_SPAN * u, 0.0, MAX_SET_SPEED)
        return self.set_speed

    def accel(self, v: np.ndarray, v_lead: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """The ACC's commanded accelerations (m/s^2), (n,), toward the current set speeds; advances its mode."""
        a, self.gap_mode = acc_accel(v, v_lead, gap, self.set_speed, self.time_gap, self.gap_mode, self.params)
        return a
