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
# # Many AVs trained together (the paper's future work: multi-agent RL)
#
# The paper trains one AV in front of 24 humans and evaluates 8 or 20 AVs in a 200-vehicle platoon; no AV ever
# trained behind another AV. Here the multi-agent policies (`--agents multi`, `grids/multiagent.toml`) were
# trained in platoons of 100 followers with an AV every 25 (4 %) or every 10 (10 %), drawn per platoon and
# episode, every AV an agent of one shared policy (parameter sharing), with the same observation as the paper's
# (its leader and the speed planner; no communication). Their energy term is the AV's own sub-platoon's (the AV
# and the humans behind it up to the next AV; the default) or, as a variant, the whole platoon's. They are
# compared with the paper's single-agent policy on every cell of Table I (200 vehicles, whole drives, the paper's
# MPG definition, Table I's start state and lane-change seed), on penetrations no policy was trained on, and per
# AV as in Fig. 2. A third multi-agent policy was trained on 300 s episodes instead of the paper's 50 s: in 50 s
# chunks started at the spawn rule's gaps the AVs behind the second meet almost no waves
# (`scripts/multiagent_training_view.py`). A fourth keeps the 50 s episodes but chains 6 of them per spawn
# (`--ma-chained-episodes 6`): the platoon drives on from one episode to the next, so later episodes start inside
# its waves.
#
# Outputs: `multiagent_table1` (one row per cell and variant: `index, penetration_pct, lane_changes, variant,
# mean_pct, std_pct, n_seeds, throughput_change_pct`), `multiagent_runs` (every run), `multiagent_shares`
# (failsafe and gap-closing shares, collisions), `multiagent_per_av` (Fig. 2's smoothing per AV, every seed, on
# drive 6 at 4 %), `multiagent_per_av_trend`, `multiagent_penetration` (+ `_runs`), and the figures
# `multiagent_table1_dots`, `multiagent_smoothing_per_av` and `multiagent_penetration`.
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/multiagent.ipynb output/notebooks/multiagent.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # the policies: see the *_models patterns; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 500)
workers = 2  # worker processes for the runs (smoke: 1)
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
av_every = [10, 25]  # AV spacings: 10 = 10 %, 25 = 4 %
lane_changes = [None, "paper"]  # Table I's columns: without and with lane changes (paper coefficients)
single_seeds = [0, 1, 2, 3]  # the paper's single-agent policy's seeds (models_dir/planner_seed<N>)
sub_platoon_models = "multiagent/sub_platoon/seed{seed}"  # folder of each multi-agent policy under models_dir
sub_platoon_seeds = [0, 1, 2, 3]  # its seeds (a list, one integer, or "0 1"); smoke: first 2
whole_platoon_models = "multiagent/whole_platoon/seed{seed}"  # the whole-platoon energy variant's folders
whole_platoon_seeds = [0]  # its seeds; empty: leave the variant out
long_models = "multiagent/sub_platoon_long/seed{seed}"  # the sub-platoon policy trained on 300 s episodes
long_seeds = [0]  # its seeds; empty: leave the variant out
chained_models = "multiagent/sub_platoon_chained/seed{seed}"  # the sub-platoon policy with 6 episodes per spawn
chained_seeds = [0]  # its seeds; empty: leave the variant out
penetrations = [1, 2, 7, 15, 20]  # penetrations (%) no policy trained on, drives without lane changes (smoke: 1)
trace_drive = 6  # the drive of the per-AV smoothing
trace_av_every = 25  # and its AV spacing (25 = 4 %)

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("multiagent", globals(), {
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
    "workers": spec.integer(1, 64),
    "drives": spec.integers(1, 6),
    "av_every": spec.integers(1, "n_vehicles"),
    "lane_changes": spec.lane_change_list(),
    "single_seeds": spec.integers(0),
    "sub_platoon_models": spec.text(),
    "sub_platoon_seeds": spec.integers(0),
    "whole_platoon_models": spec.text(),
    "whole_platoon_seeds": spec.integers(0, allow_empty=True),
    "long_models": spec.text(),
    "long_seeds": spec.integers(0, allow_empty=True),
    "chained_models": spec.text(),
    "chained_seeds": spec.integers(0, allow_empty=True),
    "penetrations": spec.integers(1, 100),
    "trace_drive": spec.integer(1, 6),
    "trace_av_every": spec.integer(1, "n_vehicles"),
}, cut=("n_vehicles", "n_steps", "workers", "drives"), many_runs=True)

