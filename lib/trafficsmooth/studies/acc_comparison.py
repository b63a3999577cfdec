"""Issue 22: the policies that drive through adaptive cruise control (ACC) beside the ACC as sold, the
FollowerStopper and the acceleration policy, in Table I's layout.

Controllers (:data:`CONTROLLERS`, the ``controller`` column), each on every cell of Table I (6 drives x {10 %, 4 %}
x {without, with the paper's lane changes}, 200 vehicles, whole drives, the paper's MPG definition, the start
state and lane-change seed of Table I):

* ``rl_set_speed`` - the set-speed policy (``--action acc_set_speed_planner``: the set speed around the speed
  planner's target, 1.1 s gap setting), one run per model seed;
* ``rl_set_speed_tanh`` - the same with its Gaussian mean squashed into (-1, 1) (``--action-mean tanh``);
* ``rl_set_speed_wide`` - the tanh one with a set-speed span of 10 m/s (``--acc-set-speed-span 10``): the planner's
  target - 10 to + 10 m/s, where the others span +- 5 m/s;
* ``rl_set_speed_gap`` - its variant that chooses the gap setting too (``acc_set_speed_planner_gap``);
* ``rl_set_speed_own`` - the first set-speed policy, around the AV's own speed (``acc_set_speed``);
* ``acc_limit`` and ``acc_planner`` - the ACC alone at the 35 m/s set speed and at the planner's target (1.1 s);
* ``fs`` - the FollowerStopper (:mod:`trafficsmooth.controllers.classic`);
* ``rl_accel`` - the paper's acceleration policy.

:func:`acc_runs` runs them (:class:`trafficsmooth.studies.comparison.Comparison`), :func:`acc_table1` gives the table
of the issue (one row per cell and controller), :func:`acc_shares` the wrappers' shares (how often the failsafe
and the gap closing act), :func:`per_av_smoothing` Fig. 2's measure per AV on one cell,
:func:`set_speed_trace` what a set-speed policy commands against what its AV drives, and :func:`action_summary`
where a policy's mean action lies on training episodes (whether the action's range binds it).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import torch as th

from ..controllers.acc import TIME_GAP_SETTINGS, ACCController
from ..data.drives import eval_drive, load_drive
from ..evaluation.evaluate import simulate
from ..evaluation.jobs import ControllerSpec
from ..rl.acc_action import chooses_gap, gap_setting
from ..rl.env import TrafficSmoothingVecEnv
from ..rl.policy import BasePolicyController, PolicyController, load_ppo
from ..rl.train import TrainSettings
from ..sim.simulator import Platoon, Simulator
from .comparison import TABLE1_AV_EVERY, TABLE1_DRIVES, TABLE1_LANE_CHANGES, Comparison, Models

CONTROLLERS = {
    "rl_set_speed": "set-speed policy (around the planner's target)",
    "rl_set_speed_tanh": "set-speed policy, tanh mean",
    "rl_set_speed_wide": "set-speed policy, tanh mean, ±10 m/s",
    "rl_set_speed_gap": "set-speed + gap-setting policy",
    "rl_set_speed_own": "set-speed policy (around the AV's speed)",
    "acc_limit": "ACC alone, 35 m/s",
    "acc_planner": "ACC alone, planner's target",
    "fs": "FollowerStopper",
    "rl_accel": "acceleration policy (paper's)",
}
"""The controllers of the comparison, in display order, with their legend labels."""
RL_CONTROLLERS = ("rl_set_speed", "rl_set_speed_tanh", "rl_set_speed_wide", "rl_set_speed_gap", "rl_set_speed_own",
                  "rl_accel")
"""Those that are trained policies, one run per model seed."""
FIXED_SPECS = {
    "acc_limit": ControllerSpec("acc", options=(("set_speed", "limit"),)),
    "acc_planner": ControllerSpec("acc", options=(("set_speed", "planner"),)),
    "fs": ControllerSpec("fs"),
}
ACC = Comparison(CONTROLLERS, RL_CONTROLLERS, FIXED_SPECS, column="controller", desc="ACC comparison")
"""The comparison (:class:`~trafficsmooth.studies.comparison.Comparison`); the functions below are its methods."""
TABLE_COLUMNS = ACC.table_columns
"""The columns of :func:`acc_table1` (issue 22)."""


def controller_specs(models: Models, fixed: Sequence[str] = tuple(FIXED_SPECS)) -> list[tuple[str, ControllerSpec]]:
    """(controller name, spec) of every run's controller: :meth:`Comparison.specs`."""
    return ACC.specs(models, fixed)


def acc_runs(models: Models, drives: Sequence[int] = TABLE1_DRIVES, av_every: Sequence[int] = TABLE1_AV_EVERY,
             lane_changes: Sequence[str | None] = TABLE1_LANE_CHANGES, n_vehicles: int = 200,
             n_steps: int | None = None, data_root: str | None = None, workers: int = 1, progress: bool = True,
             fixed: Sequence[str] = tuple(FIXED_SPECS)) -> pd.DataFrame:
    """Every run of the comparison on Table I's cells (:meth:`Comparison.runs`; ``controller`` is the comparison's
    name, ``controller_kind`` the registered controller)."""
    return ACC.runs(models, drives, av_every, lane_changes, n_vehicles, n_steps, data_root, workers, progress, fixed)


