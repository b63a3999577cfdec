"""Stress tests of the simulator and its failsafes behind random (fuzzed) trajectory leaders.

A random leader profile (:func:`random_leader`) chains segments of constant acceleration in
[:data:`MIN_LEADER_ACCEL`, :data:`MAX_LEADER_ACCEL`] m/s^2, flat lines and full stops, with speeds kept in
[0, :data:`MAX_LEADER_SPEED`] m/s, and optional one-sample sensor spikes; its positions integrate its speeds
(it never moves backwards). :func:`run_batch` drives many such leaders at once through one batched
:class:`~trafficsmooth.sim.simulator.Simulator`, AVs commanded by random actions, and checks, at every step:

* no space gap below 0 (a collision) — the bound keeps every gap >= ``HARD_MIN_GAP``;
* no speed below 0, no AV above ``AV_MAX_SPEED``, no human above max(v0, the leaders' 40 m/s cap);
* no follower braking harder than :data:`FOLLOWER_DECEL_LIMIT` unless the vehicle ahead of it braked
  harder at that step or the one before (a sensor spike of the leader can demand any deceleration), or it
  is an AV brought down to its speed cap (an AV spawned at a leader's speed above ``AV_MAX_SPEED`` is
  capped in its first step). This check applies to runs without lane changes: after a cut-in at the
  model's 0.5 s headway the IDM alone brakes far harder (its (s*/s)^2 term is unbounded; the safe-speed
  bound still rules out collisions), so with lane changes the hardest braking is reported, not checked;
* finite state everywhere.

``python -m trafficsmooth.stress --profiles 10000`` runs them in batches and ends with the line
``stress <profiles> <collisions> <min gap m> <min follower accel m/s2>`` (``make stress``).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from ..common import cli
from .idm import IDM_SETS, idm_params
from .lanes import LaneChanger
from .safety import AV_MAX_ACCEL, AV_MAX_DECEL, AV_MAX_SPEED
from .simulator import AV, EMPTY, HUMAN, VEHICLE_LENGTH, LeaderSchedule, Platoon, Simulator

DT = 0.1
MAX_LEADER_SPEED = 40.0
MIN_LEADER_ACCEL = -9.0
MAX_LEADER_ACCEL = 4.0
FOLLOWER_DECEL_LIMIT = -9.0
"""Hardest braking (m/s^2) a follower may need when the vehicle ahead brakes no harder than this."""
TOLERANCE = 1e-9


def random_leader(rng: np.random.Generator, n_steps: int, spikes: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Speeds (m/s) and positions (m) of a random leader, each (n_steps + 1,), position 0 at the start."""
    v = np.empty(n_steps + 1)
    v[0] = rng.uniform(0.0, MAX_LEADER_SPEED)
    k = 0
    while k < n_steps:
        length = int(rng.integers(1, 600))
        kind = rng.choice(["ramp", "flat", "stop"], p=[0.6, 0.25, 0.15])
        a = rng.uniform(MIN_LEADER_ACCEL, MAX_LEADER_ACCEL) if kind == "ramp" else 0.0
        if kind == "stop":
            a = rng.uniform(MIN_LEADER_ACCEL, -1.0)
        for _ in range(min(length, n_steps - k)):
            v[k + 1] = min(max(v[k] + a * DT, 0.0), MAX_LEADER_SPEED)
            k += 1
    if spikes and n_steps > 2:
        idx = rng.integers(1, n_steps, size=int(rng.integers(0, 1 + n_steps // 500)))
        v[idx] = np.clip(v[idx] + rng.uniform(-8.0, 8.0, size=idx.size), 0.0, MAX_LEADER_SPEED)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)])
    return v, x


