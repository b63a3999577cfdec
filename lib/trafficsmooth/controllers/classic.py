"""Classical wave-dampening controllers of the ring experiment (Stern et al. 2018), as AV controllers.

Both controllers of Stern et al., "Dissipation of stop-and-go waves via control of autonomous vehicles:
Field experiments", Transportation Research Part C 89 (2018) 205-221, §3, with the published constants
(the same values as the Flow framework's implementations). Each turns the AV's state into a commanded
speed ``v_cmd``; the AV tracks it in one step, ``a = (v_cmd - v) / dt``, and that acceleration then goes
through the same AV wrappers as the RL policy's (clip to [-3, 1.5] m/s^2, gap closing at h_max, the TTC
failsafe, the safe-speed bound), so that every controller is evaluated under one set of rules.
Everything is batched over the AVs, (n_avs,) arrays in :meth:`trafficsmooth.sim.simulator.Simulator.av_view` order.

**FollowerStopper** (FS). With space gap Δx, AV speed v, leader speed v_l and Δv = v_l - v::

    Δx_k = Δx_k^0 + (min(Δv, 0))^2 / (2 d_k),  k = 1, 2, 3
    ṽ    = min(max(v_l, 0), U)
    v_cmd = 0                                       if Δx <= Δx_1
            ṽ (Δx - Δx_1) / (Δx_2 - Δx_1)           if Δx_1 < Δx <= Δx_2
            ṽ + (U - ṽ) (Δx - Δx_2) / (Δx_3 - Δx_2)  if Δx_2 < Δx <= Δx_3
            U                                       if Δx > Δx_3

with Δx^0 = (4.5, 5.25, 6.0) m and d = (1.5, 1.0, 0.5) m/s^2. In the ring U was set by hand; on the
highway this project sets U to the speed planner's target at the AV (the estimate the RL policy also
reads), or to a fixed speed when ``desired_speed`` is given.

**PI with saturation** (PI). U is the mean of the AV's own speed over the last 38 s, and::

    v_target = U + v_catch min(max((Δx - g_l) / (g_u - g_l), 0), 1)
    Δx_s     = max(2 Δv, 4)
    α        = min(max((Δx - Δx_s) / γ, 0), 1),      β = 1 - α / 2
    v_cmd    = β (α v_target + (1 - α) v_l) + (1 - β) v_cmd_previous

with g_l = 7 m, g_u = 30 m, v_catch = 1 m/s and γ = 2 m. The history starts with the AV's speed at the
start of the run and includes the warm-up (when the AVs drive as humans).
"""

from __future__ import annotations

import numpy as np

from ..sim.simulator import Simulator
from .base import Controller, register
from .planner import OBSERVATION_OFFSETS, make_planner

FS_GAP0 = (4.5, 5.25, 6.0)
"""Δx_k^0, the FollowerStopper's gap thresholds at zero closing speed (m)."""
FS_DECEL = (1.5, 1.0, 0.5)
"""d_k, the decelerations that widen the thresholds with the closing speed (m/s^2)."""
PI_WINDOW_S = 38.0
"""Window of the PI controller's own-speed average U (s)."""
PI_GAP_LOW = 7.0
"""g_l (m): below it the PI target gets no catch-up speed."""
PI_GAP_HIGH = 30.0
"""g_u (m): above it the PI target gets the whole catch-up speed."""
PI_CATCH_SPEED = 1.0
"""v_catch (m/s)."""
PI_GAMMA = 2.0
"""γ (m), the width of the gap band over which the PI command blends from the leader's speed to the target."""


