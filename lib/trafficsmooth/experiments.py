"""The computations behind the paper's tables and figures, so that the notebooks only call this library.

* Parameter checks for the notebooks' validation cells (:func:`check_bool`, :func:`check_int`, ...): each
  raises :class:`ParameterError` (a ``ValueError``) naming the parameter and what is allowed.
* Models: where they live (``models/<tag>/model.zip``, tag ``planner_seed{N}`` / ``noplanner_seed{N}``), the
  paper's and the smoke-test training settings, :func:`get_model`.
* Table I (§IV): :func:`table1` runs every (model seed, drive, penetration, lane-change setting) through
  :func:`trafficsmooth.evaluate.compare`; :func:`summarize_table1`, :func:`paper_layout`,
  :func:`mpg_by_seed` and :func:`planner_ablation` shape the results, next to the paper's numbers
  (:data:`PAPER_TABLE1`, :data:`PAPER_PLANNER_ABLATION`).
* Single scenarios of Figs. 2, 4 and 5: :func:`run_scenario`.
* :func:`record`: the provenance written next to every output (parameters, seed, data and model checksums).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .idm import DEFAULT_IDM

# --------------------------------------------------------------------------------------------------------------
# The paper's numbers

PAPER_TABLE1: dict[str, tuple[float, ...]] = {
    "10% w/o LC": (7.33, 10.87, 14.65, 15.02, 22.58, 28.98),
    "10% w/ LC": (8.39, 12.63, 14.48, 13.19, 15.77, 18.55),
    "4% w/o LC": (4.29, 7.04, 9.02, 9.23, 17.05, 19.96),
    "4% w/ LC": (6.12, 9.42, 7.23, 8.54, 8.37, 15.40),
}
"""Table I of the paper (Lichtlé et al., ITSC 2023, §IV): system-MPG improvement (%) of 200 vehicles over the
all-IDM platoon, by evaluation drive 1..6 (entry i-1 is drive i), AV share and lane changes."""

PAPER_PLANNER_ABLATION = {"with_planner": 19.96, "without_planner": 16.87}
"""§IV: MPG improvement (%) on drive 6 at 4 % without lane changes, with and without the speed planner."""

PAPER_THROUGHPUT_DRIVE6_4PCT_LC = -5.0
"""§IV: "reducing throughput by 5 %" on drive 6 at 4 % with lane changes (%)."""

PENETRATIONS: dict[int, str] = {10: "10%", 25: "4%"}
"""AV every N vehicles -> the paper's name of the penetration rate."""

LANE_CHANGE_LABELS: dict[str | None, str] = {None: "w/o LC", "paper": "w/ LC", "calibrated": "w/ LC (calibrated)"}


def penetration_label(av_every: int) -> str:
    return PENETRATIONS.get(int(av_every), f"{100.0 / av_every:.3g}%")


def lane_change_label(lane_changes: str | None) -> str:
    return LANE_CHANGE_LABELS.get(lane_changes, f"w/ LC ({lane_changes})")


def config_label(av_every: int, lane_changes: str | None) -> str:
    """The paper's column name, e.g. ``"4% w/ LC"``."""
    return f"{penetration_label(av_every)} {lane_change_label(lane_changes)}"


def paper_value(drive_index: int, av_every: int, lane_changes: str | None) -> float:
    """The paper's Table I entry (%), NaN where the paper has none (e.g. calibrated lane changes)."""
    col = PAPER_TABLE1.get(config_label(av_every, lane_changes))
    if col is None or not 1 <= drive_index <= len(col):
        return float("nan")
    return col[drive_index - 1]


# --------------------------------------------------------------------------------------------------------------
# Parameter checks (the notebooks' validation cells)


class ParameterError(ValueError):
    """A notebook parameter has a value that is not allowed; the message names it and what is allowed."""


def _fail(name: str, value: Any, allowed: str) -> ParameterError:
    return ParameterError(f"parameter {name!r} = {value!r} is not allowed: {allowed}")


def check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise _fail(name, value, "expected True or False")
    return bool(value)


def check_int(name: str, value: Any, minimum: int | None = None, maximum: int | None = None,
              optional: bool = False) -> int | None:
    """An integer in [minimum, maximum]; ``None`` too when ``optional``."""
    if value is None and optional:
        return None
    rng = f" in [{'-inf' if minimum is None else minimum}, {'inf' if maximum is None else maximum}]"
    what = "expected an integer" + rng + (" or None" if optional else "")
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise _fail(name, value, what)
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise _fail(name, value, what)
    return int(value)


