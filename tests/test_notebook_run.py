"""Where a notebook run writes (trafficsmooth.notebook.notebook_run, which ``NB = start(...)``, every notebook's
validation cell, calls first):

1. an injected name the parameters cell does not declare stops the run, naming it and the closest declared name;
2. a smoke run never writes into figures/ (output/smoke/<notebook>/ instead), a run with other parameters than
   the defaults writes into figures/variants/<notebook>/<key=value,...>/, an explicit suffix names the outputs,
   an out_dir elsewhere is used as given; train.ipynb with other training settings trains into
   models/variants/<key=value>/;
3. every rule of notebooks.mk (as ``make -n -B`` prints it) still writes the committed figures into figures/ and
   the models into models/, and a make-level variant (ITERATIONS, SEEDS, ABLATION_SEEDS) writes neither;
4. end to end through papermill: ``-p smoke True`` leaves figures/ untouched, ``-p vmax 30`` fails naming it.
"""

from __future__ import annotations

import hashlib
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from trafficsmooth.common import paths
from trafficsmooth.notebook.notebook_run import begin, declared_parameters, normalise, same_value, variant_name
from trafficsmooth.notebook.params import ParameterError
from trafficsmooth.notebook.registry import models_root

REPO = paths.REPO_ROOT
NB_DIR = paths.NOTEBOOKS_DIR
FIGURES = paths.FIGURES_DIR.resolve()
MODELS = paths.MODELS_DIR.resolve()
SMOKE = paths.OUTPUT_DIR.resolve() / "smoke"
NOTEBOOKS = sorted(p.stem for p in NB_DIR.glob("*.ipynb"))


def _run(notebook: str, **passed):
    """``begin`` and ``check_common`` as ``start`` (every validation cell) calls them, with ``passed`` injected."""
    ns = declared_parameters(notebook) | passed
    nb = begin(notebook, ns)
    common = nb.check_common(ns["smoke"], ns["out_dir"], ns.get("models_dir"), ns["data_root"], ns.get("seed", 0),
                             models="models_dir" in nb.defaults)
    assert (common.out_dir, common.models_dir) == (nb.out_dir, nb.models_dir)
    return nb


# --------------------------------------------------------------------------------------------------------------
# 1. unknown parameters


def test_an_unknown_parameter_is_named_with_the_closest_declared_one():
    ns = declared_parameters("models_overview") | {"vmax": 30}
    with pytest.raises(ParameterError, match=r"'vmax' \(closest declared: 'v_max'\)"):
        begin("models_overview", ns)
    ns = declared_parameters("fig5_av_gap") | {"n_vehicle": 100, "sufix": "_x"}
    with pytest.raises(ParameterError) as err:
        begin("fig5_av_gap", ns)
    assert "'n_vehicle' (closest declared: 'n_vehicles')" in str(err.value)
    assert "'sufix' (closest declared: 'suffix')" in str(err.value)


def test_what_is_not_a_passed_parameter_is_not_unknown():
    """Modules, callables, classes, private names and IPython's In/Out are not parameters; nor, when the
    validation cell runs again in a live session, the names the notebook's own cells bind."""
    ns = declared_parameters("fig5_av_gap") | {"begin": begin, "get_ipython": lambda: None, "Path": Path, "_": 3,
                                              "__builtins__": {}, "In": [""], "Out": {}}
    nb = begin("fig5_av_gap", ns)
    assert nb.overrides == {} and not nb.named
    # the cell again, after the notebook ran (NB, DATA_ROOT, MODEL, ... exist): no error; a new name still fails
    ns |= {"NB": nb, "DATA_ROOT": "x", "TAG": "planner_seed0", "first": 1}
    begin("fig5_av_gap", ns)
    with pytest.raises(ParameterError, match="'vmax'"):
        begin("fig5_av_gap", ns | {"vmax": 3})


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_every_validation_cell_begins_with_the_helper(monkeypatch, capsys, tmp_path, name):
    """The validation cell of every notebook, run in process on its own parameters cell: one ``start`` call;
    defaults -> figures/, smoke -> output/smoke/<notebook>/ (here under a temporary output/), the checked values
    replace the passed ones; an unknown name -> ParameterError naming it (before anything else)."""
    import nbformat

    from trafficsmooth.notebook.preamble import Run

    monkeypatch.chdir(NB_DIR)
    monkeypatch.setattr(paths, "OUTPUT_DIR", tmp_path)
    cells = [c for c in nbformat.read(NB_DIR / f"{name}.ipynb", as_version=4).cells if c.cell_type == "code"]
    assert cells[1].source.count(f'NB = start("{name}", globals()') == 1
    assert "check_common(" not in cells[1].source and "begin(" not in cells[1].source
    for passed, out_dir in (({}, FIGURES), ({"smoke": True}, tmp_path.resolve() / "smoke" / name)):
        ns: dict = {}
        exec(cells[0].source, ns)  # the notebook's own cells
        ns.update(passed)
        exec(cells[1].source, ns)
        run = ns["NB"]
        assert isinstance(run, Run) and run.out_dir == out_dir and ns["out_dir"] == out_dir
        assert run.is_default is (not passed) and run.smoke is bool(passed)
        assert set(run.params) == set(declared_parameters(name))
        assert all(ns[k] is v for k, v in run.params.items())  # the notebook reads the checked values
    ns = {}
    exec(cells[0].source, ns)
    ns["vmax"] = 30
    with pytest.raises(ParameterError, match="'vmax'"):
        exec(cells[1].source, ns)


