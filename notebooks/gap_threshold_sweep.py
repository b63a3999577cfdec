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
# # Gap-closing threshold sweep: h_max = max(g, τ v) at evaluation time
#
# The paper says that a larger maximum gap h_max gives larger savings and less throughput (§III-A.2). The
# trained policies are evaluated here under other thresholds (g, τ) around the paper's (120 m, 6 s), at 4 %
# without lane changes: the AV wrapper forces the gap-closing acceleration at the new h_max and the policy
# sees the new h_max in its observation (entry 4). The policies were trained with (120 m, 6 s) only, so this
# measures what the threshold does to a fixed policy, not what a policy trained for it would do; the
# policies of `grids/gap_threshold.toml` (the default settings retrained with (60 m, 3 s) and (240 m, 12 s),
# `python -m trafficsmooth.grid train grids/gap_threshold.toml`) show that, each evaluated under its own
# threshold, when they are trained.
#
# Outputs: `gap_threshold_sweep` (MPG gain against throughput change per threshold), `gap_threshold_runs`,
# `gap_threshold_summary` and `gap_threshold_retrained` (the retrained policies).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/gap_threshold_sweep.ipynb output/notebooks/gap_threshold_sweep.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seed = 0  # unused (no lane changes here); kept for the common interface
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 1500)
workers = 2  # worker processes for the runs (smoke: 1)
speed_planner = True  # False: the policies trained without the speed planner (the ablation models)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
seeds = [0, 1]  # RL model seeds; smoke: first 2
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
av_every = 25  # one AV every N vehicles (25 = 4 %)
thresholds = [[60, 3], [60, 6], [120, 3], [120, 6], [120, 9], [240, 6], [240, 12]]  # (g m, τ s) pairs
retrained = "../grids/gap_threshold.toml"  # grid of policies retrained for a threshold; None: skip them

# %%
from trafficsmooth.notebook import experiments as ex

NB = ex.begin("gap_threshold_sweep", globals())
smoke, out_dir, models_dir, data_root, seed = NB.check_common(smoke, out_dir, models_dir, data_root, seed)
n_vehicles = ex.check_int("n_vehicles", n_vehicles, minimum=2, maximum=2000)
n_steps = ex.check_int("n_steps", n_steps, minimum=10, optional=True)
workers = ex.check_int("workers", workers, minimum=1, maximum=64)
speed_planner, suffix = ex.check_planner(speed_planner, suffix)
seeds = ex.check_int_list("seeds", seeds, minimum=0)
drives = ex.check_int_list("drives", drives, minimum=1, maximum=6)
av_every = ex.check_int("av_every", av_every, minimum=1, maximum=n_vehicles)
if not isinstance(thresholds, list | tuple) or not thresholds:
    raise ex.ParameterError(f"thresholds: expected a non-empty list of [g, τ] pairs, got {thresholds!r}")
for i, t in enumerate(thresholds):
    if not isinstance(t, list | tuple) or len(t) != 2:
        raise ex.ParameterError(f"thresholds[{i}]: expected a [g, τ] pair (m, s), got {t!r}")
thresholds = [(ex.check_float(f"thresholds[{i}][0]", g, minimum=1.0),
               ex.check_float(f"thresholds[{i}][1]", tau, minimum=0.1)) for i, (g, tau) in enumerate(thresholds)]
retrained = ex.check_str("retrained", retrained, optional=True)
if retrained is not None:
    from pathlib import Path

    retrained = Path(retrained) if Path(retrained).is_absolute() else (ex.notebook_dir() / retrained).resolve()
    if not retrained.is_file():
        raise ex.ParameterError(f"retrained: no grid file {retrained}")
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed,
              n_vehicles=n_vehicles, n_steps=n_steps, workers=workers,
              speed_planner=speed_planner, suffix=suffix, seeds=seeds, drives=drives,
              av_every=av_every, thresholds=thresholds, retrained=retrained)

# %%
import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.viz import plots, study_plots

DATA_ROOT, MODELS = ex.prepare_run(out_dir, models_dir, data_root, smoke)
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.studies import studies

RUN = ex.effective(smoke, n_vehicles=n_vehicles, n_steps=n_steps, workers=workers, seeds=seeds, drives=drives)
MODEL_PATHS, TAGS = ex.get_models(MODELS, RUN.seeds, speed_planner, smoke=smoke, data_root=DATA_ROOT)
THRESHOLDS = thresholds[:2] + [(120.0, 6.0)] if smoke else thresholds
runs = studies.gap_threshold_runs(MODEL_PATHS, THRESHOLDS, RUN.drives, av_every,
                                  RUN.n_vehicles, RUN.n_steps, DATA_ROOT, RUN.workers)
summary = runs.groupby(["gap_closing_min_m", "gap_closing_time_s"], sort=True).agg(
    mpg_gain_pct_mean=("mpg_gain_pct", "mean"), mpg_gain_pct_x_ge_0_mean=("mpg_gain_pct_x_ge_0", "mean"),
    throughput_change_pct_mean=("throughput_change_pct", "mean"),
    distance_change_pct_mean=("distance_change_pct", "mean"), collisions=("collisions", "sum"),
    n_runs=("mpg_gain_pct", "count")).reset_index()
REC = ex.record(PARAMS, [eval_drive(i) for i in RUN.drives], models=TAGS, seed=seed, data_root=DATA_ROOT,
                effective=dict(vars(RUN), thresholds=THRESHOLDS), mpg_definition="paper")
outputs.save_table(runs, out_dir / f"gap_threshold_runs{suffix}", REC)
outputs.save_table(summary, out_dir / f"gap_threshold_summary{suffix}", REC)
display(summary.round(3))
RETRAINED = (studies.retrained_threshold_runs(retrained, RUN.drives, av_every, RUN.n_vehicles, RUN.n_steps,
                                              DATA_ROOT, RUN.workers)
             if retrained is not None and not smoke else pd.DataFrame())
if len(RETRAINED):
    outputs.save_table(RETRAINED, out_dir / f"gap_threshold_retrained{suffix}", REC)
    display(RETRAINED.groupby(["trained_for", "gap_closing_min_m", "gap_closing_time_s"])[
        ["mpg_gain_pct", "throughput_change_pct", "distance_change_pct"]].mean().round(3))
else:
    print("no retrained policy evaluated (smoke mode, retrained=None, or none trained yet)")

# %%
with plots.figure(plots.SINGLE_COLUMN, 3.4) as (fig, ax):
    study_plots.threshold_tradeoff(ax, runs, retrained=RETRAINED)
    ax.set_title(f"{100 / av_every:.0f} % AVs, {len(RUN.seeds)} seed(s); paper's threshold in red", loc="left")
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / f"gap_threshold_sweep{suffix}", REC)
plt.show()
