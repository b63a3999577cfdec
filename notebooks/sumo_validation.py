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
# # SUMO as an independent referee: one lane, then a multi-lane highway with SUMO's own lane changes
#
# Every other number of this project comes from its own simulator. Here Eclipse SUMO (`trafficsmooth.sumo`)
# runs the same platoons:
#
# * `sumo_validation_traces`: one lane, all humans, whole drive. Speeds of a few followers in both engines, and
#   the largest speed difference over all followers at each time, with the project's human safe-speed bound off
#   (pure IDM in both engines) and on (the project's default; SUMO's humans are pure IDM).
# * `sumo_validation_gains`: one lane, the RL policies (4 seeds), FollowerStopper and PI on the six evaluation
#   drives at 4 % and 10 %, each engine's MPG gain over its own all-IDM platoon (table `sumo_crosscheck`, made by
#   `make sumo-tables`: more than an hour on 2 cores, so it is committed and read here).
# * `sumo_validation_time_space`: the 3-lane highway (a trajectory leader per lane, SUMO humans with LC2013
#   fitted to the project's lane-change model, AVs in their lane driven by the RL policy), one time-space diagram
#   per lane, AVs marked in black.
# * `sumo_validation_multilane`: the MPG gain on the highway per drive (table `sumo_multilane`, also made by
#   `make sumo-tables`) beside Table I's cells with the calibrated lane changes of the project's simulator.
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/sumo_validation.ipynb output/notebooks/sumo_validation.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check: it then makes small tables itself).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
tables_dir = "../figures"  # where sumo_crosscheck.csv and sumo_multilane.csv are (make sumo-tables)
model_seed = 0  # the RL policy of the time-space diagram
trace_drive = 6  # evaluation drive of the one-lane traces and of the time-space diagram
trace_slots = [1, 50, 100, 200]  # followers whose speeds are drawn (slot 1: right behind the leader)
n_vehicles = 200  # followers of the one-lane runs (smoke: 40)
n_steps = None  # simulate only the first N steps; None: whole drives (smoke: 1500)
av_every = 10  # AV spacing of the time-space diagram (per lane)
per_lane = 70  # followers per lane of the time-space diagram

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("sumo_validation", globals(), {
    "tables_dir": spec.text(),
    "model_seed": spec.integer(0),
    "trace_drive": spec.integer(1, 6),
    "n_vehicles": spec.integer(2, 2000),
    "trace_slots": spec.integers(1, "n_vehicles"),
    "n_steps": spec.integer(10, optional=True),
    "per_lane": spec.integer(2, 2000),
    "av_every": spec.integer(1, "per_lane"),
}, models="model_seed", cut=("n_vehicles", "n_steps"))

# %%
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import eval_drive, load_drive
from trafficsmooth.sumo.highway import HighwayJob
from trafficsmooth.sumo.lc_calibration import calibrated_lane_change
from trafficsmooth.sumo.multilane import MultilaneSpec, multilane_table, run_record
from trafficsmooth.sumo.runner import Job, run_sumo_jobs
from trafficsmooth.sumo.table import TableSpec, crosscheck_table
from trafficsmooth.viz import plots, sumo_plots

RUN = NB.effective
DRIVE = load_drive(eval_drive(trace_drive), NB.data_root)
MODELS_FOLDER = str(NB.model.parent.parent)
if smoke:  # small tables of this run's own (the committed ones take more than an hour)
    tables = out_dir
    small = dict(drives=(trace_drive,), av_every=(25,), seeds=(model_seed,), n_steps=600, models_dir=MODELS_FOLDER,
                 data_root=NB.data_root)
    outputs.save_table(crosscheck_table(TableSpec(n_vehicles=20, classic=("fs",), **small), out_dir / "ck", 1),
                       out_dir / "sumo_crosscheck")
    outputs.save_table(multilane_table(MultilaneSpec(n_per_lane=10, **small), out_dir / "ml", 1),
                       out_dir / "sumo_multilane")
else:
    tables = Path(tables_dir)
missing = [n for n in ("sumo_crosscheck.csv", "sumo_multilane.csv") if not (tables / n).is_file()]
if missing:
    raise FileNotFoundError(f"{missing} not in {tables}: make them with `make sumo-tables` (or set tables_dir)")
CROSSCHECK = pd.read_csv(tables / "sumo_crosscheck.csv")
MULTILANE = pd.read_csv(tables / "sumo_multilane.csv")

# %% [markdown]
# ## One lane, all humans: both engines' speeds

# %%
jobs = [Job(engine, DRIVE, RUN.n_vehicles, n_steps=RUN.n_steps, human_safe_speed=clip, label=str(clip))
        for clip in (False, True) for engine in ("project", "sumo")]
