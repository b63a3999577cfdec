"""The one call that starts every notebook (trafficsmooth.notebook.preamble.start) and the declared checks of its
parameters (trafficsmooth.notebook.spec): checked values back in the notebook's namespace, the run's folders,
models, smoke cuts and records; a spec that misses or invents a parameter is the notebook's mistake."""

from __future__ import annotations

import pytest

from trafficsmooth.notebook import spec
from trafficsmooth.notebook.notebook_run import declared_parameters
from trafficsmooth.notebook.params import ParameterError
from trafficsmooth.notebook.preamble import Run, start
from trafficsmooth.notebook.smoke import SMOKE

FIG5 = {
    "model_seed": spec.integer(0),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "drive_index": spec.integer(1, 6),
    "n_vehicles": spec.integer(2, 2000),
    "av_every": spec.integer(1, "n_vehicles"),
    "n_steps": spec.integer(10, optional=True),
    "lane_changes": spec.lane_changes(),
}
SMOOTHING = {
    "seeds": spec.integers(0),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "drives": spec.integers(1, 6),
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
}


def _models(folder, tags):
    for tag in tags:
        (folder / tag).mkdir(parents=True)
        (folder / tag / "model.zip").write_bytes(b"")


def test_the_builders_check_and_name_the_parameter():
    assert spec.integers(0)("seeds", "0 1", {}) == [0, 1]
    assert spec.integer(1, "n_vehicles")("av_every", 25, {"n_vehicles": 200}) == 25
    assert spec.number(0.0, "v_max")("claimed_boundary", 18, {"v_max": 35.0}) == 18.0
    assert spec.suffix()("suffix", None, {"speed_planner": False}) == "_noplanner"
    assert spec.choices(["fs", "pi"], allow_empty=True)("classic", "fs pi", {}) == ["fs", "pi"]
    for check, value, checked in [(spec.integer(1, "n_vehicles"), 25, {"n_vehicles": 20}),
                                  (spec.number(0.0, "v_max"), 40.0, {"v_max": 35.0}),
                                  (spec.boolean(), "yes", {}), (spec.text(), "", {}),
                                  (spec.lane_changes(optional=False), None, {}), (spec.positive(), 0, {})]:
        with pytest.raises(ParameterError, match="'p'"):
            check("p", value, checked)
    with pytest.raises(KeyError, match="n_vehicles"):  # a bound naming a parameter not checked yet
        spec.integer(1, "n_vehicles")("av_every", 25, {})


def test_start_puts_the_checked_values_back_and_places_the_run(tmp_path, capsys):
    ns = declared_parameters("smoothing") | {"smoke": True, "out_dir": str(tmp_path / "out"),
                                               "models_dir": str(tmp_path / "m"), "seeds": "2 0 1",
                                               "speed_planner": False}
    run = start("smoothing", ns, SMOOTHING, models="seeds", cut=("seeds", "n_vehicles", "n_steps"))
    assert isinstance(run, Run) and run.smoke and run.out_dir == (tmp_path / "out").resolve() and run.out_dir.is_dir()
    assert ns["seeds"] == [2, 0, 1] and ns["suffix"] == "_noplanner" and ns["out_dir"] == (tmp_path / "out").resolve()
    assert list(run.params) == list(declared_parameters("smoothing"))
    assert run.seed is None and run.data_root is None and run.models_dir == (tmp_path / "m").resolve()
    assert vars(run.effective) == dict(seeds=[2, 0], n_vehicles=SMOKE.n_vehicles, n_steps=SMOKE.n_steps)
    assert run.model_seeds == (2, 0) and run.speed_planner is False
    assert "outputs in" in capsys.readouterr().out