def check_float(name: str, value: Any, minimum: float | None = None, maximum: float | None = None) -> float:
    """A finite real number (int or float, not bool) in [minimum, maximum]."""
    what = f"expected a number in [{'-inf' if minimum is None else minimum}, {'inf' if maximum is None else maximum}]"
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise _fail(name, value, what)
    value = float(value)
    if not math.isfinite(value) or (minimum is not None and value < minimum) or \
            (maximum is not None and value > maximum):
        raise _fail(name, value, what)
    return value


def check_choice(name: str, value: Any, choices: Iterable[Any]) -> Any:
    choices = list(choices)
    if not any(value == c and isinstance(value, bool) == isinstance(c, bool) for c in choices):
        raise _fail(name, value, f"choose one of {choices}")
    return value


def check_int_list(name: str, value: Any, minimum: int | None = None, maximum: int | None = None,
                   allow_empty: bool = False) -> list[int]:
    """A list of distinct integers; also accepts one integer or a string such as ``"0 1 2"`` or ``"0,1"``
    (what ``papermill -p seeds "$(SEEDS)"`` passes)."""
    raw = value
    if isinstance(value, str):
        parts = value.replace(",", " ").split()
        try:
            value = [int(p) for p in parts]
        except ValueError:
            raise _fail(name, raw, "expected integers, e.g. [0, 1] or '0 1'") from None
    elif isinstance(value, int | np.integer) and not isinstance(value, bool):
        value = [int(value)]
    if not isinstance(value, list | tuple) or (not value and not allow_empty):
        raise _fail(name, raw, "expected a non-empty list of integers, e.g. [0, 1] or '0 1'")
    out = [check_int(f"{name}[{i}]", v, minimum, maximum) for i, v in enumerate(value)]
    if len(set(out)) != len(out):
        raise _fail(name, raw, "the integers must be distinct")
    return out


def check_str(name: str, value: Any, optional: bool = False) -> str | None:
    if value is None and optional:
        return None
    if not isinstance(value, str) or not value:
        raise _fail(name, value, "expected a non-empty string" + (" or None" if optional else ""))
    return value


def notebook_dir() -> Path:
    """The folder of the notebooks: relative notebook paths are resolved from here, whatever the cwd."""
    from .data import REPO_ROOT

    return REPO_ROOT / "notebooks"


def check_dir(name: str, value: Any, must_exist: bool = False, optional: bool = False,
              base: str | os.PathLike | None = None) -> Path | None:
    """A folder path (str or Path) made absolute: a relative one is taken from ``base`` (default: the
    notebooks folder, so "../figures" means the repository's figures/). It must exist when ``must_exist``."""
    if value is None and optional:
        return None
    if not isinstance(value, str | os.PathLike) or not str(value).strip():
        raise _fail(name, value, "expected a folder path (string)" + (" or None" if optional else ""))
    p = Path(value).expanduser()
    if not p.is_absolute():
        p = Path(base if base is not None else notebook_dir()) / p
    p = p.resolve()
    if must_exist and not p.is_dir():
        raise _fail(name, value, f"the folder {p} does not exist")
    return p


def check_suffix(name: str, value: Any, speed_planner: bool) -> str:
    """Output-name suffix: ``None`` means "" with the speed planner and "_noplanner" without."""
    if value is None:
        return "" if speed_planner else "_noplanner"
    if not isinstance(value, str) or any(c in value for c in "/\\ \t\n"):
        raise _fail(name, value, "expected None or a string without spaces or slashes, e.g. '_noplanner'")
    return value


def check_lane_changes(name: str, value: Any, optional: bool = True) -> str | None:
    """``None`` (or "none") for no lane changes, "paper", "calibrated", or a JSON file of coefficients."""
    if value is None or (isinstance(value, str) and value.lower() == "none"):
        if optional:
            return None
        raise _fail(name, value, "expected 'paper', 'calibrated' or a JSON file path")
    if not isinstance(value, str):
        raise _fail(name, value, "expected None, 'paper', 'calibrated' or a JSON file path")
    if value not in ("paper", "calibrated") and not Path(value).is_file():
        raise _fail(name, value, "expected None, 'paper', 'calibrated' or an existing JSON file path")
    return value


