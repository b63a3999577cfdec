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
# # The speed-planner ablation (§IV)
#
# The paper: on evaluation drive 6 at 4 % penetration without lane changes, the policy trained with the speed
# planner improves system MPG by +19.96 %, the one trained without it by +16.87 %. This notebook compares
# our two Table I runs, `table1_runs.csv` (with the planner) and `table1_runs_noplanner.csv` (without:
# `table1_mpg.ipynb` with `-p speed_planner False`), drive by drive and seed by seed, at 4 % without lane
# changes (the paper's setting).
#
# Outputs (in `out_dir`, each CSV + MD + JSON): `planner_ablation` (per drive: the mean gain over model seeds
# with and without the planner, their difference, the paper's values where it gives them) and
# `planner_ablation_by_seed` (the same per model seed).
#
# Run it from the repository root with `make figures` (after both Table I runs), or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/planner_ablation.ipynb output/notebooks/planner_ablation.ipynb`
# (add `-p smoke True` for a quick check on the smoke Table I runs of `output/smoke/table1_mpg/`, or
# `-p smoke True -p out_dir ../output/smoke` on those of `make smoke-figures`).

# %% tags=["parameters"]
smoke = False  # True: the runs tables are smoke runs (same outputs, meaningless numbers)
out_dir = "../figures"  # where the two runs tables are read and (see notebook_run) the ablation tables written
data_root = None  # I-24 data folder (for the drives' checksums); None: $I24_DATA, else ../shared/data/i24
runs_with = "table1_runs.csv"  # Table I runs with the planner, in out_dir
runs_without = "table1_runs_noplanner.csv"  # Table I runs without the planner, in out_dir

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("planner_ablation", globals(), {"runs_with": spec.text(), "runs_without": spec.text()})

# %%
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import file_sha256
from trafficsmooth.studies import table1

RUNS_DIR = NB.outputs_of("table1_mpg")  # out_dir as given; a smoke run: where table1_mpg's smoke runs went
WITH, WITHOUT = RUNS_DIR / runs_with, RUNS_DIR / runs_without
a, b = table1.read_runs(WITH, "runs_with"), table1.read_runs(WITHOUT, "runs_without")
table1.check_comparable_runs(a, b, WITH, WITHOUT)
REC = NB.record(sorted(set(a.drive)), inputs={p.name: file_sha256(p) for p in (WITH, WITHOUT)})

# %%
ablation = table1.planner_ablation(a, b)
outputs.save_table(ablation, out_dir / "planner_ablation", {**REC, "paper": table1.PAPER_PLANNER_ABLATION})
display(ablation.round(2))
by_seed = table1.planner_ablation_by_seed(a, b)
outputs.save_table(by_seed, out_dir / "planner_ablation_by_seed", REC)
display(by_seed[by_seed.drive_index == 6].round(2))
r6 = ablation[ablation.drive_index == 6]
if len(r6):
    r6 = r6.iloc[0]
    print(f"drive 6, 4 %, no lane changes: with planner {r6.mpg_gain_pct_with_planner:+.2f} % "
          f"(paper +19.96 %), without {r6.mpg_gain_pct_without_planner:+.2f} % (paper +16.87 %)")
