"""A bad-input corpus for the entry points: small defective files made here, each giving one clear message
that names the file (and row or line) and what was expected, and nothing written."""

import json
import re
import shutil

import numpy as np
import pytest
from stable_baselines3 import PPO

from trafficsmooth.common import cli
from trafficsmooth.common.paths import REPO_ROOT
from trafficsmooth.controllers.base import IDMController
from trafficsmooth.data.drives import DataNotFoundError, DriveFormatError, load_drive
from trafficsmooth.evaluation import command, evaluate
from trafficsmooth.rl.policy import PolicyController

MODEL = REPO_ROOT / "models" / "planner_seed0" / "model.zip"


def _rows(n: int, speed: str = "10") -> list[str]:
    return [f"{k / 10:.1f},{speed}" for k in range(n)]


DRIVE_DEFECTS = [
    ("non_utf8", b"Time,Velocity\n0.0,10\n0.1,\xff\xfe1\n", DriveFormatError, r"line 3: not UTF-8 text \(byte 0xff"),
    ("duplicated_header", b"Time,Velocity\n0.0,10\n0.1,10\nTime,Velocity\n0.2,10\n", DriveFormatError,
     r"column 'Time', row 2 \(line 4\): expected a number, got 'Time'"),
    ("huge_value", b"Time,Velocity\n0.0,1e300\n0.1,10\n", DriveFormatError, r"speed 2.778e\+299 m/s is outside"),
    ("all_zero", ("\n".join(["Time,Velocity", *_rows(50, "0")]) + "\n").encode(), DriveFormatError,
     "the leader never moves"),
    ("too_short", b"Time,Velocity\n0.0,10\n", DriveFormatError, "at least 2 rows"),
    ("negative_speed", b"Time,Velocity\n0.0,10\n0.1,-5\n", DriveFormatError, r"row 1 \(line 3\).*outside \[0, 45"),
]


@pytest.mark.parametrize(("name", "content", "error", "words"), DRIVE_DEFECTS, ids=[d[0] for d in DRIVE_DEFECTS])
def test_drive_defects_name_the_file_and_place(tmp_path, name, content, error, words):
    path = tmp_path / f"{name}.csv"
    path.write_bytes(content)
    with pytest.raises(error, match=words) as err:
        load_drive(path)
    assert str(path) in str(err.value)


def test_a_folder_where_a_drive_file_is_expected(tmp_path):
    with pytest.raises(DataNotFoundError, match=re.escape("no trajectory.csv in the folder")):
        load_drive(tmp_path)
    (tmp_path / "trajectory.csv").mkdir()  # a folder named like the file
    with pytest.raises(DataNotFoundError, match=r"no trajectory\.csv in the folder .*trajectory\.csv"):
        load_drive(tmp_path / "trajectory.csv")


@pytest.mark.parametrize(("name", "content", "error", "words"), DRIVE_DEFECTS[:3],
                         ids=[d[0] for d in DRIVE_DEFECTS[:3]])
