"""Both engines' speed on the same run: vehicle-steps per second of the project's simulator and of SUMO.

One lane: 200 IDM followers behind evaluation drive 6 (the whole drive), in the project's simulator
(``trafficsmooth.evaluation.evaluate.simulate``, recorded and scored as every evaluation) and in SUMO
(``trafficsmooth.sumo.adapter.SumoSimulator`` through the same loop; state read back by subscriptions), each
in its own process, one after the other; SUMO's time also split into stepping, reading the state back and
sending the commands. Multi-lane: the 3-lane highway (70 followers per lane, all humans, 2000 steps).
The last lines read ``bench-sumo <engine> <vehicle-steps/s> <wall s>``.
"""

import time

from trafficsmooth.data.drives import eval_drive, load_drive
from trafficsmooth.sumo.highway import HighwayJob
from trafficsmooth.sumo.multilane import run_record
from trafficsmooth.sumo.runner import Job, run_sumo_jobs


def main() -> None:
    drive = load_drive(eval_drive(6))
    jobs = [Job(engine, drive, 200) for engine in ("project", "sumo")]
    results = {}
    for job in jobs:  # one at a time: neither engine's time includes the other's load
        (run,) = run_sumo_jobs([job], 1)
        steps = run.recorder.n - 1
        results[job.engine] = (steps * run.recorder.x.shape[1], run.wall["total"], run.wall)
    t0 = time.perf_counter()
    rec = run_record(HighwayJob(drive, n_per_lane=70, n_steps=2000))
    wall = time.perf_counter() - t0
    results["sumo-3-lanes"] = (2000 * rec.x.shape[1], rec.wall["total"], rec.wall)
    print(f"drive 6, {drive.n_steps - 1} steps; 3 lanes: 2000 steps, 213 vehicles (wall with process start "
          f"{wall:.1f} s)")
    for engine, (vehicle_steps, total, parts) in results.items():
        split = ", ".join(f"{k} {v:.2f} s" for k, v in parts.items() if k not in ("total", "start"))
        print(f"{engine}: {vehicle_steps / total:,.0f} vehicle-steps/s ({total:.2f} s; {split or 'one loop'})")
    for engine, (vehicle_steps, total, _) in results.items():
        print(f"bench-sumo {engine} {vehicle_steps / total:.0f} {total:.3f}")


if __name__ == "__main__":
    main()
