"""The AV's observation (paper §III-B), one builder for the training environment and for the evaluation
controllers (the SB3 policy and its ONNX export).

Observation (all entries divided by their scale and clipped to [-1, 1]):

====  ==========================================  ======  =======
idx   entry                                       unit    scale
====  ==========================================  ======  =======
0     AV speed v_av                               m/s     40
1     leader speed v_lead                         m/s     40
2     space gap h                                 m       200
3     failsafe threshold h_min = 6 v_diff         m       200
4     gap-closing threshold h_max = max(120,6v)   m       200
5-9   AV speed 0.1, 0.2, ... 0.5 s ago            m/s     40
10    planner target at the AV                    m/s     40
11    planner target 200 m downstream             m/s     40
12    planner target 500 m downstream             m/s     40
13    planner target 1 km downstream              m/s     40
====  ==========================================  ======  =======

With ``augmented_value=True`` (training), value-function-only entries follow (hidden from the policy, §III-B):

====  ==========================================  ========
idx   entry                                       scale
====  ==========================================  ========
14    time in the chunk / horizon                 1
15    horizon (actions)                           100
16    chunk identifier: drive index               n_drives
17    chunk identifier: chunk start / drive rows  1
18    AV progress in space in the chunk           chunk length driven by the leader
19    cumulative miles, mean over the platoon     1 mile
20    cumulative gallons, mean over the platoon   0.02 gal
21    leader speed minus AV speed                 40 m/s
====  ==========================================  ========
"""

from __future__ import annotations

import numpy as np

from ..controllers.planner import OBSERVATION_OFFSETS
from ..sim.safety import PAPER_GAP_CLOSING, GapClosing, failsafe_threshold, gap_closing_threshold

HISTORY = 5
"""Past AV speeds observed: the last 0.5 s at 0.1 s."""
PLANNER_OFFSETS = OBSERVATION_OFFSETS
"""Positions ahead of the AV (m) of the observed planner targets (the speed planner's)."""
SPEED_SCALE = 40.0
"""Scale of every observed speed (m/s)."""
GAP_SCALE = 200.0
"""Scale of every observed gap and threshold (m)."""
N_POLICY_OBS = 5 + HISTORY + len(PLANNER_OFFSETS)
"""Entries the policy sees (14)."""
N_VALUE_ONLY_OBS = 8
"""Entries only the augmented value function sees (8)."""


def observe_av(v, v_lead, gap, history, targets, out: np.ndarray | None = None,
               gap_closing: GapClosing = PAPER_GAP_CLOSING) -> np.ndarray:
    """The policy observation (n_avs, N_POLICY_OBS) from AV speeds, leader speeds, gaps (n_avs,),
    speed history (n_avs, HISTORY) most recent first, and planner targets (n_avs, 4); see module docstring.
    ``out`` (n_avs, N_POLICY_OBS), float64, receives it when given. Entry 4 is the h_max in force
    (``gap_closing``'s g and τ; the paper's in training)."""
    obs = np.empty((len(v), N_POLICY_OBS)) if out is None else out
    obs[:, 0] = v / SPEED_SCALE
    obs[:, 1] = v_lead / SPEED_SCALE
    obs[:, 2] = gap / GAP_SCALE
    obs[:, 3] = failsafe_threshold(v, v_lead) / GAP_SCALE
    obs[:, 4] = gap_closing_threshold(v, gap_closing) / GAP_SCALE
    obs[:, 5:5 + HISTORY] = history / SPEED_SCALE
    obs[:, 5 + HISTORY:] = targets / SPEED_SCALE
    return np.clip(obs, -1.0, 1.0, out=obs)


def observe_value_only(out: np.ndarray, t_action: int, horizon: int, drive_frac, start_frac, progress, cum_miles,
                       cum_gallons, v_lead, v) -> None:
    """Write the :data:`N_VALUE_ONLY_OBS` value-only entries (the augmented value function's) into ``out`` (n,
    N_VALUE_ONLY_OBS), clipped to [-1, 1]: the episode's elapsed share (``t_action`` / ``horizon`` actions), the
    horizon / 100, the drive's index share, the chunk's start share of its drive, the AV's progress share of the
    leader's span, the cumulative miles, the cumulative gallons / 0.02, and (v_lead - v) / SPEED_SCALE (speeds in
    m/s); the per-row arguments are (n,) arrays."""
    out[:, 0] = t_action / horizon
    out[:, 1] = horizon / 100.0
    out[:, 2] = drive_frac
    out[:, 3] = start_frac
    out[:, 4] = progress
    out[:, 5] = cum_miles
    out[:, 6] = cum_gallons / 0.02
    out[:, 7] = (v_lead - v) / SPEED_SCALE
    np.clip(out, -1.0, 1.0, out=out)