# %%
import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.notebook.registry import get_models, get_multiagent_models
from trafficsmooth.notebook.smoke import effective
from trafficsmooth.studies import multiagent_comparison as mc
from trafficsmooth.viz import multiagent_plots, plots

RUN = NB.effective
MA = mc.MULTIAGENT


def _seeds(seeds):
    return effective(NB.smoke, seeds=seeds).seeds


MODELS = {
    "single_agent": get_models(NB.models_dir, _seeds(single_seeds), smoke=NB.smoke, data_root=NB.data_root)[0],
    "multi_sub_platoon": get_multiagent_models(NB.models_dir, sub_platoon_models, _seeds(sub_platoon_seeds),
                                               "sub_platoon", NB.smoke, NB.data_root),
    "multi_whole_platoon": get_multiagent_models(NB.models_dir, whole_platoon_models, _seeds(whole_platoon_seeds),
                                                 "whole_platoon", NB.smoke, NB.data_root),
    "multi_long_horizon": get_multiagent_models(NB.models_dir, long_models, _seeds(long_seeds), "sub_platoon",
                                                NB.smoke, NB.data_root, horizon=300),
    "multi_chained": get_multiagent_models(NB.models_dir, chained_models, _seeds(chained_seeds), "sub_platoon",
                                           NB.smoke, NB.data_root, ma_chained_episodes=6),
}
MODELS = {name: paths for name, paths in MODELS.items() if paths}
PENETRATIONS = penetrations[:1] if NB.smoke else penetrations
runs = MA.runs(MODELS, RUN.drives, av_every, lane_changes, RUN.n_vehicles, RUN.n_steps, NB.data_root, RUN.workers)
table = MA.table(runs)
shares = MA.shares(runs)
TAGS = {f"{name}_seed{s}": p for name, paths in MODELS.items() for s, p in paths.items()}
REC = NB.record([eval_drive(i) for i in RUN.drives], models=TAGS, effective=dict(vars(RUN), penetrations=PENETRATIONS),
                mpg_definition="paper")
outputs.save_table(runs, out_dir / "multiagent_runs", REC)
outputs.save_table(table, out_dir / "multiagent_table1", REC)
outputs.save_table(shares, out_dir / "multiagent_shares", REC)
display(table.pivot_table(index=["index", "penetration_pct", "lane_changes"], columns="variant", values="mean_pct",
                          sort=False)[list(MODELS)].round(2))
display(shares.round(3))

# %% [markdown]
# ## The targets of the issue
#
# The multi-agent mean gain against the single-agent one on the wavy drives 2-6 at 4 % and 10 % (without and with
# lane changes), and collisions everywhere.

# %%
for name in [n for n in MODELS if n != "single_agent"]:
    for lc in lane_changes:
        lc_name = "none" if lc is None else lc
        d = MA.beats(table, name, "single_agent", [i for i in RUN.drives if i >= 2], lc_name)
        if len(d):
            print(f"{name} vs single_agent ({lc_name} lane changes): at least as good in "
                  f"{int((d['difference_pp'] >= 0).sum())} of {len(d)} cells, {d['difference_pp'].min():+.2f} to "
                  f"{d['difference_pp'].max():+.2f} pp (mean {d['difference_pp'].mean():+.2f})")
print("collisions by variant:", runs.groupby("variant")["collisions"].sum().to_dict())