# --------------------------------------------------------------------------------------------------------------
# 2. where outputs go


def test_values_are_compared_after_light_normalisation():
    assert same_value(normalise("0 1 2 3", [0, 1, 2, 3]), [0, 1, 2, 3])
    assert same_value(normalise("0,1", [0, 1]), [0, 1])
    assert same_value(normalise(0, [0]), [0])
    assert same_value(normalise((10, 25), [10, 25]), [10, 25])
    assert normalise("none", None) is None and normalise("None", "paper") is None
    assert same_value(normalise(35, 35.0), 35.0) and same_value(normalise("35", 35.0), 35.0)
    assert same_value(normalise([[60, 3], [60, 6]], [[60, 3], [60, 6]]), [[60, 3], [60, 6]])
    assert same_value(normalise(str(REPO / "grids" / "fidelity.toml"), "../grids/fidelity.toml"),
                      "../grids/fidelity.toml")
    assert not same_value(normalise(1, True), True) and not same_value(normalise("0 1", [0, 1, 2]), [0, 1, 2])
    assert not same_value(normalise("1 6", "eval"), "eval")


def test_variant_names_are_deterministic_and_safe():
    assert variant_name({"seeds": [0, 1], "iterations": 500}) == "iterations=500,seeds=0-1"
    assert variant_name({"n_vehicles": 100}) == variant_name({"n_vehicles": 100})
    assert variant_name({"lane_changes": None, "v_max": 30.0}) == "lane_changes=None,v_max=30.0"
    assert variant_name({"thresholds": [[60, 3], [120, 6]]}) == "thresholds=60-3_120-6"
    assert variant_name({"retrained": "../grids/other grid.toml"}) == "retrained=other_grid.toml"
    assert variant_name({"fuel_model_file": "/x/../.."}) == "fuel_model_file=_"
    long = variant_name({"drives": list(range(1000))})
    assert len(long) <= 120 and long != variant_name({"drives": list(range(1001))})
    assert "/" not in long and "/" not in variant_name({"x": "a/b\\c d"})


def test_other_parameters_write_a_variant_folder():
    nb = _run("fig5_av_gap", n_vehicles=100, lane_changes="paper")
    assert nb.overrides == {"n_vehicles": 100, "lane_changes": "paper"}
    assert nb.out_dir == FIGURES / "variants" / "fig5_av_gap" / "lane_changes=paper,n_vehicles=100"
    assert nb.models_dir == MODELS and not nb.is_default  # models are read, not moved
    nb = _run("smoothing", seeds="0 1")
    assert nb.out_dir == FIGURES / "variants" / "smoothing" / "seeds=0-1"
    assert _run("smoothing", seeds="0 1 2 3").out_dir == FIGURES  # the default, spelt as make passes it
    # models_overview has no suffix: its outputs are protected the same way
    assert _run("models_overview", v_max=30).out_dir == FIGURES / "variants" / "models_overview" / "v_max=30"
    # neutral parameters, and the default folders given explicitly, are no overrides
    from trafficsmooth.data.drives import data_root as default_data_root

    assert _run("classic_controllers", workers=1, data_root=str(default_data_root())).out_dir == FIGURES
    assert _run("table1_mpg", models_dir=str(MODELS)).out_dir == FIGURES
    assert _run("train", curves=False).out_dir == FIGURES


