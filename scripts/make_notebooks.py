"""Write the figure and table notebooks of notebooks/ (without outputs) from the cell sources below.

The .ipynb files are what users open and what ``make figures`` executes with papermill; this script only
keeps their JSON consistent (deterministic cell ids, the "parameters" tag, no outputs, kernel python3).
Edit a notebook here and regenerate with::

    .venv/bin/python scripts/make_notebooks.py            # all notebooks it knows
    .venv/bin/python scripts/make_notebooks.py fig2_av_speeds
    .venv/bin/python scripts/make_notebooks.py --check     # fail if a notebook differs from this script

Conventions shared by every notebook of the project: the first code cell is tagged "parameters" and holds
at least ``smoke``, ``out_dir``, ``models_dir``, ``data_root`` and ``seed``; the next cell validates every
parameter (raising ``ValueError`` that names it); ``-p smoke True`` gives a run of seconds to a minute.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat

REPO = Path(__file__).resolve().parents[1]
NB_DIR = REPO / "notebooks"

# --------------------------------------------------------------------------------------------------------------
# Shared cells

COMMON_PARAMS = '''\
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
'''

COMMON_CHECKS = '''\
from trafficsmooth import experiments as ex

smoke = ex.check_bool("smoke", smoke)
out_dir = ex.check_dir("out_dir", out_dir)
models_dir = ex.check_dir("models_dir", models_dir)
data_root = ex.check_dir("data_root", data_root, must_exist=True, optional=True)
seed = ex.check_int("seed", seed, minimum=0)
'''

COMMON_SETUP = '''\
import os

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

from trafficsmooth import outputs, plots

if data_root is not None:
    os.environ["I24_DATA"] = str(data_root)  # also for code that looks the data up by itself
DATA_ROOT = None if data_root is None else str(data_root)
out_dir.mkdir(parents=True, exist_ok=True)
MODELS = ex.models_root(models_dir, out_dir, smoke)
print(f"outputs in {out_dir}; models in {MODELS}; smoke={smoke}")
'''

MODEL_PARAMS = '''\
model_seed = 0  # which trained policy drives the AVs: <models_dir>/<planner|noplanner>_seed<model_seed>/
speed_planner = True  # False: the policy trained without the speed planner (ablation, §IV)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
'''

MODEL_CHECKS = '''\
model_seed = ex.check_int("model_seed", model_seed, minimum=0)
speed_planner = ex.check_bool("speed_planner", speed_planner)
suffix = ex.check_suffix("suffix", suffix, speed_planner)
'''

LOAD_MODEL = '''\
TAG = ex.model_tag(model_seed, speed_planner)
MODEL = ex.get_model(MODELS, model_seed, speed_planner, smoke=smoke, data_root=DATA_ROOT)
if not smoke:
    ex.warn_if_not_paper_settings(MODEL)
STEPS = min(n_steps or ex.SMOKE_STEPS, ex.SMOKE_STEPS) if smoke else n_steps
print(f"policy {TAG}: {MODEL}; simulating {'the whole drive' if STEPS is None else f'{STEPS} steps'}")
'''

SCENARIO_PARAMS = '''\
drive_index = 6  # evaluation drive 1 (free flow) .. 6 (heaviest stop-and-go), as Fig. 3
n_vehicles = 200  # followers behind the trajectory leader
av_every = 25  # one AV every N vehicles: 25 for 4 %, 10 for 10 %
n_steps = None  # simulate only the first N 0.1 s steps; None: the whole drive (smoke: at most 1500)
'''

SCENARIO_CHECKS = '''\
drive_index = ex.check_int("drive_index", drive_index, minimum=1, maximum=6)
n_vehicles = ex.check_int("n_vehicles", n_vehicles, minimum=2, maximum=2000)
av_every = ex.check_int("av_every", av_every, minimum=1, maximum=n_vehicles)
n_steps = ex.check_int("n_steps", n_steps, minimum=10, optional=True)
'''


def md(text: str) -> tuple[str, str]:
    return ("markdown", text.strip("\n"))


def code(text: str) -> tuple[str, str]:
    return ("code", text.strip("\n"))


def params(text: str) -> tuple[str, str]:
    return ("parameters", text.strip("\n"))


def run_line(name: str, extra: str = "") -> str:
    return (f"Run it from the repository root with `make figures`, or alone with\n"
            f"`.venv/bin/python -m papermill -k python3 notebooks/{name}.ipynb output/notebooks/{name}.ipynb"
            f"{extra}`\n(add `-p smoke True -p out_dir ../output/smoke` for a quick check).")


# --------------------------------------------------------------------------------------------------------------
# data_overview

DATA_OVERVIEW = [
    md("""
# The I-24 drives: evaluation set (Fig. 3), training set, catalogue

The paper trains on four drives with waves (§II-A) and evaluates on six others, numbered 1 (free flow) to 6
(heaviest stop-and-go) in its Fig. 3. Our split is committed in `data/splits.json`; the evaluation drives
are ordered by waviness (mean |Δv| per second).

Outputs (in `out_dir`): `fig3_eval_drives` (PNG, PDF, JSON), `training_drives`, `drive_catalogue`
(CSV, MD, JSON): per west drive its duration, mean and minimum speed, waviness, time below 10 m/s,
whether real INRIX data exists (`$I24_DATA/inrix/<drive>/`) and its role in the split.

""" + run_line("data_overview")),
    params(COMMON_PARAMS + '''\
seed = 0  # unused here (no random draws); kept for the common interface
'''),
    code(COMMON_CHECKS + '''\
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed)
'''),
    code(COMMON_SETUP + '''\
from trafficsmooth.data import catalogue, load_drive, load_splits

SPLITS = load_splits()
EVAL = [load_drive(n, DATA_ROOT) for n in SPLITS["eval"]]
TRAIN = [load_drive(n, DATA_ROOT) for n in SPLITS["train"]]
'''),
    md("""
## Fig. 3: the six evaluation drives

Caption of the paper: *Trajectories used for evaluation, numbered from 1 to 6. The first one corresponds to
free flow, while the five others contain both low and high speeds, including sharp breaking, sharp
accelerating or stop-and-go behaviors.*
"""),
    code('''\
with plots.paper_style():
    fig, axes = plt.subplots(3, 2, figsize=(plots.SINGLE_COLUMN, 4.0), sharex=True, sharey=True)
    plots.drive_panels(axes, EVAL, [str(i + 1) for i in range(len(EVAL))])
    written = outputs.save_figure(fig, out_dir / "fig3_eval_drives",
                                  ex.record(PARAMS, [d.name for d in EVAL], seed=seed, data_root=DATA_ROOT,
                                            panels={str(i + 1): d.name for i, d in enumerate(EVAL)}))
plt.show()
for i, d in enumerate(EVAL):
    print(f"{i + 1}: {d.name} ({d.duration:.0f} s)")
'''),
    md("""
## The four training drives

Each training episode replays a random 50 s chunk of one of them (§II-A).
"""),
    code('''\
with plots.paper_style():
    fig, axes = plt.subplots(2, 2, figsize=(plots.SINGLE_COLUMN, 2.9), sharex=True, sharey=True)
    plots.drive_panels(axes, TRAIN, [f"T{i + 1}" for i in range(len(TRAIN))])
    outputs.save_figure(fig, out_dir / "training_drives",
                        ex.record(PARAMS, [d.name for d in TRAIN], seed=seed, data_root=DATA_ROOT,
                                  panels={f"T{i + 1}": d.name for i, d in enumerate(TRAIN)}))
plt.show()
for i, d in enumerate(TRAIN):
    print(f"T{i + 1}: {d.name} ({d.duration:.0f} s)")
'''),
    md("""
## Catalogue of the west drives

`waviness_m_s_per_s` is the mean |v[k+1] − v[k]| per second, the order of Fig. 3; `has_inrix` says
whether real INRIX speeds exist for the drive (else the speed planner is fed synthetic segment speeds).
"""),
    code('''\
cat = catalogue("west", DATA_ROOT)
outputs.save_table(cat, out_dir / "drive_catalogue",
                   ex.record(PARAMS, list(cat["drive"]), seed=seed, data_root=DATA_ROOT,
                             columns={"duration_s": "s", "mean_speed_m_s": "m/s", "min_speed_m_s": "m/s",
                                      "waviness_m_s_per_s": "mean |dv| per second (m/s per s)",
                                      "time_below_10_m_s_s": "s", "has_inrix": "bool", "role": "split"}))
print(f"{len(cat)} drives, {int(cat['has_inrix'].sum())} with INRIX data")
display(cat.sort_values("waviness_m_s_per_s", ascending=False).head(15))
'''),
]

# --------------------------------------------------------------------------------------------------------------
# train

TRAIN_NB = [
    md("""
# Training the traffic-smoothing policy (§III-C), one model per seed

