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
from pathlib import Path

from trafficsmooth.notebook import spec
from trafficsmooth.notebook.params import notebook_dir
from trafficsmooth.notebook.preamble import start


def _thresholds(name, value, checked):
    if not isinstance(value, list | tuple) or not value:
        raise spec.ParameterError(f"{name}: expected a non-empty list of [g, τ] pairs, got {value!r}")
    for i, t in enumerate(value):
        if not isinstance(t, list | tuple) or len(t) != 2:
            raise spec.ParameterError(f"{name}[{i}]: expected a [g, τ] pair (m, s), got {t!r}")
    return [(spec.number(1.0)(f"{name}[{i}][0]", g, checked), spec.number(0.1)(f"{name}[{i}][1]", tau, checked))
            for i, (g, tau) in enumerate(value)]


def _grid_file(name, value, checked):
    value = spec.text(optional=True)(name, value, checked)
    if value is None:
        return None
    path = Path(value) if Path(value).is_absolute() else (notebook_dir() / value).resolve()
    if not path.is_file():
        raise spec.ParameterError(f"{name}: no grid file {path}")
    return path


NB = start("gap_threshold_sweep", globals(), {
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
    "workers": spec.integer(1, 64),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "seeds": spec.integers(0),
    "drives": spec.integers(1, 6),
    "av_every": spec.integer(1, "n_vehicles"),
    "thresholds": _thresholds,
    "retrained": _grid_file,
}, models="seeds", cut=("n_vehicles", "n_steps", "workers", "seeds", "drives"))

# %%
import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.studies import studies
from trafficsmooth.viz import plots, study_plots

DATA_ROOT = NB.data_root
RUN = NB.effective
THRESHOLDS = [*thresholds[:2], (120.0, 6.0)] if smoke else thresholds
runs = studies.gap_threshold_runs(NB.models, THRESHOLDS, RUN.drives, av_every,
                                  RUN.n_vehicles, RUN.n_steps, DATA_ROOT, RUN.workers)
summary = studies.summarize_thresholds(runs)
REC = NB.record([eval_drive(i) for i in RUN.drives], models=NB.tags,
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
