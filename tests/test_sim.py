import numpy as np
import pytest

from trafficsmooth.data.drives import DT, list_drives, load_drive
from trafficsmooth.sim.idm import equilibrium_gap, idm_params
from trafficsmooth.sim.simulator import (
    AV,
    EMPTY,
    HUMAN,
    LEADER,
    VEHICLE_LENGTH,
    LeaderSchedule,
    Platoon,
    Simulator,
    insert_vehicle,
    remove_vehicle,
)


def constant_leader(v=20.0, n_steps=300, n_envs=1, accel_at=None):
    t = np.arange(n_steps + 1) * 0.1
    vs = np.full(n_steps + 1, v)
    if accel_at is not None:
        k0, dv = accel_at
        vs[k0:] = v + dv
    x = np.concatenate([[0.0], np.cumsum(0.5 * (vs[1:] + vs[:-1]) * 0.1)])
    acc = np.append(np.diff(vs) / 0.1, 0.0)
    tile = lambda a: np.tile(a, (n_envs, 1))  # noqa: E731
    assert len(t) == len(vs)
    return LeaderSchedule(tile(x), tile(vs), tile(acc))


def test_platoon_specs():
    assert Platoon.from_spec("1 AV + 24 humans").kinds == (LEADER, AV) + (HUMAN,) * 24
    p = Platoon.from_spec("200 vehicles, an AV every 25")
    assert p.n_followers == 200 and p.n_avs == 8 and p.kinds[1] == AV and p.kinds[26] == AV
    assert Platoon.from_spec("200 every 10").n_avs == 20
    assert Platoon.from_spec("25 humans").n_avs == 0
    with pytest.raises(ValueError, match="cannot read platoon spec"):
        Platoon.from_spec("lots of cars")


def test_equilibrium_is_steady():
    sim = Simulator(Platoon.build(10), constant_leader(20.0))
    gap0 = equilibrium_gap(20.0, idm_params("authors"))
    for _ in range(300):
        sim.step()
    assert np.allclose(sim.state.v, 20.0, atol=1e-9)
    assert np.allclose(sim.state.gaps()[0, 1:], gap0, atol=1e-6)


def test_synchronous_update_reads_previous_state():
    # the leader jumps in speed at step 1: follower 1 reacts only one step later
    sim = Simulator(Platoon.build(3), constant_leader(20.0, accel_at=(2, -5.0)))
    sim.step()
    sim.step()  # leader now at 15 m/s; followers computed from the state where it was still 20
    assert sim.state.v[0, 0] == 15.0
    assert np.allclose(sim.state.v[0, 1:], 20.0)
    sim.step()
    assert sim.state.v[0, 1] < 20.0 and sim.state.v[0, 2] == pytest.approx(20.0)


def test_ballistic_update_and_non_negative_speed():
    sim = Simulator(Platoon.build(1), constant_leader(0.0, n_steps=50))
    sim.state.v[0, 1] = 0.05
    x0 = sim.state.x[0, 1]
    sim.step()
    v1 = sim.state.v[0, 1]
    assert v1 >= 0.0
    assert sim.state.x[0, 1] == pytest.approx(x0 + 0.5 * (0.05 + v1) * 0.1)


def test_av_wrappers_in_the_loop():
    sim = Simulator(Platoon.from_spec("1 AV + 2 humans"), constant_leader(30.0))
    sim.state.x[0, 1] = sim.state.x[0, 0] - VEHICLE_LENGTH - 29.0  # gap 29 m < h_min = 30 m at 30/30
    sim.step(np.array([1.0]))
    assert sim.state.a[0, 1] == pytest.approx(-3.0)
    sim2 = Simulator(Platoon.from_spec("1 AV + 2 humans"), constant_leader(34.95))
    sim2.state.x[0, 1] = sim2.state.x[0, 0] - 300.0  # beyond gap-closing: +1.5, but speed capped at 35
    sim2.step(np.array([0.0]))
    assert sim2.state.v[0, 1] == pytest.approx(35.0)
    sim3 = Simulator(Platoon.from_spec("1 AV + 2 humans"), constant_leader(34.95))
    sim3.state.x[0, 1] = sim3.state.x[0, 0] - 300.0
    sim3.step(np.array([0.0]), av_as_human=np.array([True]))  # warm-up: IDM, no 35 m/s cap
    assert sim3.state.v[0, 1] > 35.0


