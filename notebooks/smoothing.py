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
# # Smoothing along the platoon (the claims of Figs. 2 and 4)
#
# The paper says of Fig. 2 that "the speed profiles become smoother and smoother after each AV", and of
# Fig. 4 that at 10 % "most of the waves get smoothed out". This notebook measures it for the default
# policies: for every platoon slot, the speed standard deviation, the RMS acceleration and the wave
# amplitude (std of speed minus its own 120 s moving average), over the window from the moment every AV
# is controlled (position ≥ 0) to the end of the drive, for all IDM, 4 % and 10 %, without lane changes.
#
# Outputs: `smoothing_drive6` (the three metrics against platoon position on drive 6, AVs marked),
# `smoothing_all_drives` (the wave amplitude on all six drives), `fig2_smoothing_table` (the leader and each
# AV at 4 % on drive 6, mean ± std over seeds, with the all-IDM vehicle at the same slot) and
# `smoothing_slots` (every slot, every run).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/smoothing.ipynb output/notebooks/smoothing.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seeds = [0, 1, 2, 3]  # model seeds (a list, one integer, or "0 1 2 3"); smoke: first 2
speed_planner = True  # False: the policies trained without the speed planner (ablation)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 1500)

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("smoothing", globals(), {
    "seeds": spec.integers(0),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "drives": spec.integers(1, 6),
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
}, models="seeds", cut=("seeds", "n_vehicles", "n_steps"))

# %%
import matplotlib.pyplot as plt
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.studies import fidelity
from trafficsmooth.viz import plots, study_plots

DATA_ROOT = NB.data_root
SEEDS = NB.effective.seeds
N_VEHICLES = NB.effective.n_vehicles
STEPS = NB.effective.n_steps
MODEL_PATHS, TAGS = NB.models, NB.tags
_, smoothing = fidelity.evaluate_models(MODEL_PATHS, drives, lane_changes=(None,), n_vehicles=N_VEHICLES,
                                        n_steps=STEPS, data_root=DATA_ROOT)
REC = NB.record([eval_drive(i) for i in drives], models=TAGS,
                effective=dict(seeds=SEEDS, n_vehicles=N_VEHICLES, n_steps=STEPS),
                windows_s={int(i): [float(g.window_start_s.iloc[0]), float(g.window_end_s.iloc[0])]
                           for i, g in smoothing.groupby("drive_index")})
outputs.save_table(smoothing, out_dir / f"smoothing_slots{suffix}", REC)

# %% [markdown]
# ## Drive 6: each metric against the position in the platoon

# %%
D = 6 if 6 in drives else drives[-1]
with plots.figure(plots.DOUBLE_COLUMN, 2.3, ncols=3) as (fig, axes):
    for ax, metric in zip(axes, fidelity.SMOOTHING_METRICS, strict=True):
        profiles, av_slots = fidelity.smoothing_profiles(smoothing, D, metric)
        study_plots.smoothing_profile(ax, profiles, av_slots, metric, legend=False)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), frameon=False)
    fig.suptitle(f"Drive {D}, {N_VEHICLES} vehicles, {len(SEEDS)} seed(s), mean ± std over seeds")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    outputs.save_figure(fig, out_dir / f"smoothing_drive6{suffix}", REC)
plt.show()

# %% [markdown]
# ## All six drives: wave amplitude along the platoon

# %%
nrows = (len(drives) + 2) // 3
for metric, stem, what in (("wave_std_m_s", "smoothing_all_drives", "one time window for every vehicle"),
                           ("wave_std_lagged_m_s", "smoothing_all_drives_lagged",
                            "each vehicle's window shifted by its lag behind the leader")):
    with plots.figure(plots.DOUBLE_COLUMN, 2.0 * nrows + 0.6, nrows=nrows, ncols=3, squeeze=False,
                      sharex=True) as (fig, axes):
        for ax, i in zip(axes.flat, drives, strict=False):
            profiles, av_slots = fidelity.smoothing_profiles(smoothing, i, metric)
            study_plots.smoothing_profile(ax, profiles, av_slots, metric, legend=False)
            ax.set_title(f"Drive {i}", loc="left")
            here = smoothing[smoothing.drive_index == i]
            if here[metric].isna().all():  # a lagged window longer than the drive: say why the panel is empty
                window = float(here.window_end_s.iloc[0] - here.window_start_s.iloc[0])
                ax.text(0.5, 0.5, f"undefined on this drive: its window\n({window:.0f} s) is shorter than the last\n"
                        f"vehicle's lag behind the leader ({here.lag_s.max():.0f} s)", transform=ax.transAxes,
                        ha="center", va="center", fontsize=plots.FONT_SIZE - 1)
            ax.tick_params(labelbottom=True)  # every panel keeps its tick numbers
        for ax in axes.flat[len(drives):]:
            ax.set_visible(False)
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=len(labels), frameon=False)
        fig.suptitle(f"Wave amplitude along the platoon, {what}", fontsize=plots.FONT_SIZE)
        fig.tight_layout(rect=(0, 0.05, 1, 1))
        outputs.save_figure(fig, out_dir / f"{stem}{suffix}", REC)
    plt.show()

# %% [markdown]
# ## Fig. 2 as a table: the leader and each AV at 4 % on drive 6

# %%
table = fidelity.av_table(smoothing, D, 25)
outputs.save_table(table, out_dir / f"fig2_smoothing_table{suffix}", REC)
display(table.round(3))
k, n = fidelity.av_speed_std_trend(smoothing, D, 25)
print(f"speed std decreases from one AV to the next in {k} of {n} pairs")
