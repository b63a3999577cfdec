"""The notebooks of notebooks/: committed clean, parameterised, runnable in smoke mode; and the library behind them.

1. Every notebook has no outputs and no execution counts, and its first code cell is tagged "parameters"
   with the project's common parameters; each X.ipynb has the cells of its jupytext pair X.py (the source).
2. (slow) Every notebook runs through papermill with ``-p smoke True`` into a temporary folder and writes
   the files expected of it (a generic "something was written" for notebooks not listed here); the
   speed-planner ablation path (train + table1 with ``speed_planner=False``) runs too.
3. A bad parameter value stops in the validation cell, the cell right after the parameters, with an error
   naming the parameter.
"""

from __future__ import annotations

import ast
import importlib.util
import json
from pathlib import Path

import nbformat
import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[1]
NB_DIR = REPO / "notebooks"
NOTEBOOKS = sorted(p.stem for p in NB_DIR.glob("*.ipynb"))
COMMON_PARAMETERS = {"smoke", "out_dir", "data_root"}
"""Parameters every notebook of the project has (the ones that read or train models also have ``models_dir``, and
only they; ``seed`` only the ones with random draws)."""

# Expected outputs of each notebook in smoke mode, relative to the temporary root (out/ and models/).
FIG = ("png", "pdf", "json")
TAB = ("csv", "md", "json")


def _files(stem: str, exts) -> list[str]:
    return [f"out/{stem}.{e}" for e in exts]


EXPECTED: dict[str, list[str]] = {
    "train": _files("training_curves", FIG) + _files("training_summary", TAB)
    + [f"models/planner_seed{s}/{f}" for s in (0, 1) for f in ("model.zip", "model.json", "progress.csv")],
    "data_overview": _files("fig3_eval_drives", FIG) + _files("training_drives", FIG)
    + _files("drive_catalogue", TAB),
    "models_overview": _files("fuel_map", FIG) + _files("idm_string_stability", FIG),
    "fig2_av_speeds": _files("fig2_av_speeds", FIG),
    "fig4_time_space": _files("fig4_time_space", FIG),
    "fig5_av_gap": _files("fig5_av_gap", FIG),
    "table1_mpg": _files("table1_mpg", TAB) + _files("table1_mpg_layout", TAB) + _files("table1_runs", TAB)
    + _files("mpg_by_seed", TAB) + _files("table1_summary", TAB) + _files("table1_mpg_layout_x_ge_0", TAB)
    + _files("table1_dots", FIG),
    "fidelity": _files("fidelity_grid", TAB) + _files("fidelity_cells", TAB) + _files("fidelity_table1_dots", FIG)
    + _files("fidelity_av_smoothing", FIG),
    "smoothing": _files("smoothing_drive6", FIG) + _files("smoothing_all_drives", FIG)
    + _files("smoothing_all_drives_lagged", FIG) + _files("fig2_smoothing_table", TAB) + _files("smoothing_slots", TAB),
    "sumo_validation": _files("sumo_validation_traces", FIG) + _files("sumo_validation_gains", FIG)
    + _files("sumo_validation_time_space", FIG) + _files("sumo_validation_multilane", FIG),
    "classic_controllers": _files("classic_controllers", FIG) + _files("classic_controllers", TAB)
    + _files("classic_controllers_summary", TAB) + _files("classic_controllers_runs", TAB),
    "penetration_sweep": _files("penetration_sweep", FIG) + _files("penetration_sweep_runs", TAB)
    + _files("penetration_sweep_summary", TAB),
    "gap_threshold_sweep": _files("gap_threshold_sweep", FIG) + _files("gap_threshold_runs", TAB)
    + _files("gap_threshold_summary", TAB),
    "generalisation": _files("generalisation", FIG) + _files("generalisation_runs", TAB)
    + _files("generalisation_weakest", TAB),
    "speed_planner": _files("speed_planner_drives", FIG) + _files("synthetic_vs_real_inrix", FIG),
    "acc_controller": _files("acc_table1", TAB) + _files("acc_runs", TAB) + _files("acc_shares", TAB)
    + _files("acc_per_av", TAB) + _files("acc_set_speed_trace", TAB) + _files("acc_action_summary", TAB)
    + _files("acc_table1_dots", FIG)
    + _files("acc_smoothing_per_av", FIG) + _files("acc_set_speed_drive6", FIG),
    "multiagent": _files("multiagent_table1", TAB) + _files("multiagent_runs", TAB) + _files("multiagent_shares", TAB)
    + _files("multiagent_per_av", TAB) + _files("multiagent_per_av_trend", TAB) + _files("multiagent_penetration", TAB)
    + _files("multiagent_penetration_runs", TAB) + _files("multiagent_table1_dots", FIG)
    + _files("multiagent_smoothing_per_av", FIG) + _files("multiagent_penetration", FIG),
    "lane_change_seeds": _files("lane_change_seeds", FIG) + _files("lane_change_seeds", TAB)
    + _files("lane_change_seeds_runs", TAB) + _files("table1_lc_percentiles", TAB),
}
USES_MODELS = {"train", "acc_controller", "multiagent", "fig2_av_speeds", "fig4_time_space", "fig5_av_gap",
               "table1_mpg", "smoothing",
               "classic_controllers", "penetration_sweep", "gap_threshold_sweep", "generalisation",
               "lane_change_seeds", "planner_ablation", "sumo_validation", "eval_drive_choice"}

