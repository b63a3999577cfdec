"""The reward (paper §III-A.3): its four penalty terms and their weight sets.

Reward (§III-A.3), per action, averaged over its 10 simulation steps::

    r = - c1 mean_i E_i - c2 a_out^2 - c3 1[h not in [h_min, h_max]] - c4 (h / v_av) 1[h > 10 and v_av > 1]

with E_i the fuel rate of the AV and its 24 followers in gallons per hour (the unit of the authors' code),
a_out the AV's applied acceleration (m/s^2) and c = (0.06, 0.02, 0.6, 0.005) (the set "paper" of
:data:`REWARD_SETS`; "authors_itsc" is the scale of the authors' code at their ITSC commit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sim.safety import PAPER_GAP_CLOSING, GapClosing, failsafe_threshold, gap_closing_threshold
from . import fast as fast_kernel

REWARD_TERMS = fast_kernel.TERM_NAMES
"""Names of the four reward terms (the keys of :func:`reward_terms`), in the kernel's order."""


@dataclass(frozen=True)
class RewardWeights:
    """c1..c4 of §III-A.3 (c1 multiplies fuel in gal/h)."""

    c1: float = 0.06
    c2: float = 0.02
    c3: float = 0.6
    c4: float = 0.005


REWARD_SETS: dict[str, RewardWeights] = {
    "paper": RewardWeights(),
    # The authors' code at the ITSC commit: energy / 10 and the whole reward / 10 (0.01 per gal/h),
    # acceleration 0.2 a^2 / 10, no time-gap term; the paper's c3 is kept (their code gives no value here).
    "authors_itsc": RewardWeights(c1=0.01, c2=0.02, c3=0.6, c4=0.0),
}


def reward_terms(energy_gph, a_out, gap, v, v_lead, w: RewardWeights, gap_closing: GapClosing = PAPER_GAP_CLOSING
                 ) -> dict[str, np.ndarray]:
    """The four penalty terms of §III-A.3 (positive numbers, subtracted from the reward), each (n_envs,).

    ``energy_gph`` is (n_envs, n) fuel rates in gal/h of the AV and its followers; the band is
    [h_min, h_max] with h_max = max(g, τ v) of ``gap_closing``.
    """
    h_min, h_max = failsafe_threshold(v, v_lead), gap_closing_threshold(v, gap_closing)
    out_of_band = (gap < h_min) | (gap > h_max)
    with np.errstate(divide="ignore", invalid="ignore"):
        time_gap = np.where((gap > 10.0) & (v > 1.0), gap / np.maximum(v, 1.0), 0.0)
    return {  # keys in the order of REWARD_TERMS
        "energy": w.c1 * energy_gph.mean(axis=1),
        "accel": w.c2 * a_out**2,
        "gap_band": w.c3 * out_of_band,
        "time_gap": w.c4 * time_gap,
    }
