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
# # Table I: system-MPG improvement on the six evaluation drives
#
# Caption of the paper: *We run simulations with 200 vehicles, and show the improvement in system MPG when we
# control 10% (Left) or 4% (Right) of the vehicles, compared to when all vehicles behave as IDMs, with and
# without lane-changing in both cases.* System MPG is the paper's definition by default: "the sum of the
# distances traveled by all the vehicles in the simulation, divided by the sum of their energy
# consumptions" (every vehicle, the trajectory leader included, every sample from the first step). The
# variant `x_ge_0` (followers only, samples at position ≥ 0, after the warm-up) is reported beside it, never
# instead of it. Each of our numbers is the mean over the model seeds; the paper's are in
# `trafficsmooth.studies.table1.PAPER_TABLE1`.
#
# Besides the paper's configurations there is a robustness configuration with our calibrated lane-change
# coefficients (`robustness_lane_changes = "calibrated"`, from `notebooks/lane_change_calibration.ipynb`);
# it is reported as n/a until `data/lane_change_calibrated.json` exists.
#
# Outputs (in `out_dir`, each CSV + MD + JSON): `table1_mpg{suffix}` (machine-readable: one row per cell and
# MPG definition, columns `index, penetration_pct, lane_changes, mpg_definition, mean_pct, std_pct,
# n_seeds, paper_pct`), `table1_summary{suffix}` (one row per drive × penetration × lane changes, paper
# definition: ours mean/std/min/max over seeds, the paper's, difference, throughput change, collisions,
# cut-ins), `table1_mpg_layout{suffix}` (the paper's layout, "ours (paper)", paper definition) and
# `table1_mpg_layout_x_ge_0{suffix}` (the same by the x ≥ 0 variant), `table1_runs{suffix}` (every run),
# `mpg_by_seed{suffix}` (drive × seed at 4 % without lane changes, with collisions), and the figure
# `table1_dots{suffix}` (Table I as a dot plot: seeds, mean ± std, the paper). The planner ablation
# (paper: +19.96 % with, +16.87 % without, on drive 6 at 4 % without lane changes) compares the runs of both
# settings in `planner_ablation.ipynb`.
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/table1_mpg.ipynb output/notebooks/table1_mpg.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).
#
# The ablation: `-p speed_planner False` (suffix `_noplanner`).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seed = 0  # random seed of the lane changes (the same for the RL platoon and its all-IDM reference)
seeds = [0, 1, 2, 3]  # model seeds averaged over (a list, one integer, or "0 1 2 3"); smoke: first 2
speed_planner = True  # False: the policies trained without the speed planner (ablation)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
av_every = [10, 25]  # AV spacings: 10 for 10 %, 25 for 4 %
lane_changes = [None, "paper"]  # the paper's columns: without and with lane changes (paper coefficients)
robustness_lane_changes = "calibrated"  # extra lane-change set for the robustness rows; None: skip
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 500)
human_accel = None  # bounds of every follower's acceleration: None (default, none), "authors" ([-4, 1.5]), "LO,HI"

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("table1_mpg", globals(), {
    "seeds": spec.integers(0),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "drives": spec.integers(1, 6),
    "av_every": spec.integers(1),
    "lane_changes": spec.lane_change_list(),
    "robustness_lane_changes": spec.lane_changes(),
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
    "human_accel": spec.human_accel(),
}, models="seeds", cut=("seeds", "n_vehicles", "n_steps"), many_runs=True, paper_settings=True)

# %%
import numpy as np
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.studies import table1

DATA_ROOT = NB.data_root
SEEDS = NB.effective.seeds
N_VEHICLES = NB.effective.n_vehicles
STEPS = NB.effective.n_steps
LANES = list(lane_changes)
if robustness_lane_changes is not None and robustness_lane_changes not in LANES:
    LANES.append(robustness_lane_changes)
MODEL_PATHS, TAGS = NB.models, NB.tags
print(f"{len(SEEDS)} model(s): {list(TAGS)}; lane-change sets {LANES}; {N_VEHICLES} vehicles; "
      f"{'whole drives' if STEPS is None else f'{STEPS} steps'}")

