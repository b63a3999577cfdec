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
# # Lane-change randomness: Table I's "w/ LC" columns over several lane-change seeds
#
# The cut-ins and cut-outs of the lane-change model are random. Table I (`table1_mpg.ipynb`) draws them with
# one seed (`seed = 0`: the same draws for the RL platoon and its all-IDM reference), so its "w/ LC" cells
# carry the spread of the model seeds only. This notebook is the named variant **lc_seeds**: the same cells
# with the lane changes drawn from several seeds, each compared against the all-IDM platoon with the same
# seed, and the spread across lane-change seeds next to the spread across model seeds. The default protocol
# (seed 0) is reported beside the variant, never replaced by it.
#
# Outputs (in `out_dir`): `lane_change_seeds_runs` (every run), `lane_change_seeds` (per drive × penetration:
# the mean over model and lane-change seeds, the std across lane-change seeds and across model seeds, the
# default protocol's value, the paper's; CSV + MD + JSON), `table1_lc_percentiles` (per cell, where the paper's
# value falls among the runs) and the figure `lane_change_seeds` (per cell, each
# lane-change seed's mean over model seeds as a dot, the paper as a red cross).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/lane_change_seeds.ipynb output/notebooks/lane_change_seeds.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seed = 0  # the default protocol's lane-change seed (Table I's), reported beside the variant
lc_seeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]  # lane-change seeds of the variant (smoke: first 2)
seeds = [0, 1, 2, 3]  # model seeds (planner policies); smoke: first 2
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
av_every = [10, 25]  # AV spacings: 10 for 10 %, 25 for 4 %
lane_changes = "paper"  # lane-change coefficient set: "paper", "calibrated" or a JSON file
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 500)
workers = 2  # worker processes for the runs (smoke: 1)

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("lane_change_seeds", globals(), {
    "lc_seeds": spec.integers(0),
    "seeds": spec.integers(0),
    "drives": spec.integers(1, 6),
    "av_every": spec.integers(1),
    "lane_changes": spec.lane_changes(optional=False),
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
    "workers": spec.integer(1, 64),
}, models="seeds", cut=("seeds", "n_vehicles", "n_steps", "workers"), many_runs=True)

# %%
import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.notebook.smoke import effective
from trafficsmooth.studies import table1
from trafficsmooth.viz import plots, study_plots

DATA_ROOT = NB.data_root
SEEDS = NB.effective.seeds
LC_SEEDS = sorted(set(effective(smoke, seeds=lc_seeds).seeds) | {seed})
N_VEHICLES = NB.effective.n_vehicles
STEPS = NB.effective.n_steps
MODEL_PATHS, TAGS = NB.models, NB.tags
print(f"models {list(TAGS)}; lane-change seeds {LC_SEEDS} (default protocol: {seed}); {N_VEHICLES} vehicles")

# %%
runs = pd.concat([table1.table1(MODEL_PATHS, drives, av_every, [lane_changes], n_vehicles=N_VEHICLES,
                                n_steps=STEPS, seed=s, data_root=DATA_ROOT, workers=NB.effective.workers)
                  for s in LC_SEEDS], ignore_index=True)
REC = NB.record([eval_drive(i) for i in drives], models=TAGS,
                effective=dict(seeds=SEEDS, lc_seeds=LC_SEEDS, n_vehicles=N_VEHICLES, n_steps=STEPS))
outputs.save_table(runs, out_dir / "lane_change_seeds_runs", REC)
summary = table1.lane_change_seed_spread(runs, default_lc_seed=seed)
outputs.save_table(summary, out_dir / "lane_change_seeds", REC)
display(summary.round(2))
wider = summary[summary["std_across_lc_seeds"] > summary["std_across_model_seeds"]]
print(f"{len(wider)} of {len(summary)} cells vary more across lane-change seeds than across model seeds; largest "
      f"shift of a cell's mean from the default protocol: {summary['mean_minus_default_pp'].abs().max():.2f} pp")

# %% [markdown]
# Where the paper's value falls among the runs of each cell (every lane-change seed x model seed): its
# percentile (the share of runs below it, a tie counted half; 0: below every run, 100: above every run), with
# the runs' 5th, 50th and 95th percentiles (`table1_lc_percentiles`, issue 24 item 6).

# %%
percentiles = table1.lane_change_percentiles(runs)
outputs.save_table(percentiles, out_dir / "table1_lc_percentiles", REC)
display(percentiles.round(2))
inside = percentiles["paper_percentile"].between(5, 95)
print(f"the paper's value lies between the 5th and 95th percentile of the runs in {int(inside.sum())} of "
      f"{len(percentiles)} cells; below every run in {int((percentiles['paper_percentile'] == 0).sum())}, above "
      f"every run in {int((percentiles['paper_percentile'] == 100).sum())}")

# %%
labels, values, paper = table1.lane_change_seed_dots(runs)
with plots.figure(plots.DOUBLE_COLUMN, 2.6) as (fig, ax):
    study_plots.table1_dots(ax, labels, values, paper, dot_label="lane-change seeds (mean over model seeds)",
                      mean_label="mean ± std over lane-change seeds",
                      title=f"Table I with lane changes ('{lane_changes}'), {len(LC_SEEDS)} lane-change seeds, "
                            f"{len(SEEDS)} model seed(s)")
    ax.legend(loc="upper left", ncol=3, frameon=False)
    outputs.save_figure(fig, out_dir / "lane_change_seeds", REC)
plt.show()
