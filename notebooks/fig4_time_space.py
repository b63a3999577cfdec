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
# # Fig. 4: time-space diagrams of 200 vehicles on drive 6
#
# Caption of the paper (abridged): *Each vehicle trajectory is plotted as a line in position-by-time space,
# with color representing the speed of that vehicle. Horizontal lines display the throughput of the traffic
# flow at that particular position. As a warm-up, all AVs behave as humans when their position is negative.
# Top left: all 200 vehicles are IDMs. Top right: 20 equally-spaced RL-controlled AVs (10 %). Bottom left:
# 8 equally-spaced RL-controlled AVs (4 %). Bottom right: 4 % with the lane-changing model enabled.*
#
# Throughput (vehicles per hour crossing a position) is measured at the same positions in all four panels
# (four positions spread over the road covered by the all-IDM platoon). Each panel title gives the system
# MPG and its change against the all-IDM platoon (with the same lane changes for the bottom right).
# Outputs: `fig4_time_space{suffix}` (PNG, PDF, JSON with every panel's metrics).
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/fig4_time_space.ipynb output/notebooks/fig4_time_space.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seed = 0  # random seed of the lane changes (bottom-right panel and its all-IDM reference)
model_seed = 0  # which trained policy drives the AVs: <models_dir>/<planner|noplanner>_seed<model_seed>/
speed_planner = True  # False: the policy trained without the speed planner (ablation, §IV)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
drive_index = 6  # evaluation drive 1 (free flow) .. 6 (heaviest stop-and-go)
n_vehicles = 200  # followers behind the trajectory leader
av_every_panels = [10, 25]  # AV spacing of the top-right and bottom panels (10 for 10 %, 25 for 4 %)
lane_changes = "paper"  # lane-change coefficients of the bottom-right panel: "paper" or "calibrated"
n_steps = None  # simulate only the first N 0.1 s steps; None: the whole drive (smoke: at most 1500)

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start


def _two_spacings(name, value, checked):
    value = spec.integers(1, "n_vehicles")(name, value, checked)
    if len(value) != 2:
        raise spec.ParameterError(f"parameter {name!r} = {value!r} is not allowed: expected two AV spacings "
                                  "(top right, bottom), e.g. [10, 25]")
    return value


NB = start("fig4_time_space", globals(), {
    "model_seed": spec.integer(0),
    "speed_planner": spec.boolean(),
    "suffix": spec.suffix(),
    "drive_index": spec.integer(1, 6),
    "n_vehicles": spec.integer(2, 2000),
    "av_every_panels": _two_spacings,
    "lane_changes": spec.lane_changes(optional=False),
    "n_steps": spec.integer(10, optional=True),
}, models="model_seed", cut=("n_steps",), paper_settings=True)

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

from trafficsmooth.common import outputs
from trafficsmooth.evaluation import scenarios
from trafficsmooth.viz import plots

DATA_ROOT = NB.data_root
TAG, MODEL = NB.tag, NB.model
STEPS = NB.effective.n_steps
print(f"policy {TAG}: {MODEL}; simulating {'the whole drive' if STEPS is None else f'{STEPS} steps'}")


# %%
def n_avs(k):
    return len(range(0, n_vehicles, k))


dense, sparse = av_every_panels
common = dict(n_vehicles=n_vehicles, n_steps=STEPS, seed=seed, data_root=DATA_ROOT)
base, base_series = scenarios.run_scenario(drive_index, "idm", **common)
positions = list(base.metrics["throughput_by_position"])
common["throughput_positions"] = positions
base_lc, _ = scenarios.run_scenario(drive_index, "idm", lane_changes=lane_changes, **common)
panels = [(f"All IDM ({n_vehicles} humans)", base, base_series, None)]
for k, lc, ref in ((dense, None, base), (sparse, None, base), (sparse, lane_changes, base_lc)):
    run, series = scenarios.run_scenario(drive_index, "rl", MODEL, av_every=k, lane_changes=lc, **common)
    if lc:
        title = f"{100 / k:.3g} % AVs + lane changes ('{lc}'): {n_avs(k)} RL AVs"
    else:
        title = f"{100 / k:.3g} % AVs: {n_avs(k)} RL AVs, 1 every {k}"
    panels.append((title, run, series, ref))
rows = []
for title, run, _, ref in panels:
    m = run.metrics
    gain = np.nan if ref is None else 100 * (m["system_mpg"] / ref.metrics["system_mpg"] - 1)
    rows.append(dict(panel=title, system_mpg=m["system_mpg"], mpg_gain_pct=gain,
                     throughput_veh_per_h=m["throughput_veh_per_h"], collisions=m["collisions"],
                     cut_ins=m.get("cut_ins", 0), cut_outs=m.get("cut_outs", 0)))
summary = pd.DataFrame(rows)
display(summary.round(2))

# %%
with plots.paper_style():
    fig, axes = plt.subplots(2, 2, figsize=(plots.DOUBLE_COLUMN, 5.6), sharex=True, sharey=True)
    for i, (ax, (title, run, series, ref), row) in enumerate(zip(axes.flat, panels, rows, strict=True)):
        lc_art = plots.time_space(ax, series.t, series.x, series.v, throughput=run.metrics["throughput_by_position"],
                                  throughput_ref=None if ref is None else ref.metrics["throughput_by_position"],
                                  warmup_label=i == 1)  # the first panel with AVs
        note = f"system MPG {row['system_mpg']:.1f} mi/gal"
        if ref is not None:
            note += f" ({row['mpg_gain_pct']:+.1f} %{' vs all IDM + LC' if ref is base_lc else ''})"
        ax.set_title(f"{title}\n{note}")
    lo = min(np.nanmin(p[2].x) for p in panels) / 1e3
    hi = max(np.nanmax(p[2].x) for p in panels) / 1e3
    axes[0, 0].set_ylim(lo - 0.02 * (hi - lo), hi + 0.02 * (hi - lo))
    for ax in axes[0]:
        ax.set_xlabel("")
    for ax in axes[:, 1]:
        ax.set_ylabel("")
    plots.speed_colorbar(fig, lc_art, axes, shrink=0.5, aspect=30, pad=0.07)
    notes = ["Changes are from the all-IDM platoon (for the lane-change panel, all IDM with the same lane changes, "
             "'all IDM + LC'). Dashed lines: throughput at that position and its change."]
    if any(not np.isfinite(q) for _, r, _, _ in panels for q in r.metrics["throughput_by_position"].values()):
        notes.append(plots.THROUGHPUT_NA_NOTE + ".")
    fig.supxlabel("\n".join(notes), fontsize=plots.FONT_SIZE - 1)
    outputs.save_figure(fig, out_dir / f"fig4_time_space{suffix}",
                        NB.record([base.drive], models={TAG: MODEL},
                                  throughput_positions_m=positions, panels=summary.to_dict("records")))
plt.show()