PPO with the paper's settings (`trafficsmooth.train.TrainSettings` defaults: 2,500 iterations of 9,000
steps, minibatch 3,000, 5 epochs, lr 3e-4, γ = 0.999, λ = 0.99, 4 × 64 tanh networks, augmented value
function). Each seed's model goes to `<models_dir>/planner_seed<N>/` (or `noplanner_seed<N>/` without the
speed planner): `model.zip`, its sidecar `model.json` (settings, data checksums), `progress.csv`. A model
whose sidecar matches the settings and the data checksums is reused; an interrupted run resumes from its
last checkpoint.

Training has no lane changes (the paper uses the lane-change model for evaluation only, §II-E).

Outputs (in `out_dir`): `training_curves{suffix}` (reward per step and each penalty term against the
iteration, one line per seed) and `training_summary{suffix}` (final values per seed).

The ablation without downstream information: `-p speed_planner False` (outputs get the suffix
`_noplanner`).

""" + run_line("train", " -p seeds 0")),
    params(COMMON_PARAMS + '''\
seed = 0  # unused: each model's seed is in `seeds`; kept for the common interface
seeds = [0, 1, 2, 3]  # one model per seed (a list, one integer, or a string such as "0 1 2 3"); smoke: first 2
iterations = 2500  # PPO iterations (paper: 2,500); smoke: 2 tiny iterations
speed_planner = True  # False: no downstream information (the policy sees a constant 33 m/s target)
lane_changes_in_training = False  # must stay False: the training environment has no lane changes
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
curves = True  # draw training_curves{suffix} and training_summary{suffix} for all `seeds`
'''),
    code(COMMON_CHECKS + '''\
seeds = ex.check_int_list("seeds", seeds, minimum=0)
iterations = ex.check_int("iterations", iterations, minimum=1)
speed_planner = ex.check_bool("speed_planner", speed_planner)
lane_changes_in_training = ex.check_bool("lane_changes_in_training", lane_changes_in_training)
if lane_changes_in_training:
    raise ex.ParameterError(
        "parameter 'lane_changes_in_training' = True is not supported: the training environment "
        "(trafficsmooth.env) has no lane changes, as in the paper, which uses its lane-change model for "
        "evaluation only (§II-E). Keep it False and evaluate with lane changes in table1_mpg.ipynb."
    )
suffix = ex.check_suffix("suffix", suffix, speed_planner)
curves = ex.check_bool("curves", curves)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed, seeds=seeds,
              iterations=iterations, speed_planner=speed_planner, lane_changes_in_training=False, suffix=suffix,
              curves=curves)
'''),
    code(COMMON_SETUP + '''\
import time
from dataclasses import asdict

from trafficsmooth.data import load_splits
from trafficsmooth.train import cached_model, train_or_load

SEEDS = seeds[:2] if smoke else seeds


def settings_for(s):
    if smoke:
        return ex.smoke_train_settings(s, speed_planner)
    return ex.paper_train_settings(s, speed_planner, iterations=iterations)


print("settings:", asdict(settings_for(SEEDS[0])))
'''),
    md("""
## Train (or reuse) each seed

A full run takes hours per seed on one core (`make bench-train` projects it); the progress bar shows the
reward per step and the episode MPG.
"""),
    code('''\
MODEL_PATHS = {}
for s in SEEDS:
    settings = settings_for(s)
    folder = ex.model_dir(MODELS, s, speed_planner)
    cached = cached_model(settings, folder, DATA_ROOT)
    t0 = time.perf_counter()
    MODEL_PATHS[s] = train_or_load(settings, folder, DATA_ROOT)
    how = "reused (settings and data checksums match)" if cached else f"trained in {time.perf_counter() - t0:.0f} s"
    print(f"seed {s}: {MODEL_PATHS[s]} {how}")
'''),
    md("""
## Training curves

Reward per step and the four penalty terms of §III-A.3 (c1 mean fuel rate, c2 a², c3 out-of-band gap,
c4 time gap; positive numbers subtracted from the reward), averaged over each iteration's steps, and the
MPG of the AV and its 24 followers over finished episodes. Faint: per iteration; solid: rolling mean.
"""),
    code('''\
if curves:
    progress = {f"seed {s}": pd.read_csv(ex.model_dir(MODELS, s, speed_planner) / "progress.csv") for s in SEEDS}
    label = "with speed planner" if speed_planner else "without speed planner"
    with plots.paper_style():
        fig, axes = plt.subplots(2, 3, figsize=(plots.DOUBLE_COLUMN, 4.0), sharex=True)
        plots.training_curves(axes, progress)
        fig.suptitle(f"PPO training, {label} ({len(SEEDS)} seed{'s' * (len(SEEDS) > 1)})")
        rec = ex.record(PARAMS, load_splits()["train"], models={ex.model_tag(s, speed_planner): p
                                                               for s, p in MODEL_PATHS.items()},
                        seed=seed, data_root=DATA_ROOT, settings=asdict(settings_for(SEEDS[0])))
        outputs.save_figure(fig, out_dir / f"training_curves{suffix}", rec)
    plt.show()
    last = pd.DataFrame([{"seed": int(k.split()[1]), **df.iloc[-1][["iteration", "timesteps", "wall_s",
                          "reward_per_step", "penalty_energy", "penalty_accel", "penalty_gap_band",
                          "penalty_time_gap", "episode_mpg"]].to_dict()} for k, df in progress.items()])
    outputs.save_table(last, out_dir / f"training_summary{suffix}", rec)
    display(last)
'''),
]

# --------------------------------------------------------------------------------------------------------------
# fig2

FIG2 = [
    md("""
# Fig. 2: speeds of the trajectory leader and of the AVs in a platoon of 200

Caption of the paper: *Evolution of the speed of the trajectory leader and the AVs in a platoon of 200
vehicles. The 8 AVs are equally spaced at a 4% penetration rate. The first AV in the platoon is shown in
blue, the following ones are displayed by decreasing opacity and the last one is in green, demonstrating
the smoothing effect of the AVs on the leader trajectory.* The paper uses evaluation drive 6 (§IV).

Every AV drives as a human (IDM) while its position is negative (the warm-up); that part of each AV's
curve is dotted. Outputs: `fig2_av_speeds{suffix}` (PNG, PDF, JSON with the per-vehicle smoothness).

""" + run_line("fig2_av_speeds")),
    params(COMMON_PARAMS + '''\
seed = 0  # random seed of the run (only used with lane changes, which this figure has none of)
''' + MODEL_PARAMS + SCENARIO_PARAMS),
    code(COMMON_CHECKS + MODEL_CHECKS + SCENARIO_CHECKS + '''\
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed,
              model_seed=model_seed, speed_planner=speed_planner, suffix=suffix, drive_index=drive_index,
              n_vehicles=n_vehicles, av_every=av_every, n_steps=n_steps)
'''),
    code(COMMON_SETUP + LOAD_MODEL),
    code('''\
run, series = ex.run_scenario(drive_index, "rl", MODEL, n_vehicles, av_every, n_steps=STEPS, seed=seed,
                              data_root=DATA_ROOT)
ids = ex.av_ids(series)
t, v_leader, v_avs = series.t, series.v[:, 0], series.v[:, ids]
controlled = series.x[:, ids] >= 0
print(f"drive {drive_index} ({run.drive}): {len(ids)} AVs in {n_vehicles} vehicles; system MPG "
      f"{run.metrics['system_mpg']:.2f} mi/gal, collisions {run.metrics['collisions']}")
# Smoothness over the window in which every AV is controlled (all of them past position 0), if long enough.
window = controlled[:, -1]
if window.sum() < 100:
    window = np.ones(len(t), dtype=bool)
    print("the last AV is hardly ever past its warm-up in this run: statistics over the whole run")
stats = pd.DataFrame([{"vehicle": "trajectory leader", **ex.smoothness(t, v_leader, window)}]
                     + [{"vehicle": f"AV {j + 1}", **ex.smoothness(t, v_avs[:, j], window)} for j in range(len(ids))])
display(stats.round(3))
'''),
    code('''\
pct = 100.0 / av_every
with plots.paper_style():
    fig, ax = plt.subplots(figsize=(plots.DOUBLE_COLUMN, 2.7))
    plots.av_speeds(ax, t, v_leader, v_avs, controlled)
    ax.set_title(f"Evaluation drive {drive_index}: {n_vehicles} vehicles, {len(ids)} RL AVs ({pct:.3g} %), "
                 f"policy {TAG}")
    outputs.save_figure(fig, out_dir / f"fig2_av_speeds{suffix}",
                        ex.record(PARAMS, [run.drive], models={TAG: MODEL}, seed=seed, data_root=DATA_ROOT,
                                  smoothness=stats.to_dict("records"),
                                  system_mpg=run.metrics["system_mpg"], collisions=run.metrics["collisions"]))
plt.show()
'''),
]

# --------------------------------------------------------------------------------------------------------------
# fig4

FIG4 = [
    md("""
# Fig. 4: time-space diagrams of 200 vehicles on drive 6

Caption of the paper (abridged): *Each vehicle trajectory is plotted as a line in position-by-time space,
with color representing the speed of that vehicle. Horizontal lines display the throughput of the traffic
flow at that particular position. As a warm-up, all AVs behave as humans when their position is negative.
Top left: all 200 vehicles are IDMs. Top right: 20 equally-spaced RL-controlled AVs (10 %). Bottom left:
8 equally-spaced RL-controlled AVs (4 %). Bottom right: 4 % with the lane-changing model enabled.*

