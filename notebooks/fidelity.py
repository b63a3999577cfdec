# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: tags,-all
#     notebook_metadata_filter: kernelspec,-jupytext.text_representation.jupytext_version
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Fidelity: how close each configuration of the grid comes to the paper
#
# The grid (`grids/fidelity.toml`) trains the settings the paper leaves open (start gaps, IDM set, reward
# scale, episode end, gap-closing acceleration) one at a time, each with several seeds
# (`python -m trafficsmooth.grid train grids/fidelity.toml`). This notebook scores every finished
# configuration on the whole of Table I (6 drives × {10 %, 4 %} × {without, with lane changes}, the paper's
# MPG definition) and on the smoothing metrics, and reports its distance to the paper: mean |ours − paper|
# over the 24 cells, the cells within max(1 std, 2 pp) and max(1 std, 3 pp), and the paper's trends as pass
# counts (the same counts of the paper's own numbers are given as the reference: the paper itself does not
# pass "without ≥ with lane changes" everywhere).
#
# Evaluations are cached per configuration in `out_dir/fidelity/<configuration>/` (keyed by the models'
# checksums), so a rerun only evaluates what changed. The start gaps of the *evaluation* platoon are a
# convention the paper does not state: by default the IDM equilibrium; the configurations in
# `eval_spawn_authors` are also evaluated with the authors' spawn rule, as separate rows; those in `eval_idm`
# (configuration: IDM set) with humans of another IDM set (the default models with the paper18 set, issue 24 item
# 4), as separate rows too. A configuration trained with bounds on every follower's acceleration (`human_accel`,
# the authors' whole ITSC setup) is evaluated with the same bounds.
#
# Outputs: `fidelity_grid` (one row per configuration), `fidelity_cells` (every cell of every configuration,
# both MPG definitions), `fidelity_table1_dots` (Table I as a dot plot per configuration) and
# `fidelity_av_smoothing` (speed std of each AV on drive 6 at 4 % per configuration).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/fidelity.ipynb output/notebooks/fidelity.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seed = 0  # random seed of the lane changes (the same for the RL platoon and its all-IDM reference)
grid = "../grids/fidelity.toml"  # the grid file
configurations = None  # evaluate only these configuration names (a list); None: every one with models
eval_spawn_authors = ["spawn_authors"]  # also evaluate these with the authors' start gaps in evaluation
eval_idm = {"spawn_authors": "paper18"}  # also evaluate these configurations with humans of this IDM set
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 500)

# %%
from pathlib import Path

from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start
from trafficsmooth.studies.grid import load_grid


def _grid(name, value, checked):
    return Path(spec.text()(name, value, checked))


def _configurations(name, value, checked):
    if value is None:
        return None
    value = value.split() if isinstance(value, str) else value
    names = [g.name for g in load_grid(checked["grid"]).configs]
    unknown = [c for c in value if c not in names] if isinstance(value, list | tuple) else value
    if unknown:
        raise spec.ParameterError(f"configurations: unknown {unknown!r}; the grid has {names}")
    return value


def _names(name, value, checked):
    value = value.split() if isinstance(value, str) else value
    if not isinstance(value, list | tuple):
        raise spec.ParameterError(f"{name}: expected a list of configuration names, got {value!r}")
    return list(value)


def _eval_idm(name, value, checked):
    from trafficsmooth.sim.idm import IDM_SETS

    if not isinstance(value, dict) or not all(isinstance(k, str) and v in IDM_SETS for k, v in value.items()):
        raise spec.ParameterError(f"{name}: expected {{configuration: IDM set}} with sets of {sorted(IDM_SETS)}, "
                                  f"got {value!r}")
    return dict(value)


NB = start("fidelity", globals(), {
    "grid": _grid,
    "configurations": _configurations,
    "eval_spawn_authors": _names,
    "eval_idm": _eval_idm,
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
}, cut=("n_vehicles", "n_steps"), many_runs=True)
GRID = load_grid(grid)

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import load_splits
from trafficsmooth.studies import fidelity
from trafficsmooth.viz import plots, study_plots

DATA_ROOT = NB.data_root
N_VEHICLES = NB.effective.n_vehicles
STEPS = NB.effective.n_steps
CONFIGS = configurations
if smoke and CONFIGS is None:
    CONFIGS = [c.name for c in GRID.configs if c.finished_models(DATA_ROOT)][:1]
