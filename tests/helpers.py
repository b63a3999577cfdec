"""Small helpers several test files share."""

from __future__ import annotations

from trafficsmooth.controllers.base import Controller
from trafficsmooth.data.drives import Drive
from trafficsmooth.evaluation.evaluate import baseline_metrics, compare_runs, simulate
from trafficsmooth.sim.simulator import Platoon


def compare(drive: Drive, n_vehicles: int, av_every: int, controller: Controller, **kwargs) -> dict:
    """The metrics of a controller *instance* (one built in the test, e.g. from a temporary file) against the
    all-IDM platoon, as :func:`trafficsmooth.evaluation.jobs.run_job` compares a job's (which names its controller
    by a registered name instead)."""
    base = baseline_metrics(drive, n_vehicles, av_every, **kwargs)
    run = simulate(drive, Platoon.build(n_vehicles, av_every=av_every), controller, **kwargs)
    return compare_runs(base.metrics, run)