# Smoke runs: train first and table1 last only to share their tiny models and runs (every notebook trains
# the smoke models it needs when they are missing, and the planner ablation makes both Table I runs first when
# they are missing: any one runs alone), then the ablation (no-planner training and table, the comparison).
TABLE1_RUNS = {"runs_with": {}, "runs_without": {"speed_planner": False}}
"""The planner ablation's inputs: the parameter naming each runs table, and the table1_mpg run that writes it."""
ABLATION = [
    ("train", {"speed_planner": False},
     [*_files("training_curves_noplanner", FIG), "models/noplanner_seed0/model.zip"]),
    ("table1_mpg", {"speed_planner": False},
     _files("table1_mpg_noplanner", TAB) + _files("mpg_by_seed_noplanner", TAB)),
    ("planner_ablation", {}, _files("planner_ablation", TAB) + _files("planner_ablation_by_seed", TAB)
     + _files("planner_use", TAB) + _files("planner_ablation_ci", TAB)),
    ("eval_drive_choice", {}, _files("eval_drive_candidates", TAB)),
]
EXPECTED["planner_ablation"] = ABLATION[-2][2]
EXPECTED["eval_drive_choice"] = ABLATION[-1][2]
_first = [n for n in ("train", "lane_change_calibration") if n in NOTEBOOKS]
_last = [n for n in ("table1_mpg",) if n in NOTEBOOKS]
_ablation_only = {"planner_ablation", "eval_drive_choice"}
SMOKE_RUNS = [(n, {}, EXPECTED.get(n))
              for n in _first + [n for n in NOTEBOOKS if n not in _first + _last + sorted(_ablation_only)] + _last]
SMOKE_RUNS += [r for r in ABLATION if r[0] in NOTEBOOKS]


def _read(name: str) -> nbformat.NotebookNode:
    return nbformat.read(NB_DIR / f"{name}.ipynb", as_version=4)


def _parameter_names(source: str) -> set[str]:
    names = set()
    for node in ast.parse(source).body:
        if isinstance(node, ast.Assign):
            names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def _parameter_defaults(name: str) -> dict:
    """The default values of a notebook's parameters (its parameters cell, executed)."""
    code = next(c for c in _read(name).cells if c.cell_type == "code")
    ns: dict = {}
    exec(code.source, ns)  # the notebook's own parameters cell
    return {k: ns[k] for k in _parameter_names(code.source)}


def _papermill():
    return pytest.importorskip("papermill")


def _execute(name: str, out_nb: Path, parameters: dict) -> None:
    pm = _papermill()
    pm.execute_notebook(str(NB_DIR / f"{name}.ipynb"), str(out_nb), parameters=parameters, kernel_name="python3",
                        cwd=str(NB_DIR), progress_bar=False)


# --------------------------------------------------------------------------------------------------------------
# 1. committed clean


def test_there_are_notebooks():
    assert set(EXPECTED) <= set(NOTEBOOKS), f"missing notebooks: {sorted(set(EXPECTED) - set(NOTEBOOKS))}"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_is_committed_without_outputs(name):
    nb = _read(name)
    dirty = [i for i, c in enumerate(nb.cells)
             if c.cell_type == "code" and (c.get("outputs") or c.get("execution_count") is not None)]
    assert not dirty, (f"{name}.ipynb: cells {dirty} have outputs or execution counts; clear them before "
                       "committing (jupyter nbconvert --clear-output --inplace, or regenerate)")


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_has_parameters_cell(name):
    nb = _read(name)
    code = [c for c in nb.cells if c.cell_type == "code"]
    tagged = [i for i, c in enumerate(code) if "parameters" in c.metadata.get("tags", [])]
    assert tagged == [0], f"{name}.ipynb: the first code cell (only) must be tagged 'parameters', got {tagged}"
    names = _parameter_names(code[0].source)
    required = COMMON_PARAMETERS | ({"models_dir"} if name in USES_MODELS else set())
    assert required <= names, f"{name}.ipynb: the parameters cell lacks {sorted(required - names)}"
    assert ("models_dir" in names) is (name in USES_MODELS), f"{name}.ipynb: models_dir without models, or models"
    assert "common interface" not in code[0].source, f"{name}.ipynb: a parameter kept only for a common interface"
    assert len(code) > 1, f"{name}.ipynb: no validation cell after the parameters"


