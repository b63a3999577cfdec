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
# `trafficsmooth.lane_calibration`, compares them with the authors' (`lib/trafficsmooth/lane_change_paper.json`),
# and writes `data/lane_change_calibrated.json`, which `trafficsmooth.lanes.load_lane_change_params("calibrated")`
# reads.
#
# Relative paths (`out_dir`) are taken relative to the `notebooks/` folder, whatever the working directory.
# In smoke mode only a few drives are used and the coefficients go to `out_dir`, never to `data/`.

# %% tags=["parameters"]
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
out_dir = "../figures"  # where figures and tables go (relative to notebooks/)
smoke = False  # True: a few drives, few bootstrap draws, output JSON into out_dir (seconds)
direction = "east"  # drives to calibrate on: "east", "west" or "both"
# detector thresholds (see trafficsmooth.lane_calibration.DetectorConfig)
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
# --- validate the parameters -------------------------------------------------------------------------
import numbers
import textwrap
from pathlib import Path


def _need(ok, name, allowed, value):
    if not ok:
        raise ValueError(f"parameter {name!r} must be {allowed}, got {value!r}")


_need(data_root is None or (isinstance(data_root, str) and Path(data_root).is_dir()), "data_root",
      "None or an existing folder", data_root)
_need(isinstance(out_dir, str) and out_dir.strip() != "", "out_dir", "a non-empty folder path", out_dir)
_need(isinstance(smoke, bool), "smoke", "True or False", smoke)
_need(direction in ("east", "west", "both"), "direction", "one of 'east', 'west', 'both'", direction)
_need(breakpoint_method in ("cv", "ml"), "breakpoint_method", "'cv' or 'ml'", breakpoint_method)
for _name in ("res_tol", "jump_min", "max_gap"):
    _v = globals()[_name]
    _need(isinstance(_v, numbers.Real) and not isinstance(_v, bool) and _v > 0, _name, "a number > 0", _v)
for _name in ("merge_steps", "pre_steps", "persist_steps", "max_transition_steps", "dropout_steps",
              "max_hold_steps", "min_events", "n_boot", "seed"):
    _v = globals()[_name]
    _need(isinstance(_v, numbers.Integral) and not isinstance(_v, bool) and _v >= 0, _name, "an integer >= 0", _v)
for _name in ("persist_steps", "max_transition_steps", "min_events"):
    _need(globals()[_name] >= 1, _name, "an integer >= 1", globals()[_name])

# %%
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from trafficsmooth import lane_calibration as lc
from trafficsmooth import outputs, plots
from trafficsmooth.data import REPO_ROOT
from trafficsmooth.data import data_root as find_data_root
from trafficsmooth.lanes import PARAM_FILES, load_lane_change_params, p_cut_in, p_cut_out

NOTEBOOK_DIR = REPO_ROOT / "notebooks"
OUT = (NOTEBOOK_DIR / out_dir).resolve() if not Path(out_dir).is_absolute() else Path(out_dir)
OUT.mkdir(parents=True, exist_ok=True)
ROOT = find_data_root(data_root)
JSON_OUT = (OUT / "lane_change_calibrated.json") if smoke else PARAM_FILES["calibrated"]
SMOKE_DRIVES = 6  # drives per direction in smoke mode
config = lc.DetectorConfig(res_tol=float(res_tol), jump_min=float(jump_min), merge_steps=merge_steps,
                           pre_steps=pre_steps, persist_steps=persist_steps,
                           max_transition_steps=max_transition_steps, dropout_steps=dropout_steps,
                           max_hold_steps=max_hold_steps, max_gap=float(max_gap))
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
series_cache = {}


def series_of(drive):
    if drive not in series_cache:
        folder = next(d for d in lc.directions(direction) if (ROOT / d / drive / "trajectory.csv").is_file())
        series_cache[drive] = lc.read_radar(ROOT / folder / drive / "trajectory.csv")
    return series_cache[drive]


def pick(frame, n):
    # n candidates spread over the range of |jump| (smallest, ..., largest)
    if len(frame) == 0:
        return frame
    order = frame.assign(aj=frame.jump.abs()).sort_values("aj")
    idx = np.unique(np.round(np.linspace(0, len(order) - 1, n)).astype(int))
    return order.iloc[idx]