Throughput (vehicles per hour crossing a position) is measured at the same positions in all four panels
(four positions spread over the road covered by the all-IDM platoon). Each panel title gives the system
MPG and its change against the all-IDM platoon (with the same lane changes for the bottom right).
Outputs: `fig4_time_space{suffix}` (PNG, PDF, JSON with every panel's metrics).

""" + run_line("fig4_time_space")),
    params(COMMON_PARAMS + '''\
seed = 0  # random seed of the lane changes (bottom-right panel and its all-IDM reference)
''' + MODEL_PARAMS + '''\
drive_index = 6  # evaluation drive 1 (free flow) .. 6 (heaviest stop-and-go)
n_vehicles = 200  # followers behind the trajectory leader
av_every_panels = [10, 25]  # AV spacing of the top-right and bottom panels (10 for 10 %, 25 for 4 %)
lane_changes = "paper"  # lane-change coefficients of the bottom-right panel: "paper" or "calibrated"
n_steps = None  # simulate only the first N 0.1 s steps; None: the whole drive (smoke: at most 1500)
'''),
    code(COMMON_CHECKS + MODEL_CHECKS + '''\
drive_index = ex.check_int("drive_index", drive_index, minimum=1, maximum=6)
n_vehicles = ex.check_int("n_vehicles", n_vehicles, minimum=2, maximum=2000)
av_every_panels = ex.check_int_list("av_every_panels", av_every_panels, minimum=1, maximum=n_vehicles)
if len(av_every_panels) != 2:
    raise ex.ParameterError(f"parameter 'av_every_panels' = {av_every_panels!r} is not allowed: expected two "
                            "AV spacings (top right, bottom), e.g. [10, 25]")
lane_changes = ex.check_lane_changes("lane_changes", lane_changes, optional=False)
n_steps = ex.check_int("n_steps", n_steps, minimum=10, optional=True)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed,
              model_seed=model_seed, speed_planner=speed_planner, suffix=suffix, drive_index=drive_index,
              n_vehicles=n_vehicles, av_every_panels=av_every_panels, lane_changes=lane_changes, n_steps=n_steps)
'''),
    code(COMMON_SETUP + LOAD_MODEL),
    code('''\
def n_avs(k):
    return len(range(0, n_vehicles, k))


dense, sparse = av_every_panels
common = dict(n_vehicles=n_vehicles, n_steps=STEPS, seed=seed, data_root=DATA_ROOT)
base, base_series = ex.run_scenario(drive_index, "idm", **common)
positions = list(base.metrics["throughput_by_position"])
common["throughput_positions"] = positions
base_lc, _ = ex.run_scenario(drive_index, "idm", lane_changes=lane_changes, **common)
panels = [(f"All IDM ({n_vehicles} humans)", base, base_series, None)]
for k, lc, ref in ((dense, None, base), (sparse, None, base), (sparse, lane_changes, base_lc)):
    run, series = ex.run_scenario(drive_index, "rl", MODEL, av_every=k, lane_changes=lc, **common)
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
'''),
    code('''\
with plots.paper_style():
    fig, axes = plt.subplots(2, 2, figsize=(plots.DOUBLE_COLUMN, 5.6), sharex=True, sharey=True)
    for i, (ax, (title, run, series, ref), row) in enumerate(zip(axes.flat, panels, rows, strict=True)):
        lc_art = plots.time_space(ax, series.t, series.x, series.v, throughput=run.metrics["throughput_by_position"],
                                  warmup_label=i == 0)
        note = f"system MPG {row['system_mpg']:.1f} mi/gal"
        if ref is not None:
            note += f" ({row['mpg_gain_pct']:+.1f} % vs all IDM{' + LC' if ref is base_lc else ''})"
        ax.set_title(f"{title}\\n{note}")
    lo = min(np.nanmin(p[2].x) for p in panels) / 1e3
    hi = max(np.nanmax(p[2].x) for p in panels) / 1e3
    axes[0, 0].set_ylim(lo - 0.02 * (hi - lo), hi + 0.02 * (hi - lo))
    for ax in axes[0]:
        ax.set_xlabel("")
    for ax in axes[:, 1]:
        ax.set_ylabel("")
    plots.speed_colorbar(fig, lc_art, axes, shrink=0.5, aspect=30, pad=0.01)
    outputs.save_figure(fig, out_dir / f"fig4_time_space{suffix}",
                        ex.record(PARAMS, [base.drive], models={TAG: MODEL}, seed=seed, data_root=DATA_ROOT,
                                  throughput_positions_m=positions, panels=summary.to_dict("records")))
plt.show()
'''),
]

# --------------------------------------------------------------------------------------------------------------
# fig5

FIG5 = [
    md("""
# Fig. 5: space gap of the first AV, with the failsafe and gap-closing thresholds

Caption of the paper: *Space gap of the first AV in the platoon (in blue) by time, on the same scenario as
in Fig. 2. The orange line shows the gap-closing threshold h_max and the green line shows the failsafe
threshold h_min.* With h_max = max(120 m, 6 s · v) and h_min = 6 s · v_diff, v_diff = v (1 + 4/30) + 1 −
v_lead (§III-A.2); h_min is negative when the leader is much faster (the axis starts at 0 m).

Outputs: `fig5_av_gap{suffix}` (PNG, PDF, JSON with the time spent at each threshold).

""" + run_line("fig5_av_gap")),
    params(COMMON_PARAMS + '''\
seed = 0  # random seed of the lane changes (only with lane_changes set)
''' + MODEL_PARAMS + SCENARIO_PARAMS + '''\
lane_changes = None  # None as in the paper's figure; "paper" or "calibrated" to see cut-ins
'''),
    code(COMMON_CHECKS + MODEL_CHECKS + SCENARIO_CHECKS + '''\
lane_changes = ex.check_lane_changes("lane_changes", lane_changes)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed,
              model_seed=model_seed, speed_planner=speed_planner, suffix=suffix, drive_index=drive_index,
              n_vehicles=n_vehicles, av_every=av_every, n_steps=n_steps, lane_changes=lane_changes)
'''),
    code(COMMON_SETUP + LOAD_MODEL),
    code('''\
from trafficsmooth.safety import failsafe_threshold, gap_closing_threshold

run, series = ex.run_scenario(drive_index, "rl", MODEL, n_vehicles, av_every, lane_changes=lane_changes,
                              n_steps=STEPS, seed=seed, data_root=DATA_ROOT)
first = int(ex.av_ids(series)[0])
tr = ex.vehicle_and_leader(run.recorder, first)
h_min = failsafe_threshold(tr["v"], tr["v_lead"])
h_max = gap_closing_threshold(tr["v"])
warmup = tr["x"] < 0
on = tr["present"] & ~warmup
share = dict(
    controlled_s=float(on.sum() * 0.1),
    at_or_below_h_min_pct=float(100 * np.mean(tr["gap"][on] <= h_min[on])) if on.any() else np.nan,
    at_or_above_h_max_pct=float(100 * np.mean(tr["gap"][on] >= h_max[on])) if on.any() else np.nan,
    mean_gap_m=float(np.nanmean(tr["gap"][on])) if on.any() else np.nan,
    max_gap_m=float(np.nanmax(tr["gap"][on])) if on.any() else np.nan,
)
print(f"first AV (vehicle {first}) on drive {drive_index}:", {k: round(v, 2) for k, v in share.items()})
'''),
    code('''\
with plots.paper_style():
    fig, ax = plt.subplots(figsize=(plots.SINGLE_COLUMN, 2.8))
    plots.gap_plot(ax, tr["t"], tr["gap"], h_min, h_max, warmup=warmup)
    ax.set_title(f"Drive {drive_index}, first of {len(ex.av_ids(series))} AVs ({100 / av_every:.3g} %), {TAG}"
                 + (f", lane changes ({lane_changes})" if lane_changes else ""))
    outputs.save_figure(fig, out_dir / f"fig5_av_gap{suffix}",
                        ex.record(PARAMS, [run.drive], models={TAG: MODEL}, seed=seed, data_root=DATA_ROOT,
                                  first_av=share))
plt.show()
'''),
]

# --------------------------------------------------------------------------------------------------------------
# table1

TABLE1 = [
    md("""
# Table I: system-MPG improvement on the six evaluation drives

Caption of the paper: *We run simulations with 200 vehicles, and show the improvement in system MPG when we
control 10% (Left) or 4% (Right) of the vehicles, compared to when all vehicles behave as IDMs, with and
without lane-changing in both cases.* System MPG is the paper's definition by default: "the sum of the
distances traveled by all the vehicles in the simulation, divided by the sum of their energy
consumptions" (every vehicle, the trajectory leader included, every sample from the first step). The
variant `x_ge_0` (followers only, samples at position ≥ 0, after the warm-up) is reported beside it, never
instead of it. Each of our numbers is the mean over the model seeds; the paper's are in
`trafficsmooth.experiments.PAPER_TABLE1`.

Besides the paper's configurations there is a robustness configuration with our calibrated lane-change
coefficients (`robustness_lane_changes = "calibrated"`, from `notebooks/lane_change_calibration.ipynb`);
it is reported as n/a until `data/lane_change_calibrated.json` exists.

Outputs (in `out_dir`, each CSV + MD + JSON): `table1_mpg{suffix}` (machine-readable: one row per cell and
MPG definition, columns `index, penetration_pct, lane_changes, mpg_definition, mean_pct, std_pct,
n_seeds, paper_pct`), `table1_summary{suffix}` (one row per drive × penetration × lane changes, paper
definition: ours mean/std/min/max over seeds, the paper's, difference, throughput change, collisions,
cut-ins), `table1_mpg_layout{suffix}` (the paper's layout, "ours (paper)", paper definition) and
`table1_mpg_layout_x_ge_0{suffix}` (the same by the x ≥ 0 variant), `table1_runs{suffix}` (every run),
`mpg_by_seed{suffix}` (drive × seed at 4 % without lane changes, with collisions) and, once both the planner
and the no-planner runs exist, `planner_ablation` (paper: +19.96 % with, +16.87 % without, on
drive 6 at 4 % without lane changes).

""" + run_line("table1_mpg", "") + """

The ablation: `-p speed_planner False` (suffix `_noplanner`)."""),
    params(COMMON_PARAMS + '''\
seed = 0  # random seed of the lane changes (the same for the RL platoon and its all-IDM reference)
seeds = [0, 1, 2, 3]  # model seeds averaged over (a list, one integer, or "0 1 2 3"); smoke: first 2
speed_planner = True  # False: the policies trained without the speed planner (ablation)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
av_every = [10, 25]  # AV spacings: 10 for 10 %, 25 for 4 %
lane_changes = [None, "paper"]  # the paper's columns: without and with lane changes (paper coefficients)
robustness_lane_changes = "calibrated"  # extra lane-change set for the robustness rows; None: skip
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 500)
'''),
    code(COMMON_CHECKS + '''\
seeds = ex.check_int_list("seeds", seeds, minimum=0)
speed_planner = ex.check_bool("speed_planner", speed_planner)
suffix = ex.check_suffix("suffix", suffix, speed_planner)
drives = ex.check_int_list("drives", drives, minimum=1, maximum=6)
av_every = ex.check_int_list("av_every", av_every, minimum=1)
lane_changes = ex.check_lane_change_list("lane_changes", lane_changes)
robustness_lane_changes = ex.check_lane_changes("robustness_lane_changes", robustness_lane_changes)
n_vehicles = ex.check_int("n_vehicles", n_vehicles, minimum=2, maximum=2000)
n_steps = ex.check_int("n_steps", n_steps, minimum=10, optional=True)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed, seeds=seeds,
              speed_planner=speed_planner, suffix=suffix, drives=drives, av_every=av_every,
              lane_changes=lane_changes, robustness_lane_changes=robustness_lane_changes, n_vehicles=n_vehicles,
              n_steps=n_steps)
'''),
    code(COMMON_SETUP + '''\
from trafficsmooth.data import eval_drive

SEEDS = seeds[:2] if smoke else seeds
N_VEHICLES = min(n_vehicles, 40) if smoke else n_vehicles
STEPS = min(n_steps or 500, 500) if smoke else n_steps
LANES = list(lane_changes)
if robustness_lane_changes is not None and robustness_lane_changes not in LANES:
    LANES.append(robustness_lane_changes)
MODEL_PATHS = {s: ex.get_model(MODELS, s, speed_planner, smoke=smoke, data_root=DATA_ROOT) for s in SEEDS}
if not smoke:
    for p in MODEL_PATHS.values():
        ex.warn_if_not_paper_settings(p)
TAGS = {ex.model_tag(s, speed_planner): p for s, p in MODEL_PATHS.items()}
print(f"{len(SEEDS)} model(s): {list(TAGS)}; lane-change sets {LANES}; {N_VEHICLES} vehicles; "
      f"{'whole drives' if STEPS is None else f'{STEPS} steps'}")
'''),
    md("""
## Runs

One comparison per (model seed, drive, penetration, lane-change set): the RL platoon and the all-IDM
platoon on the same drive with the same lane-change seed.
"""),
    code('''\
runs = ex.table1(MODEL_PATHS, drives, av_every, LANES, n_vehicles=N_VEHICLES, n_steps=STEPS, seed=seed,
                 data_root=DATA_ROOT)
REC = ex.record(PARAMS, [eval_drive(i) for i in drives], models=TAGS, seed=seed, data_root=DATA_ROOT,
                effective=dict(seeds=SEEDS, n_vehicles=N_VEHICLES, n_steps=STEPS, lane_changes=LANES),
                paper_table1=ex.PAPER_TABLE1)
outputs.save_table(runs, out_dir / f"table1_runs{suffix}", REC)
print(f"{len(runs)} runs; collisions in total: {int(np.nansum(runs['collisions']))}")
'''),
    md("""
## Table I, ours next to the paper's
"""),
    code('''\
from trafficsmooth import fidelity

cells = fidelity.table1_cells(runs)
summary = ex.summarize_table1(runs)
layout = ex.paper_layout(summary)
layout_x = ex.paper_layout(ex.summarize_table1(runs.assign(mpg_gain_pct=runs["mpg_gain_pct_x_ge_0"])))
outputs.save_table(cells, out_dir / f"table1_mpg{suffix}", REC)
outputs.save_table(summary, out_dir / f"table1_summary{suffix}", REC)
outputs.save_table(layout, out_dir / f"table1_mpg_layout{suffix}", REC)
outputs.save_table(layout_x, out_dir / f"table1_mpg_layout_x_ge_0{suffix}", REC)
print("Paper's MPG definition (all vehicles, every sample):")
display(layout)
print("Variant x_ge_0 (followers at x >= 0):")
display(layout_x)
display(summary.drop(columns=["note"]).round(2))
for note in sorted(set(summary["note"].dropna()) - {""}):
    print("note:", note)
d6 = summary[(summary.drive_index == 6) & (summary.av_every == 25) & (summary.lane_changes == "paper")]
if len(d6):
    print(f"drive 6, 4 %, with lane changes: MPG {d6.mpg_gain_pct_mean.iloc[0]:+.2f} % (paper +15.40 %), "
          f"throughput {d6.throughput_change_pct_mean.iloc[0]:+.2f} % (paper about "
          f"{ex.PAPER_THROUGHPUT_DRIVE6_4PCT_LC:+.0f} %)")
'''),
    md("""
## Per-seed MPG improvement (4 %, without lane changes)
"""),
    code('''\
if 25 in av_every and None in lane_changes:
    by_seed = ex.mpg_by_seed(runs, av_every=25, lane_changes="none")
else:
    k, lc = av_every[-1], lane_changes[0]
    print(f"4 % without lane changes was not run: per-seed table for {ex.config_label(k, lc)} instead")
    by_seed = ex.mpg_by_seed(runs, av_every=k, lane_changes=lc or "none")
outputs.save_table(by_seed, out_dir / f"mpg_by_seed{suffix}", REC)
display(by_seed.round(2))
'''),
    md("""
## Speed-planner ablation

Printed (and written to `planner_ablation` and, seed by seed, `planner_ablation_by_seed`) once both
`table1_runs.csv` (with the planner) and `table1_runs_noplanner.csv` exist in `out_dir`, i.e. after this
notebook ran with both settings.
"""),
    code('''\
with_p, without_p = out_dir / "table1_runs.csv", out_dir / "table1_runs_noplanner.csv"
if with_p.is_file() and without_p.is_file():
    a, b = pd.read_csv(with_p, keep_default_na=False, na_values=[""]), pd.read_csv(without_p,
                                                                                 keep_default_na=False,
                                                                                 na_values=[""])
    same = all(sorted(set(a[c])) == sorted(set(b[c])) for c in ("n_vehicles", "n_steps", "lc_seed"))
    if not same:
        print("planner ablation skipped: the two runs differ in n_vehicles, n_steps or lane-change seed")
    else:
        ablation = ex.planner_ablation(a, b)
        outputs.save_table(ablation, out_dir / "planner_ablation",
                           ex.record(PARAMS, [eval_drive(i) for i in drives], seed=seed, data_root=DATA_ROOT,
                                     inputs={p.name: ex.file_sha256(p) for p in (with_p, without_p)},
                                     paper=ex.PAPER_PLANNER_ABLATION))
        display(ablation.round(2))
        by_seed = ex.planner_ablation_by_seed(a, b)
        outputs.save_table(by_seed, out_dir / "planner_ablation_by_seed",
                           ex.record(PARAMS, [eval_drive(i) for i in drives], seed=seed, data_root=DATA_ROOT,
                                     inputs={p.name: ex.file_sha256(p) for p in (with_p, without_p)}))
        display(by_seed[by_seed.drive_index == 6].round(2))
        r6 = ablation[ablation.drive_index == 6]
        if len(r6):
            r6 = r6.iloc[0]
            print(f"drive 6, 4 %, no lane changes: with planner {r6.mpg_gain_pct_with_planner:+.2f} % "
                  f"(paper +19.96 %), without {r6.mpg_gain_pct_without_planner:+.2f} % (paper +16.87 %)")
else:
    missing = [p.name for p in (with_p, without_p) if not p.is_file()]
    print(f"planner ablation: waiting for {missing} (run with -p speed_planner True / False)")
'''),
]

# --------------------------------------------------------------------------------------------------------------
# models_overview

MODELS_OVERVIEW = [
    md("""
# The models inside the simulation: fuel consumption and human-driver string stability

* `fuel_map`: fuel rate (gal/h) of the 2019 Toyota RAV4 polynomial model (§II-C, zero grade) over speed and
  acceleration, with the feasible-acceleration limit a_max(v) = b1 exp(−b2 v) + b3 of the same model file and
  the AV's action bounds [−3, 1.5] m/s².
* `idm_string_stability`: the linear string-stability criterion f_v² − 2 f_v f_Δv − 2 f_s of the IDM at each
  equilibrium speed, for our two parameter sets: "authors" (the authors' code) and "paper18" (adjusted so the
  boundary is the paper's claimed 18 m/s, §II-D). Negative = string-unstable.

""" + run_line("models_overview")),
    params(COMMON_PARAMS + '''\
seed = 0  # unused here (no random draws); kept for the common interface
fuel_model_file = None  # fuel model JSON; None: the packaged copy of rav4_2019_fuel_model.json
v_max = 35.0  # speed range of both plots (m/s)
accel_range = [-3.5, 3.0]  # acceleration range of the fuel map (m/s^2)
claimed_boundary = 18.0  # the paper's "unstable below 18 m/s" (m/s)
'''),
    code(COMMON_CHECKS + '''\
from pathlib import Path

if fuel_model_file is not None and not (isinstance(fuel_model_file, str) and Path(fuel_model_file).is_file()):
    raise ex.ParameterError(f"parameter 'fuel_model_file' = {fuel_model_file!r} is not allowed: expected None or "
                            "an existing JSON file")
v_max = ex.check_float("v_max", v_max, minimum=1.0, maximum=44.0)
if not (isinstance(accel_range, list | tuple) and len(accel_range) == 2):
    raise ex.ParameterError(f"parameter 'accel_range' = {accel_range!r} is not allowed: expected [min, max]")
accel_range = [ex.check_float(f"accel_range[{i}]", a, -10.0, 10.0) for i, a in enumerate(accel_range)]
if accel_range[0] >= accel_range[1]:
    raise ex.ParameterError(f"parameter 'accel_range' = {accel_range!r} is not allowed: min must be below max")
claimed_boundary = ex.check_float("claimed_boundary", claimed_boundary, minimum=0.0, maximum=v_max)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed,
              fuel_model_file=fuel_model_file, v_max=v_max, accel_range=accel_range,
              claimed_boundary=claimed_boundary)
'''),
    code(COMMON_SETUP + '''\
import json

from trafficsmooth.fuel import MODEL_FILE, load_fuel_model
from trafficsmooth.idm import IDM_SETS, instability_boundary, string_stability

FUEL_FILE = Path(fuel_model_file) if fuel_model_file is not None else MODEL_FILE
SPEC = json.loads(FUEL_FILE.read_text())
FUEL = load_fuel_model(FUEL_FILE)
FEASIBLE = SPEC.get("feasible_accel")
print(f"fuel model: {SPEC.get('name')} ({FUEL_FILE}); feasible acceleration: {FEASIBLE}")
'''),
    md("""
## Fuel map
"""),
    code('''\
with plots.paper_style():
    fig, ax = plt.subplots(figsize=(plots.SINGLE_COLUMN, 2.7))
    cs = plots.fuel_map(ax, FUEL, v_max=v_max, a_range=tuple(accel_range), feasible=FEASIBLE)
    cb = fig.colorbar(cs, ax=ax)
    cb.set_label("Fuel rate (gal/h)")
    ax.set_title("2019 Toyota RAV4 fuel model (zero grade)")
    outputs.save_figure(fig, out_dir / "fuel_map",
                        ex.record(PARAMS, seed=seed, fuel_model=str(FUEL_FILE),
                                  fuel_model_sha256=ex.file_sha256(FUEL_FILE), feasible_accel=FEASIBLE))
plt.show()
'''),
    md("""
## IDM string stability
"""),
    code('''\
v = np.linspace(0.5, v_max, 400)
curves = {name: string_stability(v, p) for name, p in IDM_SETS.items()}
bounds = {name: instability_boundary(p) for name, p in IDM_SETS.items()}
with plots.paper_style():
    fig, ax = plt.subplots(figsize=(plots.SINGLE_COLUMN, 3.1))
    plots.string_stability_plot(ax, v, curves, bounds, claimed=claimed_boundary)
    ax.set_title("Linear string stability of the IDM")
    outputs.save_figure(fig, out_dir / "idm_string_stability",
                        ex.record(PARAMS, seed=seed, boundaries_m_s=bounds,
                                  idm_sets={k: vars(p) for k, p in IDM_SETS.items()}))
plt.show()
print({k: round(b, 2) for k, b in bounds.items()})
'''),
]

# --------------------------------------------------------------------------------------------------------------
# fidelity

FIDELITY = [
    md("""
# Fidelity: how close each configuration of the grid comes to the paper

The grid (`grids/fidelity.toml`) trains the settings the paper leaves open (start gaps, IDM set, reward
scale, episode end, gap-closing acceleration) one at a time, each with several seeds
(`python -m trafficsmooth.grid train grids/fidelity.toml`). This notebook scores every finished
configuration on the whole of Table I (6 drives × {10 %, 4 %} × {without, with lane changes}, the paper's
MPG definition) and on the smoothing metrics, and reports its distance to the paper: mean |ours − paper|
over the 24 cells, the cells within max(1 std, 2 pp) and max(1 std, 3 pp), and the paper's trends as pass
counts (the same counts of the paper's own numbers are given as the reference: the paper itself does not
pass "without ≥ with lane changes" everywhere).

Evaluations are cached per configuration in `out_dir/fidelity/<configuration>/` (keyed by the models'
checksums), so a rerun only evaluates what changed. The start gaps of the *evaluation* platoon are a
convention the paper does not state: by default the IDM equilibrium; the configurations in
`eval_spawn_authors` are also evaluated with the authors' spawn rule, as separate rows.

Outputs: `fidelity_grid` (one row per configuration), `fidelity_cells` (every cell of every configuration,
both MPG definitions), `fidelity_table1_dots` (Table I as a dot plot per configuration) and
`fidelity_av_smoothing` (speed std of each AV on drive 6 at 4 % per configuration).

""" + run_line("fidelity")),
    params(COMMON_PARAMS + """\
seed = 0  # random seed of the lane changes (the same for the RL platoon and its all-IDM reference)
grid = "../grids/fidelity.toml"  # the grid file
configurations = None  # evaluate only these configuration names (a list); None: every one with models
eval_spawn_authors = ["spawn_authors"]  # also evaluate these with the authors' start gaps in evaluation
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 500)
"""),
    code(COMMON_CHECKS + """\
from pathlib import Path

from trafficsmooth.grid import load_grid

grid = Path(ex.check_str("grid", grid))
GRID = load_grid(grid)
if configurations is not None:
    if isinstance(configurations, str):
        configurations = configurations.split()
    unknown = [c for c in configurations if c not in [g.name for g in GRID.configs]]
    if unknown:
        raise ex.ParameterError(f"configurations: unknown {unknown}; the grid has {[g.name for g in GRID.configs]}")
if isinstance(eval_spawn_authors, str):
    eval_spawn_authors = eval_spawn_authors.split()
if not isinstance(eval_spawn_authors, list | tuple):
    raise ex.ParameterError(f"eval_spawn_authors: expected a list of configuration names, got {eval_spawn_authors!r}")
n_vehicles = ex.check_int("n_vehicles", n_vehicles, minimum=2, maximum=2000)
n_steps = ex.check_int("n_steps", n_steps, minimum=10, optional=True)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed, grid=grid,
              configurations=configurations, eval_spawn_authors=list(eval_spawn_authors), n_vehicles=n_vehicles,
              n_steps=n_steps)
"""),
    code(COMMON_SETUP + """\
from trafficsmooth import fidelity
from trafficsmooth.data import load_splits

N_VEHICLES = min(n_vehicles, 40) if smoke else n_vehicles
STEPS = min(n_steps or 500, 500) if smoke else n_steps
CONFIGS = configurations
if smoke and CONFIGS is None:
    CONFIGS = [c.name for c in GRID.configs if c.finished_models(DATA_ROOT)][:1]
runs, smoothing, summary = fidelity.evaluate_grid(GRID, out_dir / "fidelity", DATA_ROOT, n_vehicles=N_VEHICLES,
                                                  n_steps=STEPS, configs=CONFIGS, lc_seed=seed,
                                                  eval_spawn_authors=eval_spawn_authors)
if summary.empty:
    raise RuntimeError(f"no configuration of {grid} has a finished model; train with "
                       f"python -m trafficsmooth.grid train {grid}")
REC = ex.record(PARAMS, load_splits()["eval"], seed=seed, data_root=DATA_ROOT,
                effective=dict(configurations=list(summary["configuration"]), n_vehicles=N_VEHICLES, n_steps=STEPS))
outputs.save_table(summary, out_dir / "fidelity_grid", REC)
cells = pd.concat([fidelity.table1_cells(g).assign(configuration=c) for c, g in runs.groupby("configuration",
                                                                                              sort=False)])
outputs.save_table(cells, out_dir / "fidelity_cells", REC)
display(summary.drop(columns=["overrides"]).round(2))
"""),
    md("""
## Table I per configuration (paper's MPG definition)

Each seed a dot, the mean ± std a square with a bar, the paper's value a red cross.
"""),
    code("""\
names = list(summary["configuration"])
with plots.figure(plots.DOUBLE_COLUMN, 1.35 * len(names) + 0.9, nrows=len(names), ncols=1, sharex=True,
                  squeeze=False) as (fig, axes):
    for ax, name in zip(axes[:, 0], names, strict=True):
        row = summary[summary["configuration"] == name].iloc[0]
        labels, values, paper = fidelity.dot_plot_data(runs[runs["configuration"] == name])
        plots.table1_dots(ax, labels, values, paper, title=f"{name}: mean |ours − paper| "
                          f"{row['mean_abs_diff_pp']:.1f} pp, {row['within_1std_or_3pp']}/{row['cells']} cells "
                          f"within max(1 std, 3 pp)")
    axes[0, 0].legend(loc="upper left", ncol=3, frameon=False)
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / "fidelity_table1_dots", REC)
plt.show()
"""),
    md("""