def _cell_contents(nb) -> list[tuple[str, str, list[str]]]:
    return [(c.cell_type, c.source, list(c.metadata.get("tags", []))) for c in nb.cells]


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_has_the_cells_of_its_percent_script(name):
    jupytext = pytest.importorskip("jupytext")
    script = NB_DIR / f"{name}.py"
    assert script.is_file(), f"notebooks/{name}.ipynb has no pair notebooks/{name}.py: run make notebooks"
    assert _cell_contents(_read(name)) == _cell_contents(jupytext.read(script)), (
        f"notebooks/{name}.ipynb and notebooks/{name}.py differ: run make notebooks (jupytext --sync), "
        "which keeps the one edited last")


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_notebook_dependencies_follow_the_imports():
    deps = _script("notebook_deps")
    fig2 = {p.relative_to(deps.LIB).as_posix() for p in deps.library_files(NB_DIR / "fig2_av_speeds.py")}
    assert {"sim/simulator.py", "rl/env.py", "rl/policy.py", "evaluation/scenarios.py", "__init__.py",
            "sim/__init__.py"} <= fig2  # imported, directly or not (a subpackage's __init__ runs first)
    assert not {"studies/sweep.py", "studies/grid.py", "sim/stress.py"} & fig2  # never imported by that notebook
    calib = {p.relative_to(deps.LIB).as_posix() for p in deps.library_files(NB_DIR / "lane_change_calibration.py")}
    assert "studies/lane_calibration/__init__.py" in calib and "studies/lane_calibration/fits.py" in calib


def test_notebook_pairs_script_finds_and_clears_outputs(tmp_path):
    pairs = _script("notebook_pairs")
    for ext in ("py", "ipynb"):
        (tmp_path / f"fig5_av_gap.{ext}").write_bytes((NB_DIR / f"fig5_av_gap.{ext}").read_bytes())
    nb_path = tmp_path / "fig5_av_gap.ipynb"
    assert pairs.problems(nb_path) == []
    before = nb_path.stat().st_mtime_ns
    assert pairs.clear(nb_path) is False and nb_path.stat().st_mtime_ns == before  # nothing to clear: untouched
    nb = nbformat.read(nb_path, as_version=4)
    code = next(c for c in nb.cells if c.cell_type == "code")
    code.outputs, code.execution_count = [nbformat.v4.new_output("stream", text="x")], 3
    nbformat.write(nb, nb_path)
    assert pairs.problems(nb_path) == ["fig5_av_gap.ipynb has outputs"]
    assert pairs.clear(nb_path) is True and pairs.problems(nb_path) == []
    (tmp_path / "fig5_av_gap.py").write_text((tmp_path / "fig5_av_gap.py").read_text() + "\n# %%\nx = 1\n")
    assert pairs.problems(nb_path) == ["fig5_av_gap.ipynb and fig5_av_gap.py differ"]


def test_every_percent_script_has_its_notebook():
    orphans = sorted(p.name for p in NB_DIR.glob("*.py") if not p.with_suffix(".ipynb").is_file())
    assert not orphans, f"notebooks/{orphans} have no .ipynb: run make notebooks"


# --------------------------------------------------------------------------------------------------------------
# 2. smoke runs


@pytest.fixture(scope="module")
def smoke_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("notebooks_smoke")
    (root / "out").mkdir()
    (root / "models").mkdir()
    (root / "executed").mkdir()
    return root


@pytest.fixture(scope="module")
def explicit_data_root():
    """The data folder, given to every smoke run as ``data_root`` while ``$I24_DATA`` points nowhere: a
    notebook, or a library call in it, that looked the data up by itself instead of from its parameter
    fails (the kernels inherit this environment)."""
    from trafficsmooth.data.drives import DataNotFoundError, data_root

    try:
        root = str(data_root(None).resolve())
    except DataNotFoundError as e:
        pytest.skip(str(e))
    mp = pytest.MonkeyPatch()
    mp.setenv("I24_DATA", str(REPO / "no-such-folder" / "i24"))
    yield root
    mp.undo()


def _snapshot(root: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file() and "executed" not in p.parts}


def _smoke_params(smoke_root: Path, data_root: str, **extra) -> dict:
    return {"smoke": True, "out_dir": str(smoke_root / "out"), "models_dir": str(smoke_root / "models"),
            "data_root": data_root, **extra}