acc = cands[cands.reason == "accepted"]
examples = pd.concat([
    pick(acc[acc.kind == "in"], 3), pick(acc[acc.kind == "out"], 3),
    cands[cands.reason.str.startswith("dropout")].head(1),
    cands[cands.reason == "jump below jump_min"].pipe(lambda f: f.iloc[(f.jump.abs()).argsort()[::-1][:1]]),
])
n_panels = len(examples)
ncols = 3
nrows = int(np.ceil(n_panels / ncols))
with plots.paper_style():
    fig, axes = plt.subplots(nrows, ncols, figsize=(plots.DOUBLE_COLUMN, 2.1 * nrows), squeeze=False)
    window = 40  # rows either side
    for ax, (_, ev) in zip(axes.flat, examples.iterrows(), strict=False):
        s = series_of(ev.drive)
        a, b = int(ev.row_before), int(ev.row_after)
        lo, hi = max(a - window, 0), min(b + window, s.n - 1)
        rows = np.arange(lo, hi + 1)
        t = (rows - a) * 0.1
        integral = np.concatenate([[0.0], np.cumsum(0.5 * (s.rel_v[1:] + s.rel_v[:-1]) * 0.1)])
        fwd = s.gap[a] + integral[rows] - integral[a]
        bwd = s.gap[b] + integral[rows] - integral[b]
        ax.plot(t, s.gap[rows], "k.-", ms=3, lw=0.8, label="measured gap")
        ax.plot(t[rows >= a], fwd[rows >= a], "C0--", lw=1.2, label="predicted by rel. velocity, old leader")
        ax.plot(t[rows <= b], bwd[rows <= b], "C1--", lw=1.2, label="predicted by rel. velocity, new leader")
        ax.axvspan(0, (b - a) * 0.1, color="0.85", zorder=0)
        verdict = {"in": "cut-in", "out": "cut-out"}[ev.kind] if ev.reason == "accepted" else f"rejected: {ev.reason}"
        ax.set_title("\n".join([*textwrap.wrap(f"{verdict}: jump J = {ev.jump:+.1f} m", 40),
                                f"{ev.drive[:10]}, row {a}, track {ev.track_before:.0f} -> {ev.track_after:.0f}"]))
        ax.set_xlabel("time from the last row before (s)")
        ax.set_ylabel("space gap (m)")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n_panels:]:
        ax.axis("off")
    fig.legend(*axes.flat[0].get_legend_handles_labels(), loc="outside lower center", ncol=3, frameon=False)
    fig.suptitle(f"Lane-change detector on the I-24 radar ({direction} drives): examples")
    record = outputs.provenance(params, checksums, seed, data_root=ROOT) | {
        "examples": examples[["drive", "kind", "row_before", "row_after", "jump", "reason"]].to_dict(orient="records")}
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
b = cal.cut_in.breakpoint
xh, xv = cal.exposure_gap, cal.exposure_v_lead
ins, outs = events[events.kind == "in"], events[events.kind == "out"]
boot_tab = lc.bootstrap_coefficients(detections, b, boot, rng) if boot > 0 else pd.DataFrame()
h_grid = np.linspace(0.0, 130.0, 261)
v_grid = np.linspace(0.0, 40.0, 161)


def paper_mix(h, v_exposure):
    # the authors' P_in(h) averaged over the leader speeds v_exposure (m/s)
    frac_low = np.mean(v_exposure <= paper.in_breaks[0]) if v_exposure.size else 0.0
    return frac_low * p_cut_in(h, 0.0, paper) + (1 - frac_low) * p_cut_in(h, 99.0, paper)


def y_top(tab, *curves):
    # room for the curves and the well-measured bins (>= 1000 steps); wider error bars are cut
    well = tab[tab.exposure >= 1000]
    top = max([float(np.nanmax(c)) for c in curves] + ([float(well.ci_hi.max())] if len(well) else []))
    return 1.15 * top if top > 0 else 1e-3