runs = list(run_sumo_jobs(jobs, 2))
pure = {"project": runs[0].recorder, "sumo": runs[1].recorder}
slots = [s for s in trace_slots if s <= RUN.n_vehicles]
REC = NB.record([DRIVE.name], models=NB.tags, effective=vars(RUN))
with plots.figure(plots.DOUBLE_COLUMN, 4.2, nrows=2, sharex=True) as (fig, (ax_v, ax_dv)):
    sumo_plots.speed_traces(ax_v, pure, slots)
    ax_v.set_title(f"Evaluation drive {trace_drive}, {RUN.n_vehicles} IDM followers, pure IDM in both engines",
                   loc="left")
    ax_v.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    sumo_plots.max_speed_difference(ax_dv, {
        "safe-speed bound off (pure IDM in both)": (runs[0].recorder, runs[1].recorder),
        "bound on in the project (its default)": (runs[2].recorder, runs[3].recorder)})
    ax_dv.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / "sumo_validation_traces", REC)
plt.show()

# %% [markdown]
# ## One lane, the controllers: each engine's MPG gain over its own all-IDM platoon

# %%
with plots.figure(plots.DOUBLE_COLUMN, 2.8, ncols=2, sharey=True, squeeze=False) as (fig, axes):
    handles, labels = sumo_plots.penetration_panels(axes[0], CROSSCHECK, "{:.0f} % AVs, one lane, no lane changes")
    fig.legend(handles, labels, loc="lower center", ncol=3, frameon=False)
    fig.tight_layout(rect=(0, 0.16, 1, 1))
    outputs.save_figure(fig, out_dir / "sumo_validation_gains",
                        NB.record(models=NB.tags, table=str(tables / "sumo_crosscheck.csv")))
plt.show()
cols = ["index", "controller", "penetration_pct", "project_mpg_gain_pct", "sumo_mpg_gain_pct", "gain_diff_pp",
        "project_collisions", "sumo_collisions"]
display(CROSSCHECK.groupby(["index", "controller", "penetration_pct"])[cols[3:]].mean().round(2))

# %% [markdown]
# ## The multi-lane highway: a time-space diagram per lane

# %%
job = HighwayJob(DRIVE, n_per_lane=per_lane, av_every=av_every, controller="rl", model=str(NB.model),
                 n_steps=RUN.n_steps, lane_change=calibrated_lane_change(), data_root=NB.data_root)
highway = run_record(job)
with plots.figure(plots.DOUBLE_COLUMN, 5.4, nrows=3, sharex=True, sharey=True) as (fig, axes):
    lc = sumo_plots.lane_time_space(axes, highway)
    for ax in axes[:-1]:
        ax.set_xlabel("")
    plots.speed_colorbar(fig, lc, list(axes))
    fig.suptitle(f"3-lane SUMO highway, drive {trace_drive}: RL AVs every {av_every} vehicles per lane (black), "
                 "SUMO humans with LC2013", fontsize=plots.FONT_SIZE, x=0.01, ha="left")
    outputs.save_figure(fig, out_dir / "sumo_validation_time_space",
                        NB.record([DRIVE.name], models=NB.tags, lane_change=dict(job.lane_change),
                                  escaped=len(highway.escaped), collisions=len(highway.collisions)))
plt.show()

# %% [markdown]
# ## The multi-lane highway: MPG gain per drive, beside Table I's cells with lane changes

# %%
table1 = None
table1_file = tables / "table1_runs.csv"
if table1_file.is_file():
    t1 = pd.read_csv(table1_file)
    table1 = t1[t1["lane_changes"] == "calibrated"]
with plots.figure(plots.DOUBLE_COLUMN, 2.8, ncols=2, sharey=True, squeeze=False) as (fig, axes):
    markers = None if table1 is None else {
        pct: table1[table1["av_every"] == round(100 / pct)].groupby("drive_index")["mpg_gain_pct"].mean()
        for pct in (4.0, 10.0)}
    handles, labels = sumo_plots.penetration_panels(
        axes[0], MULTILANE, "{:.0f} % AVs per lane, SUMO's lane changes", markers=markers,
        marker_label="RL, Table I with calibrated lane changes (project)", controllers=("rl", "fs"),
        engines=(("mpg_gain_pct", "SUMO 3 lanes"),))
    fig.legend(handles, labels, loc="lower center", ncol=3, frameon=False)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    outputs.save_figure(fig, out_dir / "sumo_validation_multilane",
                        NB.record(models=NB.tags, table=str(tables / "sumo_multilane.csv")))
plt.show()
display(MULTILANE.groupby(["index", "controller", "penetration_pct"])[
    ["mpg_gain_pct", "throughput_change_pct", "cut_ins_per_av_h", "av_follower", "collisions", "escaped"]
].mean().round(2))
