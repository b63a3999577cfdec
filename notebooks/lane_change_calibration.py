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
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Lane changes on the I-24: detecting cut-ins and cut-outs, and calibrating the model
#
# The paper (§II-E) uses a lane-change model for evaluation: per 0.1 s step and per ego vehicle, a cut-in
# probability $P_\text{in}(h, v_\text{lead})$ and a cut-out probability $P_\text{out}(v_\text{lead})$, both
# piecewise second-order polynomials, and a clipped normal law for the gap ratio of an inserted vehicle. Its
# coefficients were fitted on unpublished data. This notebook estimates ours from the radar of the published
# drives (SpaceGap, RelativeVelocity, TrackID, LateralDistance, ValidPt) with
# `trafficsmooth.studies.lane_calibration`, compares them with the authors' (`lib/trafficsmooth/sim/lane_change_paper.json`),
# and writes `data/lane_change_calibrated.json`, which `trafficsmooth.sim.lanes.load_lane_change_params("calibrated")`
# reads.
#
# Relative paths (`out_dir`) are taken relative to the `notebooks/` folder, whatever the working directory.
# Only a run of the defaults into figures/ writes `data/lane_change_calibrated.json`; a smoke run (a few drives;
# outputs in `output/smoke/lane_change_calibration/`), a run with other parameters
# (`figures/variants/lane_change_calibration/<key=value,...>/`) or one into another `out_dir` writes its
# coefficients into its `out_dir`, never into `data/`.

# %% tags=["parameters"]
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
out_dir = "../figures"  # where figures and tables go (relative to notebooks/)
smoke = False  # True: a few drives, few bootstrap draws, JSON into output/smoke/ (seconds)
direction = "east"  # drives to calibrate on: "east", "west" or "both"
# detector thresholds (see trafficsmooth.studies.lane_calibration.DetectorConfig)
res_tol = 0.5  # m per 0.1 s step of unexplained gap change that makes a step anomalous
jump_min = 5.0  # m: smallest unexplained gap jump of a lane change
merge_steps = 3  # ordinary steps allowed inside one transition
pre_steps = 10  # steps (0.1 s) of clean following required before
persist_steps = 10  # steps the new gap must persist after
max_transition_steps = 30  # longest transition (steps)
dropout_steps = 30  # two opposite jumps this close that cancel: a radar dropout
max_hold_steps = 15  # longer runs of a repeated radar value are invalid
max_gap = 200.0  # m: gaps at or above are "no target" (the radar reports 252 m)
min_events = 10  # events needed on each side of a candidate breakpoint
breakpoint_method = "cv"  # "cv": largest held-out likelihood over folds of drives; "ml": largest likelihood
n_boot = 200  # bootstrap resamples of the drives for the coefficients' intervals
seed = 0

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start

NB = start("lane_change_calibration", globals(), {
    "direction": spec.choice(["east", "west", "both"]),
    "breakpoint_method": spec.choice(["cv", "ml"]),
    **{name: spec.positive() for name in ("res_tol", "jump_min", "max_gap")},
    **{name: spec.integer(0) for name in ("merge_steps", "pre_steps", "dropout_steps", "max_hold_steps", "n_boot")},
    **{name: spec.integer(1) for name in ("persist_steps", "max_transition_steps", "min_events")},
})

# %%
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from trafficsmooth.common import outputs
from trafficsmooth.data.drives import data_root as find_data_root
from trafficsmooth.sim.lanes import PARAM_FILES, load_lane_change_params, params_from_dict
from trafficsmooth.studies import lane_calibration as lc
from trafficsmooth.studies.lane_calibration import report
from trafficsmooth.viz import lane_change_plots, plots

DATA_ROOT = NB.data_root
OUT = out_dir
ROOT = find_data_root(DATA_ROOT)
# only the run of the defaults into figures/ writes the committed coefficients; any other run writes into out_dir
JSON_OUT = PARAM_FILES["calibrated"] if NB.is_default else OUT / "lane_change_calibrated.json"
SMOKE_DRIVES = 6  # drives per direction in smoke mode
config = lc.DetectorConfig(res_tol=res_tol, jump_min=jump_min, merge_steps=merge_steps, pre_steps=pre_steps,
                           persist_steps=persist_steps, max_transition_steps=max_transition_steps,
                           dropout_steps=dropout_steps, max_hold_steps=max_hold_steps, max_gap=max_gap)
breakpoints = lc.DEFAULT_BREAKPOINTS if not smoke else tuple(np.arange(12.0, 31.0, 3.0))
min_ev = min_events if not smoke else min(min_events, 3)
boot = n_boot if not smoke else min(n_boot, 10)
params = dict(data_root=str(ROOT), out_dir=str(OUT), smoke=smoke, direction=direction, min_events=min_ev,
              breakpoint_method=breakpoint_method,
              n_boot=boot, breakpoints=list(breakpoints), detector=config.__dict__)