tables = {}
with plots.paper_style():
    fig, axes = plt.subplots(2, 3, figsize=(plots.DOUBLE_COLUMN, 6.0))
    for ax, (label, e_mask, x_mask, fit) in zip(axes[0, :2], [
            (f"v_lead <= {b:g} m/s", ins.v_lead_before <= b, xv <= b, cal.cut_in.low),
            (f"v_lead > {b:g} m/s", ins.v_lead_before > b, xv > b, cal.cut_in.high)], strict=True):
        tab = lc.bin_rates(ins.gap_before[e_mask], xh[x_mask], lc.DEFAULT_H_EDGES)
        tables[f"cut_in {label}"] = tab
        m = tab.exposure > 0
        ax.errorbar(tab.x_mean[m], tab.rate[m], yerr=[tab.rate[m] - tab.ci_lo[m], tab.ci_hi[m] - tab.rate[m]],
                    fmt="ko", ms=4, capsize=2, label="data (binned, 95 % CI)")
        ax.plot(h_grid, fit(h_grid), "C0-", lw=2, label="ours (ML fit)")
        ax.plot(h_grid, paper_mix(h_grid, xv[x_mask]), "C3--", lw=1.5, label="authors' coefficients")
        ax.set_title(f"cut-in, {label.replace('<=', '≤')}\n{int(e_mask.sum())} events, {int(x_mask.sum()):,} steps")
        ax.set_xlabel("space gap to the leader (m)")
        ax.set_ylabel("cut-in probability\nper 0.1 s step (–)")
        ax.set_ylim(0, y_top(tab, fit(h_grid), paper_mix(h_grid, xv[x_mask])))
        ax.grid(alpha=0.3)
    ax = axes[0, 2]
    tab = lc.bin_rates(outs.v_lead_before, xv, lc.DEFAULT_V_EDGES)
    tables["cut_out"] = tab
    m = tab.exposure > 0
    ax.errorbar(tab.x_mean[m], tab.rate[m], yerr=[tab.rate[m] - tab.ci_lo[m], tab.ci_hi[m] - tab.rate[m]],
                fmt="ko", ms=4, capsize=2, label="data (binned, 95 % CI)")
    ax.plot(v_grid, cal.cut_out(v_grid), "C0-", lw=2, label="ours (ML fit)")
    ax.plot(v_grid, p_cut_out(v_grid, paper), "C3--", lw=1.5, label="authors' coefficients")
    ax.set_title(f"cut-out\n{len(outs)} events, {xv.size:,} steps")
    ax.set_xlabel("leader speed (m/s)")
    ax.set_ylabel("cut-out probability\nper 0.1 s step (–)")
    ax.set_ylim(0, y_top(tab, cal.cut_out(v_grid), p_cut_out(v_grid, paper)))
    ax.grid(alpha=0.3)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside lower center", ncol=3, frameon=False)

    ax = axes[1, 0]
    r = np.clip(ins.ratio.to_numpy(), 0, 1)
    ax.hist(r, bins=np.linspace(0, 1, 21), density=True, color="0.7", edgecolor="k", label=f"data ({r.size} cut-ins)")
    u = np.linspace(0, 1, 201)
    for mean, std, style, name in [(cal.gap_ratio.mean, cal.gap_ratio.std, "C0-", "ours"),
                                   (paper.ratio_mean, paper.ratio_std, "C3--", "authors'")]:
        ax.plot(u, np.exp(-0.5 * ((u - mean) / std) ** 2) / (std * np.sqrt(2 * np.pi)), style, lw=2,
                label=f"{name}: N({mean:.2f}, {std:.2f})")
    ax.set_xlabel("gap ratio at a cut-in:\nnew gap / old gap (–)")
    ax.set_ylabel("density (–)")
    ax.set_title("gap ratio of the ego at a cut-in\n(normal, clipped to [0, 1])")
    ax.legend(loc="upper left", frameon=False)
    ax.grid(alpha=0.3)

    ax = axes[1, 1]
    scan = cal.cut_in.scan
    ax.plot(scan.breakpoint, scan.loglik - np.nanmax(scan.loglik), "C0o-", label="in sample")
    if "cv_loglik" in scan:
        ax.plot(scan.breakpoint, scan.cv_loglik - np.nanmax(scan.cv_loglik), "C2s-",
                label=f"held out ({lc.CV_FOLDS} folds)")
    ax.axvline(b, color="k", ls=":", label=f"chosen ({cal.cut_in.method}): {b:g} m/s")
    ax.axvline(paper.in_breaks[0], color="C3", ls="--", label=f"authors': {paper.in_breaks[0]:g} m/s")
    ax.set_xlabel("candidate breakpoint:\nleader speed (m/s)")
    ax.set_ylabel("log-likelihood − its max (–)")
    ax.set_title(f"cut-in breakpoint profile\n(each piece ≥ {min_ev} events)")
    ax.legend(loc="lower center")
    ax.grid(alpha=0.3)

    ax = axes[1, 2]
    hist = ax.hist2d(xh, xv, bins=[np.arange(0, 141, 5), np.arange(0, 41, 1)], cmap="Greys", cmin=1)
    ax.plot(ins.gap_before, ins.v_lead_before, "C0^", ms=4, label="cut-in")
    ax.plot(outs.gap_before, outs.v_lead_before, "C1v", ms=4, label="cut-out")
    ax.axhline(b, color="C0", ls=":")
    fig.colorbar(hist[3], ax=ax, label="exposure (steps per cell)")
    ax.set_xlabel("space gap to the leader (m)")
    ax.set_ylabel("leader speed (m/s)")
    ax.set_title("exposure (0.1 s steps)\nand lane changes")
    ax.legend(loc="lower right", frameon=False)
    fig.suptitle(f"Lane-change model: I-24 radar ({direction} drives, {len(cal.drives_used)} drives) vs the authors'")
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
def ci(col):
    if boot_tab.empty or col not in boot_tab or boot_tab[col].notna().sum() < 2:
        return (np.nan, np.nan)
    return tuple(np.nanpercentile(boot_tab[col], [2.5, 97.5]))