def test_the_evaluation_cli_reports_the_defect_and_writes_nothing(tmp_path, capsys, name, content, error, words):
    path = tmp_path / f"{name}.csv"
    path.write_bytes(content)
    out = tmp_path / "emissions.csv"
    assert cli.run(command.main, ["--drive", str(path), "--emissions", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and str(path) in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


# --------------------------------------------------------------------------------------------------------------
# model files


def _tiny_ppo(tmp_path, n_obs: int, n_actions: int = 1):
    import gymnasium as gym
    from gymnasium import spaces

    class Toy(gym.Env):
        observation_space = spaces.Box(-1, 1, (n_obs,), np.float32)
        action_space = spaces.Box(-3, 1.5, (n_actions,), np.float32)

        def reset(self, *, seed=None, options=None):
            return np.zeros(n_obs, np.float32), {}

        def step(self, action):
            return np.zeros(n_obs, np.float32), 0.0, True, False, {}

    path = tmp_path / "model.zip"
    PPO("MlpPolicy", Toy(), n_steps=8, batch_size=8, device="cpu").save(path)
    return path


@pytest.mark.parametrize(("n_obs", "n_actions", "words"), [(5, 1, "at least 14 entries"),
                                                          (14, 2, "one acceleration")])
def test_a_model_of_another_shape_is_refused(tmp_path, n_obs, n_actions, words):
    path = _tiny_ppo(tmp_path, n_obs, n_actions)
    with pytest.raises(ValueError, match=words) as err:
        PolicyController.load(path, speed_planner=False)
    assert str(path) in str(err.value)


@pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")
def test_a_sidecar_that_belongs_to_another_model(tmp_path):
    model = tmp_path / "model.zip"
    shutil.copy(MODEL, model)
    record = json.loads(MODEL.with_suffix(".json").read_text())
    record["parameters"]["augmented_value"] = False
    model.with_suffix(".json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="the sidecar belongs to another model"):
        PolicyController.load(model)
    model.with_suffix(".json").write_text("{not json")
    with pytest.raises(ValueError, match=re.escape("model.json: not a model sidecar")):
        PolicyController.load(model)


@pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")
def test_a_model_without_sidecar_warns_and_assumes_the_planner(tmp_path):
    model = tmp_path / "model.zip"
    shutil.copy(MODEL, model)
    with pytest.warns(UserWarning, match="no sidecar"):
        controller = PolicyController.load(model)
    assert controller.speed_planner is True


# --------------------------------------------------------------------------------------------------------------
# evaluation command line: sizes, steps, spawn rule, strict JSON, repaired drives


def _fail_if_run(*args, **kwargs):
    raise AssertionError("the run started although its input is bad")


def _usage_error(capsys, main, argv) -> str:
    """argparse's usage error: status 2 and a message on stderr (returned)."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize("vehicles", ["MAX+1", "1000000000", "0"])
def test_evaluate_bounds_the_platoon_size(capsys, monkeypatch, vehicles):
    vehicles = str(evaluate.MAX_VEHICLES + 1) if vehicles == "MAX+1" else vehicles
    monkeypatch.setattr(evaluate, "simulate", _fail_if_run)
    monkeypatch.setattr(evaluate.Platoon, "build", _fail_if_run)
    err = _usage_error(capsys, command.main, ["--eval-index", "1", "--vehicles", vehicles])
    assert "argument --vehicles" in err and f"1..{evaluate.MAX_VEHICLES}" in err and repr(vehicles) in err


def test_evaluate_refuses_a_run_that_does_not_fit_in_memory(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(evaluate, "available_memory_bytes", lambda: 10**6)
    monkeypatch.setattr(evaluate, "Recorder", _fail_if_run)
    out = tmp_path / "emissions.csv"
    assert cli.run(command.main, ["--eval-index", "6", "--vehicles", "200", "--emissions", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    need = evaluate.run_memory_bytes(200, load_drive(evaluate.eval_drive(6)).n_steps - 1, emissions=True)
    assert len(err) == 1 and err[0].startswith("error: a run of 200 vehicles over ")
    assert f"needs about {need / 1e9:.2f} GB of memory" in err[0] and "0.00 GB is available" in err[0]
    assert "--vehicles" in err[0] and not any(tmp_path.iterdir())
    with pytest.raises(evaluate.RunTooLargeError, match="GB of memory"):  # the library refuses it too
        evaluate.simulate(load_drive(evaluate.eval_drive(6)), evaluate.Platoon.build(200), IDMController())


def test_the_memory_estimate_covers_what_a_run_allocates():
    """tracemalloc's peak of a whole run (simulation, record, scoring) stays within the estimate."""
    import tracemalloc

    drive = load_drive(evaluate.eval_drive(6))
    n_vehicles, n_steps = 100, 2000
    tracemalloc.start()
    try:
        evaluate.simulate(drive, evaluate.Platoon.build(n_vehicles, av_every=25), IDMController(),
                          n_steps=n_steps)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = evaluate.run_memory_bytes(n_vehicles, n_steps)
    assert 0.5 * estimate < peak <= estimate
    assert evaluate.available_memory_bytes() is None or evaluate.available_memory_bytes() > 0


@pytest.mark.parametrize("steps", ["-1", "0", "x"])
def test_evaluate_steps_must_be_at_least_one(capsys, steps):
    err = _usage_error(capsys, command.main, ["--eval-index", "1", "--steps", steps])
    allowed = f"expected an integer >= {evaluate.MIN_STEPS}"
    assert (f"argument --steps: {allowed}, got {steps!r}" in err if steps != "x"
            else f"argument --steps: invalid int value: 'x'; {allowed}" in err)


def test_evaluate_steps_beyond_the_drive(capsys):
    n_steps = load_drive(evaluate.eval_drive(1)).n_steps - 1
    assert cli.run(command.main, ["--eval-index", "1", "--steps", str(n_steps + 1)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: --steps {n_steps + 1}: ") and f"{n_steps} steps" in err[0]


def _strict(text: str) -> dict:
    def refuse(constant):
        raise AssertionError(f"{constant} is not JSON")

    return json.loads(text, parse_constant=refuse)


def test_evaluate_json_is_strict_and_says_why_a_value_is_missing(capsys):
    assert cli.run(command.main, ["--eval-index", "1", "--steps", "5", "--json"]) == 0
    record = _strict(capsys.readouterr().out.strip().splitlines()[-1])
    missing = [k for k, v in record.items() if v is None or (isinstance(v, dict) and None in v.values())]
    assert "throughput_veh_per_h" in missing and sorted(missing) == sorted(record["missing"])
    assert all(isinstance(why, str) and why for why in record["missing"].values())
    assert "too short" in record["missing"]["throughput_veh_per_h"]
    assert evaluate.json_record({"a": float("nan"), "b": {1.0: float("inf")}, "c": 1.0}) == (
        '{"a": null, "b": {"1.0": null}, "c": 1.0, "missing": {"a": "not defined for this run", '
        '"b": "not defined for this run"}}')


@pytest.mark.parametrize(("argv", "flag", "words"), [
    (["--eval-index", "abc"], "--eval-index", "expected an evaluation drive 1..6 or 'all', got 'abc'"),
    (["--eval-index", "1", "--seed", "-1"], "--seed", "expected an integer >= 0, got '-1'"),
    (["--eval-index", "1", "--av-every", "0"], "--av-every", "expected an integer >= 1, got '0'"),
    (["--eval-index", "1", "--controller", "acc", "--set-speed", "40"], "--set-speed",
     "expected 'limit', 'planner' or a speed in [0, 35.76] m/s, got '40'"),
    (["--eval-index", "1", "--controller", "acc", "--time-gap", "1.3"], "--time-gap", "invalid choice: 1.3"),
])
def test_evaluate_flag_values_name_the_flag(capsys, argv, flag, words):
    assert f"argument {flag}: {words}" in _usage_error(capsys, command.main, argv)


def test_an_eval_index_out_of_range_names_the_flag(capsys):
    assert cli.run(command.main, ["--eval-index", "0"]) == 2
    assert capsys.readouterr().err.startswith("error: --eval-index: evaluation drive index must be in 1..6")


@pytest.mark.parametrize(("module", "argv", "flag"), [
    ("stress", ["--seed", "-1"], "--seed"), ("stress", ["--profiles", "0"], "--profiles"),
    ("grid", ["status", "grids/fidelity.toml", "--jobs", "0"], "--jobs"),
    ("sweep", ["s.toml", "--cpus", "0"], "--cpus"), ("grid", ["train", "g.toml", "--cpus", "0"], "--cpus"),
])
def test_integer_flags_of_the_other_commands_name_the_flag(capsys, module, argv, flag):
    import importlib

    main = importlib.import_module(f"trafficsmooth.{module}").main
    assert f"argument {flag}: expected an integer >= " in _usage_error(capsys, main, argv)


def test_a_model_file_that_is_not_a_model(tmp_path, capsys):
    bad = tmp_path / "model.zip"
    bad.write_bytes(b"PK\x03\x04 truncated")
    assert cli.run(command.main, ["--eval-index", "1", "--controller", "rl", "--model", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {bad}: not a readable trained model") and "Error:" not in err
    assert "saved by trafficsmooth train" in err


@pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")
def test_an_output_under_a_regular_file(tmp_path, capsys):
    from trafficsmooth.common.outputs import atomic_path
    from trafficsmooth.rl import export

    blocker = tmp_path / "somefile"
    blocker.write_text("a file, not a folder")
    assert cli.run(export.main, [str(MODEL), "--out", str(blocker / "x.onnx")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --out {blocker / 'x.onnx'}: {blocker} is a file, not a folder"]
    with pytest.raises(NotADirectoryError, match=f"cannot write .*: {blocker} is a file, not a folder"):
        with atomic_path(blocker / "deeper" / "x.csv"):
            pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["somefile"]


def _fast_drive(tmp_path, speed_kmh: float = 130.0):
    path = tmp_path / "fast.csv"
    path.write_text("\n".join(["Time,Velocity", *_rows(60, f"{speed_kmh}")]) + "\n")
    return path


def test_evaluate_has_the_spawn_rule_its_advice_names(tmp_path, capsys):
    import inspect

    from trafficsmooth.sim.simulator import SPAWN_RULES

    drive = _fast_drive(tmp_path)  # 36.1 m/s: above the itsc set's v0, so no IDM equilibrium gap
    argv = ["--drive", str(drive), "--idm", "itsc", "--vehicles", "5", "--json"]
    assert cli.run(command.main, argv) == 2
    assert "--spawn authors" in capsys.readouterr().err
    assert cli.run(command.main, [*argv, "--spawn", "authors"]) == 0
    assert _strict(capsys.readouterr().out.strip().splitlines()[-1])["spawn"] == "authors"
    default = inspect.signature(evaluate.simulate).parameters["spawn"].default
    assert cli.run(command.main, ["--drive", str(drive), "--vehicles", "5", "--json"]) == 0
    assert _strict(capsys.readouterr().out.strip().splitlines()[-1])["spawn"] == default
    assert f"{{{','.join(SPAWN_RULES)}}}" in _usage_error(capsys, command.main, [*argv, "--spawn", "nowhere"])


def test_interpolated_speeds_are_reported_by_file_and_row(tmp_path, capsys):
    body = _rows(60)
    body[5], body[20], body[21] = "0.5,", "2.0,", "2.1,"  # speeds missing in row 5 and rows 20-21
    path = tmp_path / "holes.csv"
    path.write_text("\n".join(["Time,Velocity", *body]) + "\n")
    assert cli.run(command.main, ["--drive", str(path), "--vehicles", "5", "--json"]) == 0
    captured = capsys.readouterr()
    warnings = [line for line in captured.err.splitlines() if line.startswith("warning: ")]
    assert len(warnings) == 1 and str(path) in warnings[0]
    assert "row 5 (line 7)" in warnings[0] and "rows 20-21 (lines 22-23)" in warnings[0]
    record = _strict(captured.out.strip().splitlines()[-1])
    assert len(record["repairs"]) == 1 and record["repairs"][0] in warnings[0]


# --------------------------------------------------------------------------------------------------------------
# the training environment


@pytest.mark.parametrize("planner", [True, False], ids=["planner", "no_planner"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_action_is_a_value_error_in_the_gymnasium_env(planner, bad):
    import gymnasium as gym

    from trafficsmooth import ENV_ID

    env = gym.make(ENV_ID, speed_planner=planner)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="the action is not finite"):
        env.step(np.array([bad], dtype=np.float32))
    obs, reward, *_ = env.step(np.zeros(1, dtype=np.float32))  # the platoon is unharmed
    assert np.isfinite(obs).all() and np.isfinite(reward)


@pytest.mark.parametrize("fast", [False, True], ids=["numpy", "numba"])
@pytest.mark.parametrize("planner", [True, False], ids=["planner", "no_planner"])
def test_a_non_finite_action_is_a_value_error_in_the_vecenv(planner, fast):
    from trafficsmooth.rl import fast as fast_kernel
    from trafficsmooth.rl.env import EnvConfig, TrafficSmoothingVecEnv

    if fast and not fast_kernel.available():
        pytest.skip("numba is not installed")
    env = TrafficSmoothingVecEnv(2, EnvConfig(speed_planner=planner), seed=0, fast=fast)
    env.reset()
    with pytest.raises(ValueError, match=r"the action is not finite: nan for environment 1 \(1 of 2\)"):
        env.step(np.array([[0.0], [np.nan]], dtype=np.float32))
    obs, reward, _, _ = env.step(np.zeros((2, 1), dtype=np.float32))
    assert np.isfinite(obs).all() and np.isfinite(reward).all()


def test_a_non_finite_av_command_in_the_simulator():
    from trafficsmooth.sim.simulator import Simulator

    from .test_sim import constant_leader

    sim = Simulator(evaluate.Platoon.build(5, av_every=2), constant_leader(20.0, n_steps=10))
    before = sim.state.copy()
    with pytest.raises(ValueError, match="the AV command is not finite"):
        sim.step(np.array([0.0, np.nan, 0.0]))
    assert np.array_equal(sim.state.x, before.x) and np.array_equal(sim.state.v, before.v) and sim.k == 0


def test_the_available_memory_counts_a_cgroups_inactive_page_cache_as_free(tmp_path):
    """memory.current includes the page cache (the drives just read): its inactive part is reclaimable."""
    (tmp_path / "meminfo").write_text("MemTotal: 100000000 kB\nMemAvailable: 90000000 kB\n")
    cgroup = tmp_path / "cgroup"
    cgroup.mkdir()
    (cgroup / "memory.max").write_text(f"{8 * 2**30}\n")
    (cgroup / "memory.current").write_text(f"{8 * 2**30 - 2**20}\n")  # at the limit, mostly page cache
    (cgroup / "memory.stat").write_text(f"anon {2**30}\ninactive_file {6 * 2**30}\nactive_file 0\n")
    have = evaluate.available_memory_bytes(tmp_path / "meminfo", cgroup)
    assert have == 2**20 + 6 * 2**30
    (cgroup / "memory.max").write_text("max\n")
    assert evaluate.available_memory_bytes(tmp_path / "meminfo", cgroup) == 90000000 * 1024
