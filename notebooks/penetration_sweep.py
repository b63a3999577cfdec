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
# # Penetration sweep: energy against throughput
#
# The paper says that its policy trades some throughput for energy, in words only. Here the policy (and the
# FollowerStopper for reference) drives 1 to 100 % of the platoon on every evaluation drive without lane
# changes: MPG gain (paper's definition) and throughput change for each penetration. A penetration p % is
# one AV every round(100 / p) followers (7 % is one in 14, 15 % one in 7).
#
# Outputs: `penetration_sweep` (the figure: gain against penetration, and gain against throughput change),
# `penetration_sweep_runs` (every run) and `penetration_sweep_summary` (mean over drives per penetration).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/penetration_sweep.ipynb output/notebooks/penetration_sweep.ipynb`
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
seeds = [0]  # RL model seeds; smoke: first 2
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
penetrations = [1, 2, 4, 7, 10, 15, 20, 100]  # AV penetration rates (%)
classic = ["fs"]  # classical controllers swept as well ("fs", "pi"; [] for none)

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("penetration_sweep", globals(), {
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
    "workers": spec.integer(1, 64),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "seeds": spec.integers(0),
    "drives": spec.integers(1, 6),
    "penetrations": spec.integers(1, 100),
    "classic": spec.choices(["fs", "pi"], allow_empty=True),
}, models="seeds", cut=("n_vehicles", "n_steps", "workers", "seeds", "drives"))

# %%
import matplotlib.pyplot as plt
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.studies import studies
from trafficsmooth.viz import plots, study_plots

DATA_ROOT = NB.data_root
RUN = NB.effective
PENETRATIONS = ([p for p in penetrations if p in (4, 100)] or penetrations[:2]) if smoke else penetrations
runs = studies.penetration_runs(NB.models, PENETRATIONS, RUN.drives, classic,
                                RUN.n_vehicles, RUN.n_steps, DATA_ROOT, RUN.workers)
summary = studies.summarize_penetration(runs)
REC = NB.record([eval_drive(i) for i in RUN.drives], models=NB.tags,
                effective=dict(vars(RUN), penetrations=PENETRATIONS), mpg_definition="paper")
outputs.save_table(runs, out_dir / f"penetration_sweep_runs{suffix}", REC)
outputs.save_table(summary, out_dir / f"penetration_sweep_summary{suffix}", REC)
display(summary.round(3))

# %%
with plots.figure(plots.DOUBLE_COLUMN, 2.5, ncols=2) as (fig, (ax_gain, ax_tradeoff)):
    study_plots.penetration_curves(ax_gain, ax_tradeoff, runs)
    ax_gain.set_title(f"Drives {', '.join(map(str, RUN.drives))}, mean", loc="left")
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / f"penetration_sweep{suffix}", REC)
plt.show()