rows = [{"part": "cut-in breakpoint", "coefficient": "v_lead (m/s)", "ours": b, "ours_ci_lo": np.nan,
         "ours_ci_hi": np.nan, "authors": paper.in_breaks[0]}]
for part, fit, key, pc, pd_ in [
        (f"cut-in, v_lead <= {b:g} (ours) / <= 25 (authors')", cal.cut_in.low, "in_low",
         paper.in_coeffs[0], paper.in_divisors[0]),
        (f"cut-in, v_lead > {b:g} (ours) / > 25 (authors')", cal.cut_in.high, "in_high",
         paper.in_coeffs[1], paper.in_divisors[1]),
        ("cut-out", cal.cut_out, "out", paper.out_coeffs, paper.out_divisor)]:
    unit = "v_lead" if key == "out" else "h"
    for i, name in enumerate(["c0 (1)", f"c1 (1/{'(m/s)' if key == 'out' else 'm'})",
                              f"c2 (1/{'(m/s)^2' if key == 'out' else 'm^2'})"]):
        lo_, hi_ = ci(f"{key}_c{i}")
        rows.append({"part": part, "coefficient": f"{name} of {unit}", "ours": fit.coeffs[i], "ours_ci_lo": lo_,
                     "ours_ci_hi": hi_, "authors": pc[i] / pd_})
for name, ours_v, auth_v, key in [("mean (-)", cal.gap_ratio.mean, paper.ratio_mean, "ratio_mean"),
                                  ("std (-)", cal.gap_ratio.std, paper.ratio_std, "ratio_std")]:
    lo_, hi_ = ci(key)
    rows.append({"part": "gap ratio", "coefficient": name, "ours": ours_v, "ours_ci_lo": lo_, "ours_ci_hi": hi_,
                 "authors": auth_v})
coef = pd.DataFrame(rows)
outputs.save_table(coef, OUT / "lane_change_coefficients", outputs.provenance(params, checksums, seed, data_root=ROOT))
coef

# %% [markdown]
# The coefficients are strongly correlated, so their separate intervals are wide; the probabilities at a few
# operating points are better determined (95 % intervals from the same resamples):

# %%
points = pd.DataFrame({"h (m)": [20.0, 40.0, 60.0, 40.0, 60.0, 100.0],
                       "v_lead (m/s)": [10.0, 15.0, 20.0, 28.0, 30.0, 30.0]})
h_pt, v_pt = points["h (m)"].to_numpy(), points["v_lead (m/s)"].to_numpy()
points["P_in ours"] = cal.cut_in(h_pt, v_pt)
points["P_in authors'"] = p_cut_in(h_pt, v_pt, paper)
points["P_out ours"] = cal.cut_out(v_pt)
points["P_out authors'"] = p_cut_out(v_pt, paper)
if not boot_tab.empty:
    def poly(c0, c1, c2, x):
        return np.clip(c0[:, None] + x[None, :] * (c1[:, None] + x[None, :] * c2[:, None]), 0.0, 1.0)

    def cols(key):
        return [boot_tab[f"{key}_c{i}"].to_numpy() for i in range(3)]

    draws_in = np.where(v_pt[None, :] <= b, poly(*cols("in_low"), h_pt), poly(*cols("in_high"), h_pt))
    draws_out = poly(*cols("out"), v_pt)
    points["P_in ours 2.5%"], points["P_in ours 97.5%"] = np.nanpercentile(draws_in, [2.5, 97.5], axis=0)
    points["P_out ours 2.5%"], points["P_out ours 97.5%"] = np.nanpercentile(draws_out, [2.5, 97.5], axis=0)
points

# %% [markdown]
# ## Writing the coefficients
#
# Same schema as `lane_change_paper.json` (divisors 1), plus counts, exposure, the drives used and skipped,
# the detector's thresholds, the bootstrap intervals and the provenance. Written atomically.

# %%
from trafficsmooth.lanes import params_from_dict

doc = cal.to_json()
doc["bootstrap_95ci"] = {col: list(ci(col)) for col in boot_tab.columns} if not boot_tab.empty else {}
doc["bootstrap_draws"] = int(len(boot_tab))
doc["operating_points"] = points.to_dict(orient="records")
doc["provenance"] = outputs.provenance(params, {}, seed, data_root=ROOT)
params_from_dict(doc, str(JSON_OUT))  # the simulator can read it
outputs.write_json(JSON_OUT, doc)
ours = load_lane_change_params(JSON_OUT)
print(f"wrote {JSON_OUT}")
print(ours)
