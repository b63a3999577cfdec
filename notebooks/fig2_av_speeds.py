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
# # Fig. 2: speeds of the trajectory leader and of the AVs in a platoon of 200
#
# Caption of the paper: *Evolution of the speed of the trajectory leader and the AVs in a platoon of 200
# vehicles. The 8 AVs are equally spaced at a 4% penetration rate. The first AV in the platoon is shown in
# blue, the following ones are displayed by decreasing opacity and the last one is in green, demonstrating
# the smoothing effect of the AVs on the leader trajectory.* The paper uses evaluation drive 6 (§IV).
#
# Every AV drives as a human (IDM) while its position is negative (the warm-up); that part of each AV's
# curve is dotted. Outputs: `fig2_av_speeds{suffix}` (PNG, PDF, JSON with the per-vehicle smoothness).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/fig2_av_speeds.ipynb output/notebooks/fig2_av_speeds.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seed = 0  # random seed of the run (only used with lane changes, which this figure has none of)
model_seed = 0  # which trained policy drives the AVs: <models_dir>/<planner|noplanner>_seed<model_seed>/
speed_planner = True  # False: the policy trained without the speed planner (ablation, §IV)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
drive_index = 6  # evaluation drive 1 (free flow) .. 6 (heaviest stop-and-go), as Fig. 3
n_vehicles = 200  # followers behind the trajectory leader
av_every = 25  # one AV every N vehicles: 25 for 4 %, 10 for 10 %
n_steps = None  # simulate only the first N 0.1 s steps; None: the whole drive (smoke: at most 1500)

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("fig2_av_speeds", globals(), {
    "model_seed": spec.integer(0),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "drive_index": spec.integer(1, 6),
    "n_vehicles": spec.integer(2, 2000),
    "av_every": spec.integer(1, "n_vehicles"),
    "n_steps": spec.integer(10, optional=True),
}, models="model_seed", cut=("n_steps",), paper_settings=True)

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.evaluation import scenarios
from trafficsmooth.viz import plots

DATA_ROOT = NB.data_root
TAG, MODEL = NB.tag, NB.model
STEPS = NB.effective.n_steps
print(f"policy {TAG}: {MODEL}; simulating {'the whole drive' if STEPS is None else f'{STEPS} steps'}")

# %%
run, series = scenarios.run_scenario(drive_index, "rl", MODEL, n_vehicles, av_every, n_steps=STEPS, seed=seed,
                              data_root=DATA_ROOT)
ids = scenarios.av_ids(series)
t, v_leader, v_avs = series.t, series.v[:, 0], series.v[:, ids]
controlled = series.x[:, ids] >= 0
print(f"drive {drive_index} ({run.drive}): {len(ids)} AVs in {n_vehicles} vehicles; system MPG "
      f"{run.metrics['system_mpg']:.2f} mi/gal, collisions {run.metrics['collisions']}")
# Smoothness over the window in which every AV is controlled (all of them past position 0), if long enough.
window = controlled[:, -1]
if window.sum() < 100:
    window = np.ones(len(t), dtype=bool)
    print("the last AV is hardly ever past its warm-up in this run: statistics over the whole run")
stats = pd.DataFrame([{"vehicle": "trajectory leader", **scenarios.smoothness(t, v_leader, window)}]
                     + [{"vehicle": f"AV {j + 1}", **scenarios.smoothness(t, v_avs[:, j], window)} for j in range(len(ids))])
display(stats.round(3))

# %%
pct = 100.0 / av_every
with plots.paper_style():
    fig, ax = plt.subplots(figsize=(plots.DOUBLE_COLUMN, 2.7))
    plots.av_speeds(ax, t, v_leader, v_avs, controlled)
    ax.set_title(f"Evaluation drive {drive_index}: {n_vehicles} vehicles, {len(ids)} RL AVs ({pct:.3g} %), "
                 f"policy {TAG}")
    outputs.save_figure(fig, out_dir / f"fig2_av_speeds{suffix}",
                        NB.record([run.drive], models={TAG: MODEL},
                                  smoothness=stats.to_dict("records"),
                                  system_mpg=run.metrics["system_mpg"], collisions=run.metrics["collisions"]))
plt.show()