def check_lane_change_list(name: str, value: Any) -> list[str | None]:
    if isinstance(value, str) or value is None:
        value = [value]
    if not isinstance(value, list | tuple) or not value:
        raise _fail(name, value, "expected a non-empty list of None / 'paper' / 'calibrated'")
    return [check_lane_changes(f"{name}[{i}]", v) for i, v in enumerate(value)]


# --------------------------------------------------------------------------------------------------------------
# Models

SMOKE_STEPS = 1500
"""Drive steps simulated in smoke mode (150 s)."""


def model_tag(seed: int, speed_planner: bool = True) -> str:
    return f"{'planner' if speed_planner else 'noplanner'}_seed{seed}"


def model_dir(models_dir: str | os.PathLike, seed: int, speed_planner: bool = True) -> Path:
    return Path(models_dir) / model_tag(seed, speed_planner)


def models_root(models_dir: str | os.PathLike, out_dir: str | os.PathLike, smoke: bool) -> Path:
    """Where a notebook reads and writes models: ``models_dir``; but in smoke mode, when ``models_dir`` is the
    repository's models/ folder, the tiny smoke models go to ``out_dir/smoke_models`` instead, so that they
    never sit next to (or replace) real ones."""
    from .data import REPO_ROOT

    models_dir = Path(models_dir).resolve()
    if smoke and models_dir == (REPO_ROOT / "models").resolve():
        return Path(out_dir).resolve() / "smoke_models"
    return models_dir


def paper_train_settings(seed: int, speed_planner: bool = True, iterations: int = 2500, **overrides):
    """The paper's PPO settings (§III-C), i.e. :class:`~trafficsmooth.train.TrainSettings` defaults."""
    from .train import TrainSettings

    return TrainSettings(seed=seed, iterations=iterations, speed_planner=speed_planner, **overrides)


def smoke_train_settings(seed: int, speed_planner: bool = True):
    """A tiny training run for smoke tests: 2 iterations of 4 platoons x 50 steps, batch 100, 1 epoch."""
    from .train import TrainSettings

    return TrainSettings(seed=seed, iterations=2, n_envs=4, n_steps=50, batch_size=100, n_epochs=1,
                         speed_planner=speed_planner, checkpoint_every=1)


def get_model(models_dir: str | os.PathLike, seed: int, speed_planner: bool = True, smoke: bool = False,
              data_root: str | None = None) -> Path:
    """The trained ``model.zip`` of (seed, planner switch).

    In smoke mode a tiny model is trained there if missing (seconds). Otherwise the model must exist:
    train it with ``notebooks/train.ipynb`` (``make models/<tag>/model.zip``).
    """
    folder = model_dir(models_dir, seed, speed_planner)
    if smoke:
        from .train import train_or_load

        return train_or_load(smoke_train_settings(seed, speed_planner), folder, data_root)
    path = folder / "model.zip"
    if not path.is_file():
        raise FileNotFoundError(
            f"no trained model at {path}. Train it with notebooks/train.ipynb (e.g. `make {path}` or "
            f"papermill notebooks/train.ipynb out.ipynb -p seeds {seed} -p speed_planner {speed_planner}), "
            "or run this notebook with -p smoke True"
        )
    return path


def model_settings(path: str | os.PathLike) -> dict:
    """The training parameters recorded in a model's sidecar, upgraded to today's settings (empty if none)."""
    from .train import read_sidecar

    return read_sidecar(path).get("parameters", {})


def warn_if_not_paper_settings(path: str | os.PathLike) -> list[str]:
    """Warn (and return the differences) when a model was not trained with the paper's settings."""
    params = model_settings(path)
    if not params:
        warnings.warn(f"{path}: no sidecar model.json, training settings unknown", stacklevel=2)
        return ["unknown"]
    ref = paper_train_settings(params.get("seed", 0), params.get("speed_planner", True))
    from dataclasses import asdict

    ignore = {"seed", "speed_planner", "checkpoint_every", "torch_threads"}
    diffs = [f"{k}={params.get(k)!r} (paper {v!r})" for k, v in asdict(ref).items()
             if k not in ignore and params.get(k) != v]
    if diffs:
        warnings.warn(f"{path} was not trained with the paper's settings: " + ", ".join(diffs), stacklevel=2)
    return diffs


# --------------------------------------------------------------------------------------------------------------
# Provenance