def test_the_models_of_a_run(tmp_path):
    _models(tmp_path / "m", ["planner_seed3", "planner_seed0", "planner_seed1"])
    ns = declared_parameters("smoothing") | {"out_dir": str(tmp_path / "out"), "models_dir": str(tmp_path / "m"),
                                               "seeds": [3, 0]}
    run = start("smoothing", ns, SMOOTHING, models="seeds", cut=("seeds",))
    assert run.models == {3: tmp_path / "m" / "planner_seed3" / "model.zip",
                          0: tmp_path / "m" / "planner_seed0" / "model.zip"}
    assert list(run.tags) == ["planner_seed3", "planner_seed0"]
    with pytest.raises(RuntimeError, match="not one"):
        run.model  # noqa: B018
    ns = declared_parameters("fig5_av_gap") | {"out_dir": str(tmp_path / "out"), "models_dir": str(tmp_path / "m"),
                                                 "model_seed": 1}
    run = start("fig5_av_gap", ns, FIG5, models="model_seed", cut=("n_steps",))
    assert (run.tag, run.model) == ("planner_seed1", tmp_path / "m" / "planner_seed1" / "model.zip")
    assert run.seed == 0 and vars(run.effective) == {"n_steps": None}
    ns["model_seed"] = 2
    with pytest.raises(FileNotFoundError, match="planner_seed2"):
        start("fig5_av_gap", ns, FIG5, models="model_seed").models  # noqa: B018


def test_a_bad_value_stops_before_anything_is_written(tmp_path):
    ns = declared_parameters("fig5_av_gap") | {"out_dir": str(tmp_path / "out"), "n_vehicles": 20, "av_every": 25}
    with pytest.raises(ParameterError, match="'av_every'"):
        start("fig5_av_gap", ns, FIG5)
    assert not (tmp_path / "out").exists() and ns["av_every"] == 25


def test_a_spec_that_misses_or_invents_a_parameter_is_the_notebooks_mistake(tmp_path):
    ns = declared_parameters("fig5_av_gap") | {"out_dir": str(tmp_path / "out")}
    partial = {k: v for k, v in FIG5.items() if k != "lane_changes"}
    with pytest.raises(TypeError, match="no check for \\['lane_changes'\\]"):
        start("fig5_av_gap", ns, partial)
    with pytest.raises(TypeError, match="not declared: \\['workers'\\]"):
        start("fig5_av_gap", ns, FIG5 | {"workers": spec.integer(1)})
    with pytest.raises(TypeError, match="checked by start itself"):
        start("fig5_av_gap", ns, FIG5 | {"seed": spec.integer(0)})
    with pytest.raises(TypeError, match="smoke mode cuts only"):
        start("fig5_av_gap", ns, FIG5, cut=("av_every",))
    assert not (tmp_path / "out").exists()


def test_the_record_names_the_runs_parameters_and_seed(tmp_path):
    ns = declared_parameters("fig5_av_gap") | {"out_dir": str(tmp_path / "out"), "seed": 4, "suffix": "_x"}
    run = start("fig5_av_gap", ns, FIG5)
    rec = run.record(note="x")
    assert rec["seed"] == 4 and rec["note"] == "x"
    assert rec["parameters"]["suffix"] == "_x" and rec["parameters"]["seed"] == 4
    assert set(rec["parameters"]) == set(declared_parameters("fig5_av_gap"))


def test_the_cell_again_in_a_live_session(tmp_path):
    """Run again after the notebook ran: the names its cells bind are not unknown parameters, a new name is."""
    ns = declared_parameters("smoothing") | {"out_dir": str(tmp_path / "out"), "models_dir": str(tmp_path / "m")}
    ns["NB"] = start("smoothing", ns, SMOOTHING)
    ns |= {"DATA_ROOT": None, "SEEDS": [0, 1], "smoothing": object()}
    assert start("smoothing", ns, SMOOTHING).out_dir == (tmp_path / "out").resolve()
    with pytest.raises(ParameterError, match="'vmax'"):
        start("smoothing", ns | {"vmax": 3}, SMOOTHING)