paper = load_lane_change_params("paper")
print(f"data: {ROOT}\nfigures: {OUT}\ncoefficients: {JSON_OUT}")

# %% [markdown]
# ## Detection
#
# For every drive that has relative-velocity values, the detector compares each 0.1 s change of the space
# gap with the change the relative velocity explains, groups the unexplained steps into transitions, and keeps
# a transition as a cut-in (gap drop) or cut-out (gap rise) when its jump is at least `jump_min`, the rows
# around are valid, the old leader was followed steadily before, the new gap persists for `persist_steps`,
# and it is not undone by an opposite jump soon after (a radar dropout or spurious target).

# %%
t0 = time.time()
detections, checksums = lc.detect_drives(direction, ROOT, config, limit=SMOKE_DRIVES if smoke else None)
cal = lc.calibrate(detections, direction, config, checksums, breakpoints=breakpoints, min_events=min_ev,
                   breakpoint_method=breakpoint_method, seed=seed)
events, cands = cal.events, cal.candidates
print(f"{len(detections)} drives read, {len(cal.drives_used)} used, {len(cal.drives_skipped)} skipped "
      f"({sorted(set(cal.drives_skipped.values()))}); {time.time() - t0:.1f} s")
print(f"exposure {cal.exposure_gap.size} steps ({cal.exposure_gap.size * 0.1 / 3600:.2f} h); "
      f"cut-ins {int((events.kind == 'in').sum())}, cut-outs {int((events.kind == 'out').sum())}")
cands.groupby(["reason", "kind"]).size().unstack(fill_value=0)

# %%
events.groupby("kind")[["gap_before", "gap_after", "jump", "ratio", "v_lead_before", "duration_steps",
                        "track_changed"]].mean()

# %% [markdown]
# ### Example events
#
# Each panel shows the measured space gap around a candidate and the gaps the relative velocity predicts:
# forward from the last row before the transition (old leader) and backward from the first row after it
# (new leader). A lane change shows as a jump between the two predictions; the shaded band is the
# transition. The last panels show rejected candidates.

# %%
examples = lane_change_plots.example_events(cands)
record = outputs.provenance(params, checksums, seed, data_root=ROOT) | {
    "examples": examples[["drive", "kind", "row_before", "row_after", "jump", "reason"]].to_dict(orient="records")}
with plots.paper_style():  # saved in the style too: tick labels are made when the figure is drawn
    fig = lane_change_plots.detector_examples_figure(examples, lane_change_plots.radar_reader(ROOT), direction)
    outputs.save_figure(fig, OUT / "lane_change_detector_examples", record)
plt.show()

# %% [markdown]
# ## Rates and fits
#
# Per-step rates in bins (Wilson 95 % intervals, exposure = steps at which a lane change would have been
# seen), our maximum-likelihood fits, and the authors' coefficients. For $P_\text{in}$ the authors' curve is
# averaged over the leader speeds of the exposure in each panel's speed range (their breakpoint is at 25 m/s).

# %%
rng = np.random.default_rng(seed)
boot_tab = lc.bootstrap_coefficients(detections, cal.cut_in.breakpoint, boot, rng) if boot > 0 else pd.DataFrame()
with plots.paper_style():
    fig, tables = lane_change_plots.fit_figure(cal, paper, min_ev)
    record = outputs.provenance(params, checksums, seed, data_root=ROOT) | {
        "binned_rates": {k: v.to_dict(orient="list") for k, v in tables.items()}}
    outputs.save_figure(fig, OUT / "lane_change_fit", record)
plt.show()


# %% [markdown]
# ## Coefficients
#
# Effective coefficients (the polynomial divided by its divisor) per 0.1 s step; ours with 95 % intervals
# from resampling the drives (breakpoint held at its fitted value).

# %%
coef = report.coefficient_table(cal, paper, boot_tab)
outputs.save_table(coef, OUT / "lane_change_coefficients", outputs.provenance(params, checksums, seed, data_root=ROOT))
coef

# %% [markdown]
# The coefficients are strongly correlated, so their separate intervals are wide; the probabilities at a few
# operating points are better determined (95 % intervals from the same resamples):

# %%
points = report.operating_points(cal, paper, boot_tab)
points

# %% [markdown]
# ## Writing the coefficients
#
# Same schema as `lane_change_paper.json` (divisors 1), plus counts, exposure, the drives used and skipped,
# the detector's thresholds, the bootstrap intervals and the provenance. Written atomically, and only when
# something but the provenance changed.

# %%
doc = report.calibrated_document(cal, boot_tab, points, outputs.provenance(params, {}, seed, data_root=ROOT))
params_from_dict(doc, str(JSON_OUT))  # the simulator can read it
# unchanged coefficients leave the file (and the checksum every Table I record names) as it is
written = outputs.write_json_if_changed(JSON_OUT, doc, ignore=("provenance",))
ours = load_lane_change_params(JSON_OUT)
print(f"{'wrote' if written else 'unchanged (only the provenance would differ), kept'} {JSON_OUT}")
print(ours)