def acc_table1(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per cell and controller, columns :data:`TABLE_COLUMNS` (:meth:`Comparison.table`)."""
    return ACC.table(runs)


def acc_shares(runs: pd.DataFrame) -> pd.DataFrame:
    """How often the failsafe and the gap closing act, collisions (:meth:`Comparison.shares`)."""
    return ACC.shares(runs)


def beats(table: pd.DataFrame, winner: str, loser: str, drives: Sequence[int] = (2, 3, 4, 5, 6),
          lane_changes: str = "none") -> pd.DataFrame:
    """``winner``'s mean gain minus ``loser``'s per cell (:meth:`Comparison.beats`)."""
    return ACC.beats(table, winner, loser, drives, lane_changes)


def dot_data(runs: pd.DataFrame) -> tuple[list[str], dict, dict]:
    """Cell labels, runs and means per controller for a dot plot (:meth:`Comparison.dot_data`)."""
    return ACC.dot_data(runs)


def per_av_smoothing(specs: Mapping[str, ControllerSpec], drive_index: int = 6, av_every: int = 25,
                     n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None,
                     workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """Fig. 2's smoothing per AV, one run per controller of ``specs`` (name -> spec)
    (:meth:`Comparison.per_av_smoothing`)."""
    return ACC.per_av_smoothing(list(specs.items()), drive_index, av_every, n_vehicles, n_steps, data_root,
                                workers, progress)


def set_speed_trace(model: str | os.PathLike, drive_index: int = 6, av_every: int = 25, av_number: int = 1,
                    n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None) -> pd.DataFrame:
    """What a set-speed policy (``model``, an ACC action type) commands against what its AV drives, on one cell
    without lane changes: per step (``t_s``), AV ``av_number``'s (1 = the first) set speed, its speed, the
    speed of the vehicle ahead, its gap setting (s), and the same for the ACC alone at the planner's target
    (``acc_*`` columns, same AV)."""
    drive = load_drive(eval_drive(drive_index), data_root)
    policy = PolicyController.load(Path(model), data_root=data_root)
    if policy.action_type == "accel":
        raise ValueError(f"{model}: set_speed_trace needs a set-speed policy; this one's action is 'accel'")
    columns: dict[str, list] = {}
    n_avs = len(range(0, n_vehicles, av_every))
    if not 1 <= av_number <= n_avs:
        raise ValueError(f"av_number must be in 1..{n_avs}, got {av_number}")
    j = av_number - 1

    def record(prefix: str):
        def hook(sim: Simulator, controller) -> None:
            v, v_lead, _, x = sim.av_view()
            if isinstance(controller, BasePolicyController):
                assert controller.acc is not None
                set_speed, time_gap = controller.acc.set_speed, controller.acc.time_gap
            else:  # the ACC alone: its set speed at the new time (the planner's target moves slowly)
                set_speed, time_gap = controller.set_speeds(sim, x), controller.time_gap
            if prefix == "":
                columns.setdefault("t_s", []).append(sim.k * sim.dt)
            for key, value in (("set_speed_m_s", set_speed), ("speed_m_s", v), ("leader_speed_m_s", v_lead),
                               ("time_gap_s", time_gap)):
                columns.setdefault(prefix + key, []).append(float(np.broadcast_to(value, v.shape)[j]))
        return hook

    platoon = Platoon.build(n_vehicles, av_every=av_every)
    simulate(drive, platoon, policy, n_steps=n_steps, on_step=record(""))
    simulate(drive, platoon, ACCController(set_speed="planner", data_root=data_root), n_steps=n_steps,
             on_step=record("acc_"))
    return pd.DataFrame(columns)


def action_summary(model: str | os.PathLike, episodes: int = 4, n_envs: int = 8, seed: int = 7,
                   data_root: str | None = None) -> dict[str, float]:
    """Where the mean action of a set-speed policy (``model``, an ACC action type) lies on fresh training episodes
    (its sidecar's settings, ``episodes`` episodes of ``n_envs`` platoons, chunks drawn with ``seed``, the policy's
    deterministic actions driving): ``decisions`` (observations seen), the shares (%) of decisions whose set-speed
    mean u is beyond [-1, 1] (``beyond_range_pct``: a linear mean the action's clip cuts), above 0.95 and below
    -0.95 (``near_top_pct``, ``near_bottom_pct``: at the span's ends, for a tanh mean too), the mean of u, and the
    mean set-speed offset from its base in m/s (``offset_m_s``: span x clip(u, -1, 1)); for a gap-choosing policy also
    the share of each gap setting (``gap_<s>s_pct``). A policy whose u sits at an end on most decisions is bound by
    its span."""
    settings = TrainSettings.of_model(model)
    if settings.action == "accel":
        raise ValueError(f"{model}: action_summary needs a set-speed policy; this one's action is 'accel'")
    if episodes < 1 or n_envs < 1:
        raise ValueError(f"episodes and n_envs must be integers >= 1, got {episodes} and {n_envs}")
    ppo = load_ppo(Path(model))
    env = TrafficSmoothingVecEnv(n_envs, settings.env_config(data_root), seed=seed)
    obs = np.asarray(env.reset())
    means = []
    for _ in range(episodes * settings.horizon):
        with th.no_grad():
            mean = ppo.policy._predict(th.as_tensor(obs), deterministic=True).numpy().reshape(n_envs, -1)
        means.append(mean)
        obs = np.asarray(env.step(mean)[0])
    u_all = np.concatenate(means)
    u = u_all[:, 0]
    out = {"decisions": float(len(u)), "beyond_range_pct": 100 * float(np.mean(np.abs(u) > 1.0)),
           "near_top_pct": 100 * float(np.mean(u > 0.95)), "near_bottom_pct": 100 * float(np.mean(u < -0.95)),
           "mean_u": float(u.mean()), "offset_m_s": settings.acc_set_speed_span * float(np.clip(u, -1, 1).mean()),
           "span_m_s": settings.acc_set_speed_span}
    if chooses_gap(settings.action):
        gaps = gap_setting(u_all[:, 1])
        for g in TIME_GAP_SETTINGS:
            out[f"gap_{g:g}s_pct"] = 100 * float(np.mean(gaps == g))
    return out