def file_sha256(path: str | os.PathLike) -> str:
    from .data import file_sha256 as _sha

    return _sha(path)


def drive_checksums(names: Iterable[str], data_root: str | None = None) -> dict[str, str]:
    from .data import load_drive

    return {n: load_drive(n, data_root).sha256 for n in names}


def record(parameters: Mapping[str, Any], drives: Iterable[str] = (), models: Mapping[str, Path] | None = None,
           seed: int | None = None, data_root: str | None = None, **extra) -> dict:
    """Provenance for an output: the notebook's parameters, the seed, and the SHA-256 of every drive used and
    of every model (keys ``model:<tag>``); ``extra`` entries are added at the top level."""
    from .outputs import provenance

    sums = drive_checksums(drives, data_root)
    for tag, path in (models or {}).items():
        sums[f"model:{tag}"] = file_sha256(path)
    rec = provenance({k: _plain(v) for k, v in parameters.items()}, sums, seed=seed)
    rec.update({k: _plain(v) for k, v in extra.items()})
    return rec


def _plain(v: Any) -> Any:
    """``v`` as JSON-ready data; paths inside the repository or the data folder become relative to it
    (``<data>/...`` for the data), so that no machine's absolute path lands in a committed sidecar."""
    if isinstance(v, Path) or (isinstance(v, str) and os.path.isabs(v)):
        from .outputs import portable_path

        return portable_path(v)
    if isinstance(v, tuple | list):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, np.generic):
        return v.item()
    return v


# --------------------------------------------------------------------------------------------------------------
# Scenarios (Figs. 2, 4, 5)


def run_scenario(drive_index: int, controller: str = "rl", model_path: str | os.PathLike | None = None,
                 n_vehicles: int = 200, av_every: int | None = 25, lane_changes: str | None = None,
                 n_steps: int | None = None, seed: int = 0, data_root: str | None = None,
                 throughput_positions=None):
    """Simulate one platoon on evaluation drive ``drive_index`` and return (RunResult, VehicleSeries).

    ``controller`` "idm" makes every vehicle a human (``av_every`` is then ignored). The run's metrics are
    rescored at ``throughput_positions`` (m) when given, so that panels share throughput lines.
    """
    from .data import eval_drive, load_drive
    from .evaluate import IDMController, make_controller, simulate
    from .metrics import by_vehicle, score
    from .sim import Platoon

    drive = load_drive(eval_drive(drive_index), data_root)
    if controller == "idm":
        platoon, ctrl = Platoon.build(n_vehicles), IDMController()
    else:
        platoon = Platoon.build(n_vehicles, av_every=av_every)
        ctrl = make_controller("rl", str(model_path), data_root=data_root)
    run = simulate(drive, platoon, ctrl, lane_changes=lane_changes, seed=seed, n_steps=n_steps)
    if throughput_positions is not None:
        extra = score(run.recorder, throughput_positions=throughput_positions)
        run.metrics["throughput_by_position"] = extra["throughput_by_position"]
        run.metrics["throughput_veh_per_h"] = extra["throughput_veh_per_h"]
    return run, by_vehicle(run.recorder)


def av_ids(series) -> np.ndarray:
    """Vehicle ids of the AVs of a :class:`~trafficsmooth.metrics.VehicleSeries`, in platoon order."""
    from .sim import AV

    return np.flatnonzero(series.kind == AV)


def vehicle_and_leader(rec, vid: int) -> dict[str, np.ndarray]:
    """Time series of vehicle ``vid`` and of whoever is directly ahead of it (lane changes may change that):
    ``t`` (s), ``x`` (m), ``v`` (m/s), ``v_lead`` (m/s), ``gap`` (m, space gap), ``present`` (bool), each (n,)."""
    from .sim import VEHICLE_LENGTH

    n = rec.n
    mask = rec.vid[:n] == vid
    present = mask.any(axis=1)
    slot = np.argmax(mask, axis=1)
    rows = np.arange(n)
    lead = np.maximum(slot - 1, 0)
    ok = present & (slot > 0)
    nan = np.full(n, np.nan)
    x = np.where(present, rec.x[rows, slot], nan)
    v = np.where(present, rec.v[rows, slot], nan)
    x_lead = np.where(ok, rec.x[rows, lead], nan)
    v_lead = np.where(ok, rec.v[rows, lead], nan)
    return {"t": rec.t, "x": x, "v": v, "v_lead": v_lead, "gap": x_lead - x - VEHICLE_LENGTH, "present": present}


