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
# # A policy that drives through adaptive cruise control (the paper's future work)
#
# The paper ends with ACC-based controllers, "where the policy outputs a desired set-speed instead of an
# acceleration". Here the policy's action sets the set speed of an ACC (Xiao, Wang and van Arem 2017, the
# model identified on production cars by Milanés and Shladover 2014; `trafficsmooth.controllers.acc`), which
# turns it into an acceleration at every 0.1 s step; the AV wrappers (gap closing, TTC failsafe) stay the last
# layer. The set-speed policy sets it around the speed planner's target (`--action acc_set_speed_planner`, 1.1 s
# gap setting); a second version of it squashes its Gaussian mean into (-1, 1) by a tanh (`--action-mean tanh`:
# the first one's mean sat beyond the action's range on most observations, so it drove bang-bang set speeds), and a
# third widens the set speed's span from +-5 to +-10 m/s around the target (`--acc-set-speed-span 10`, tanh mean: the
# tanh policy's mean sat at the +5 m/s end); its variant chooses the gap setting too (`acc_set_speed_planner_gap`); the first policy, around
# the AV's own speed (`acc_set_speed`), is shown beside them. They are compared on every cell of Table I
# (200 vehicles, whole drives, the paper's MPG definition, Table I's start state and lane-change seed) with
# the ACC alone (as sold: at the 35 m/s set speed, and at the planner's target), the FollowerStopper and the
# paper's acceleration policy.
#
# Outputs: `acc_table1` (one row per cell and controller: `index, penetration_pct, lane_changes, controller,
# mean_pct, std_pct, n_seeds, throughput_change_pct`), `acc_runs` (every run), `acc_shares` (how often the
# failsafe and the gap closing act, collisions), `acc_per_av` (Fig. 2's smoothing per AV on drive 6 at 4 %),
# `acc_set_speed_trace`, `acc_action_summary` (where each set-speed policy's mean action lies on training episodes),
# and the figures `acc_table1_dots`, `acc_smoothing_per_av` and `acc_set_speed_drive6`.
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/acc_controller.ipynb output/notebooks/acc_controller.ipynb`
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
set_speed_models = "acc/set_speed_planner/seed{seed}"  # folder of each set-speed policy under models_dir
set_speed_seeds = [0, 1, 2, 3]  # its seeds (a list, one integer, or "0 1"); smoke: first 2
tanh_models = "acc/set_speed_planner_tanh/seed{seed}"  # the set-speed policy with a tanh-squashed mean
tanh_seeds = [0]  # its seeds; empty: leave it out
wide_models = "acc/set_speed_planner_wide/seed{seed}"  # the tanh-mean policy with a +-10 m/s set-speed span
wide_seeds = [0]  # its seeds; empty: leave it out
wide_span = 10.0  # its set-speed span (m/s), which its sidecar must record
gap_models = "acc/set_speed_planner_gap/seed{seed}"  # the gap-setting variant's folders
gap_seeds = [0, 1, 2, 3]  # its seeds; empty: leave the variant out
own_models = "acc_set_speed_seed{seed}"  # the first set-speed policy, around the AV's own speed
own_seeds = [0]  # its seeds; empty: leave it out
accel_seeds = [0, 1, 2, 3]  # the acceleration policy's seeds (models_dir/planner_seed<N>)
trace_drive = 6  # the drive of the per-AV smoothing and the set-speed trace
trace_av_every = 25  # and its AV spacing (25 = 4 %)

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("acc_controller", globals(), {
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
    "workers": spec.integer(1, 64),
    "drives": spec.integers(1, 6),
    "av_every": spec.integers(1, "n_vehicles"),
    "lane_changes": spec.lane_change_list(),
    "set_speed_models": spec.text(),
    "set_speed_seeds": spec.integers(0),
    "tanh_models": spec.text(),
    "tanh_seeds": spec.integers(0, allow_empty=True),
    "wide_models": spec.text(),
    "wide_seeds": spec.integers(0, allow_empty=True),
    "wide_span": spec.number(0.1, 35.76),
    "gap_models": spec.text(),
    "gap_seeds": spec.integers(0, allow_empty=True),
    "own_models": spec.text(),
    "own_seeds": spec.integers(0, allow_empty=True),
    "accel_seeds": spec.integers(0),
    "trace_drive": spec.integer(1, 6),
    "trace_av_every": spec.integer(1, "n_vehicles"),
}, cut=("n_vehicles", "n_steps", "workers", "drives"), many_runs=True)

# %%
import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.notebook.registry import get_action_models, get_models
from trafficsmooth.notebook.smoke import effective
from trafficsmooth.studies import acc_comparison as ac
from trafficsmooth.viz import acc_plots, plots

RUN = NB.effective


def _seeds(seeds):
    return effective(NB.smoke, seeds=seeds).seeds


MODELS = {
    "rl_set_speed": get_action_models(NB.models_dir, set_speed_models, _seeds(set_speed_seeds),
                                      "acc_set_speed_planner", NB.smoke, NB.data_root),
    "rl_set_speed_tanh": get_action_models(NB.models_dir, tanh_models, _seeds(tanh_seeds), "acc_set_speed_planner",
                                           NB.smoke, NB.data_root, action_mean="tanh"),
    "rl_set_speed_wide": get_action_models(NB.models_dir, wide_models, _seeds(wide_seeds), "acc_set_speed_planner",
                                           NB.smoke, NB.data_root, action_mean="tanh", span=wide_span),
    "rl_set_speed_gap": get_action_models(NB.models_dir, gap_models, _seeds(gap_seeds), "acc_set_speed_planner_gap",
                                          NB.smoke, NB.data_root),
    "rl_set_speed_own": get_action_models(NB.models_dir, own_models, _seeds(own_seeds), "acc_set_speed", NB.smoke,
                                          NB.data_root),
    "rl_accel": get_models(NB.models_dir, _seeds(accel_seeds), smoke=NB.smoke, data_root=NB.data_root)[0],
}
MODELS = {name: paths for name, paths in MODELS.items() if paths}
runs = ac.acc_runs(MODELS, RUN.drives, av_every, lane_changes, RUN.n_vehicles, RUN.n_steps, NB.data_root,
                   RUN.workers)
table = ac.acc_table1(runs)
shares = ac.acc_shares(runs)
TAGS = {f"{name}_seed{s}": p for name, paths in MODELS.items() for s, p in paths.items()}
REC = NB.record([eval_drive(i) for i in RUN.drives], models=TAGS, effective=vars(RUN), mpg_definition="paper")
outputs.save_table(runs, out_dir / "acc_runs", REC)
outputs.save_table(table, out_dir / "acc_table1", REC)
outputs.save_table(shares, out_dir / "acc_shares", REC)
display(table.pivot_table(index=["index", "penetration_pct", "lane_changes"], columns="controller",
                          values="mean_pct", sort=False)[[c for c in ac.CONTROLLERS if c in MODELS
                                                          or c in ac.FIXED_SPECS]].round(2))
display(shares.round(3))

# %% [markdown]
# ## The targets of the issue
#
# The set-speed policy against the ACC alone on the wavy drives 2-6 (each penetration, without and with lane
# changes), against the acceleration policy on drives 5-6 at 4 %, and the failsafe's share of AV samples.

# %%
for policy in [p for p in ("rl_set_speed", "rl_set_speed_tanh", "rl_set_speed_wide") if p in MODELS]:
    for lc in lane_changes:
        name = "none" if lc is None else lc
        for rival in ("acc_limit", "acc_planner"):
            d = ac.beats(table, policy, rival, [i for i in RUN.drives if i >= 2], name)
            print(f"{policy} vs {rival} ({name} lane changes): ahead in {int(d['beats'].sum())} of {len(d)} "
                  f"cells, by {d['difference_pp'].min():+.2f} to {d['difference_pp'].max():+.2f} pp")
    d = ac.beats(table, policy, "rl_accel", [i for i in RUN.drives if i >= 5], "none")
    print(f"{policy} minus the acceleration policy, drives 5-6 without lane changes (pp):",
          d.round(2).to_dict("records"))
print("collisions by controller:", runs.groupby("controller")["collisions"].sum().to_dict())

# %% [markdown]
# ## Every cell as a dot plot
#
# Per cell, each controller's mean gain (a marker) and, for the trained policies, each seed's run (small dots).

# %%
labels, values, means = ac.dot_data(runs)
with plots.figure(plots.DOUBLE_COLUMN, 4.2, layout="constrained") as (fig, ax):
    acc_plots.controller_dots(ax, labels, values, means)
    ax.set_title("MPG gain per Table I cell: the set-speed policies, the ACC alone, FS and the acceleration "
                 "policy", loc="left")
    handles, names = ax.get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=3, frameon=False)
    outputs.save_figure(fig, out_dir / "acc_table1_dots", REC)
plt.show()

# %% [markdown]
# ## Smoothing per AV (Fig. 2's measure) on one cell
#
# Each controller's first run (seed 0 of the policies) on drive `trace_drive` at `trace_av_every` without lane
# changes: every AV's speed std over one window common to all runs (left), and its speed std over its own window
# shifted by its lag behind the leader relative to the vehicle directly ahead (right; below 1: it damps).

# %%
first = {}
for name, spec_ in ac.controller_specs(MODELS):
    first.setdefault(name, spec_)
per_av = ac.per_av_smoothing(first, trace_drive, trace_av_every, RUN.n_vehicles, RUN.n_steps, NB.data_root,
                             RUN.workers)
outputs.save_table(per_av, out_dir / "acc_per_av", REC)
with plots.figure(plots.DOUBLE_COLUMN, 3.0, ncols=2, layout="constrained") as (fig, axes):
    acc_plots.per_av_curves(axes[0], per_av, "speed_std_m_s", "Speed std, common window (m/s)")
    acc_plots.per_av_curves(axes[1], per_av, "speed_std_lagged_vs_ahead", "Speed std / vehicle ahead's (lagged)")
    axes[1].axhline(1.0, color="0.3", lw=0.6)
    pct = 100 / trace_av_every
    axes[0].set_title(f"Drive {trace_drive}, {pct:.0f} % AVs, no lane changes", loc="left")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=4, frameon=False)
    outputs.save_figure(fig, out_dir / "acc_smoothing_per_av", REC)
plt.show()

# %% [markdown]
# ## What the set-speed policy commands
#
# The first AV of seed 0 of the set-speed policy on the same cell: the set speed it commands against the speed it
# drives and the speed of the vehicle ahead; dotted, the planner's target, the set speed of the ACC alone.

# %%
trace = ac.set_speed_trace(MODELS["rl_set_speed"][min(MODELS["rl_set_speed"])], trace_drive, trace_av_every, 1,
                           RUN.n_vehicles, RUN.n_steps, NB.data_root)
outputs.save_table(trace, out_dir / "acc_set_speed_trace", REC)
with plots.figure(plots.DOUBLE_COLUMN, 2.8, layout="constrained") as (fig, ax):
    acc_plots.set_speed_plot(ax, trace)
    ax.set_title(f"Drive {trace_drive}, {100 / trace_av_every:.0f} % AVs: AV 1 of the set-speed policy (seed "
                 f"{min(MODELS['rl_set_speed'])})", loc="left")
    handles, names = ax.get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=4, frameon=False)
    outputs.save_figure(fig, out_dir / "acc_set_speed_drive6", REC)
plt.show()
print(f"mean |set speed - speed| {abs(trace.set_speed_m_s - trace.speed_m_s).mean():.2f} m/s; "
      f"set speed above the planner's target on {100 * (trace.set_speed_m_s > trace.acc_set_speed_m_s).mean():.0f} %"
      " of steps")

# %% [markdown]
# ## Where the policies' mean action lies
#
# Each set-speed policy (every seed) on fresh training episodes (its own training settings, chunks drawn with seed 7,
# its deterministic actions driving): the share of decisions whose mean set-speed action u is beyond [-1, 1] (cut by
# the action's clip), at the top or bottom end (|u| > 0.95), and the mean set-speed offset from the planner's target.
# A policy at one end on most decisions is bound by its span.

# %%
summary = pd.DataFrame([{"controller": name, "model_seed": seed, **ac.action_summary(path, data_root=NB.data_root)}
                        for name, paths in MODELS.items() if name != "rl_accel" for seed, path in paths.items()])
outputs.save_table(summary, out_dir / "acc_action_summary", REC)
display(summary.round(3))