## Does each AV smooth more than the one before? (drive 6, 4 %)

Speed standard deviation of the trajectory leader and of each AV over the window where all AVs are
controlled, mean over seeds, one line per configuration; the all-IDM platoon's vehicles at the same slots
in grey.
"""),
    code("""\
with plots.figure(plots.DOUBLE_COLUMN, 2.6) as (fig, ax):
    base_drawn = False
    for name in names:
        table = fidelity.av_table(smoothing[smoothing["configuration"] == name], 6, 25)
        if table.empty:
            continue
        ax.plot(np.arange(len(table)), table["speed_std_m_s_mean"], marker="o", ms=2.5, lw=0.9, label=name)
        if not base_drawn:
            ax.plot(np.arange(len(table)), table["speed_std_m_s_all_idm"], color="0.6", lw=0.9, ls="--",
                    label="all IDM, same slots")
            base_drawn = True
            ax.set_xticks(np.arange(len(table)), ["leader"] + [str(i) for i in range(1, len(table))])
    ax.set_xlabel("Trajectory leader, then AV number in platoon order (drive 6, 4 %)")
    ax.set_ylabel("Speed std (m/s)")
    ax.set_ylim(bottom=0)
    ax.grid(True)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / "fidelity_av_smoothing", REC)
plt.show()
"""),
]

# --------------------------------------------------------------------------------------------------------------
# smoothing

SMOOTHING = [
    md("""
