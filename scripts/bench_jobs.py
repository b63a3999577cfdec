"""The evaluation engine's backends on the same jobs: a local process pool against Ray (issue 37).

    python scripts/bench_jobs.py [--workers 2] [--address host:port] [--drives 1 2] [--repeat 1]

Runs FS and PI at 4 % and 10 % on each drive (200 followers, whole drives) once with ``backend="process"`` and once
with ``backend="ray"`` (the cluster at ``--address`` or ``RAY_ADDRESS``, else a local Ray of ``--workers`` CPUs,
its start counted), checks that both give the same metrics, and prints the wall time of each, in seconds.
"""

from __future__ import annotations

import argparse
import json
import time

from trafficsmooth.data.drives import eval_drive
from trafficsmooth.evaluation.jobs import ControllerSpec, Job, run_jobs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--address", default=None, help="a Ray cluster (default RAY_ADDRESS, else a local Ray)")
    ap.add_argument("--drives", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    jobs = [Job(eval_drive(i), ControllerSpec(c), k) for i in args.drives for k in (25, 10) for c in ("fs", "pi")]
    print(f"{len(jobs)} jobs (drives {args.drives}, FS and PI at 4 % and 10 %, 200 followers), "
          f"{args.workers} workers", flush=True)
    rows = {}
    for _ in range(args.repeat):
        for backend in ("process", "ray"):
            t0 = time.perf_counter()
            results = run_jobs(jobs, args.workers, progress=False, backend=backend, address=args.address)
            print(f"{backend:8s} {time.perf_counter() - t0:7.1f} s", flush=True)
            rows[backend] = [json.dumps(r.metrics, sort_keys=True, default=str) for r in results]
    print("same metrics" if rows["process"] == rows["ray"] else "METRICS DIFFER between the backends")


if __name__ == "__main__":
    main()