# %% [markdown]
# ## Runs
#
# One comparison per (model seed, drive, penetration, lane-change set): the RL platoon and the all-IDM
# platoon on the same drive with the same lane-change seed.

# %%
runs = table1.table1(MODEL_PATHS, drives, av_every, LANES, n_vehicles=N_VEHICLES, n_steps=STEPS, seed=seed,
                     data_root=DATA_ROOT, human_accel=human_accel)
REC = NB.record([eval_drive(i) for i in drives], models=TAGS,
                effective=dict(seeds=SEEDS, n_vehicles=N_VEHICLES, n_steps=STEPS, lane_changes=LANES),
                paper_table1=table1.PAPER_TABLE1)
outputs.save_table(runs, out_dir / f"table1_runs{suffix}", REC)
print(f"{len(runs)} runs; collisions in total: {int(np.nansum(runs['collisions']))}")

# %% [markdown]
# ## Table I, ours next to the paper's

# %%
from trafficsmooth.studies import fidelity

cells = fidelity.table1_cells(runs)
summary = table1.summarize_table1(runs)
layout = table1.paper_layout(summary)
layout_x = table1.paper_layout(table1.summarize_table1(runs.assign(mpg_gain_pct=runs["mpg_gain_pct_x_ge_0"])))
outputs.save_table(cells, out_dir / f"table1_mpg{suffix}", REC)
outputs.save_table(summary, out_dir / f"table1_summary{suffix}", REC)
outputs.save_table(layout, out_dir / f"table1_mpg_layout{suffix}", REC)
outputs.save_table(layout_x, out_dir / f"table1_mpg_layout_x_ge_0{suffix}", REC)
print("Paper's MPG definition (all vehicles, every sample):")
display(layout)
print("Variant x_ge_0 (followers at x >= 0):")
display(layout_x)
display(summary.drop(columns=["note"]).round(2))
for note in sorted(set(summary["note"].dropna()) - {""}):
    print("note:", note)
d6 = summary[(summary.drive_index == 6) & (summary.av_every == 25) & (summary.lane_changes == "paper")]
if len(d6):
    print(f"drive 6, 4 %, with lane changes: MPG {d6.mpg_gain_pct_mean.iloc[0]:+.2f} % (paper +15.40 %), "
          f"throughput {d6.throughput_change_pct_mean.iloc[0]:+.2f} % (paper about "
          f"{table1.PAPER_THROUGHPUT_DRIVE6_4PCT_LC:+.0f} %)")

# %% [markdown]
# ## Table I as a dot plot
#
# Every cell of the paper's Table I: our seeds as dots, their mean ± std, the paper's value as a red cross
# (the paper's MPG definition). In the tables a † marks the cells whose paper value lies more than one
# standard deviation from our mean (`beyond_1std` in `table1_summary`).

# %%
import matplotlib.pyplot as plt

from trafficsmooth.viz import plots, study_plots

labels, values, paper = fidelity.dot_plot_data(runs)
scored = summary[summary["paper_mpg_gain_pct"].notna()]
with plots.figure(plots.DOUBLE_COLUMN, 3.0) as (fig, ax):
    study_plots.table1_dots(ax, labels, values, paper,
                      title=f"Table I, {len(SEEDS)} seed(s) per cell: the paper beyond 1 std of ours in "
                            f"{int(scored['beyond_1std'].sum())} of {len(scored)} cells")
    ax.legend(loc="upper left", ncol=3, frameon=False)
    outputs.save_figure(fig, out_dir / f"table1_dots{suffix}", REC)
plt.show()

# %% [markdown]
# ## Per-seed MPG improvement (4 %, without lane changes)

# %%
if 25 in av_every and None in lane_changes:
    by_seed = table1.mpg_by_seed(runs, av_every=25, lane_changes="none")
else:
    k, lc = av_every[-1], lane_changes[0]
    print(f"4 % without lane changes was not run: per-seed table for {table1.config_label(k, lc)} instead")
    by_seed = table1.mpg_by_seed(runs, av_every=k, lane_changes=lc or "none")
outputs.save_table(by_seed, out_dir / f"mpg_by_seed{suffix}", REC)
display(by_seed.round(2))
