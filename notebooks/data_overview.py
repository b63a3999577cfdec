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
# # The I-24 drives: evaluation set (Fig. 3), training set, catalogue
#
# The paper trains on four drives with waves (§II-A) and evaluates on six others, numbered 1 (free flow) to 6
# (heaviest stop-and-go) in its Fig. 3. Our split is committed in `data/splits.json`; the evaluation drives
# are ordered by waviness (mean |Δv| per second).
#
# Outputs (in `out_dir`): `fig3_eval_drives` (PNG, PDF, JSON), `training_drives`, `drive_catalogue`
# (CSV, MD, JSON): per west drive its duration, mean and minimum speed, waviness, time below 10 m/s,
# whether real INRIX data exists (`$I24_DATA/inrix/<drive>/`) and its role in the split.
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/data_overview.ipynb output/notebooks/data_overview.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24

# %%
from trafficsmooth.notebook.preamble import start

NB = start("data_overview", globals())

# %%
import matplotlib.pyplot as plt
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import catalogue, load_drive, load_splits
from trafficsmooth.viz import plots

DATA_ROOT = NB.data_root
SPLITS = load_splits()
EVAL = [load_drive(n, DATA_ROOT) for n in SPLITS["eval"]]
TRAIN = [load_drive(n, DATA_ROOT) for n in SPLITS["train"]]

# %% [markdown]
# ## Fig. 3: the six evaluation drives
#
# Caption of the paper: *Trajectories used for evaluation, numbered from 1 to 6. The first one corresponds to
# free flow, while the five others contain both low and high speeds, including sharp breaking, sharp
# accelerating or stop-and-go behaviors.*

# %%
with plots.paper_style():
    fig, axes = plt.subplots(3, 2, figsize=(plots.SINGLE_COLUMN, 4.0), sharex=True, sharey=True)
    plots.drive_panels(axes, EVAL, [str(i + 1) for i in range(len(EVAL))])
    written = outputs.save_figure(fig, out_dir / "fig3_eval_drives",
                                  NB.record([d.name for d in EVAL],
                                            panels={str(i + 1): d.name for i, d in enumerate(EVAL)}))
plt.show()
for i, d in enumerate(EVAL):
    print(f"{i + 1}: {d.name} ({d.duration:.0f} s)")

# %% [markdown]
# ## The four training drives
#
# Each training episode replays a random 50 s chunk of one of them (§II-A).

# %%
with plots.paper_style():
    fig, axes = plt.subplots(2, 2, figsize=(plots.SINGLE_COLUMN, 2.9), sharex=True, sharey=True)
    plots.drive_panels(axes, TRAIN, [f"T{i + 1}" for i in range(len(TRAIN))])
    outputs.save_figure(fig, out_dir / "training_drives",
                        NB.record([d.name for d in TRAIN],
                                  panels={f"T{i + 1}": d.name for i, d in enumerate(TRAIN)}))
plt.show()
for i, d in enumerate(TRAIN):
    print(f"T{i + 1}: {d.name} ({d.duration:.0f} s)")

# %% [markdown]
# ## Catalogue of the west drives
#
# `waviness_m_s_per_s` is the mean |v[k+1] − v[k]| per second, the order of Fig. 3; `has_inrix` says
# whether real INRIX speeds exist for the drive (else the speed planner is fed synthetic segment speeds).

# %%
cat = catalogue("west", DATA_ROOT)
outputs.save_table(cat, out_dir / "drive_catalogue",
                   NB.record(list(cat["drive"]),
                             columns={"duration_s": "s", "mean_speed_m_s": "m/s", "min_speed_m_s": "m/s",
                                      "waviness_m_s_per_s": "mean |dv| per second (m/s per s)",
                                      "time_below_10_m_s_s": "s", "has_inrix": "bool", "role": "split"}))
print(f"{len(cat)} drives, {int(cat['has_inrix'].sum())} with INRIX data")
display(cat.sort_values("waviness_m_s_per_s", ascending=False).head(15))