def smoothness(t: np.ndarray, v: np.ndarray, mask: np.ndarray | None = None) -> dict[str, float]:
    """Speed standard deviation (m/s), RMS acceleration (m/s^2) and minimum speed (m/s) of one speed trace,
    over the samples where ``mask`` (default: all finite ones)."""
    v = np.asarray(v, dtype=float)
    m = np.isfinite(v) if mask is None else (np.asarray(mask, bool) & np.isfinite(v))
    if m.sum() < 3:
        return {"speed_std_m_s": float("nan"), "accel_rms_m_s2": float("nan"), "min_speed_m_s": float("nan")}
    dt = float(t[1] - t[0])
    a = np.diff(v) / dt
    am = m[1:] & m[:-1]
    return {"speed_std_m_s": float(np.std(v[m])), "accel_rms_m_s2": float(np.sqrt(np.mean(a[am] ** 2))),
            "min_speed_m_s": float(np.min(v[m]))}


# --------------------------------------------------------------------------------------------------------------
# Table I


RUN_COLUMNS = ("model_seed", "drive_index", "drive", "av_every", "penetration", "lane_changes", "config",
               "system_mpg", "baseline_system_mpg", "mpg_gain_pct", "mpg_gain_pct_paper", "mpg_gain_pct_x_ge_0",
               "system_mpg_x_ge_0", "baseline_system_mpg_x_ge_0", "paper_mpg_gain_pct", "throughput_veh_per_h",
               "throughput_change_pct", "collisions", "baseline_collisions", "min_gap_m", "cut_ins", "cut_outs",
               "n_vehicles", "n_steps", "lc_seed", "idm", "spawn", "note")


def table1(models: Mapping[int, str | os.PathLike], drives: Sequence[int] = (1, 2, 3, 4, 5, 6),
           av_every: Sequence[int] = (10, 25), lane_changes: Sequence[str | None] = (None, "paper", "calibrated"),
           n_vehicles: int = 200, n_steps: int | None = None, seed: int = 0, data_root: str | None = None,
           progress: bool = True, idm: str | None = None, spawn: str = "equilibrium") -> pd.DataFrame:
    """Every run behind Table I: one row per (model seed, drive index, AV spacing, lane-change set).

    ``mpg_gain_pct`` is by the paper's MPG definition; ``mpg_gain_pct_x_ge_0`` by the x >= 0 variant (see
    :mod:`trafficsmooth.metrics`). The humans follow ``idm`` (default: the IDM set the models were trained
    with, which must then be the same for all of them); ``spawn`` is the start-gap rule of every run.

    ``models`` maps model seed -> ``model.zip``. Each row is :func:`trafficsmooth.evaluate.compare` of the
    RL platoon against the all-IDM one (same drive, same lane-change seed ``seed``), whole drives unless
    ``n_steps``. A lane-change set that cannot be loaded (e.g. "calibrated" before its calibration has
    been run) gives rows of NaN with the reason in ``note``. Columns: :data:`RUN_COLUMNS`.
    """
    from tqdm.auto import tqdm

    from .data import eval_drive, load_drive
    from .evaluate import compare, make_controller

    lane_ok: dict[str | None, str] = {}
    for lc in lane_changes:
        if lc is None:
            lane_ok[lc] = ""
            continue
        try:
            from .lanes import load_lane_change_params

            load_lane_change_params(lc)
            lane_ok[lc] = ""
        except (ImportError, ValueError, OSError) as e:
            lane_ok[lc] = f"lane-change set {lc!r} unavailable: {e}"
            warnings.warn(lane_ok[lc], stacklevel=2)
    drive_objs = {i: load_drive(eval_drive(i), data_root) for i in drives}
    if idm is None:
        from .train import read_sidecar

        sets = {read_sidecar(p).get("parameters", {}).get("idm", DEFAULT_IDM) for p in models.values()}
        if len(sets) > 1:
            raise ValueError(f"the models were trained with different IDM sets {sorted(sets)}; pass idm=")
        idm = sets.pop() if sets else DEFAULT_IDM
    jobs = [(s, i, k, lc) for s in models for i in drives for k in av_every for lc in lane_changes]
    rows = []
    controllers = {s: make_controller("rl", str(p), data_root=data_root) for s, p in models.items()}
    for s, i, k, lc in tqdm(jobs, desc="Table I runs", unit="run", disable=not progress):
        d = drive_objs[i]
        row = dict(model_seed=s, drive_index=i, drive=d.name, av_every=k, penetration=penetration_label(k),
                   lane_changes=lc or "none", config=config_label(k, lc), paper_mpg_gain_pct=paper_value(i, k, lc),
                   n_vehicles=n_vehicles, n_steps=n_steps if n_steps is not None else d.n_steps - 1, lc_seed=seed,
                   idm=idm, spawn=spawn, note=lane_ok[lc])
        if not lane_ok[lc]:
            m = compare(d, n_vehicles, k, controllers[s], lane_changes=lc, seed=seed, n_steps=n_steps, idm=idm,
                        spawn=spawn)
            row.update({c: m.get(c) for c in ("system_mpg", "baseline_system_mpg", "mpg_gain_pct",
                                               "mpg_gain_pct_paper", "mpg_gain_pct_x_ge_0", "system_mpg_x_ge_0",
                                               "baseline_system_mpg_x_ge_0",
                                               "throughput_veh_per_h", "throughput_change_pct", "collisions",
                                               "baseline_collisions", "min_gap_m", "cut_ins", "cut_outs")})
        rows.append(row)
    return pd.DataFrame(rows, columns=list(RUN_COLUMNS))