@dataclass
class BatchResult:
    """Counts and extremes over the profiles run. ``min_follower_accel`` (m/s^2) is the hardest braking of a
    follower beyond that of the vehicle ahead of it (at that step or the one before), AVs brought to their
    speed cap left out, over the runs without lane changes; ``min_follower_accel_lc`` the same with them.
    Either stays +inf where no such braking happened (or no such run: ``profiles_lc`` of the profiles had lane
    changes); :func:`report_lines` says so instead of printing it."""

    profiles: int
    collisions: int = 0
    min_gap_m: float = np.inf
    min_follower_accel: float = np.inf
    min_follower_accel_lc: float = np.inf
    decel_violations: int = 0
    speed_violations: int = 0
    non_finite: int = 0
    profiles_lc: int = 0

    def merge(self, other: BatchResult) -> BatchResult:
        return BatchResult(self.profiles + other.profiles, self.collisions + other.collisions,
                           min(self.min_gap_m, other.min_gap_m),
                           min(self.min_follower_accel, other.min_follower_accel),
                           min(self.min_follower_accel_lc, other.min_follower_accel_lc),
                           self.decel_violations + other.decel_violations,
                           self.speed_violations + other.speed_violations, self.non_finite + other.non_finite,
                           self.profiles_lc + other.profiles_lc)


def run_batch(rng: np.random.Generator, n_envs: int, n_steps: int, n_followers: int, av_every: int | None,
              idm: str, spawn: str = "authors", spikes: bool = True, lane_changes: str | None = None) -> BatchResult:
    """``n_envs`` random leaders of ``n_steps`` steps, each with ``n_followers`` followers (an AV every
    ``av_every``, random actions), stepped together, with the cut-in / cut-out model ``lane_changes``
    ("paper", "calibrated") or none; returns the checks' counts and extremes."""
    profiles = [random_leader(rng, n_steps, spikes) for _ in range(n_envs)]
    v_lead = np.stack([p[0] for p in profiles])
    x_lead = np.stack([p[1] for p in profiles])
    accel = np.zeros_like(v_lead)
    accel[:, :-1] = np.diff(v_lead, axis=1) / DT
    platoon = Platoon.build(n_followers, av_every=av_every)
    p = idm_params(idm)
    if spawn == "equilibrium" and (v_lead[:, 0] >= p.v0).any():
        spawn = "authors"
    capacity = None if lane_changes is None else 2 * (n_followers + 1) + 10
    sim = Simulator(platoon, LeaderSchedule(x_lead, v_lead, accel), idm=p, spawn=spawn, capacity=capacity)
    changer = None
    if lane_changes is not None:
        changer = LaneChanger.for_simulator(sim, lane_changes, rng)
    human_cap = max(p.v0, MAX_LEADER_SPEED) + TOLERANCE
    res = BatchResult(n_envs, profiles_lc=n_envs if lane_changes is not None else 0)
    for _ in range(n_steps):
        cmd = rng.uniform(AV_MAX_DECEL, AV_MAX_ACCEL, size=sim.n_avs) if sim.n_avs else None
        kind = sim.state.kind[:, 1:]
        capped = (kind == AV) & (sim.state.v[:, 1:] > AV_MAX_SPEED)
        a_before = sim.state.a[:, :-1].copy()
        sim.step(cmd)
        s = sim.state
        alive = kind != EMPTY
        gap = (s.x[:, :-1] - s.x[:, 1:] - VEHICLE_LENGTH)[alive]
        vf, af = s.v[:, 1:], s.a[:, 1:]
        res.non_finite += int((~np.isfinite(s.x) | ~np.isfinite(s.v) | ~np.isfinite(s.a)).sum())
        if gap.size:
            res.collisions += int((gap <= 0.0).sum())
            res.min_gap_m = min(res.min_gap_m, float(gap.min()))
        ahead = np.minimum(s.a[:, :-1], a_before)
        own = alive & ~capped & (af < ahead - TOLERANCE)  # braking harder than the vehicle ahead
        if own.any():
            low = float(af[own].min())
            if changer is None:
                res.min_follower_accel = min(res.min_follower_accel, low)
            else:
                res.min_follower_accel_lc = min(res.min_follower_accel_lc, low)
        if changer is None:
            hard = alive & (af < FOLLOWER_DECEL_LIMIT - TOLERANCE) & (af < ahead - TOLERANCE) & ~capped
            res.decel_violations += int(hard.sum())
        over = np.where(kind == AV, vf > AV_MAX_SPEED + TOLERANCE, (kind == HUMAN) & (vf > human_cap))
        res.speed_violations += int((alive & (vf < 0.0)).sum() + (alive & over).sum())
        if changer is not None:
            changer.apply(sim)
    return res


