import json

import numpy as np
import pytest

from trafficsmooth.controllers.base import IDMController
from trafficsmooth.evaluation.command import main
from trafficsmooth.evaluation.evaluate import simulate
from trafficsmooth.evaluation.metrics import Recorder, by_vehicle, emissions_table, score, throughput
from trafficsmooth.sim.fuel import METERS_PER_MILE, load_fuel_model
from trafficsmooth.sim.simulator import Platoon, Simulator

from .test_sim import constant_leader


def run_constant(v=20.0, n=5, steps=600):
    sim = Simulator(Platoon.build(n), constant_leader(v, n_steps=steps))
    sim.state.x += 2000.0  # everyone past the warm-up line from the start
    sim.leader.x[:] += 2000.0
    rec = Recorder(sim, steps)
    for _ in range(steps):
        sim.step()
        rec.record(sim)
    return rec


def test_system_mpg_at_constant_speed_is_the_cruise_mpg():
    rec = run_constant(20.0)
    gph = load_fuel_model().gallons_per_hour(20.0, 0.0)
    cruise = (20.0 * 3600 / METERS_PER_MILE) / gph
    m = score(rec)  # the paper's definition: the leader and the 5 followers
    assert m["mpg_definition"] == "paper"
    assert m["system_mpg"] == pytest.approx(cruise, rel=1e-9)
    assert m["total_miles"] == pytest.approx(6 * 600 * 0.1 * 20.0 / METERS_PER_MILE)
    assert m["collisions"] == 0 and m["n_vehicles"] == 5
    m0 = score(rec, mpg_definition="x_ge_0")  # followers only
    assert m0["system_mpg"] == pytest.approx(cruise, rel=1e-9) and m0["system_mpg_paper"] == m["system_mpg"]
    assert m0["total_miles"] == pytest.approx(5 * 600 * 0.1 * 20.0 / METERS_PER_MILE)
    with pytest.raises(ValueError, match="mpg_definition"):
        score(rec, mpg_definition="x>=0")


def test_throughput_of_equally_spaced_vehicles():
    rec = run_constant(20.0, n=10, steps=1200)
    s = by_vehicle(rec)
    spacing = rec.x[0, 1] - rec.x[0, 2]
    tp = throughput(s, [rec.x[0, 1] + 100.0])
    assert tp[0] == pytest.approx(20.0 / spacing * 3600, rel=1e-2)


def test_a_vehicle_inserted_downstream_does_not_count_as_crossing():
    from trafficsmooth.sim.simulator import insert_vehicle

    sim = Simulator(Platoon.build(4), constant_leader(20.0, n_steps=600), capacity=6)
    rec = Recorder(sim, 600)
    p = None
    for k in range(600):
        sim.step()
        if k == 100:  # insert a human ahead of follower 1, already past the measuring position
            s = sim.state
            p = s.x[0, 1] - 1.0
            insert_vehicle(s, 0, 1, 0.5 * (s.x[0, 0] + s.x[0, 1]), 20.0)
            sim.refresh_layout()
        rec.record(sim)
    series = by_vehicle(rec)
    x = np.where(series.present, series.x, -np.inf)
    first = np.argmax(x >= p, axis=0)[1:]  # followers
    crossing_times = np.sort(series.t[first[[0, 1, 2, 3]]])  # the four original followers
    expected = 3 / (crossing_times[-1] - crossing_times[0]) * 3600
    assert throughput(series, [p])[0] == pytest.approx(expected)


def test_warmup_samples_count_only_by_the_paper_definition():
    sim = Simulator(Platoon.build(3), constant_leader(20.0, n_steps=10))  # 1 s: all followers stay at x < 0
    rec = Recorder(sim, 10)
    for _ in range(10):
        sim.step()
        rec.record(sim)
    assert score(rec, mpg_definition="x_ge_0")["total_miles"] == 0.0
    # the paper's definition counts the leader (at x >= 0) and the followers behind the line: 4 x 10 samples
    assert score(rec)["total_miles"] == pytest.approx(4 * 10 * 0.1 * 20.0 / METERS_PER_MILE)


