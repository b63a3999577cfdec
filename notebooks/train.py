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
# # Training the traffic-smoothing policy (§III-C), one model per seed
#
# PPO with the paper's settings (`trafficsmooth.rl.train.TrainSettings` defaults: 2,500 iterations of 9,000
# steps, minibatch 3,000, 5 epochs, lr 3e-4, γ = 0.999, λ = 0.99, 4 × 64 tanh networks, augmented value
# function). Each seed's model goes to `<models_dir>/planner_seed<N>/` (or `noplanner_seed<N>/` without the
# speed planner): `model.zip`, its sidecar `model.json` (settings, data checksums), `progress.csv`. A model
# whose sidecar matches the settings and the data checksums is reused; an interrupted run resumes from its
# last checkpoint.
#
# Training has no lane changes (the paper uses the lane-change model for evaluation only, §II-E).
#
# Outputs (in `out_dir`): `training_curves{suffix}` (reward per step and each penalty term against the
# iteration, one line per seed) and `training_summary{suffix}` (final values per seed).
#
# The ablation without downstream information: `-p speed_planner False` (outputs get the suffix
# `_noplanner`).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/train.ipynb output/notebooks/train.ipynb -p seeds 0`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seeds = [0, 1, 2, 3]  # one model per seed (a list, one integer, or a string such as "0 1 2 3"); smoke: first 2
iterations = 2500  # PPO iterations (paper: 2,500); smoke: 2 tiny iterations
speed_planner = True  # False: no downstream information (the policy sees a constant 33 m/s target)
lane_changes_in_training = False  # must stay False: the training environment has no lane changes
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
curves = True  # draw training_curves{suffix} and training_summary{suffix} for all `seeds`

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start


def _no_lane_changes(name, value, checked):
    if spec.boolean()(name, value, checked):
        raise spec.ParameterError(
            f"parameter {name!r} = True is not supported: the training environment "
            "(trafficsmooth.rl.env) has no lane changes, as in the paper, which uses its lane-change model for "
            "evaluation only (§II-E). Keep it False and evaluate with lane changes in table1_mpg.ipynb."
        )
    return False


NB = start("train", globals(), {
    "seeds": spec.integers(0),
    "iterations": spec.integer(1),
    "speed_planner": spec.boolean(),
    "lane_changes_in_training": _no_lane_changes,
    "suffix": spec.suffix(),
    "curves": spec.boolean(),
}, cut=("seeds",))

# %%
import time
from dataclasses import asdict

import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import load_splits
from trafficsmooth.notebook.registry import model_dir, model_tag, paper_train_settings, smoke_train_settings
from trafficsmooth.rl.sidecars import cached_model
from trafficsmooth.rl.train import train_or_load
from trafficsmooth.viz import plots

DATA_ROOT, MODELS = NB.data_root, NB.models_dir
SEEDS = NB.effective.seeds

def settings_for(s):
    if smoke:
        return smoke_train_settings(s, speed_planner)
    return paper_train_settings(s, speed_planner, iterations=iterations)


print("settings:", asdict(settings_for(SEEDS[0])))

# %% [markdown]
# ## Train (or reuse) each seed
#
# A full run takes hours per seed on one core (`make bench-train` projects it); the progress bar shows the
# reward per step and the episode MPG.

# %%
MODEL_PATHS = {}
for s in SEEDS:
    settings = settings_for(s)
    folder = model_dir(MODELS, s, speed_planner)
    cached = cached_model(settings, folder, DATA_ROOT)
    t0 = time.perf_counter()
    MODEL_PATHS[s] = train_or_load(settings, folder, DATA_ROOT)
    how = "reused (settings and data checksums match)" if cached else f"trained in {time.perf_counter() - t0:.0f} s"
    print(f"seed {s}: {MODEL_PATHS[s]} {how}")

# %% [markdown]
# ## Training curves
#
# Reward per step and the four penalty terms of §III-A.3 (c1 mean fuel rate, c2 a², c3 out-of-band gap,
# c4 time gap; positive numbers subtracted from the reward), averaged over each iteration's steps, and the
# MPG of the AV and its 24 followers over finished episodes. Faint: per iteration; solid: rolling mean.

# %%
if curves:
    progress = {f"seed {s}": pd.read_csv(model_dir(MODELS, s, speed_planner) / "progress.csv") for s in SEEDS}
    label = "with speed planner" if speed_planner else "without speed planner"
    with plots.paper_style():
        fig, axes = plt.subplots(2, 3, figsize=(plots.DOUBLE_COLUMN, 4.0), sharex=True)
        plots.training_curves(axes, progress)
        fig.suptitle(f"PPO training, {label} ({len(SEEDS)} seed{'s' * (len(SEEDS) > 1)})")
        rec = NB.record(load_splits()["train"], models={model_tag(s, speed_planner): p for s, p in MODEL_PATHS.items()},
                        settings=asdict(settings_for(SEEDS[0])))
        outputs.save_figure(fig, out_dir / f"training_curves{suffix}", rec)
    plt.show()
    last = pd.DataFrame([{"seed": int(k.split()[1]), **df.iloc[-1][["iteration", "timesteps", "wall_s",
                          "reward_per_step", "penalty_energy", "penalty_accel", "penalty_gap_band",
                          "penalty_time_gap", "episode_mpg"]].to_dict()} for k, df in progress.items()])
    outputs.save_table(last, out_dir / f"training_summary{suffix}", rec)
    display(last)