def summarize_table1(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (drive index, penetration, lane changes): our MPG gain over model seeds (mean, std, min,
    max), the paper's, the difference (percentage points), throughput change, collisions and cut-ins."""
    keys = ["drive_index", "av_every", "penetration", "lane_changes", "config"]
    g = runs.groupby(keys, sort=False, dropna=False)
    out = g.agg(
        mpg_gain_pct_mean=("mpg_gain_pct", "mean"),
        mpg_gain_pct_std=("mpg_gain_pct", "std"),
        mpg_gain_pct_min=("mpg_gain_pct", "min"),
        mpg_gain_pct_max=("mpg_gain_pct", "max"),
        paper_mpg_gain_pct=("paper_mpg_gain_pct", "first"),
        throughput_change_pct_mean=("throughput_change_pct", "mean"),
        collisions_total=("collisions", lambda c: float(np.nansum(c.astype(float))) if c.notna().any() else np.nan),
        cut_ins_mean=("cut_ins", "mean"),
        n_seeds=("mpg_gain_pct", "count"),
        note=("note", "first"),
    ).reset_index()
    out.insert(out.columns.get_loc("paper_mpg_gain_pct") + 1, "difference_pp",
               out["mpg_gain_pct_mean"] - out["paper_mpg_gain_pct"])
    order = {k: i for i, k in enumerate(["none", "paper", "calibrated"])}
    out["_lc"] = out["lane_changes"].map(lambda s: order.get(s, 9))
    out = out.sort_values(["drive_index", "av_every", "_lc"]).drop(columns="_lc").reset_index(drop=True)
    return out


def _pct(x: float, digits: int = 2) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:+.{digits}f}%"


def paper_layout(summary: pd.DataFrame) -> pd.DataFrame:
    """Table I as in the paper (Index x configuration), each cell "ours (paper)" as text; ours is the mean
    over model seeds, ± the standard deviation when there are several."""
    configs = list(dict.fromkeys(summary["config"]))
    rows = []
    for i, sub in summary.groupby("drive_index", sort=True):
        row: dict[str, Any] = {"Index": int(i)}
        for c in configs:
            r = sub[sub["config"] == c]
            if r.empty:
                row[c] = ""
                continue
            r = r.iloc[0]
            ours = _pct(r["mpg_gain_pct_mean"])
            if r["n_seeds"] > 1 and math.isfinite(r["mpg_gain_pct_std"]):
                ours += f" ± {r['mpg_gain_pct_std']:.2f}"
            paper = r["paper_mpg_gain_pct"]
            row[c] = ours + (f" ({_pct(paper)})" if math.isfinite(paper) else "")
        rows.append(row)
    return pd.DataFrame(rows)