def test_batched_envs_are_independent_and_match_single_runs():
    drive = load_drive(list_drives("west")[2])
    starts = np.array([0, 1000, 3000])
    platoon = Platoon.from_spec("1 AV + 24 humans")
    batch = Simulator(platoon, LeaderSchedule.from_chunks(drive, starts, 500))
    singles = [Simulator(platoon, LeaderSchedule.from_chunks(drive, starts[i:i + 1], 500)) for i in range(3)]
    rng = np.random.default_rng(0)
    for _ in range(500):
        cmd = rng.uniform(-3, 1.5, size=3)
        batch.step(cmd)
        for i, s in enumerate(singles):
            s.step(cmd[i:i + 1])
    for i, s in enumerate(singles):
        np.testing.assert_array_equal(batch.state.x[i], s.state.x[0])


def test_determinism_same_inputs_same_numbers():
    drive = load_drive(list_drives("west")[5])

    def run(seed):
        rng = np.random.default_rng(seed)
        sim = Simulator(Platoon.build(50, av_every=10), LeaderSchedule.from_drive(drive, 0, 1000))
        for _ in range(1000):
            sim.step(rng.uniform(-3, 1.5, size=sim.n_avs))
        return sim.state.x.copy()

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_insert_and_remove_keep_order_and_ids():
    sim = Simulator(Platoon.build(4, av_every=2), constant_leader(20.0), capacity=8)
    s = sim.state
    x_mid = 0.5 * (s.x[0, 1] + s.x[0, 2])
    new_id = insert_vehicle(s, 0, 2, x_mid, 20.0)
    sim.refresh_layout()
    assert new_id == 5 and list(s.vid[0, :6]) == [0, 1, 5, 2, 3, 4]
    assert list(sim.av_cols) == [1, 4]
    assert remove_vehicle(s, 0, 3) == 2
    assert list(s.vid[0]) == [0, 1, 5, 3, 4, -1, -1, -1] and s.kind[0, -1] == EMPTY
    for _ in range(50):
        sim.step()
    g = s.gaps()[0]
    assert np.all(g[1:5] > 0) and np.all(np.isinf(g[5:]))


def _padded(schedule: LeaderSchedule, n_steps: int) -> LeaderSchedule:
    """``schedule`` continued at its last speed (no acceleration) to ``n_steps`` steps."""
    extra = n_steps - schedule.n_steps
    t = DT * np.arange(1, extra + 1)
    x = np.concatenate([schedule.x, schedule.x[:, -1:] + schedule.v[:, -1:] * t], axis=1)
    v = np.concatenate([schedule.v, np.repeat(schedule.v[:, -1:], extra, axis=1)], axis=1)
    a = np.concatenate([schedule.accel, np.zeros((1, extra))], axis=1)
    return LeaderSchedule(x, v, a)


@pytest.mark.slow
def test_no_collision_200_idm_behind_every_west_drive():
    """All 55 west drives in one batched simulator (one environment each; shorter drives continue at their
    last speed), 200 IDM followers behind each."""
    names = list_drives("west")
    schedules = [LeaderSchedule.from_drive(load_drive(n)) for n in names]
    longest = max(s.n_steps for s in schedules)
    sim = Simulator(Platoon.build(200), LeaderSchedule.stack([_padded(s, longest) for s in schedules]))
    min_gap = np.full(len(names), np.inf)
    while not sim.done:
        sim.step()
        min_gap = np.minimum(min_gap, sim.state.gaps()[:, 1:].min(axis=1))
    collided = [n for n, g in zip(names, min_gap, strict=True) if not g > 0.0]
    assert not collided, f"collisions behind {collided}"
