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
# # How much does the choice of the six evaluation drives matter?
#
# The paper evaluates on six west drives with real INRIX data but names only three of them (our indices 3, 4 and
# 6, from the authors' code). The other three are our choice: the west drives with real INRIX that are not
# training drives are seven; ordered by waviness (mean |Δv| per second, `data/catalogue.csv`), we took six and
# left out `2021-03-08-22-35-14_..._0_4597`, a second free-flow drive of the same evening as index 1
# (`data/splits.json`). Nothing was reordered to fit the paper. Here Table I's cells without lane changes are
# shown on all seven candidates, with their waviness, so that a reader sees how much the choice moves the numbers:
# the six evaluation drives' cells are read from `table1_runs.csv` (the committed Table I runs), the left-out
# drive is run here with the same models and settings.
#
# Output: `eval_drive_candidates` (one row per candidate drive and penetration: role, known from the authors,
# waviness, MPG gain mean ± std over the model seeds, the paper's value for its index).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/eval_drive_choice.ipynb output/notebooks/eval_drive_choice.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seeds = [0, 1, 2, 3]  # RL model seeds (those of table1_runs.csv); smoke: first 2
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps; None: whole drives (smoke: 1500)
workers = 2  # worker processes for the runs (smoke: 1)
runs_table = "table1_runs.csv"  # Table I's runs, in out_dir (make figures writes it first)

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("eval_drive_choice", globals(), {
    "seeds": spec.integers(0),
    "n_vehicles": spec.integer(2, 2000),
    "n_steps": spec.integer(10, optional=True),
    "workers": spec.integer(1, 64),
    "runs_table": spec.text(),
}, models="seeds", cut=("n_vehicles", "n_steps", "workers", "seeds"))

# %%
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.studies import studies, table1

RUN = NB.effective
candidates = studies.candidate_drives(NB.data_root)
RUNS_FILE = NB.outputs_of("table1_mpg") / runs_table
t1 = table1.read_runs(RUNS_FILE, "runs_table")
t1 = t1[(t1["lane_changes"] == "none") & t1["model_seed"].isin(RUN.seeds)]
left_out = candidates.loc[candidates["role"] == "left out", "drive"].tolist()
new = studies.drive_runs(NB.models, left_out, (10, 25), RUN.n_vehicles, RUN.n_steps, NB.data_root, RUN.workers)
rows = [t1[["drive", "av_every", "model_seed", "mpg_gain_pct"]],
        new[["drive", "av_every", "model_seed", "mpg_gain_pct"]]]
runs = pd.concat(rows, ignore_index=True)
cells = (runs.groupby(["drive", "av_every"])["mpg_gain_pct"].agg(["mean", "std", "count"])
         .rename(columns={"mean": "mpg_gain_pct_mean", "std": "mpg_gain_pct_std", "count": "n_seeds"}).reset_index())
out = candidates.merge(cells, on="drive")
out["penetration"] = out["av_every"].map(table1.penetration_label)
out["paper_mpg_gain_pct"] = [table1.paper_value(int(i), int(k), None) if pd.notna(i) else float("nan")
                             for i, k in zip(out["drive_index"], out["av_every"], strict=True)]
out = out.sort_values(["av_every", "waviness_m_s_per_s"]).reset_index(drop=True)
outputs.save_table(out, out_dir / "eval_drive_candidates",
                   NB.record(list(candidates["drive"]), models=NB.tags, effective=vars(RUN),
                             runs_table=str(RUNS_FILE)))
display(out.drop(columns=["drive"]).round(3))
