"""The evaluation engine on Ray (issue 37): run_jobs with backend "ray" against a real cluster started by
``ray start --head`` on loopback gives the process pool's results, in the order of the jobs."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from trafficsmooth.data.drives import eval_drive
from trafficsmooth.evaluation.jobs import BACKEND_VAR, ControllerSpec, Job, run_jobs

JOBS = [Job(eval_drive(1), ControllerSpec("fs"), 10, 30, 400), Job(eval_drive(1), ControllerSpec("pi"), 10, 30, 400),
        Job(eval_drive(2), ControllerSpec("fs"), 5, 20, 400), Job(eval_drive(2), ControllerSpec("idm"), 5, 20, 400)]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rows(results) -> list[str]:
    return [json.dumps([r.job.controller.name, r.job.drive, r.drive, r.n_steps, r.metrics], sort_keys=True, default=str)
            for r in results]


def test_an_unknown_backend_is_one_clear_error(monkeypatch):
    monkeypatch.setenv(BACKEND_VAR, "cluster")
    with pytest.raises(ValueError, match=r"the jobs' backend must be one of \('process', 'ray'\)"):
        run_jobs(JOBS[:1], progress=False)


@pytest.mark.slow
def test_run_jobs_on_a_ray_cluster_on_loopback_gives_the_process_pools_results(tmp_path):
    pytest.importorskip("ray")
    ray_cli = shutil.which("ray", path=str(Path(sys.executable).parent)) or shutil.which("ray")
    if ray_cli is None:
        pytest.skip("Ray's command line is not installed (pip install -e .[sweep])")
    port = _free_port()
    env = {**os.environ, "RAY_memory_monitor_refresh_ms": "0", "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    env.pop("NPY_DISABLE_CPU_FEATURES", None)  # a cluster's own environment: run_jobs passes its workers the pin
    started = subprocess.run([ray_cli, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}",
                              "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats"],
                             env=env, capture_output=True, text=True, timeout=180)
    assert started.returncode == 0, started.stdout[-2000:] + started.stderr[-2000:]
    try:
        on_ray = run_jobs(JOBS, workers=2, progress=False, backend="ray", address=f"127.0.0.1:{port}")
    finally:
        subprocess.run([ray_cli, "stop", "--force"], env=env, capture_output=True, timeout=120)
    pool = run_jobs(JOBS, workers=2, progress=False, backend="process")
    assert [r.job for r in on_ray] == JOBS
    assert _rows(on_ray) == _rows(pool)


def test_a_clusters_workers_get_this_processs_kernel_settings(monkeypatch):
    """A cluster's workers start with their own environment: run_jobs passes them the kernel and thread settings
    (numpy's AVX2 pin above all: a worker without it moved the FollowerStopper's throughput on drive 6 at 4 % on an
    AVX-512 machine, -0.5184 % against -0.5244 %, in scripts/bench_jobs.py against a `ray start` cluster)."""
    import types

    seen = {}

    class Stop(Exception):
        pass

    def init(**kwargs):
        seen.update(kwargs)
        raise Stop

    fake = types.SimpleNamespace(is_initialized=lambda: False, init=init, shutdown=lambda: None)
    monkeypatch.setitem(sys.modules, "ray", fake)
    monkeypatch.setenv("NPY_DISABLE_CPU_FEATURES", "X86_V4 AVX512_ICL AVX512_SPR")
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    with pytest.raises(Stop):
        run_jobs(JOBS[:1], progress=False, backend="ray", address="127.0.0.1:1")
    assert seen["address"] == "127.0.0.1:1"
    env = seen["runtime_env"]["env_vars"]
    assert env["NPY_DISABLE_CPU_FEATURES"] == "X86_V4 AVX512_ICL AVX512_SPR" and env["OMP_NUM_THREADS"] == "1"
