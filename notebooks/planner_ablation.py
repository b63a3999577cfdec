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
# with and without the planner, their difference, the paper's values where it gives them),
# `planner_ablation_by_seed` (the same per model seed) and `planner_use` (does a planner policy use its targets?
# each planner seed fed its own drive's targets, the constant 33 m/s a no-planner policy sees, and another
# drive's targets: free-flow drive 1's, or drive 6's on drive 1) and `planner_ablation_ci` (per drive at 4 %: the
# difference with minus without the planner paired by model seed over `ci_seeds`, with its 95 % Student-t
# interval; every drive rerun for both arms, so that each has as many seeds as the interval needs).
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
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip, for planner_use; smoke: tiny models
seeds = [0, 1, 2, 3]  # planner model seeds of planner_use (smoke: first 2)
use_drives = [6]  # evaluation drives of planner_use
use_av_every = [25]  # AV spacings of planner_use (25 = 4 %)
n_vehicles = 200  # followers of planner_use's runs (smoke: 40)
n_steps = None  # simulate only the first N steps; None: whole drives (smoke: 1500)
workers = 2  # worker processes for planner_use and the paired runs (smoke: 1)
ci_seeds = [0, 1, 2, 3, 4, 5]  # model seeds of both arms for planner_ablation_ci (smoke: first 2)
ci_drives = [1, 2, 3, 4, 5, 6]  # evaluation drives of planner_ablation_ci

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("planner_ablation", globals(), {
    "runs_with": spec.text(), "runs_without": spec.text(),
    "seeds": spec.integers(0), "use_drives": spec.integers(1, 6), "n_vehicles": spec.integer(2, 2000),
    "use_av_every": spec.integers(1, "n_vehicles"), "n_steps": spec.integer(10, optional=True),
    "workers": spec.integer(1, 64), "ci_seeds": spec.integers(0), "ci_drives": spec.integers(1, 6),
}, models="seeds", cut=("n_vehicles", "n_steps", "workers", "seeds"))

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

# %% [markdown]
# ## Does a planner policy use its targets?
#
# The same planner policies on the same drive, fed three sources of targets at test time. If the policy ignored
# its targets, the three gains would be the same.

# %%
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.studies import studies

RUN = NB.effective
use = studies.planner_use_runs(NB.models, use_drives, use_av_every, RUN.n_vehicles, RUN.n_steps, NB.data_root,
                               RUN.workers)
outputs.save_table(use, out_dir / "planner_use",
                   NB.record([eval_drive(i) for i in use_drives], models=NB.tags, effective=vars(RUN)))
display(use.pivot_table(index=["drive_index", "penetration_pct", "model_seed"], columns="targets",
                        values="mpg_gain_pct").round(2))
display(use.groupby(["drive_index", "penetration_pct", "targets"])["mpg_gain_pct"].agg(["mean", "std"]).round(2))

# %% [markdown]
# ## How sure is the difference? (paired by model seed, 95 % interval)
#
# Both arms' seeds `ci_seeds` on every drive at 4 % without lane changes; a seed number is a different training
# run in each arm, started from the same random state, so the pairs share the seed's initial weights and
# episode draws. The interval is mean ± t_{n-1} s / sqrt(n) of the per-seed differences.

# %%
from trafficsmooth.notebook.registry import get_models
from trafficsmooth.notebook.smoke import effective

CI_SEEDS = effective(smoke, seeds=ci_seeds).seeds
with_paths, with_tags = get_models(NB.models_dir, CI_SEEDS, True, smoke=smoke, data_root=NB.data_root)
without_paths, without_tags = get_models(NB.models_dir, CI_SEEDS, False, smoke=smoke, data_root=NB.data_root)
pairs = studies.planner_pair_runs(with_paths, without_paths, ci_drives, use_av_every, RUN.n_vehicles, RUN.n_steps,
                                  NB.data_root, RUN.workers)
ci = studies.planner_ablation_ci(pairs)
CI_REC = NB.record([eval_drive(i) for i in ci_drives], models={**with_tags, **without_tags},
                   effective=dict(vars(RUN), ci_seeds=CI_SEEDS))
outputs.save_table(ci, out_dir / "planner_ablation_ci", CI_REC)
display(ci.round(2))
for _, r in ci.iterrows():
    sign = "excludes 0" if r.ci_low_pp > 0 or r.ci_high_pp < 0 else "includes 0"
    print(f"drive {r['index']:.0f} at {r.penetration_pct:g} %: {r.mean_diff_pp:+.2f} pp over {r.n_pairs} pairs, "
          f"95 % interval [{r.ci_low_pp:+.2f}, {r.ci_high_pp:+.2f}] ({sign})")