def _run_smoke(smoke_root: Path, data_root: str, name: str, extra: dict) -> None:
    tag = "-".join(f"{k}{v}" for k, v in extra.items())
    _execute(name, smoke_root / "executed" / f"{name}{tag}.ipynb", _smoke_params(smoke_root, data_root, **extra))


def _ensure_table1_runs(smoke_root: Path, data_root: str) -> None:
    """The two Table I runs tables the planner ablation reads, made by table1_mpg if missing."""
    params = _parameter_defaults("planner_ablation")
    for key, extra in TABLE1_RUNS.items():
        if not (smoke_root / "out" / params[key]).is_file():
            _run_smoke(smoke_root, data_root, "table1_mpg", extra)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "extra", "expected"), SMOKE_RUNS,
                         ids=[n + ("-" + "-".join(f"{k}={v}" for k, v in e.items()) if e else "")
                              for n, e, _ in SMOKE_RUNS])
def test_notebook_smoke_run(smoke_root, explicit_data_root, name, extra, expected):
    if name in ("planner_ablation", "eval_drive_choice"):
        _ensure_table1_runs(smoke_root, explicit_data_root)
    before = _snapshot(smoke_root)
    params = _smoke_params(smoke_root, explicit_data_root, **extra)
    if "models_dir" not in _parameter_defaults(name):
        params.pop("models_dir")
    tag = "-".join(f"{k}{v}" for k, v in extra.items())
    _execute(name, smoke_root / "executed" / f"{name}{tag}.ipynb", params)
    after = _snapshot(smoke_root)
    if expected is None:  # a notebook this test knows nothing about: it must write something non-empty
        written = [p for p, m in after.items() if before.get(p) != m and p.stat().st_size > 0]
        assert written, f"{name}.ipynb wrote no file under {smoke_root}"
        return
    missing = [f for f in expected if not (smoke_root / f).is_file()]
    empty = [f for f in expected if (smoke_root / f).is_file() and (smoke_root / f).stat().st_size == 0]
    assert not missing and not empty, f"{name}.ipynb: missing {missing}, empty {empty}"
    stale = [f for f in expected if before.get(smoke_root / f) == after.get(smoke_root / f)]
    assert not stale, f"{name}.ipynb did not (re)write {stale}"
    for f in expected:
        if f.startswith("out/") and f.endswith(".json"):
            rec = json.loads((smoke_root / f).read_text())
            assert {"parameters", "seed", "data_sha256", "git_commit"} <= set(rec), f"{f}: incomplete provenance"
            assert rec["parameters"]["smoke"] is True
            assert rec["parameters"].get("data_root") in (None, "<data>"), f"{f}: data_root not portable"


# --------------------------------------------------------------------------------------------------------------
# 3. bad parameters stop in the validation cell


