"""What every controller of the evaluation provides (:class:`Controller`), and the all-human baseline.

A controller drives the AVs of a :class:`~trafficsmooth.sim.simulator.Simulator`: ``reset`` at the start of a
run, ``act`` every step. :class:`IDMController` lets the AVs drive as the IDM humans; the others are the classic
controllers (:mod:`trafficsmooth.controllers.classic`), the trained policy
(:class:`trafficsmooth.rl.policy.PolicyController`) and its ONNX export
(:class:`trafficsmooth.rl.export.OnnxController`).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..data.drives import Drive
from ..sim.simulator import Simulator


class Controller(Protocol):
    """What drives the AVs: ``act`` returns commanded accelerations (m/s^2), (n_avs,), or None for IDM."""

    name: str

    def reset(self, sim: Simulator, drive: Drive | None = None) -> None: ...

    def act(self, sim: Simulator) -> np.ndarray | None: ...


class IDMController:
    """AVs drive exactly as the human IDM vehicles (the all-human baseline)."""

    name = "idm"

    def reset(self, sim: Simulator, drive: Drive | None = None) -> None:
        pass

    def act(self, sim: Simulator) -> None:
        return None
