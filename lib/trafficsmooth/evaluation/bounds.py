"""The physical bound of a drive: the system MPG if the followers drove at the leader's mean speed.

Over a drive of T seconds (n steps of dt) the trajectory leader covers D = Σ v_k dt at the mean speed
v̄ = D / T. If each of N followers drove at v̄ for the same T (the same distance as the leader, no
acceleration), each would use f(v̄, 0) T of fuel, with f the fuel model in gal/s. Two bounds follow:

- ``constant_speed_mpg`` = v̄ / f(v̄, 0): every vehicle, the leader included, at the constant speed;
- ``followers_constant_speed_mpg`` = (1 + N) D / (F_L + N f(v̄, 0) T), with F_L the leader's fuel as
  recorded: the paper's system MPG (every vehicle, the leader included) when no controller can change the
  leader. This is the reference for the share of the possible gain a controller captures::

      share = (MPG_controller - MPG_all_idm) / (followers_constant_speed_mpg - MPG_all_idm)

Both use the sums of :func:`trafficsmooth.evaluation.metrics.score` (samples k >= 1, acceleration applied to reach
each speed), so that a platoon that really drives at constant speed scores exactly the bound. The bound is
a reference, not a theorem: the fuel model is not convex everywhere (it is floored at idle and cheaper
while decelerating), so a run may in principle exceed it; ``share`` > 1 would flag that.
"""

from __future__ import annotations

import numpy as np

from ..data.drives import Drive
from ..sim.fuel import METERS_PER_MILE, SECONDS_PER_HOUR, FuelModel, load_fuel_model
from ..sim.simulator import DT, LeaderSchedule


def physical_bound(drive: Drive, n_followers: int, n_steps: int | None = None,
                   fuel: FuelModel | None = None) -> dict[str, float]:
    """The bounds of the module docstring for ``n_followers`` behind ``drive`` (whole drive unless ``n_steps``).

    Returns ``mean_speed_m_s``, ``duration_s``, ``leader_mpg`` (as recorded), ``constant_speed_mpg`` and
    ``followers_constant_speed_mpg`` (mi/gal).
    """
    if n_followers < 0:
        raise ValueError(f"n_followers must be >= 0, got {n_followers}")
    fuel = fuel or load_fuel_model()
    leader = LeaderSchedule.from_drive(drive, 0, n_steps)
    n = leader.n_steps
    if n < 1:
        raise ValueError(f"{drive.name}: a bound needs at least 2 rows, got {n + 1}")
    dt = DT
    v = leader.v[0, 1: n + 1]
    a = leader.accel[0, :n]
    duration = n * dt
    miles_leader = float(v.sum() * dt / METERS_PER_MILE)
    gallons_leader = float(fuel.gallons_per_hour(v, a).sum() * dt / SECONDS_PER_HOUR)
    v_mean = float(v.mean())
    gallons_constant = float(fuel.gallons_per_hour(v_mean, 0.0)) * duration / SECONDS_PER_HOUR
    return dict(
        mean_speed_m_s=v_mean,
        duration_s=duration,
        leader_mpg=miles_leader / gallons_leader,
        constant_speed_mpg=miles_leader / gallons_constant,
        followers_constant_speed_mpg=(1 + n_followers) * miles_leader
        / (gallons_leader + n_followers * gallons_constant),
    )


def captured_share(mpg: float, baseline_mpg: float, bound_mpg: float) -> float:
    """Share (0 = the all-IDM platoon, 1 = the bound) of the possible MPG gain that ``mpg`` captures."""
    room = bound_mpg - baseline_mpg
    return float((mpg - baseline_mpg) / room) if room > 0 else float(np.nan)