def test_other_models_or_data_are_a_variant_too(tmp_path):
    """Table I of other models (e.g. trained with 500 iterations) must not land on the committed Table I."""
    nb = _run("table1_mpg", models_dir=str(MODELS / "variants" / "iterations=500"))
    assert nb.out_dir == FIGURES / "variants" / "table1_mpg" / "models_dir=iterations_500" and not nb.is_default
    nb = _run("lane_change_calibration", data_root=str(tmp_path))
    assert nb.out_dir.parent == FIGURES / "variants" / "lane_change_calibration" and not nb.is_default


def test_the_ablations_suffix_does_not_name_other_ablation_runs():
    """make's no-planner rule (ablation seeds, suffix _noplanner) is the default no-planner run; the same
    suffix with other seeds is a variant, as is the suffix on a run with the planner."""
    assert _run("table1_mpg", seeds="0 1 2", speed_planner=False, suffix="_noplanner").out_dir == FIGURES
    assert _run("table1_mpg", seeds="0 1 2", speed_planner=False).out_dir == FIGURES
    nb = _run("train", seeds="0", speed_planner=False, suffix="_noplanner")
    assert nb.out_dir == FIGURES / "variants" / "train" / "seeds=0" and not nb.named
    assert _run("table1_mpg", suffix="_noplanner").out_dir.parent == FIGURES / "variants" / "table1_mpg"


def test_speed_planner_false_with_other_seeds_than_the_ablations_is_a_variant():
    """Alone it would write the *_noplanner outputs with the notebook's default seeds (four) over make's ablation
    (three seeds): the seeds are the override."""
    nb = _run("table1_mpg", speed_planner=False)
    assert nb.out_dir == FIGURES / "variants" / "table1_mpg" / "seeds=0-1-2-3"
    assert _run("table1_mpg", speed_planner=False, suffix="_noplanner", seeds="0 1 2").out_dir == FIGURES
    nb = _run("table1_mpg", speed_planner=False, suffix="")  # no suffix at all: the default outputs' names
    assert nb.overrides == {"speed_planner": False}
    assert nb.out_dir == FIGURES / "variants" / "table1_mpg" / "speed_planner=False"


def test_an_explicit_suffix_names_the_outputs():
    nb = _run("fig4_time_space", av_every_panels="20 50", suffix="_5pct_2pct")
    assert nb.named and nb.overrides == {"av_every_panels": [20, 50]} and nb.out_dir == FIGURES
    assert not nb.is_default


def test_smoke_never_writes_into_figures():
    nb = _run("fig5_av_gap", smoke=True)
    assert nb.out_dir == SMOKE / "fig5_av_gap" and nb.models_dir == MODELS
    # its tiny models go under output/smoke/ too (registry.models_root), never next to figures/
    assert models_root(nb.models_dir, nb.out_dir, True) == SMOKE / "fig5_av_gap" / "smoke_models"
    for out_dir in ("../figures/x", str(FIGURES / "variants" / "y")):
        assert _run("fig5_av_gap", smoke=True, out_dir=out_dir).out_dir == SMOKE / "fig5_av_gap"
    assert _run("fig5_av_gap", smoke=True, suffix="_x", n_vehicles=50).out_dir == SMOKE / "fig5_av_gap"


def test_an_out_dir_elsewhere_is_used_as_given(tmp_path):
    assert _run("fig5_av_gap", out_dir=str(tmp_path), n_vehicles=100).out_dir == tmp_path
    assert _run("fig5_av_gap", out_dir=str(tmp_path), smoke=True).out_dir == tmp_path
    inside = FIGURES / "variants" / "make" / "iterations=500"
    assert _run("fig5_av_gap", out_dir=str(inside), n_vehicles=100).out_dir == inside
    nb = _run("lane_change_calibration", out_dir=str(tmp_path))
    assert nb.out_dir == tmp_path and not nb.is_default  # the calibration writes its JSON there, not to data/