def mpg_by_seed(runs: pd.DataFrame, av_every: int = 25, lane_changes: str = "none") -> pd.DataFrame:
    """MPG improvement (%) and collisions per drive (rows) and model seed (columns) for one configuration
    (default 4 % without lane changes), with the mean and standard deviation over seeds and the paper's value."""
    sel = runs[(runs["av_every"] == av_every) & (runs["lane_changes"] == lane_changes)]
    gain = sel.pivot_table(index="drive_index", columns="model_seed", values="mpg_gain_pct", aggfunc="first")
    coll = sel.pivot_table(index="drive_index", columns="model_seed", values="collisions", aggfunc="first")
    out = pd.DataFrame({"drive_index": gain.index.astype(int)})
    for s in gain.columns:
        out[f"mpg_gain_pct_seed{s}"] = gain[s].to_numpy()
    out["mpg_gain_pct_mean"] = gain.mean(axis=1).to_numpy()
    out["mpg_gain_pct_std"] = gain.std(axis=1).to_numpy() if gain.shape[1] > 1 else np.nan
    out["paper_mpg_gain_pct"] = [paper_value(int(i), av_every, None if lane_changes == "none" else lane_changes)
                                 for i in gain.index]
    for s in coll.columns:
        out[f"collisions_seed{s}"] = coll[s].to_numpy()
    return out


def planner_ablation(runs_with: pd.DataFrame, runs_without: pd.DataFrame, av_every: int = 25,
                     lane_changes: str = "none") -> pd.DataFrame:
    """MPG improvement with and without the speed planner per drive (mean over model seeds), at 4 % without
    lane changes by default, next to the paper's (it gives the ablation for drive 6 only)."""
    def mean_gain(runs):
        sel = runs[(runs["av_every"] == av_every) & (runs["lane_changes"] == lane_changes)]
        return sel.groupby("drive_index")["mpg_gain_pct"].agg(["mean", "count"])

    w, wo = mean_gain(runs_with), mean_gain(runs_without)
    idx = sorted(set(w.index) | set(wo.index))
    lc = None if lane_changes == "none" else lane_changes
    out = pd.DataFrame({
        "drive_index": idx,
        "mpg_gain_pct_with_planner": [w["mean"].get(i, np.nan) for i in idx],
        "mpg_gain_pct_without_planner": [wo["mean"].get(i, np.nan) for i in idx],
        "paper_with_planner": [paper_value(i, av_every, lc) for i in idx],
        "paper_without_planner": [PAPER_PLANNER_ABLATION["without_planner"]
                                  if (i == 6 and av_every == 25 and lc is None) else np.nan for i in idx],
        "n_seeds_with": [int(w["count"].get(i, 0)) for i in idx],
        "n_seeds_without": [int(wo["count"].get(i, 0)) for i in idx],
    })
    out.insert(3, "difference_pp", out["mpg_gain_pct_with_planner"] - out["mpg_gain_pct_without_planner"])
    return out


def planner_ablation_by_seed(runs_with: pd.DataFrame, runs_without: pd.DataFrame, av_every: int = 25,
                             lane_changes: str = "none") -> pd.DataFrame:
    """The planner ablation seed by seed: per (drive, model seed) the MPG gain with and without the planner
    (paper's definition; the same seed number is a different training run in each, started from the same
    random state), their difference, and over seeds the mean and std of each in rows with ``model_seed``
    "mean" and "std"."""
    def gains(runs):
        sel = runs[(runs["av_every"] == av_every) & (runs["lane_changes"] == lane_changes)]
        return sel.pivot_table(index="drive_index", columns="model_seed", values="mpg_gain_pct", aggfunc="first")

    w, wo = gains(runs_with), gains(runs_without)
    rows = []
    for i in sorted(set(w.index) | set(wo.index)):
        seeds = sorted(set(w.columns) | set(wo.columns))
        a = np.array([w.loc[i].get(s, np.nan) if i in w.index else np.nan for s in seeds], dtype=float)
        b = np.array([wo.loc[i].get(s, np.nan) if i in wo.index else np.nan for s in seeds], dtype=float)
        for s, x, y in zip(seeds, a, b, strict=True):
            rows.append(dict(drive_index=int(i), model_seed=str(s), with_planner_pct=x, without_planner_pct=y,
                             difference_pp=x - y))
        for name, f in (("mean", np.nanmean), ("std", lambda z: np.nanstd(z, ddof=1))):
            rows.append(dict(drive_index=int(i), model_seed=name, with_planner_pct=f(a), without_planner_pct=f(b),
                             difference_pp=f(a - b)))
    return pd.DataFrame(rows)
