"""Issue 23: the policies trained with several AVs per platoon (multi-agent, parameter sharing;
:mod:`trafficsmooth.rl.multiagent`) beside the paper's single-agent policy, in Table I's layout and beyond.

Variants (:data:`VARIANTS`, the ``variant`` column), every one a trained policy with one run per model seed:

* ``single_agent`` - the paper's policy (one AV in front of 24 humans; ``models/planner_seed<N>``);
* ``multi_sub_platoon`` - the multi-agent policy whose energy term is its own sub-platoon's (the AV and the
  humans behind it up to the next AV; ``grids/multiagent.toml`` config ``sub_platoon``, the default scope);
* ``multi_whole_platoon`` - the same with the whole platoon's energy (config ``whole_platoon``);
* ``multi_long_horizon`` - the sub-platoon one trained on 300 s episodes instead of the paper's 50 s (config
  ``sub_platoon_long``);
* ``multi_chained`` - the sub-platoon one trained on 50 s episodes chained 6 per spawn (config
  ``sub_platoon_chained``, ``--ma-chained-episodes 6``), so that later episodes start inside the platoon's waves.

All are evaluated exactly alike (:class:`~trafficsmooth.studies.comparison.Comparison`): 200 vehicles, whole
drives, the paper's MPG definition, Table I's start state and lane-change seed. :data:`MULTIAGENT` gives Table I's
runs and table (columns :data:`TABLE_COLUMNS`) and Fig. 2's smoothing per AV; :func:`penetration_runs` the
penetrations no policy was trained on, and :func:`per_av_trend` whether the speed std falls from AV to AV.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from ..data.drives import eval_drive
from ..evaluation.jobs import Job
from .comparison import TABLE1_DRIVES, Comparison, Models, falls_every_step, per_av_mean
from .studies import penetration_av_every, study_runs

VARIANTS = {
    "single_agent": "single-agent (paper's)",
    "multi_sub_platoon": "multi-agent, own sub-platoon's energy",
    "multi_whole_platoon": "multi-agent, whole platoon's energy",
    "multi_long_horizon": "multi-agent, 300 s episodes",
    "multi_chained": "multi-agent, 6 episodes per spawn",
}
"""The variants, in display order, with their legend labels."""
MODEL_FOLDERS = {
    "single_agent": "planner_seed{seed}",
    "multi_sub_platoon": "multiagent/sub_platoon/seed{seed}",
    "multi_whole_platoon": "multiagent/whole_platoon/seed{seed}",
    "multi_long_horizon": "multiagent/sub_platoon_long/seed{seed}",
    "multi_chained": "multiagent/sub_platoon_chained/seed{seed}",
}
"""Each variant's model folder under models/ (``{seed}`` the model seed)."""
MULTIAGENT = Comparison(VARIANTS, tuple(VARIANTS), column="variant", desc="multi-agent comparison")
TABLE_COLUMNS = MULTIAGENT.table_columns
"""The columns of the table (issue 23): index, penetration_pct, lane_changes, variant, mean_pct, std_pct,
n_seeds, throughput_change_pct."""
UNTRAINED_PENETRATIONS_PCT = (1, 2, 7, 15, 20)
"""Penetrations (%) that neither the single-agent training (one AV in 25 vehicles, 4 %) nor the multi-agent one
(4 % and 10 %) saw."""


def penetration_runs(models: Models, penetrations: Sequence[float] = UNTRAINED_PENETRATIONS_PCT,
                     drives: Sequence[int] = TABLE1_DRIVES, n_vehicles: int = 200, n_steps: int | None = None,
                     data_root: str | None = None, workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """Every variant's every seed at each penetration (one AV every round(100 / p) followers, column
    ``target_pct``) on each evaluation drive, without lane changes; the variant in ``variant``."""
    specs = MULTIAGENT.specs(models)
    jobs = [Job(eval_drive(i), spec, penetration_av_every(p), n_vehicles, n_steps, data_root=data_root,
                tags=(("variant", name), ("index", i), ("target_pct", float(p))))
            for name, spec in specs for i in drives for p in penetrations]
    return study_runs(jobs, workers, progress, desc="penetrations")


def penetration_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (target penetration, variant): the MPG gain over drives and seeds (mean, and std over seeds of each
    seed's mean over the drives), seeds, the mean throughput change and collisions (sum), from
    :func:`penetration_runs`."""
    per_seed = runs.groupby(["target_pct", "variant", "model_seed"], sort=False).agg(
        gain=("mpg_gain_pct", "mean"), throughput=("throughput_change_pct", "mean"),
        collisions=("collisions", "sum"), penetration_pct=("penetration_pct", "first")).reset_index()
    out = per_seed.groupby(["target_pct", "variant"], sort=False).agg(
        penetration_pct=("penetration_pct", "first"), mean_pct=("gain", "mean"), std_pct=("gain", "std"),
        n_seeds=("gain", "count"), throughput_change_pct=("throughput", "mean"),
        collisions=("collisions", "sum")).reset_index()
    order = {name: i for i, name in enumerate(VARIANTS)}
    return (out.assign(_v=out["variant"].map(order)).sort_values(["target_pct", "_v"]).drop(columns="_v")
            .reset_index(drop=True))


def per_av_trend(smoothing: pd.DataFrame, metric: str = "speed_std_m_s") -> pd.DataFrame:
    """Per variant: of the steps AV j -> AV j + 1 (those with known values), how many do not rise in the seed-mean
    ``metric`` within the two AVs' seed std combined (:func:`~trafficsmooth.studies.comparison.falls_every_step`;
    no band for a variant of one seed, judged strictly), how many strictly do not rise, the first AV after which it
    rises, and the seed-mean ``metric`` of the first and last AV (``first_av_value``, ``last_av_value``; ``metric``
    names it); from :meth:`~trafficsmooth.studies.comparison.Comparison.per_av_smoothing` rows."""
    stats = per_av_mean(smoothing, "variant", metric)
    rows = []
    for name in [n for n in VARIANTS if n in set(stats["variant"])]:
        s = stats[stats["variant"] == name].sort_values("av_number")
        mean, std = s["mean"].to_numpy(), s["std"].to_numpy()
        ok_noise, steps = falls_every_step(mean, std)
        ok_strict, _ = falls_every_step(mean)
        rises = [int(a) for a, b, c in zip(s["av_number"].iloc[:-1], mean[:-1], mean[1:], strict=True)
                 if c > b]  # a comparison with NaN is False: a step with an unknown value is no rise
        rows.append({"variant": name, "n_runs": int(s["n_runs"].max()), "steps": steps,
                     "steps_not_rising_within_noise": ok_noise, "steps_not_rising": ok_strict,
                     "first_rise_after_av": rises[0] if rises else None, "metric": metric,
                     "first_av_value": float(mean[0]), "last_av_value": float(mean[-1])})
    out = pd.DataFrame(rows)
    return out.astype({"first_rise_after_av": "Int64"}) if len(out) else out