def test_training_with_other_settings_moves_the_models():
    nb = _run("train", iterations=500, seeds="0 1")
    assert nb.models_dir == MODELS / "variants" / "iterations=500"
    assert nb.out_dir == FIGURES / "variants" / "train" / "iterations=500,seeds=0-1"
    assert _run("train", seeds=0, curves=False).models_dir == MODELS  # another seed: the same models/
    assert _run("train", iterations=500, smoke=True).models_dir == MODELS  # smoke models: models_root's business
    assert _run("train", iterations=500, models_dir="/tmp").models_dir == Path("/tmp").resolve()


def test_the_lane_change_calibration_writes_data_only_for_the_default_run():
    assert _run("lane_change_calibration").is_default
    assert not _run("lane_change_calibration", smoke=True).is_default
    nb = _run("lane_change_calibration", direction="west", n_boot=10)
    assert not nb.is_default and nb.out_dir == FIGURES / "variants" / "lane_change_calibration" / \
        "direction=west,n_boot=10"


def test_the_planner_ablation_reads_the_runs_where_table1_wrote_them():
    assert _run("planner_ablation", smoke=True).outputs_of("table1_mpg") == SMOKE / "table1_mpg"
    nb = _run("planner_ablation", runs_without="table1_runs_x.csv")
    assert nb.outputs_of("table1_mpg") == FIGURES and nb.out_dir.parent == FIGURES / "variants" / "planner_ablation"
    smoke_out = (REPO / "output" / "smoke").resolve()
    assert _run("planner_ablation", smoke=True, out_dir=str(smoke_out)).outputs_of("table1_mpg") == smoke_out


# --------------------------------------------------------------------------------------------------------------
# 3. notebooks.mk


def _papermill_value(text: str):
    """A ``-p`` value as papermill's command line reads it."""
    if text in ("True", "False", "None"):
        return {"True": True, "False": False, "None": None}[text]
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _make_runs(*args: str) -> list[tuple[str, dict]]:
    """``(notebook, parameters)`` of every papermill command ``make -n -B figures`` prints, and the lines of the
    other commands."""
    if shutil.which("make") is None:
        pytest.skip("needs GNU make")
    out = subprocess.run(["make", "-n", "-B", "--no-print-directory", "figures", *args], cwd=REPO,
                         capture_output=True, text=True, check=True, timeout=300).stdout
    runs = []
    for line in out.splitlines():
        if "-m papermill" not in line:
            continue
        words = shlex.split(line)
        i = words.index("papermill")
        notebook = next(Path(w).stem for w in words[i:] if w.startswith("notebooks/") and w.endswith(".ipynb"))
        params, j = {}, i
        while j < len(words) and words[j] not in ("&&", ";"):
            if words[j] == "-p":
                params[words[j + 1]] = _papermill_value(words[j + 2])
                j += 2
            j += 1
        runs.append((notebook, params))
    return runs, out


def test_the_rules_of_make_figures_write_the_committed_outputs_where_they_are():
    """Every rule of notebooks.mk, fed to the helper with its -p values: figures into figures/ (the model rules,
    which draw nothing, into the executed notebooks' scratch folder), models into models/."""
    runs, _ = _make_runs()
    assert {n for n, _ in runs} == set(NOTEBOOKS)
    scratch = (REPO / "output" / "notebooks").resolve()
    for notebook, params in runs:
        nb = _run(notebook, **params)
        trains = notebook == "train" and params.get("curves") is False
        assert nb.out_dir == (scratch if trains else FIGURES), (notebook, params, nb.reason)
        assert nb.models_dir == (MODELS if "models_dir" in nb.defaults else None), (notebook, params)
        if notebook == "lane_change_calibration":
            assert nb.is_default  # the committed data/lane_change_calibrated.json


def test_a_make_level_variant_writes_neither_figures_nor_models():
    runs, out = _make_runs("ITERATIONS=500", "SEEDS=0 1")
    name = variant_name({"iterations": 500, "seeds": [0, 1]})
    fig = FIGURES / "variants" / "make" / name
    scratch = (REPO / "output" / "notebooks" / "variants" / name).resolve()
    assert runs and "lane_change_calibration" not in {n for n, _ in runs}  # the committed calibration is used
    for notebook, params in runs:
        nb = _run(notebook, **params)
        assert nb.out_dir in (fig, scratch), (notebook, params, nb.out_dir)
        if "models_dir" in nb.defaults:
            assert nb.models_dir == MODELS / "variants" / "iterations=500", (notebook, params)
    assert f"--out figures/variants/make/{name}/synthetic_inrix_rmse" in out
    assert "--out figures/synthetic_inrix_rmse" not in out