# %% [markdown]
# ## Every cell as a dot plot
#
# Per cell, each variant's mean gain (a marker) and each seed's run (small dots).

# %%
labels, values, means = MA.dot_data(runs)
with plots.figure(plots.DOUBLE_COLUMN, 4.2, layout="constrained") as (fig, ax):
    multiagent_plots.variant_dots(ax, labels, values, means)
    ax.set_title("MPG gain per Table I cell: single-agent and multi-agent policies", loc="left")
    handles, names = ax.get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=3, frameon=False)
    outputs.save_figure(fig, out_dir / "multiagent_table1_dots", REC)
plt.show()

# %% [markdown]
# ## Smoothing per AV (Fig. 2's measure), every seed
#
# Every seed of every variant on drive `trace_drive` at `trace_av_every` without lane changes: each AV's speed std
# and acceleration RMS over one window common to all runs, and its speed std over its own window shifted by its
# lag behind the leader relative to the vehicle directly ahead (below 1: it damps). Lines: mean over seeds; bands:
# +- one std over seeds (none for a variant of one seed, whose trend is then judged without a noise band). The target: with the multi-agent policy the speed std falls from AV to AV at every
# step, within seed noise.

# %%
per_av = MA.per_av_smoothing(MA.specs(MODELS), trace_drive, trace_av_every, RUN.n_vehicles, RUN.n_steps,
                             NB.data_root, RUN.workers)
trend = pd.concat([mc.per_av_trend(per_av, m) for m in ("speed_std_m_s", "speed_std_lagged_m_s")], ignore_index=True)
outputs.save_table(per_av, out_dir / "multiagent_per_av", REC)
outputs.save_table(trend, out_dir / "multiagent_per_av_trend", REC)
display(trend)
with plots.figure(plots.DOUBLE_COLUMN, 3.0, ncols=3, layout="constrained") as (fig, axes):
    multiagent_plots.per_av_curves(axes[0], per_av, "speed_std_m_s", "Speed std, common window (m/s)")
    multiagent_plots.per_av_curves(axes[1], per_av, "accel_rms_m_s2", "Acceleration RMS (m/s²)")
    multiagent_plots.per_av_curves(axes[2], per_av, "speed_std_lagged_vs_ahead",
                                   "Speed std / vehicle ahead's (lagged)")
    axes[2].axhline(1.0, color="0.3", lw=0.6)
    axes[0].set_title(f"Drive {trace_drive}, {100 / trace_av_every:.0f} % AVs, no lane changes", loc="left")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=4, frameon=False)
    outputs.save_figure(fig, out_dir / "multiagent_smoothing_per_av", REC)
plt.show()

# %% [markdown]
# ## Penetrations no policy trained on
#
# Every seed at `penetrations` on every evaluation drive without lane changes (one AV every round(100 / p)
# followers), with Table I's 4 % and 10 % cells without lane changes beside them: the MPG gain averaged over the
# drives (mean and std over seeds) and the throughput change.

# %%
pen_runs = mc.penetration_runs(MODELS, PENETRATIONS, RUN.drives, RUN.n_vehicles, RUN.n_steps, NB.data_root,
                               RUN.workers)
trained = runs[runs["lane_changes"] == "none"].assign(target_pct=lambda r: 100.0 / r["av_every"])
penetration = mc.penetration_table(pd.concat([pen_runs, trained[pen_runs.columns.intersection(trained.columns)]],
                                             ignore_index=True))
outputs.save_table(pen_runs, out_dir / "multiagent_penetration_runs", REC)
outputs.save_table(penetration, out_dir / "multiagent_penetration", REC)
display(penetration.round(2))
with plots.figure(plots.SINGLE_COLUMN, 2.6, layout="constrained") as (fig, ax):
    multiagent_plots.penetration_curves(ax, penetration)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=1, frameon=False)
    outputs.save_figure(fig, out_dir / "multiagent_penetration", REC)
plt.show()
