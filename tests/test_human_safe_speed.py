"""The simulator's ``human_safe_speed`` setting: on (the default) the humans obey the safe-speed bound, off they
follow pure IDM (as SUMO's humans); a commanded AV obeys the bound either way."""

import numpy as np

from trafficsmooth.sim.idm import idm_accel, idm_params
from trafficsmooth.sim.safety import AV_MAX_SPEED, safe_speed
from trafficsmooth.sim.simulator import VEHICLE_LENGTH, LeaderSchedule, Platoon, Simulator


def braking_leader(n_steps: int = 400) -> LeaderSchedule:
    """A leader at 30 m/s that brakes at 6 m/s^2 to 5 m/s at t = 2 s, then holds: the IDM humans brake late."""
    v = np.full(n_steps + 1, 30.0)
    k = np.arange(n_steps + 1)
    v = np.where(k >= 20, np.maximum(30.0 - 0.6 * (k - 20), 5.0), v)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.1)])
    return LeaderSchedule(x[None], v[None], np.append(np.diff(v) / 0.1, 0.0)[None])


def run(platoon: Platoon, on: bool, cmd=None):
    """Step the platoon behind the braking leader; yield (simulator, state before the step) every step."""
    sim = Simulator(platoon, braking_leader(), human_safe_speed=on)
    while not sim.done:
        before = sim.state.copy()
        sim.step(None if cmd is None else np.full(sim.n_avs, cmd))
        yield sim, before


def test_off_is_pure_idm_and_on_binds_on_this_leader():
    p = idm_params("authors")
    exceeded = 0
    for sim, before in run(Platoon.build(10), on=False):
        x, v = before.x[:, :], before.v
        gap = x[:, :-1] - x[:, 1:] - VEHICLE_LENGTH
        pure = np.maximum(v[:, 1:] + idm_accel(v[:, 1:], v[:, :-1], gap, p) * sim.dt, 0.0)
        np.testing.assert_array_equal(sim.state.v[:, 1:], pure)
        exceeded += int(np.sum(pure > safe_speed(gap, v[:, 1:], v[:, :-1], sim.dt)))
    assert exceeded > 0, "the bound never binds behind this leader: the test would not see the setting"


def test_on_is_the_default_and_caps_the_humans():
    a = Simulator(Platoon.build(10), braking_leader())
    assert a.human_safe_speed
    for sim, before in run(Platoon.build(10), on=True):
        a.step()
        np.testing.assert_array_equal(a.state.v, sim.state.v)
        gap = before.x[:, :-1] - before.x[:, 1:] - VEHICLE_LENGTH
        assert np.all(sim.state.v[:, 1:] <= safe_speed(gap, before.v[:, 1:], before.v[:, :-1], sim.dt))


def test_a_commanded_av_keeps_the_bound_with_the_setting_off():
    platoon = Platoon.build(6, av_every=3)
    for sim, before in run(platoon, on=False, cmd=1.5):  # full throttle: the bound (or 35 m/s) must stop it
        r, c = sim.av_rows, sim.av_cols
        gap = before.x[r, c - 1] - before.x[r, c] - VEHICLE_LENGTH
        cap = np.minimum(safe_speed(gap, before.v[r, c], before.v[r, c - 1], sim.dt), AV_MAX_SPEED)
        assert np.all(sim.state.v[r, c] <= cap)