runs, smoothing, summary = fidelity.evaluate_grid(GRID, out_dir / "fidelity", DATA_ROOT, n_vehicles=N_VEHICLES,
                                                  n_steps=STEPS, configs=CONFIGS, lc_seed=seed,
                                                  eval_spawn_authors=eval_spawn_authors, eval_idm=eval_idm)
if summary.empty:
    raise RuntimeError(f"no configuration of {grid} has a finished model; train with "
                       f"python -m trafficsmooth.grid train {grid}")
REC = NB.record(load_splits()["eval"],
                effective=dict(configurations=list(summary["configuration"]), n_vehicles=N_VEHICLES, n_steps=STEPS))
outputs.save_table(summary, out_dir / "fidelity_grid", REC)
cells = pd.concat([fidelity.table1_cells(g).assign(configuration=c) for c, g in runs.groupby("configuration",
                                                                                              sort=False)])
outputs.save_table(cells, out_dir / "fidelity_cells", REC)
display(summary.drop(columns=["overrides"]).round(2))

# %% [markdown]
# ## Table I per configuration (paper's MPG definition)
#
# Each seed a dot, the mean ± std a square with a bar, the paper's value a red cross.

# %%
names = list(summary["configuration"])
with plots.figure(plots.DOUBLE_COLUMN, 1.35 * len(names) + 0.9, nrows=len(names), ncols=1, sharex=True,
                  squeeze=False) as (fig, axes):
    for ax, name in zip(axes[:, 0], names, strict=True):
        row = summary[summary["configuration"] == name].iloc[0]
        labels, values, paper = fidelity.dot_plot_data(runs[runs["configuration"] == name])
        study_plots.table1_dots(ax, labels, values, paper, title=f"{name}: mean |ours − paper| "
                          f"{row['mean_abs_diff_pp']:.1f} pp, {row['within_1std_or_3pp']}/{row['cells']} cells "
                          f"within max(1 std, 3 pp)")
    # the legend below the last panel's tick labels: inside the first panel it would cover its highest cells
    handles, legend_labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, legend_labels, loc="lower center", ncol=3, frameon=False)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    outputs.save_figure(fig, out_dir / "fidelity_table1_dots", REC)
plt.show()

# %% [markdown]
# ## Does each AV smooth more than the one before? (drive 6, 4 %)
#
# Speed standard deviation of the trajectory leader and of each AV over the window where all AVs are
# controlled, mean over seeds, one line per configuration; the all-IDM platoon's vehicles at the same slots
# in grey.
#
# Each configuration is measured over its own window: it starts when every AV of that configuration's runs is
# at x >= 0 (and so controlled) and ends with the shortest run, and platoons that start differently (start gaps,
# IDM set) reach x >= 0 at different times. So the trajectory leader's own std, the first point, differs between
# lines (about 6.5 against 7.4 m/s on drive 6): the lines measure different parts of the drive. Compare the steps
# along one line, not the levels of two lines; the lagged measure of `smoothing.ipynb` compares every vehicle
# over one part of the drive.

# %%
with plots.figure(plots.DOUBLE_COLUMN, 2.6) as (fig, ax):
    base_drawn = False
    for k, name in enumerate(names):
        table = fidelity.av_table(smoothing[smoothing["configuration"] == name], 6, 25)
        if table.empty:
            continue
        # more configurations than one colour cycle: tab20's colours, evaluation-only variants dotted
        ax.plot(np.arange(len(table)), table["speed_std_m_s_mean"], marker="o", ms=2.5, lw=0.9, label=name,
                color=plt.cm.tab20(k % 20), ls=":" if "[eval" in name else "-")
        if not base_drawn:
            ax.plot(np.arange(len(table)), table["speed_std_m_s_all_idm"], color="0.6", lw=0.9, ls="--",
                    label="all IDM, same slots")
            base_drawn = True
            ax.set_xticks(np.arange(len(table)), ["leader"] + [str(i) for i in range(1, len(table))])
    ax.set_xlabel("Trajectory leader, then AV number in platoon order (drive 6, 4 %)")
    ax.set_ylabel("Speed std (m/s)")
    ax.set_title("each configuration over its own window (from when all its AVs are controlled): "
                 "levels differ between lines, the leader's too", fontsize=7)
    ax.set_ylim(bottom=0)
    ax.grid(True)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / "fidelity_av_smoothing", REC)
plt.show()