# Smoothing along the platoon (the claims of Figs. 2 and 4)

The paper says of Fig. 2 that "the speed profiles become smoother and smoother after each AV", and of
Fig. 4 that at 10 % "most of the waves get smoothed out". This notebook measures it for the default
policies: for every platoon slot, the speed standard deviation, the RMS acceleration and the wave
amplitude (std of speed minus its own 120 s moving average), over the window from the moment every AV
is controlled (position ≥ 0) to the end of the drive, for all IDM, 4 % and 10 %, without lane changes.

Outputs: `smoothing_drive6` (the three metrics against platoon position on drive 6, AVs marked),
`smoothing_all_drives` (the wave amplitude on all six drives), `fig2_smoothing_table` (the leader and each
AV at 4 % on drive 6, mean ± std over seeds, with the all-IDM vehicle at the same slot) and
`smoothing_slots` (every slot, every run).

""" + run_line("smoothing")),
    params(COMMON_PARAMS + """\
seed = 0  # unused (no lane changes here); kept for the common interface
seeds = [0, 1, 2, 3]  # model seeds (a list, one integer, or "0 1 2 3"); smoke: first 2
speed_planner = True  # False: the policies trained without the speed planner (ablation)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 1500)
"""),
    code(COMMON_CHECKS + """\
