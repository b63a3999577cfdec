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
# # Generalisation: every drive the policies were not trained on, both directions
#
# The policies were trained on four westbound drives. Here they drive at 4 % (no lane changes) behind every
# other westbound drive (51, the six evaluation drives among them) and every eastbound one (60, the other
# direction of the same road). Drives without real INRIX data get the synthetic INRIX of
# `trafficsmooth.data.synthetic_inrix` for the speed planner (column `has_inrix`).
#
# Outputs: `generalisation` (MPG gain against the drive's waviness, one dot per drive and seed),
# `generalisation_runs` (every run) and `generalisation_weakest` (every drive whose mean gain over seeds is
# negative, and at least the five smallest gains, with what may explain them).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/generalisation.ipynb output/notebooks/generalisation.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 1500)
workers = 2  # worker processes for the runs (smoke: 1)
speed_planner = True  # False: the policies trained without the speed planner (the ablation models)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
seeds = [0, 1]  # RL model seeds; smoke: first 2
directions = ["west", "east"]  # which drives
av_every = 25  # one AV every N vehicles (25 = 4 %)

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("generalisation", globals(), {
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
    "workers": spec.integer(1, 64),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "seeds": spec.integers(0),
    "directions": spec.choices(["west", "east"]),
    "av_every": spec.integer(1, "n_vehicles"),
}, models="seeds", cut=("n_vehicles", "n_steps", "workers", "seeds"))

# %%
import matplotlib.pyplot as plt
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.studies import studies
from trafficsmooth.viz import plots, study_plots

DATA_ROOT = NB.data_root
RUN = NB.effective
DRIVES = studies.generalisation_drives(directions, DATA_ROOT)
if smoke:
    DRIVES = DRIVES.groupby("direction", sort=False).head(2).reset_index(drop=True)
runs = studies.generalisation_runs(NB.models, DRIVES, av_every, RUN.n_vehicles, RUN.n_steps, DATA_ROOT, RUN.workers)
weakest = studies.weakest_drives(runs)
REC = NB.record(list(DRIVES["drive"]), models=NB.tags,
                effective=dict(vars(RUN), n_drives=len(DRIVES)), mpg_definition="paper")
outputs.save_table(runs, out_dir / f"generalisation_runs{suffix}", REC)
outputs.save_table(weakest, out_dir / f"generalisation_weakest{suffix}", REC)
by_dir = runs.groupby(["direction", "role"]).agg(drives=("drive", "nunique"), gain_mean=("mpg_gain_pct", "mean"),
                                                 gain_min=("mpg_gain_pct", "min"), gain_max=("mpg_gain_pct", "max"))
display(by_dir.round(2))
print(f"{int(weakest['negative'].sum())} drive(s) with a negative mean gain")
display(weakest.round(3))

# %%
with plots.figure(plots.SINGLE_COLUMN, 2.8) as (fig, ax):
    study_plots.generalisation_scatter(ax, runs)
    ax.set_title(f"{runs['drive'].nunique()} drives x {len(RUN.seeds)} seed(s), {100 / av_every:.0f} % AVs"
                 + ("" if speed_planner else ", no planner"), loc="left")
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / f"generalisation{suffix}", REC)
plt.show()
