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
# # Classical controllers and the physical bound, side by side with the RL policy
#
# The paper compares its policy only with all-human traffic. Here the two wave-dampening controllers of the
# ring experiment (Stern et al. 2018, *Transportation Research Part C* 89: FollowerStopper and PI with
# saturation, their published constants, `trafficsmooth.controllers.classic`) drive the same AVs on the same cells as
# Table I without lane changes, under the same AV wrappers (gap closing, TTC failsafe). U of the
# FollowerStopper is the speed planner's target at the AV.
#
# Each drive's **physical bound** (`trafficsmooth.evaluation.bounds`) is the paper-definition MPG if every follower
# drove at the leader's mean speed for the whole drive (same distance as the leader, no accelerations); the
# **share of the bound** is (MPG − MPG all IDM) / (bound − MPG all IDM).
#
# Outputs: `classic_controllers` (Table I layout: MPG gain ± std over seeds and throughput change per cell),
# `classic_controllers_summary` (every cell and controller: gains by both MPG definitions, throughput and
# distance changes, share of the bound, time at the failsafe), `classic_controllers_runs` (every run) and
# the figure `classic_controllers` (gain per drive and controller at 4 % and 10 %, bound marked).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/classic_controllers.ipynb output/notebooks/classic_controllers.ipynb`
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
seeds = [0, 1, 2, 3]  # RL model seeds (a list, one integer, or "0 1 2 3"); smoke: first 2
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
av_every = [10, 25]  # AV spacings: 10 = 10 %, 25 = 4 %
classic = ["fs", "pi"]  # classical controllers: "fs" FollowerStopper, "pi" PI with saturation

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("classic_controllers", globals(), {
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
    "workers": spec.integer(1, 64),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "seeds": spec.integers(0),
    "drives": spec.integers(1, 6),
    "av_every": spec.integers(1, "n_vehicles"),
    "classic": spec.choices(["fs", "pi"], allow_empty=True),
}, models="seeds", cut=("n_vehicles", "n_steps", "workers", "seeds", "drives"))

# %%
import matplotlib.pyplot as plt
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.studies import studies
from trafficsmooth.viz import plots, study_plots

RUN = NB.effective
runs = studies.controller_runs(NB.models, RUN.drives, av_every, classic,
                               RUN.n_vehicles, RUN.n_steps, NB.data_root, RUN.workers)
summary = studies.summarize_controllers(runs)
layout = studies.controller_layout(summary)
REC = NB.record([eval_drive(i) for i in RUN.drives], models=NB.tags, effective=vars(RUN), mpg_definition="paper")
outputs.save_table(runs, out_dir / f"classic_controllers_runs{suffix}", REC)
outputs.save_table(summary, out_dir / f"classic_controllers_summary{suffix}", REC)
outputs.save_table(layout, out_dir / f"classic_controllers{suffix}", REC)
display(layout)
display(summary[["drive_index", "penetration_pct", "controller", "mpg_gain_pct_mean", "throughput_change_pct_mean",
                 "distance_change_pct_mean", "share_of_bound_mean", "av_failsafe_share_mean"]].round(3))

# %% [markdown]
# ## MPG gain per drive and controller, the bound marked

# %%
bound = summary.groupby("drive_index")["bound_gain_pct"].first().to_dict()
with plots.figure(plots.DOUBLE_COLUMN, 2.4, ncols=len(av_every), squeeze=False, sharey=True) as (fig, axes):
    for ax, k in zip(axes[0], av_every, strict=True):
        study_plots.controller_bars(ax, summary, k, bound)
        ax.set_title(f"{100 / k:.0f} % AVs, no lane changes", loc="left")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    outputs.save_figure(fig, out_dir / f"classic_controllers{suffix}", REC)
plt.show()