seeds = ex.check_int_list("seeds", seeds, minimum=0)
speed_planner = ex.check_bool("speed_planner", speed_planner)
suffix = ex.check_suffix("suffix", suffix, speed_planner)
drives = ex.check_int_list("drives", drives, minimum=1, maximum=6)
n_vehicles = ex.check_int("n_vehicles", n_vehicles, minimum=2, maximum=2000)
n_steps = ex.check_int("n_steps", n_steps, minimum=10, optional=True)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed, seeds=seeds,
              speed_planner=speed_planner, suffix=suffix, drives=drives, n_vehicles=n_vehicles, n_steps=n_steps)
"""),
    code(COMMON_SETUP + """\
from trafficsmooth import fidelity
from trafficsmooth.data import eval_drive

SEEDS = seeds[:2] if smoke else seeds
N_VEHICLES = min(n_vehicles, 40) if smoke else n_vehicles
STEPS = min(n_steps or ex.SMOKE_STEPS, ex.SMOKE_STEPS) if smoke else n_steps
MODEL_PATHS = {s: ex.get_model(MODELS, s, speed_planner, smoke=smoke, data_root=DATA_ROOT) for s in SEEDS}
TAGS = {ex.model_tag(s, speed_planner): p for s, p in MODEL_PATHS.items()}
_, smoothing = fidelity.evaluate_models(MODEL_PATHS, drives, lane_changes=(None,), n_vehicles=N_VEHICLES,
                                        n_steps=STEPS, data_root=DATA_ROOT)
REC = ex.record(PARAMS, [eval_drive(i) for i in drives], models=TAGS, seed=seed, data_root=DATA_ROOT,
                effective=dict(seeds=SEEDS, n_vehicles=N_VEHICLES, n_steps=STEPS),
                windows_s={int(i): [float(g.window_start_s.iloc[0]), float(g.window_end_s.iloc[0])]
                           for i, g in smoothing.groupby("drive_index")})
outputs.save_table(smoothing, out_dir / f"smoothing_slots{suffix}", REC)
"""),
    md("""
## Drive 6: each metric against the position in the platoon
"""),
    code("""\
D = 6 if 6 in drives else drives[-1]
with plots.figure(plots.DOUBLE_COLUMN, 2.3, ncols=3) as (fig, axes):
    for j, (ax, metric) in enumerate(zip(axes, fidelity.SMOOTHING_METRICS, strict=True)):
        profiles, av_slots = fidelity.smoothing_profiles(smoothing, D, metric)
        plots.smoothing_profile(ax, profiles, av_slots, metric, legend=(j == 0))
    fig.suptitle(f"Drive {D}, {N_VEHICLES} vehicles, {len(SEEDS)} seed(s), mean ± std over seeds")
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / f"smoothing_drive6{suffix}", REC)
plt.show()
"""),
    md("""
## All six drives: wave amplitude along the platoon
"""),
    code("""\
nrows = (len(drives) + 2) // 3
with plots.figure(plots.DOUBLE_COLUMN, 2.0 * nrows + 0.3, nrows=nrows, ncols=3, squeeze=False,
                  sharex=True) as (fig, axes):
    for ax, i in zip(axes.flat, drives, strict=False):
        profiles, av_slots = fidelity.smoothing_profiles(smoothing, i, "wave_std_m_s")
        plots.smoothing_profile(ax, profiles, av_slots, "wave_std_m_s", legend=(i == drives[0]))
        ax.set_title(f"Drive {i}", loc="left")
    for ax in axes.flat[len(drives):]:
        ax.set_visible(False)
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / f"smoothing_all_drives{suffix}", REC)
plt.show()
"""),
    md("""
## Fig. 2 as a table: the leader and each AV at 4 % on drive 6
"""),
    code("""\
table = fidelity.av_table(smoothing, D, 25)
outputs.save_table(table, out_dir / f"fig2_smoothing_table{suffix}", REC)
display(table.round(3))
k, n = fidelity.av_speed_std_trend(smoothing, D, 25)
print(f"speed std decreases from one AV to the next in {k} of {n} pairs")
"""),
]


# --------------------------------------------------------------------------------------------------------------
# Beyond the paper (issue 11): classical controllers and the physical bound, penetration, gap thresholds,
# generalisation. Shared parameters: the model seeds, the worker processes.

BEYOND_PARAMS = COMMON_PARAMS + """\
seed = 0  # unused (no lane changes here); kept for the common interface
n_vehicles = 200  # followers behind the trajectory leader (smoke: 40)
n_steps = None  # simulate only the first N steps of each drive; None: whole drives (smoke: 1500)
workers = 2  # worker processes for the runs (smoke: 1)
speed_planner = True  # False: the policies trained without the speed planner (the ablation models)
suffix = None  # appended to output names; None: "" with the planner, "_noplanner" without
"""

BEYOND_CHECKS = COMMON_CHECKS + """\
n_vehicles = ex.check_int("n_vehicles", n_vehicles, minimum=2, maximum=2000)
n_steps = ex.check_int("n_steps", n_steps, minimum=10, optional=True)
workers = ex.check_int("workers", workers, minimum=1, maximum=64)
speed_planner = ex.check_bool("speed_planner", speed_planner)
suffix = ex.check_suffix("suffix", suffix, speed_planner)
"""

BEYOND_SETUP = COMMON_SETUP + """\
from trafficsmooth import studies
from trafficsmooth.data import eval_drive