def test_paper_mpg_weights_vehicles_by_their_fuel():
    """Two vehicles at 10 and 30 m/s: system MPG is total miles over total gallons, not the mean of MPGs."""
    fuel = load_fuel_model()
    sim = Simulator(Platoon.build(1), constant_leader(30.0, n_steps=100))
    sim.state.v[0, 1] = 10.0
    sim.state.x[0, 1] = sim.state.x[0, 0] - 900.0
    rec = Recorder(sim, 100)
    rec.v[:] = np.array([30.0, 10.0])  # hold the speeds fixed in the record: a hand-made trace
    rec.a[:] = 0.0
    rec.x[:] = np.array([1000.0, 100.0])
    rec.kind[:], rec.vid[:] = rec.kind[0], rec.vid[0]
    rec.n = 101
    miles = 100 * 0.1 * (30.0 + 10.0) / METERS_PER_MILE
    gallons = 100 * 0.1 * (fuel.gallons_per_hour(30.0, 0.0) + fuel.gallons_per_hour(10.0, 0.0)) / 3600
    assert score(rec)["system_mpg"] == pytest.approx(miles / gallons, rel=1e-12)


def test_emissions_table_columns_and_rows():
    rec = run_constant(20.0, n=3, steps=10)
    t = emissions_table(rec)
    assert list(t.columns) == ["time_s", "vehicle_id", "kind", "position_m", "speed_m_s", "accel_m_s2", "gap_m",
                               "fuel_gal_per_h"]
    assert len(t) == 11 * 4 and set(t["kind"]) == {"leader", "human"}
    assert t.loc[t.kind == "leader", "gap_m"].isna().all()


def test_simulate_a_real_drive_chunk():
    from trafficsmooth.data.drives import eval_drive, load_drive

    r = simulate(load_drive(eval_drive(6)), Platoon.build(50, av_every=25), IDMController(), n_steps=2000)
    assert r.metrics["collisions"] == 0 and 15 < r.metrics["system_mpg"] < 80


def test_cli_json_last_line(capsys, tmp_path):
    out = tmp_path / "em.csv"
    assert main(["--eval-index", "1", "--vehicles", "20", "--steps", "600", "--json", "--emissions", str(out)]) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("system_mpg", "throughput_veh_per_h", "collisions", "drive"):
        assert key in last
    assert last["collisions"] == 0 and out.stat().st_size > 0
    assert np.isfinite(last["system_mpg"])


def test_generated_outputs_do_not_mark_the_commit_dirty(tmp_path, monkeypatch):
    import subprocess

    from trafficsmooth.common import outputs

    repo = tmp_path / "repo"
    (repo / "lib").mkdir(parents=True)
    (repo / "figures").mkdir()
    (repo / "lib" / "a.py").write_text("x = 1\n")
    (repo / "figures" / "t.csv").write_text("a\n")
    (repo / "data").mkdir()
    (repo / "data" / "lane_change_calibrated.json").write_text("{}\n")
    (repo / "data" / "splits.json").write_text("{}\n")
    git = ["git", "-c", "user.email=t@t", "-c", "user.name=t"]
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    subprocess.run([*git, "add", "-A"], cwd=repo, check=True)
    subprocess.run([*git, "commit", "-qm", "init"], cwd=repo, check=True)
    monkeypatch.setattr(outputs, "REPO_ROOT", repo)
    assert not outputs.git_commit().endswith("-dirty")
    (repo / "figures" / "t.csv").write_text("b\n")
    (repo / "data" / "lane_change_calibrated.json").write_text('{"rewritten": true}\n')  # a notebook's output
    assert not outputs.git_commit().endswith("-dirty")
    (repo / "data" / "splits.json").write_text('{"train": []}\n')  # an input
    assert outputs.git_commit().endswith("-dirty")
    subprocess.run(["git", "checkout", "-q", "data/splits.json"], cwd=repo, check=True)
    (repo / "lib" / "a.py").write_text("x = 2\n")
    assert outputs.git_commit().endswith("-dirty")


def test_the_failsafe_share_is_a_measure_of_controlled_avs():
    """The all-IDM controller never commands its AVs (they drive as humans, without failsafe): no share, and the
    record says why; a commanded run's share is that of its record, unchanged."""
    from trafficsmooth.data.drives import eval_drive, load_drive
    from trafficsmooth.evaluation.evaluate import make_controller, missing_reasons
    from trafficsmooth.evaluation.metrics import av_failsafe_share

    drive = load_drive(eval_drive(6))
    idm = simulate(drive, Platoon.build(30, av_every=10), IDMController(), n_steps=600)
    assert np.isnan(idm.metrics["av_failsafe_share"])
    assert np.isfinite(av_failsafe_share(idm.recorder))  # its AV slots were past the warm-up: missing by choice
    assert "--controller idm" in missing_reasons(dict(idm.metrics, controller="idm"))["av_failsafe_share"]
    pi = simulate(drive, Platoon.build(30, av_every=10), make_controller("pi"), n_steps=600)
    assert pi.metrics["av_failsafe_share"] == av_failsafe_share(pi.recorder)