def follower_stopper_command(v, v_lead, gap, desired):
    """The FollowerStopper's commanded speed (m/s), (n,), from AV speed, leader speed, space gap and U."""
    v, v_lead, gap, desired = np.broadcast_arrays(*(np.asarray(z, dtype=float) for z in (v, v_lead, gap, desired)))
    closing = np.minimum(v_lead - v, 0.0) ** 2
    dx1, dx2, dx3 = (g0 + closing / (2.0 * d) for g0, d in zip(FS_GAP0, FS_DECEL, strict=True))
    v_tilde = np.minimum(np.maximum(v_lead, 0.0), desired)
    with np.errstate(divide="ignore", invalid="ignore"):
        ramp_stop = v_tilde * (gap - dx1) / (dx2 - dx1)
        ramp_free = v_tilde + (desired - v_tilde) * (gap - dx2) / (dx3 - dx2)
    return np.select([gap <= dx1, gap <= dx2, gap <= dx3], [0.0, ramp_stop, ramp_free], default=desired)


@register("fs")
class FollowerStopperController(Controller):
    """FollowerStopper on every AV (module docstring), with the paper's gap closing.

    Args:
        desired_speed: U (m/s); None (the default) takes the speed planner's target at each AV.
        data_root: I-24 data folder, where the planner reads the drive's INRIX speeds.
    """

    def __init__(self, desired_speed: float | None = None, data_root: str | None = None):
        if desired_speed is not None and not desired_speed > 0:
            raise ValueError(f"desired_speed must be > 0 m/s, got {desired_speed}")
        super().__init__()
        self.desired_speed = desired_speed
        self.data_root = data_root

    def reset(self, sim: Simulator, drive=None) -> None:
        self.planner = None
        if self.desired_speed is None:
            if drive is None:
                raise ValueError("the FollowerStopper with the planner's U needs the drive; pass desired_speed")
            self.planner = make_planner(drive, True, self.data_root)

    def desired(self, sim: Simulator, x: np.ndarray) -> np.ndarray:
        """U (m/s) of each AV at positions ``x`` (m)."""
        if self.planner is None:
            assert self.desired_speed is not None, "reset() makes a planner when U is not fixed"
            return np.full(len(x), float(self.desired_speed))
        return self.planner.targets(np.full(len(x), sim.k * sim.dt), x, OBSERVATION_OFFSETS[:1])[:, 0]

    def act(self, sim: Simulator) -> np.ndarray:
        v, v_lead, gap, x = sim.av_view()
        return (follower_stopper_command(v, v_lead, gap, self.desired(sim, x)) - v) / sim.dt


@register("pi")
class PISaturationController(Controller):
    """PI with saturation on every AV (module docstring), with the paper's gap closing; its state is the speed
    history and the last command."""

    @classmethod
    def make(cls, model: str | None = None, **kwargs) -> PISaturationController:
        """As :meth:`Controller.make`; a data folder (``data_root``) is ignored: the PI reads no planner."""
        kwargs.pop("data_root", None)
        return cls(**kwargs)

    def reset(self, sim: Simulator, drive=None) -> None:
        v = sim.av_view()[0]
        self.window = max(1, round(PI_WINDOW_S / sim.dt))
        self.history = np.zeros((self.window, len(v)))
        self.history[0] = v
        self.count = 1
        self.total = v.copy()
        self.v_cmd = v.copy()

    def _remember(self, v: np.ndarray) -> np.ndarray:
        """Push ``v`` into the ring buffer and return U, the mean over the last ``window`` samples."""
        i = self.count % self.window
        if self.count >= self.window:
            self.total -= self.history[i]
        self.history[i] = v
        self.total += v
        self.count += 1
        return self.total / min(self.count, self.window)

    def act(self, sim: Simulator) -> np.ndarray:
        v, v_lead, gap, _ = sim.av_view()
        mean_speed = self._remember(v) if sim.k > 0 else self.total.copy()
        v_target = mean_speed + PI_CATCH_SPEED * np.clip((gap - PI_GAP_LOW) / (PI_GAP_HIGH - PI_GAP_LOW), 0.0, 1.0)
        gap_safe = np.maximum(2.0 * (v_lead - v), 4.0)
        alpha = np.clip((gap - gap_safe) / PI_GAMMA, 0.0, 1.0)
        beta = 1.0 - 0.5 * alpha
        self.v_cmd = beta * (alpha * v_target + (1.0 - alpha) * v_lead) + (1.0 - beta) * self.v_cmd
        return (self.v_cmd - v) / sim.dt