N_VEHICLES = min(n_vehicles, 40) if smoke else n_vehicles
STEPS = min(n_steps or ex.SMOKE_STEPS, ex.SMOKE_STEPS) if smoke else n_steps
WORKERS = 1 if smoke else workers
SEEDS = seeds[:1] if smoke else seeds
MODEL_PATHS = {s: ex.get_model(MODELS, s, speed_planner, smoke=smoke, data_root=DATA_ROOT) for s in SEEDS}
TAGS = {ex.model_tag(s, speed_planner): p for s, p in MODEL_PATHS.items()}
EFFECTIVE = dict(seeds=SEEDS, n_vehicles=N_VEHICLES, n_steps=STEPS, workers=WORKERS)
"""

CLASSIC = [
    md("""
# Classical controllers and the physical bound, side by side with the RL policy

The paper compares its policy only with all-human traffic. Here the two wave-dampening controllers of the
ring experiment (Stern et al. 2018, *Transportation Research Part C* 89: FollowerStopper and PI with
saturation, their published constants, `trafficsmooth.classic`) drive the same AVs on the same cells as
Table I without lane changes, under the same AV wrappers (gap closing, TTC failsafe). U of the
FollowerStopper is the speed planner's target at the AV.

Each drive's **physical bound** (`trafficsmooth.bounds`) is the paper-definition MPG if every follower
drove at the leader's mean speed for the whole drive (same distance as the leader, no accelerations); the
**share of the bound** is (MPG − MPG all IDM) / (bound − MPG all IDM).

Outputs: `classic_controllers` (Table I layout: MPG gain ± std over seeds and throughput change per cell),
`classic_controllers_summary` (every cell and controller: gains by both MPG definitions, throughput and
distance changes, share of the bound, time at the failsafe), `classic_controllers_runs` (every run) and
the figure `classic_controllers` (gain per drive and controller at 4 % and 10 %, bound marked).

""" + run_line("classic_controllers")),
    params(BEYOND_PARAMS + """\
seeds = [0, 1, 2, 3]  # RL model seeds (a list, one integer, or "0 1 2 3"); smoke: the first
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
av_every = [10, 25]  # AV spacings: 10 = 10 %, 25 = 4 %
classic = ["fs", "pi"]  # classical controllers: "fs" FollowerStopper, "pi" PI with saturation
"""),
    code(BEYOND_CHECKS + """\
seeds = ex.check_int_list("seeds", seeds, minimum=0)
drives = ex.check_int_list("drives", drives, minimum=1, maximum=6)
av_every = ex.check_int_list("av_every", av_every, minimum=1, maximum=n_vehicles)
classic = ex.check_choice_list("classic", classic, ["fs", "pi"], allow_empty=True)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed,
              n_vehicles=n_vehicles, n_steps=n_steps, workers=workers,
              speed_planner=speed_planner, suffix=suffix, seeds=seeds, drives=drives,
              av_every=av_every, classic=classic)
"""),
    code(BEYOND_SETUP + """\
DRIVE_IDS = drives[:2] if smoke else drives
runs = studies.controller_runs(MODEL_PATHS, DRIVE_IDS, av_every, classic, N_VEHICLES, STEPS, DATA_ROOT, WORKERS)
summary = studies.summarize_controllers(runs)
layout = studies.controller_layout(summary)
REC = ex.record(PARAMS, [eval_drive(i) for i in DRIVE_IDS], models=TAGS, seed=seed, data_root=DATA_ROOT,
                effective=EFFECTIVE, mpg_definition="paper")
outputs.save_table(runs, out_dir / f"classic_controllers_runs{suffix}", REC)
outputs.save_table(summary, out_dir / f"classic_controllers_summary{suffix}", REC)
outputs.save_table(layout, out_dir / f"classic_controllers{suffix}", REC)
display(layout)
display(summary[["drive_index", "penetration_pct", "controller", "mpg_gain_pct_mean", "throughput_change_pct_mean",
                 "distance_change_pct_mean", "share_of_bound_mean", "av_failsafe_share_mean"]].round(3))
"""),
    md("""
## MPG gain per drive and controller, the bound marked
"""),
    code("""\
bound = summary.groupby("drive_index")["bound_gain_pct"].first().to_dict()
with plots.figure(plots.DOUBLE_COLUMN, 2.4, ncols=len(av_every), squeeze=False, sharey=True) as (fig, axes):
    for ax, k in zip(axes[0], av_every, strict=True):
        plots.controller_bars(ax, summary, k, bound)
        ax.set_title(f"{100 / k:.0f} % AVs, no lane changes", loc="left")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    outputs.save_figure(fig, out_dir / f"classic_controllers{suffix}", REC)
plt.show()
"""),
]

PENETRATION = [
    md("""
# Penetration sweep: energy against throughput

The paper says that its policy trades some throughput for energy, in words only. Here the policy (and the
FollowerStopper for reference) drives 1 to 100 % of the platoon on every evaluation drive without lane
changes: MPG gain (paper's definition) and throughput change for each penetration. A penetration p % is
one AV every round(100 / p) followers (7 % is one in 14, 15 % one in 7).

Outputs: `penetration_sweep` (the figure: gain against penetration, and gain against throughput change),
`penetration_sweep_runs` (every run) and `penetration_sweep_summary` (mean over drives per penetration).

""" + run_line("penetration_sweep")),
    params(BEYOND_PARAMS + """\
seeds = [0]  # RL model seeds; smoke: the first
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
penetrations = [1, 2, 4, 7, 10, 15, 20, 100]  # AV penetration rates (%)
classic = ["fs"]  # classical controllers swept as well ("fs", "pi"; [] for none)
"""),
    code(BEYOND_CHECKS + """\
seeds = ex.check_int_list("seeds", seeds, minimum=0)
drives = ex.check_int_list("drives", drives, minimum=1, maximum=6)
penetrations = ex.check_int_list("penetrations", penetrations, minimum=1, maximum=100)
classic = ex.check_choice_list("classic", classic, ["fs", "pi"], allow_empty=True)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed,
              n_vehicles=n_vehicles, n_steps=n_steps, workers=workers,
              speed_planner=speed_planner, suffix=suffix, seeds=seeds, drives=drives,
              penetrations=penetrations, classic=classic)
"""),
    code(BEYOND_SETUP + """\
DRIVE_IDS = drives[:2] if smoke else drives
PENETRATIONS = ([p for p in penetrations if p in (4, 100)] or penetrations[:2]) if smoke else penetrations
runs = studies.penetration_runs(MODEL_PATHS, PENETRATIONS, DRIVE_IDS, classic, N_VEHICLES, STEPS, DATA_ROOT, WORKERS)
summary = runs.groupby(["controller", "target_pct"], sort=True)[
    ["penetration_pct", "mpg_gain_pct", "mpg_gain_pct_x_ge_0", "throughput_change_pct", "distance_change_pct",
     "collisions", "av_failsafe_share"]].mean().reset_index()
REC = ex.record(PARAMS, [eval_drive(i) for i in DRIVE_IDS], models=TAGS, seed=seed, data_root=DATA_ROOT,
                effective=dict(EFFECTIVE, penetrations=PENETRATIONS), mpg_definition="paper")
outputs.save_table(runs, out_dir / f"penetration_sweep_runs{suffix}", REC)
outputs.save_table(summary, out_dir / f"penetration_sweep_summary{suffix}", REC)
display(summary.round(3))
"""),
    code("""\
with plots.figure(plots.DOUBLE_COLUMN, 2.5, ncols=2) as (fig, (ax_gain, ax_tradeoff)):
    plots.penetration_curves(ax_gain, ax_tradeoff, runs)
    ax_gain.set_title(f"Drives {', '.join(map(str, DRIVE_IDS))}, mean", loc="left")
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / f"penetration_sweep{suffix}", REC)
plt.show()
"""),
]

GAP_THRESHOLD = [
    md("""
# Gap-closing threshold sweep: h_max = max(g, τ v) at evaluation time

The paper says that a larger maximum gap h_max gives larger savings and less throughput (§III-A.2). The
trained policies are evaluated here under other thresholds (g, τ) around the paper's (120 m, 6 s), at 4 %
without lane changes: the AV wrapper forces the gap-closing acceleration at the new h_max and the policy
sees the new h_max in its observation (entry 4). The policies were trained with (120 m, 6 s) only, so this
measures what the threshold does to a fixed policy, not what a policy trained for it would do; the
policies of `grids/gap_threshold.toml` (the default settings retrained with (60 m, 3 s) and (240 m, 12 s),
`python -m trafficsmooth.grid train grids/gap_threshold.toml`) show that, each evaluated under its own
threshold, when they are trained.

