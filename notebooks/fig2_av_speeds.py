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
from trafficsmooth.notebook import experiments as ex

NB = ex.begin("fig2_av_speeds", globals())
smoke, out_dir, models_dir, data_root, seed = NB.check_common(smoke, out_dir, models_dir, data_root, seed)
model_seed = ex.check_int("model_seed", model_seed, minimum=0)
speed_planner, suffix = ex.check_planner(speed_planner, suffix)
drive_index = ex.check_int("drive_index", drive_index, minimum=1, maximum=6)
n_vehicles = ex.check_int("n_vehicles", n_vehicles, minimum=2, maximum=2000)
av_every = ex.check_int("av_every", av_every, minimum=1, maximum=n_vehicles)
n_steps = ex.check_int("n_steps", n_steps, minimum=10, optional=True)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed,
              model_seed=model_seed, speed_planner=speed_planner, suffix=suffix, drive_index=drive_index,
              n_vehicles=n_vehicles, av_every=av_every, n_steps=n_steps)

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.viz import plots

DATA_ROOT, MODELS = ex.prepare_run(out_dir, models_dir, data_root, smoke)
TAG = ex.model_tag(model_seed, speed_planner)
MODEL = ex.get_model(MODELS, model_seed, speed_planner, smoke=smoke, data_root=DATA_ROOT)
if not smoke:
    ex.warn_if_not_paper_settings(MODEL)
STEPS = ex.effective(smoke, n_steps=n_steps).n_steps
print(f"policy {TAG}: {MODEL}; simulating {'the whole drive' if STEPS is None else f'{STEPS} steps'}")

# %%
run, series = ex.run_scenario(drive_index, "rl", MODEL, n_vehicles, av_every, n_steps=STEPS, seed=seed,
                              data_root=DATA_ROOT)
ids = ex.av_ids(series)
t, v_leader, v_avs = series.t, series.v[:, 0], series.v[:, ids]
controlled = series.x[:, ids] >= 0
print(f"drive {drive_index} ({run.drive}): {len(ids)} AVs in {n_vehicles} vehicles; system MPG "
      f"{run.metrics['system_mpg']:.2f} mi/gal, collisions {run.metrics['collisions']}")
# Smoothness over the window in which every AV is controlled (all of them past position 0), if long enough.
window = controlled[:, -1]
if window.sum() < 100:
    window = np.ones(len(t), dtype=bool)
    print("the last AV is hardly ever past its warm-up in this run: statistics over the whole run")
stats = pd.DataFrame([{"vehicle": "trajectory leader", **ex.smoothness(t, v_leader, window)}]
                     + [{"vehicle": f"AV {j + 1}", **ex.smoothness(t, v_avs[:, j], window)} for j in range(len(ids))])
display(stats.round(3))

# %%
pct = 100.0 / av_every
with plots.paper_style():
    fig, ax = plt.subplots(figsize=(plots.DOUBLE_COLUMN, 2.7))
    plots.av_speeds(ax, t, v_leader, v_avs, controlled)
    ax.set_title(f"Evaluation drive {drive_index}: {n_vehicles} vehicles, {len(ids)} RL AVs ({pct:.3g} %), "
                 f"policy {TAG}")
    outputs.save_figure(fig, out_dir / f"fig2_av_speeds{suffix}",
                        ex.record(PARAMS, [run.drive], models={TAG: MODEL}, seed=seed, data_root=DATA_ROOT,
                                  smoothness=stats.to_dict("records"),
                                  system_mpg=run.metrics["system_mpg"], collisions=run.metrics["collisions"]))
plt.show()