def test_make_names_its_variants_as_the_helper_does():
    if shutil.which("make") is None:
        pytest.skip("needs GNU make")

    def var(name, *args):
        return subprocess.run(["make", "-s", "--no-print-directory", f"print-{name}", *args], cwd=REPO,
                              capture_output=True, text=True, check=True, timeout=120).stdout.strip()

    assert (var("FIG"), var("MODELS_DIR"), var("NB_OUT")) == ("figures", "models", "output/notebooks")
    args = ("SEEDS=1 0", "ABLATION_SEEDS=0 1", "ITERATIONS=100")
    name = variant_name({"seeds": [1, 0], "ablation_seeds": [0, 1], "iterations": 100})
    assert var("FIG", *args) == f"figures/variants/make/{name}"
    assert var("MODELS_DIR", *args) == "models/variants/iterations=100"
    assert var("MODELS_DIR", "SEEDS=0 1") == "models"  # fewer seeds: the same models
    # smoke-figures gives models_dir only to the notebooks that declare it
    lacking = {n for n in NOTEBOOKS if "models_dir" not in declared_parameters(n)}
    assert set(var("NO_MODELS_DIR").split()) == lacking


# --------------------------------------------------------------------------------------------------------------
# 4. end to end (papermill, the command line of issue 19)


def _tree(folder: Path) -> dict[str, tuple[int, str]]:
    return {str(p.relative_to(folder)): (p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _papermill(tmp_path: Path, notebook: str, *params: str) -> subprocess.CompletedProcess:
    pytest.importorskip("papermill")
    cmd = [sys.executable, "-m", "papermill", "-k", "python3", "--cwd", str(NB_DIR), "--no-progress-bar",
           str(NB_DIR / f"{notebook}.ipynb"), str(tmp_path / f"{notebook}.ipynb")]
    for name, value in zip(params[::2], params[1::2], strict=True):
        cmd += ["-p", name, value]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def test_a_smoke_run_leaves_figures_untouched(tmp_path):
    """``papermill notebooks/models_overview.ipynb out.ipynb --cwd notebooks -p smoke True`` (default out_dir):
    figures/ is byte for byte and time stamp for time stamp the same; the outputs are in output/smoke/."""
    out = SMOKE / "models_overview"
    shutil.rmtree(out, ignore_errors=True)
    had_smoke = SMOKE.exists()
    before = _tree(FIGURES)
    try:
        done = _papermill(tmp_path, "models_overview", "smoke", "True")
        assert done.returncode == 0, done.stderr[-3000:]
        assert _tree(FIGURES) == before, "a smoke run changed figures/"
        written = {p.name for p in out.iterdir()}
        assert {f"{s}.{e}" for s in ("fuel_map", "idm_string_stability") for e in ("png", "pdf", "json")} <= written
        assert not (FIGURES / "smoke_models").exists()
    finally:
        shutil.rmtree(out, ignore_errors=True)
        if not had_smoke and SMOKE.is_dir() and not any(SMOKE.iterdir()):
            SMOKE.rmdir()


def test_a_misspelt_parameter_fails_naming_it(tmp_path):
    done = _papermill(tmp_path, "models_overview", "vmax", "30", "out_dir", str(tmp_path / "out"))
    assert done.returncode != 0
    assert "ParameterError" in done.stderr and "'vmax' (closest declared: 'v_max')" in done.stderr, \
        done.stderr[-3000:]
    assert not (tmp_path / "out").exists()


def test_papermill_inject_paths_are_not_unknown_parameters():
    from trafficsmooth.notebook.notebook_run import unknown_parameters

    namespace = {"PAPERMILL_INPUT_PATH": "a.ipynb", "PAPERMILL_OUTPUT_PATH": "b.ipynb", "vmax": 30, "smoke": False}
    assert unknown_parameters(namespace, {"smoke": False}) == ["vmax"]


def test_an_explicit_data_root_needs_no_valid_default(monkeypatch, tmp_path):
    """$I24_DATA naming no folder and data_root given (as the smoke tests do): no error, and a variant."""
    monkeypatch.setenv("I24_DATA", str(tmp_path / "no-such-folder"))
    nb = _run("data_overview", data_root=str(tmp_path))
    assert nb.out_dir.parent == FIGURES / "variants" / "data_overview"
