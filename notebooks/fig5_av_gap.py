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
# # Fig. 5: space gap of the first AV, with the failsafe and gap-closing thresholds
#
# Caption of the paper: *Space gap of the first AV in the platoon (in blue) by time, on the same scenario as
# in Fig. 2. The orange line shows the gap-closing threshold h_max and the green line shows the failsafe
# threshold h_min.* With h_max = max(g, τ v), the policy's own gap-closing setting (the paper's g = 120 m and
# τ = 6 s for the default models), and h_min = 6 s · v_diff, v_diff = v (1 + 4/30) + 1 − v_lead (§III-A.2);
# h_min is negative when the leader is much faster (the axis goes below 0 m to show it).
#
# Outputs: `fig5_av_gap{suffix}` (PNG, PDF, JSON with the time spent at each threshold).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/fig5_av_gap.ipynb output/notebooks/fig5_av_gap.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seed = 0  # random seed of the lane changes (only with lane_changes set)
model_seed = 0  # which trained policy drives the AVs: <models_dir>/<planner|noplanner>_seed<model_seed>/
speed_planner = True  # False: the policy trained without the speed planner (ablation, §IV)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
drive_index = 6  # evaluation drive 1 (free flow) .. 6 (heaviest stop-and-go), as Fig. 3
n_vehicles = 200  # followers behind the trajectory leader
av_every = 25  # one AV every N vehicles: 25 for 4 %, 10 for 10 %
n_steps = None  # simulate only the first N 0.1 s steps; None: the whole drive (smoke: at most 1500)
lane_changes = None  # None as in the paper's figure; "paper" or "calibrated" to see cut-ins

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("fig5_av_gap", globals(), {
    "model_seed": spec.integer(0),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "drive_index": spec.integer(1, 6),
    "n_vehicles": spec.integer(2, 2000),
    "av_every": spec.integer(1, "n_vehicles"),
    "n_steps": spec.integer(10, optional=True),
    "lane_changes": spec.lane_changes(),
}, models="model_seed", cut=("n_steps",), paper_settings=True)

# %%
import matplotlib.pyplot as plt
import numpy as np

from trafficsmooth.common import outputs
from trafficsmooth.evaluation import scenarios
from trafficsmooth.notebook.registry import model_settings
from trafficsmooth.viz import plots

DATA_ROOT = NB.data_root
TAG, MODEL = NB.tag, NB.model
STEPS = NB.effective.n_steps
print(f"policy {TAG}: {MODEL}; simulating {'the whole drive' if STEPS is None else f'{STEPS} steps'}")

# %%
from trafficsmooth.sim.safety import GapClosing, failsafe_threshold, gap_closing_threshold

run, series = scenarios.run_scenario(drive_index, "rl", MODEL, n_vehicles, av_every, lane_changes=lane_changes,
                              n_steps=STEPS, seed=seed, data_root=DATA_ROOT)
first = int(scenarios.av_ids(series)[0])
tr = scenarios.vehicle_and_leader(run.recorder, first)
h_min = failsafe_threshold(tr["v"], tr["v_lead"])
TRAINED = model_settings(MODEL)  # the policy's own h_max = max(g, τ v), as its wrapper applies it
GAP_CLOSING = GapClosing.from_params(TRAINED)
h_max = gap_closing_threshold(tr["v"], GAP_CLOSING)
print(f"h_max = max({GAP_CLOSING.min_gap:g} m, {GAP_CLOSING.time_gap:g} s · v), the policy's gap-closing setting")
warmup = tr["x"] < 0
on = tr["present"] & ~warmup
share = dict(
    controlled_s=float(on.sum() * run.recorder.dt),
    at_or_below_h_min_pct=float(100 * np.mean(tr["gap"][on] <= h_min[on])) if on.any() else np.nan,
    at_or_above_h_max_pct=float(100 * np.mean(tr["gap"][on] >= h_max[on])) if on.any() else np.nan,
    mean_gap_m=float(np.nanmean(tr["gap"][on])) if on.any() else np.nan,
    max_gap_m=float(np.nanmax(tr["gap"][on])) if on.any() else np.nan,
)
print(f"first AV (vehicle {first}) on drive {drive_index}:", {k: round(v, 2) for k, v in share.items()})

# %%
with plots.paper_style():
    fig, ax = plt.subplots(figsize=(plots.SINGLE_COLUMN, 3.4))
    plots.gap_plot(ax, tr["t"], tr["gap"], h_min, h_max, warmup=warmup)
    ax.set_title(f"Drive {drive_index}, first of {len(scenarios.av_ids(series))} AVs ({100 / av_every:.3g} %), {TAG}"
                 + (f", lane changes ({lane_changes})" if lane_changes else ""))
    outputs.save_figure(fig, out_dir / f"fig5_av_gap{suffix}",
                        NB.record([run.drive], models={TAG: MODEL}, first_av=share))
plt.show()