def stress(n_profiles: int, seed: int = 0, batch: int = 500, progress: bool = True) -> BatchResult:
    """``n_profiles`` random scenarios in batches: lengths from 1 step to 1 hour, 1-40 followers, any IDM set,
    penetrations from none to all AVs, both spawn rules, lane changes on and off."""
    rng = np.random.default_rng(seed)
    total: BatchResult | None = None
    lengths = np.array([1, 2, 10, 100, 600, 3000, 36000])
    weights = np.array([0.05, 0.05, 0.15, 0.3, 0.3, 0.149, 0.001])
    bar = tqdm(total=n_profiles, desc="stress profiles", unit="profile", disable=not progress)
    done = 0
    while done < n_profiles:
        n_steps = int(rng.choice(lengths, p=weights / weights.sum()))
        n_envs = min(batch if n_steps < 36000 else 4, n_profiles - done)
        n_followers = int(rng.integers(1, 41))
        av_every = [None, 1, 2, 5, 10, 25][int(rng.integers(0, 6))]
        idm = list(IDM_SETS)[int(rng.integers(0, len(IDM_SETS)))]
        spawn = ["authors", "equilibrium"][int(rng.integers(0, 2))]
        lanes = [None, "paper"][int(rng.integers(0, 2))] if n_steps < 36000 else None
        r = run_batch(rng, n_envs, n_steps, n_followers, av_every, idm, spawn, lane_changes=lanes)
        total = r if total is None else total.merge(r)
        done += n_envs
        bar.update(n_envs)
    bar.close()
    assert total is not None
    return total


def _braking(value: float, runs: int, kind: str, digits: int = 2) -> str:
    """The hardest follower braking ``value`` (m/s^2) of the ``runs`` profiles of ``kind``, or why there is none."""
    if np.isfinite(value):
        return f"{value:.{digits}f} m/s2"
    if runs == 0:
        return f"none (no profile ran {kind})"
    return "none (no follower braked harder than the vehicle ahead of it)"


def report_lines(r: BatchResult) -> list[str]:
    """What ``python -m trafficsmooth.stress`` prints: the checks, the hardest braking with and without lane
    changes (finite, or why there is none), and last ``stress <profiles> <collisions> <min gap m> <min follower
    accel m/s2>``, the last field ``nan`` when a line above says why there is none."""
    lines = [f"decel violations {r.decel_violations}, speed violations {r.speed_violations}, non-finite values "
             f"{r.non_finite}; hardest follower braking with lane changes "
             f"{_braking(r.min_follower_accel_lc, r.profiles_lc, 'with lane changes', 1)} (reported, not checked)"]
    last = f"{r.min_follower_accel:.2f}"
    if not np.isfinite(r.min_follower_accel):
        last = "nan"
        lines.append("hardest follower braking without lane changes (the last field): "
                     + _braking(r.min_follower_accel, r.profiles - r.profiles_lc, "without lane changes"))
    return [*lines, f"stress {r.profiles} {r.collisions} {r.min_gap_m:.3f} {last}"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=cli.prog_name("trafficsmooth.stress"), description=__doc__.splitlines()[0])
    cli.add_debug_flag(ap)
    ap.add_argument("--profiles", type=cli.int_arg(1), default=10_000, help="random leader profiles (default 10,000)")
    ap.add_argument("--seed", type=cli.int_arg(0), default=0, help="seed of the profiles (>= 0)")
    args = ap.parse_args(argv)
    r = stress(args.profiles, args.seed)
    print("\n".join(report_lines(r)))
    return 0 if (r.collisions == r.decel_violations == r.speed_violations == r.non_finite == 0) else 1


if __name__ == "__main__":
    sys.exit(cli.run(main))