Outputs: `gap_threshold_sweep` (MPG gain against throughput change per threshold), `gap_threshold_runs`,
`gap_threshold_summary` and `gap_threshold_retrained` (the retrained policies).

""" + run_line("gap_threshold_sweep")),
    params(BEYOND_PARAMS + """\
seeds = [0, 1]  # RL model seeds; smoke: the first
drives = [1, 2, 3, 4, 5, 6]  # evaluation drive indices
av_every = 25  # one AV every N vehicles (25 = 4 %)
thresholds = [[60, 3], [60, 6], [120, 3], [120, 6], [120, 9], [240, 6], [240, 12]]  # (g m, τ s) pairs
retrained = "../grids/gap_threshold.toml"  # grid of policies retrained for a threshold; None: skip them
"""),
    code(BEYOND_CHECKS + """\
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
"""),
    code(BEYOND_SETUP + """\
DRIVE_IDS = drives[:2] if smoke else drives
THRESHOLDS = thresholds[:2] + [(120.0, 6.0)] if smoke else thresholds
runs = studies.gap_threshold_runs(MODEL_PATHS, THRESHOLDS, DRIVE_IDS, av_every, N_VEHICLES, STEPS, DATA_ROOT, WORKERS)
summary = runs.groupby(["gap_closing_min_m", "gap_closing_time_s"], sort=True).agg(
    mpg_gain_pct_mean=("mpg_gain_pct", "mean"), mpg_gain_pct_x_ge_0_mean=("mpg_gain_pct_x_ge_0", "mean"),
    throughput_change_pct_mean=("throughput_change_pct", "mean"),
    distance_change_pct_mean=("distance_change_pct", "mean"), collisions=("collisions", "sum"),
    n_runs=("mpg_gain_pct", "count")).reset_index()
REC = ex.record(PARAMS, [eval_drive(i) for i in DRIVE_IDS], models=TAGS, seed=seed, data_root=DATA_ROOT,
                effective=dict(EFFECTIVE, thresholds=THRESHOLDS), mpg_definition="paper")
outputs.save_table(runs, out_dir / f"gap_threshold_runs{suffix}", REC)
outputs.save_table(summary, out_dir / f"gap_threshold_summary{suffix}", REC)
display(summary.round(3))
RETRAINED = (studies.retrained_threshold_runs(retrained, DRIVE_IDS, av_every, N_VEHICLES, STEPS, DATA_ROOT, WORKERS)
             if retrained is not None and not smoke else pd.DataFrame())
if len(RETRAINED):
    outputs.save_table(RETRAINED, out_dir / f"gap_threshold_retrained{suffix}", REC)
    display(RETRAINED.groupby(["trained_for", "gap_closing_min_m", "gap_closing_time_s"])[
        ["mpg_gain_pct", "throughput_change_pct", "distance_change_pct"]].mean().round(3))
else:
    print("no retrained policy evaluated (smoke mode, retrained=None, or none trained yet)")
"""),
    code("""\
with plots.figure(plots.SINGLE_COLUMN, 3.4) as (fig, ax):
    plots.threshold_tradeoff(ax, runs, retrained=RETRAINED)
    ax.set_title(f"{100 / av_every:.0f} % AVs, {len(SEEDS)} seed(s); paper's threshold in red", loc="left")
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / f"gap_threshold_sweep{suffix}", REC)
plt.show()
"""),
]

GENERALISATION = [
    md("""
# Generalisation: every drive the policies were not trained on, both directions

The policies were trained on four westbound drives. Here they drive at 4 % (no lane changes) behind every
other westbound drive (51, the six evaluation drives among them) and every eastbound one (60, the other
direction of the same road). Drives without real INRIX data get the synthetic INRIX of
`trafficsmooth.synthetic_inrix` for the speed planner (column `has_inrix`).

Outputs: `generalisation` (MPG gain against the drive's waviness, one dot per drive and seed),
`generalisation_runs` (every run) and `generalisation_weakest` (every drive whose mean gain over seeds is
negative, and at least the five smallest gains, with what may explain them).

""" + run_line("generalisation")),
    params(BEYOND_PARAMS + """\
seeds = [0, 1]  # RL model seeds; smoke: the first
directions = ["west", "east"]  # which drives
av_every = 25  # one AV every N vehicles (25 = 4 %)
"""),
    code(BEYOND_CHECKS + """\
seeds = ex.check_int_list("seeds", seeds, minimum=0)
directions = ex.check_choice_list("directions", directions, ["west", "east"])
av_every = ex.check_int("av_every", av_every, minimum=1, maximum=n_vehicles)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed,
              n_vehicles=n_vehicles, n_steps=n_steps, workers=workers,
              speed_planner=speed_planner, suffix=suffix, seeds=seeds, directions=directions,
              av_every=av_every)
"""),
    code(BEYOND_SETUP + """\
DRIVES = studies.generalisation_drives(directions, DATA_ROOT)
if smoke:
    DRIVES = DRIVES.groupby("direction", sort=False).head(2).reset_index(drop=True)
runs = studies.generalisation_runs(MODEL_PATHS, DRIVES, av_every, N_VEHICLES, STEPS, DATA_ROOT, WORKERS)
weakest = studies.weakest_drives(runs)
REC = ex.record(PARAMS, list(DRIVES["drive"]), models=TAGS, seed=seed, data_root=DATA_ROOT,
                effective=dict(EFFECTIVE, n_drives=len(DRIVES)), mpg_definition="paper")
outputs.save_table(runs, out_dir / f"generalisation_runs{suffix}", REC)
outputs.save_table(weakest, out_dir / f"generalisation_weakest{suffix}", REC)
by_dir = runs.groupby(["direction", "role"]).agg(drives=("drive", "nunique"), gain_mean=("mpg_gain_pct", "mean"),
                                                 gain_min=("mpg_gain_pct", "min"), gain_max=("mpg_gain_pct", "max"))
display(by_dir.round(2))
print(f"{int(weakest['negative'].sum())} drive(s) with a negative mean gain")
display(weakest.round(3))
"""),
    code("""\
with plots.figure(plots.SINGLE_COLUMN, 2.8) as (fig, ax):
    plots.generalisation_scatter(ax, runs)
    ax.set_title(f"{runs['drive'].nunique()} drives x {len(SEEDS)} seed(s), {100 / av_every:.0f} % AVs"
                 + ("" if speed_planner else ", no planner"), loc="left")
    fig.tight_layout()
    outputs.save_figure(fig, out_dir / f"generalisation{suffix}", REC)
plt.show()
"""),
]


NOTEBOOKS = {
    "data_overview": DATA_OVERVIEW,
    "train": TRAIN_NB,
    "fig2_av_speeds": FIG2,
    "fig4_time_space": FIG4,
    "fig5_av_gap": FIG5,
    "table1_mpg": TABLE1,
    "models_overview": MODELS_OVERVIEW,
    "fidelity": FIDELITY,
    "smoothing": SMOOTHING,
    "classic_controllers": CLASSIC,
    "penetration_sweep": PENETRATION,
    "gap_threshold_sweep": GAP_THRESHOLD,
    "generalisation": GENERALISATION,
}
"""Notebooks written by this script (other notebooks in notebooks/ are maintained by hand)."""


def build(name: str, cells: list[tuple[str, str]]) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.metadata = {
        "kernelspec": {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"},
        "language_info": {"name": "python"},
    }
    for i, (kind, src) in enumerate(cells):
        cid = f"{name.replace('_', '-')}-{i:02d}"
        if kind == "markdown":
            cell = nbformat.v4.new_markdown_cell(src)
        else:
            cell = nbformat.v4.new_code_cell(src)
            if kind == "parameters":
                cell.metadata["tags"] = ["parameters"]
        cell["id"] = cid
        nb.cells.append(cell)
    nbformat.validate(nb)
    return nb


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help=f"notebooks to write (default all: {', '.join(NOTEBOOKS)})")
    ap.add_argument("--check", action="store_true", help="only report notebooks that differ; exit 1 if any")
    args = ap.parse_args(argv)
    unknown = [n for n in args.names if n not in NOTEBOOKS]
    if unknown:
        ap.error(f"unknown notebook(s) {unknown}; known: {list(NOTEBOOKS)}")
    NB_DIR.mkdir(exist_ok=True)
    stale = []
    for name in args.names or NOTEBOOKS:
        text = nbformat.writes(build(name, NOTEBOOKS[name])) + "\n"
        path = NB_DIR / f"{name}.ipynb"
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(path.name)
            continue
        tmp = path.with_suffix(".ipynb.tmp")
        tmp.write_text(text)
        tmp.replace(path)
        print(f"wrote {path.relative_to(REPO)}")
    if stale:
        print("differ from scripts/make_notebooks.py: " + ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
