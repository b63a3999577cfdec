"""What smoke mode (``-p smoke True``: a run of seconds that checks a notebook end to end, meaningless
numbers) cuts, in one place for every notebook: :data:`SMOKE` and :func:`effective`. The tiny models of
smoke mode are :func:`trafficsmooth.notebook.registry.smoke_train_settings`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from types import SimpleNamespace


@dataclass(frozen=True)
class SmokeLimits:
    n_vehicles: int = 40
    """Followers behind the trajectory leader, at most."""
    n_steps: int = 1500
    """0.1 s steps of a drive, at most, where a notebook simulates a few scenarios (150 s)."""
    n_steps_many: int = 500
    """0.1 s steps, at most, where a notebook simulates many runs (Table I and its variants: 50 s)."""
    seeds: int = 2
    """Model seeds (and lane-change seeds): the first ones only."""
    drives: int = 2
    """Drives of a list of evaluation drives: the first ones only."""
    workers: int = 1
    """Worker processes."""


SMOKE = SmokeLimits()


def effective(smoke: bool, *, n_vehicles: int | None = None, n_steps: int | None = None,
              seeds: Sequence[int] | None = None, drives: Sequence[int] | None = None, workers: int | None = None,
              many_runs: bool = False) -> SimpleNamespace:
    """The values a run uses: those given, cut to :data:`SMOKE` in smoke mode (``n_steps`` None, the whole
    drive, becomes the limit; ``many_runs`` selects the tighter step limit). The given ones are set, and
    always ``n_steps``; record them next to the outputs (``vars(result)``)."""
    out = SimpleNamespace()
    if n_vehicles is not None:
        out.n_vehicles = min(n_vehicles, SMOKE.n_vehicles) if smoke else n_vehicles
    limit = SMOKE.n_steps_many if many_runs else SMOKE.n_steps
    out.n_steps = (min(n_steps or limit, limit) if smoke else n_steps)
    if seeds is not None:
        out.seeds = list(seeds)[: SMOKE.seeds] if smoke else list(seeds)
    if drives is not None:
        out.drives = list(drives)[: SMOKE.drives] if smoke else list(drives)
    if workers is not None:
        out.workers = SMOKE.workers if smoke else workers
    return out