def _failing_cell_follows_parameters(nb_path: Path) -> bool:
    nb = nbformat.read(nb_path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    injected = [i for i, c in enumerate(code) if "injected-parameters" in c.metadata.get("tags", [])]
    assert injected, "papermill did not inject the parameters"
    nxt = code[injected[0] + 1]
    return any(o.get("output_type") == "error" for o in nxt.get("outputs", []))


BAD_PARAMETERS = [
    ("train", {"lane_changes_in_training": True}, ["lane_changes_in_training", "not supported"]),
    ("fig2_av_speeds", {"drive_index": 9}, ["drive_index"]),
    ("table1_mpg", {"seeds": "zero one"}, ["seeds"]),
    ("fidelity", {"configurations": ["no_such_configuration"]}, ["configurations"]),
    ("smoothing", {"drives": [7]}, ["drives"]),
    ("classic_controllers", {"classic": ["mpc"]}, ["classic[0]"]),
    ("penetration_sweep", {"penetrations": [0]}, ["penetrations"]),
    ("gap_threshold_sweep", {"thresholds": [[120, 6, 1]]}, ["thresholds[0]", "pair"]),
    ("gap_threshold_sweep", {"retrained": "no/such/grid.toml"}, ["retrained", "no grid file"]),
    ("generalisation", {"directions": ["north"]}, ["directions[0]"]),
]


@pytest.mark.parametrize(("name", "params", "words"), [b for b in BAD_PARAMETERS if b[0] in NOTEBOOKS],
                         ids=[b[0] for b in BAD_PARAMETERS if b[0] in NOTEBOOKS])
def test_bad_parameter_is_named(tmp_path, name, params, words):
    pm = _papermill()
    out = tmp_path / f"{name}.ipynb"
    with pytest.raises(pm.PapermillExecutionError) as err:
        _execute(name, out, {"out_dir": str(tmp_path / "out"), **params})
    assert err.value.ename in ("ValueError", "ParameterError"), err.value.ename
    for w in words:
        assert w in err.value.evalue, f"{w!r} not in the error: {err.value.evalue}"
    assert _failing_cell_follows_parameters(out), "the error was not raised in the validation cell"
    assert not (tmp_path / "out").exists(), "the notebook wrote outputs before validating its parameters"


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_bad_smoke_value_is_named(tmp_path, name):
    pm = _papermill()
    out = tmp_path / f"{name}.ipynb"
    with pytest.raises(pm.PapermillExecutionError) as err:
        _execute(name, out, {"smoke": "maybe", "out_dir": str(tmp_path / "out")})
    assert "smoke" in err.value.evalue, err.value.evalue
    assert _failing_cell_follows_parameters(out), "the error was not raised in the validation cell"


# --------------------------------------------------------------------------------------------------------------
# The library behind the notebooks (fast)


def test_parameter_checks_name_the_parameter():
    from trafficsmooth.notebook import params

    assert params.check_int_list("seeds", "0 1, 2") == [0, 1, 2]
    assert params.check_int_list("seeds", 3) == [3]
    assert params.check_suffix("suffix", None, speed_planner=False) == "_noplanner"
    assert params.check_lane_changes("lc", "none") is None
    for call, name in [(lambda: params.check_bool("smoke", "yes"), "smoke"),
                       (lambda: params.check_int("n_steps", True), "n_steps"),
                       (lambda: params.check_int("drive_index", 7, 1, 6), "drive_index"),
                       (lambda: params.check_int_list("seeds", [0, 0]), "seeds"),
                       (lambda: params.check_int_list("seeds", []), "seeds"),
                       (lambda: params.check_float("v_max", float("nan")), "v_max"),
                       (lambda: params.check_lane_changes("lane_changes", "sometimes"), "lane_changes"),
                       (lambda: params.check_dir("data_root", "/no/such/folder", must_exist=True), "data_root")]:
        with pytest.raises(ValueError, match=name):
            call()


def test_common_checks_normalise_and_name_the_parameter(tmp_path):
    from trafficsmooth.notebook import params

    common = params.check_common(False, str(tmp_path / "out"), "../models", str(tmp_path), 3)
    assert common == (False, tmp_path / "out", (params.notebook_dir() / "../models").resolve(), tmp_path, 3)
    assert common.models_dir.name == "models" and common.models_dir.is_absolute()
    assert params.check_common(True, str(tmp_path), "ignored", None, 0, models=False).models_dir is None
    for args, name in [((1, tmp_path, tmp_path, None, 0), "smoke"), ((False, "", tmp_path, None, 0), "out_dir"),
                       ((False, tmp_path, None, None, 0), "models_dir"),
                       ((False, tmp_path, tmp_path, tmp_path / "missing", 0), "data_root"),
                       ((False, tmp_path, tmp_path, None, -1), "seed")]:
        with pytest.raises(ValueError, match=name):
            params.check_common(*args)


def test_get_models_gives_paths_by_seed_and_by_tag(tmp_path):
    from trafficsmooth.notebook.registry import get_models

    for s in (0, 2):
        (tmp_path / f"noplanner_seed{s}").mkdir()
        (tmp_path / f"noplanner_seed{s}" / "model.zip").write_bytes(b"")
    paths, tags = get_models(tmp_path, [2, 0], speed_planner=False)
    assert paths == {2: tmp_path / "noplanner_seed2" / "model.zip", 0: tmp_path / "noplanner_seed0" / "model.zip"}
    assert tags == {"noplanner_seed2": paths[2], "noplanner_seed0": paths[0]}
    with pytest.raises(FileNotFoundError, match="noplanner_seed1"):
        get_models(tmp_path, [0, 1], speed_planner=False)


def test_smoke_limits_are_one_table():
    from trafficsmooth.notebook.smoke import SMOKE, effective

    full = effective(False, n_vehicles=200, n_steps=None, seeds=[0, 1, 2, 3], drives=[1, 6], workers=2)
    assert vars(full) == dict(n_vehicles=200, n_steps=None, seeds=[0, 1, 2, 3], drives=[1, 6], workers=2)
    cut = effective(True, n_vehicles=200, n_steps=None, seeds=[3, 1, 2], drives=[6, 5, 4], workers=2)
    assert vars(cut) == dict(n_vehicles=SMOKE.n_vehicles, n_steps=SMOKE.n_steps, seeds=[3, 1],
                             drives=[6, 5], workers=1)
    assert effective(True, n_steps=100).n_steps == 100  # below the limit: kept
    assert effective(True, n_steps=None, many_runs=True).n_steps == SMOKE.n_steps_many
    # no notebook spells a limit of the shared dimensions itself (lane_change_calibration has smoke cuts of its
    # own dimensions: drives per direction, events per fit piece, bootstrap draws)
    import re

    own = re.compile(r"(n_vehicles|n_steps|seeds|drives|workers)\b[^\n]*\bif smoke else")
    for nb in sorted(p for p in NB_DIR.glob("*.py") if p.stem != "lane_change_calibration"):
        hits = [ln for ln in nb.read_text().splitlines() if own.search(ln) and "effective(" not in ln]
        assert not hits, f"{nb.name} spells smoke limits itself: {hits}"


def test_models_root_keeps_smoke_models_away_from_real_ones(tmp_path):
    from trafficsmooth.common.paths import REPO_ROOT
    from trafficsmooth.notebook.registry import model_tag, models_root

    assert models_root(REPO_ROOT / "models", tmp_path, smoke=True) == tmp_path.resolve() / "smoke_models"
    assert models_root(REPO_ROOT / "models", tmp_path, smoke=False) == (REPO_ROOT / "models").resolve()
    assert models_root(tmp_path / "m", tmp_path, smoke=True) == (tmp_path / "m").resolve()
    assert model_tag(2, False) == "noplanner_seed2"


def test_paper_table1_constant_matches_the_paper_source():
    """PAPER_TABLE1 against Table I of ../shared/paper/paper.tex (skipped where the paper is absent)."""
    import re

    from trafficsmooth.common.paths import REPO_ROOT
    from trafficsmooth.studies import table1

    tex = REPO_ROOT.parent / "shared" / "paper" / "paper.tex"
    if not tex.is_file():
        pytest.skip(f"no paper source at {tex}")
    rows = re.findall(r"^\s*([1-6]) & \+([\d.]+)\\% & \+([\d.]+)\\% & \+([\d.]+)\\% & \+([\d.]+)\\%",
                      tex.read_text(), flags=re.M)
    assert len(rows) == 6
    columns = list(table1.PAPER_TABLE1)
    for index, *values in rows:
        for col, v in zip(columns, values, strict=True):
            assert table1.PAPER_TABLE1[col][int(index) - 1] == float(v), (index, col)
    assert np.isnan(table1.paper_value(6, 25, "calibrated"))


def _fake_runs(seeds=(0, 1), offset=0.0) -> pd.DataFrame:
    from trafficsmooth.studies import table1

    rows = []
    for s in seeds:
        for i in (1, 6):
            for k in (10, 25):
                for lc in ("none", "paper"):
                    rows.append(dict(model_seed=s, drive_index=i, av_every=k, penetration=table1.penetration_label(k),
                                     lane_changes=lc, config=table1.config_label(k, None if lc == "none" else lc),
                                     mpg_gain_pct=i + s + offset, paper_mpg_gain_pct=table1.paper_value(
                                         i, k, None if lc == "none" else lc),
                                     throughput_change_pct=-1.0, collisions=0, cut_ins=3, note=""))
    return pd.DataFrame(rows)


def test_table1_shaping():
    from trafficsmooth.studies import table1

    runs = _fake_runs()
    summary = table1.summarize_table1(runs)
    assert len(summary) == 2 * 2 * 2
    r = summary[(summary.drive_index == 6) & (summary.av_every == 25) & (summary.lane_changes == "none")].iloc[0]
    assert r.mpg_gain_pct_mean == pytest.approx(6.5) and r.n_seeds == 2
    assert r.difference_pp == pytest.approx(6.5 - 19.96)
    assert r.mpg_gain_pct_std == pytest.approx(0.5**0.5) and bool(r.beyond_1std)  # 13.46 pp off, std 0.71
    layout = table1.paper_layout(summary)
    assert list(layout.columns) == ["Index", "10% w/o LC", "10% w/ LC", "4% w/o LC", "4% w/ LC"]
    assert layout.loc[layout.Index == 6, "4% w/o LC"].iloc[0] == "+6.50% ± 0.71 (+19.96%) †"
    # within one std: gains 19.46 and 20.46 around the paper's 19.96 get no dagger
    close = _fake_runs(offset=19.96 - 6.5, seeds=(0, 1))
    close = close[(close.drive_index == 6) & (close.config == "4% w/o LC")]
    row = table1.summarize_table1(close).iloc[0]
    assert not bool(row.beyond_1std) and "†" not in table1.paper_layout(table1.summarize_table1(close)).iloc[0, 1]
    by_seed = table1.mpg_by_seed(runs)
    assert list(by_seed["mpg_gain_pct_seed1"]) == [2.0, 7.0]
    ablation = table1.planner_ablation(runs, _fake_runs(offset=-3.0))
    six = ablation[ablation.drive_index == 6].iloc[0]
    assert six.difference_pp == pytest.approx(3.0) and six.paper_without_planner == 16.87
    per_seed = table1.planner_ablation_by_seed(runs, _fake_runs(offset=-3.0))
    six = per_seed[per_seed.drive_index == 6].set_index("model_seed")
    assert list(six.index) == ["0", "1", "mean", "std"]
    assert six.loc["1", "with_planner_pct"] == 7.0 and six.loc["1", "difference_pp"] == pytest.approx(3.0)
    assert six.loc["std", "difference_pp"] == pytest.approx(0.0)


def test_lane_change_seed_spread_by_hand():
    from trafficsmooth.studies import table1

    # one cell; gains[model seed][lc seed]: model 0 -> 10, 12, 14; model 1 -> 11, 13, 15
    rows = [dict(drive_index=6, av_every=25, penetration="4%", lane_changes="paper", config="4% w/ LC",
                 model_seed=m, lc_seed=c, mpg_gain_pct=10 + m + 2 * c, paper_mpg_gain_pct=15.4)
            for m in (0, 1) for c in (0, 1, 2)]
    out = table1.lane_change_seed_spread(pd.DataFrame(rows), default_lc_seed=0).iloc[0]
    assert out.mpg_gain_pct_mean == pytest.approx(12.5)
    assert out.std_across_lc_seeds == pytest.approx(2.0)  # means 10.5, 12.5, 14.5
    assert out.std_across_model_seeds == pytest.approx(0.5**0.5)  # means 12, 13
    assert out.default_protocol_pct == pytest.approx(10.5) and out.mean_minus_default_pp == pytest.approx(2.0)
    assert (out.n_lc_seeds, out.n_model_seeds, out.paper_mpg_gain_pct) == (3, 2, 15.4)
    labels, values, paper = table1.lane_change_seed_dots(pd.DataFrame(rows))
    assert labels == ["6 · 4% w/ LC"] and list(values[labels[0]]) == [10.5, 12.5, 14.5] and paper[labels[0]] == 15.4


def test_lane_change_percentiles_by_hand():
    from trafficsmooth.studies import table1

    # one cell of 6 runs: gains 10, 11, 12, 13, 14, 15; the paper's 12 ties one run and is above two
    rows = [dict(drive_index=6, av_every=25, lane_changes="paper", model_seed=m, lc_seed=c,
                 mpg_gain_pct=10 + m + 2 * c, paper_mpg_gain_pct=12.0) for m in (0, 1) for c in (0, 1, 2)]
    out = table1.lane_change_percentiles(pd.DataFrame(rows))
    assert list(out.columns) == list(table1.LC_PERCENTILE_COLUMNS) and len(out) == 1
    r = out.iloc[0]
    assert (r["index"], r.penetration_pct, r.n_runs, r.n_lc_seeds, r.n_model_seeds) == (6, 4.0, 6, 3, 2)
    assert r.paper_percentile == pytest.approx(100 * 2.5 / 6)  # 2 below, 1 tie counted half
    assert r.mean_pct == pytest.approx(12.5) and r.p50_pct == pytest.approx(12.5)
    assert r.p05_pct == pytest.approx(10.25) and r.p95_pct == pytest.approx(14.75)  # linear: 10 + 0.25, 15 - 0.25
    rows = [dict(row, paper_mpg_gain_pct=20.0) for row in rows]
    assert table1.lane_change_percentiles(pd.DataFrame(rows)).iloc[0].paper_percentile == 100.0


def test_planner_ablation_inputs_are_checked(tmp_path):
    from trafficsmooth.studies import table1

    with pytest.raises(FileNotFoundError, match=r"runs_with: no runs table .*table1_mpg\.ipynb"):
        table1.read_runs(tmp_path / "table1_runs.csv", "runs_with")
    (tmp_path / "other.csv").write_text("drive_index,mpg_gain_pct\n6,1.0\n")
    with pytest.raises(ValueError, match=r"runs_without: .*other.csv is not a Table I runs table .*model_seed"):
        table1.read_runs(tmp_path / "other.csv", "runs_without")
    runs = _fake_runs().assign(drive="d", n_vehicles=200, n_steps=4926, lc_seed=0)
    runs.to_csv(tmp_path / "table1_runs.csv", index=False)
    back = table1.read_runs(tmp_path / "table1_runs.csv", "runs_with")
    assert list(back.lane_changes.unique()) == ["none", "paper"]  # "none" stays a string, not NaN
    table1.check_comparable_runs(back, runs)
    with pytest.raises(ValueError, match=r"different n_vehicles \(\[200\] vs \[100\]\)"):
        table1.check_comparable_runs(back, runs.assign(n_vehicles=100))


def test_plot_helpers_label_every_axis():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    from trafficsmooth.viz import plots

    t = np.arange(0, 50, 0.1)
    x = np.stack([20 * t - 30 * j for j in range(5)], axis=1)
    v = np.full_like(x, 20.0)
    x[100:, 4] = np.nan  # a vehicle that left
    with plots.paper_style():
        fig, axes = plt.subplots(2, 2, figsize=(plots.DOUBLE_COLUMN, 4))
        lc = plots.time_space(axes[0, 0], t, x, v, throughput={0.0: 1800.0, 500.0: float("nan")})
        plots.speed_colorbar(fig, lc, axes[0, 0])
        plots.av_speeds(axes[0, 1], t, v[:, 0], v[:, 1:], controlled=x[:, 1:] >= 0)
        plots.gap_plot(axes[1, 0], t, 30 + 0 * t, 10 + 0 * t, np.maximum(120, 6 * v[:, 0]), warmup=t < 5)
        plots.string_stability_plot(axes[1, 1], t[5:], {"a": t[5:] - 20}, {"a": 20.0})
        for ax in axes.flat:
            assert "(" in ax.get_xlabel() and "(" in ax.get_ylabel(), (ax.get_xlabel(), ax.get_ylabel())
            assert ax.get_legend() is not None or ax is axes[0, 0]
        assert len(lc.get_segments()) > 0
        plt.close(fig)
    assert list(plots.av_alphas(4)) == [1.0, pytest.approx(0.625), 0.25, 1.0]



def test_committed_outputs_hold_no_absolute_paths_of_this_machine():
    """Sidecars and tables in figures/ and models/ name paths relative to the repository or the data."""
    from trafficsmooth.common.paths import REPO_ROOT

    if not (REPO_ROOT / "figures").is_dir():
        pytest.skip("no figures folder")
    roots = {str(REPO_ROOT.resolve()), str(REPO_ROOT.resolve().parent)}
    offenders = []
    for folder in ("figures", "models"):
        for p in (REPO_ROOT / folder).rglob("*"):
            if p.suffix in (".json", ".csv", ".md") and p.is_file() and p.stat().st_size < 5_000_000:
                text = p.read_text(errors="replace")
                if any(r + "/" in text for r in roots):
                    offenders.append(str(p.relative_to(REPO_ROOT)))
    assert not offenders, f"absolute paths in {offenders[:10]} (+{max(len(offenders) - 10, 0)} more)"


def _wrong_values(default):
    """Values of the wrong type for a parameter whose default is ``default``."""
    if isinstance(default, bool):
        return ["maybe", 2]
    if isinstance(default, int):
        return ["three", 2.5, True]
    if isinstance(default, float):
        return ["fast", [1.0]]
    if isinstance(default, list | tuple):
        return [2.5, {"a": 1}]
    if isinstance(default, str):
        return [12, ["x"]]
    return [{"a": 1}]  # None: an optional value of some type; a dict is never one


PARAMETER_CASES = []
for _nb in NOTEBOOKS:
    _cells = [c for c in _read(_nb).cells if c.cell_type == "code"]
    _i = next(i for i, c in enumerate(_cells) if "parameters" in c.metadata.get("tags", []))
    _ns: dict = {}
    exec(_cells[_i].source, _ns)  # the notebook's own parameters cell
    for _name in _parameter_names(_cells[_i].source):
        for _value in _wrong_values(_ns[_name]):
            PARAMETER_CASES.append((_nb, _name, _value))


@pytest.mark.parametrize(("name", "parameter", "value"), PARAMETER_CASES,
                         ids=[f"{n}-{p}-{type(v).__name__}" for n, p, v in PARAMETER_CASES])
def test_every_parameter_of_a_wrong_type_is_named_by_the_validation_cell(monkeypatch, name, parameter, value):
    """Exec the parameters cell, override one parameter with a value of the wrong type, exec the validation
    cell: it must raise ValueError naming the parameter (no kernel: the cells' own code, in process, from
    the notebooks' folder as papermill --cwd notebooks runs them)."""
    monkeypatch.chdir(NB_DIR)
    cells = [c for c in _read(name).cells if c.cell_type == "code"]
    i = next(k for k, c in enumerate(cells) if "parameters" in c.metadata.get("tags", []))
    ns: dict = {}
    exec(cells[i].source, ns)
    ns[parameter] = value
    with pytest.raises(ValueError, match=parameter):
        exec(cells[i + 1].source, ns)
