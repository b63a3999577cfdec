"""Portable mode (issue 25): asked for by --portable or TRAFFICSMOOTH_PORTABLE, the command line restarts itself with
the pinned kernels, and a run that finds them missing stops with one error line."""

from __future__ import annotations

import os
import sys

import pytest

from trafficsmooth.common import portable
from trafficsmooth.common.portable import PORTABLE_ENV, PortableError


@pytest.fixture
def clean_env(monkeypatch):
    for name in (*PORTABLE_ENV, portable.PORTABLE_VAR):
        monkeypatch.delenv(name, raising=False)
    return monkeypatch


def test_portable_mode_is_asked_for_by_the_flag_or_the_environment(clean_env):
    assert not portable.requested(["--seed", "0"])
    assert portable.requested(["--seed", "0", "--portable"])
    assert not portable.requested(["--", "--portable"])  # after "--": an argument, not the flag
    clean_env.setenv(portable.PORTABLE_VAR, "0")
    assert not portable.requested()
    clean_env.setenv(portable.PORTABLE_VAR, "yes")
    assert portable.requested()


def test_missing_names_each_variable_with_its_value_there(clean_env):
    assert len(portable.missing()) == len(PORTABLE_ENV)
    for name, value in PORTABLE_ENV.items():
        clean_env.setenv(name, value)
    assert portable.missing() == []
    clean_env.setenv("MKL_CBWR", "AVX2")
    assert portable.missing() == ["MKL_CBWR=COMPATIBLE ('AVX2')"]
    assert portable.missing({})[0] == "ATEN_CPU_CAPABILITY=avx2 (unset)"


def test_the_command_line_restarts_itself_with_the_pinned_environment(clean_env):
    calls = []
    clean_env.setattr(os, "execve", lambda exe, argv, env: calls.append((exe, argv, env)))
    portable.reexec_if_requested(["--seed", "0"])  # not asked for: nothing
    assert calls == []
    portable.reexec_if_requested(["--portable"])
    (exe, argv, env), = calls
    assert exe == sys.executable and argv == [sys.executable, *sys.orig_argv[1:]]
    assert {k: env[k] for k in PORTABLE_ENV} == PORTABLE_ENV and env[portable.PORTABLE_VAR] == "1"
    for name, value in PORTABLE_ENV.items():  # already set: no restart (so no loop)
        clean_env.setenv(name, value)
    portable.reexec_if_requested(["--portable"])
    assert len(calls) == 1


def test_a_cpu_without_avx2_is_refused_before_any_restart(clean_env):
    from trafficsmooth.common import cpu

    clean_env.setattr(os, "execve", lambda *a: pytest.fail("restarted"))
    clean_env.setattr(cpu, "cpu_model", lambda: {"model": "Old CPU", "avx2": False, "fma": False})
    with pytest.raises(PortableError, match="needs a CPU with AVX2 and FMA; Old CPU lacks them"):
        portable.reexec_if_requested(["--portable"])


def test_a_portable_training_without_the_pinned_environment_is_one_error_line(clean_env, capsys, tmp_path):
    """In-process (no restart: the arguments are not the process's command line): exit 2, one line naming what is
    missing and how to set it; nothing is trained."""
    from trafficsmooth.__main__ import main as dispatcher
    from trafficsmooth.common import cli
    from trafficsmooth.rl.train import main

    clean_env.setattr(os, "execve", lambda *a: pytest.fail("restarted"))
    for run in (lambda a: cli.run(main, a), lambda a: dispatcher(["train", *a])):
        assert run(["--portable", "--iterations", "1", "--out", str(tmp_path / "run")]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: portable mode (--portable or TRAFFICSMOOTH_PORTABLE=1) needs, before Python "
                              "starts: ATEN_CPU_CAPABILITY=avx2 (unset)") and len(err.splitlines()) == 1
        assert "make train PORTABLE=1" in err
    assert not (tmp_path / "run").exists()


def test_a_portable_evaluation_without_the_pinned_environment_is_one_error_line(clean_env, capsys):
    from trafficsmooth.common import cli
    from trafficsmooth.evaluation.command import main

    clean_env.setattr(os, "execve", lambda *a: pytest.fail("restarted"))
    assert cli.run(main, ["--portable", "--eval-index", "6", "--controller", "fs", "--steps", "10"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: portable mode") and len(err.splitlines()) == 1


def _numpy_avx512_on() -> bool:
    from numpy._core._multiarray_umath import __cpu_features__

    return any(__cpu_features__.get(f) for f in PORTABLE_ENV["NPY_DISABLE_CPU_FEATURES"].split())


def test_libraries_loaded_before_the_environment_was_set_are_caught(clean_env, record_property):
    """The variables set now, after numba (and, in the full suite, torch) loaded: numba still compiles for the host,
    and check says so; it also names torch and numpy exactly when they chose kernels above AVX2, which depends on
    the host (AVX2 or AVX-512) and on whether an earlier test loaded torch. The host's choices are recorded."""
    import numba

    for name, value in PORTABLE_ENV.items():
        clean_env.setenv(name, value)
    if numba.config.CPU_NAME == PORTABLE_ENV["NUMBA_CPU_NAME"]:
        pytest.skip("this process was started portable")
    torch = sys.modules.get("torch")
    capability = torch.backends.cpu.get_cpu_capability() if torch is not None else "torch not loaded"
    from trafficsmooth.common.cpu import cpu_model

    record_property("host_cpu_avx512f", cpu_model().get("avx512f"))
    record_property("host_torch_capability", capability)
    record_property("host_numpy_avx512", _numpy_avx512_on())
    with pytest.raises(PortableError) as caught:
        portable.check()
    message = str(caught.value)
    assert message.startswith("portable mode: ")
    assert "numba compiles for the host CPU, not x86-64-v3" in message
    assert ("torch's CPU capability is" in message) == (torch is not None and capability != "AVX2"), (capability,
                                                                                                      message)
    assert ("numpy dispatches to" in message) == _numpy_avx512_on(), message
    with pytest.raises(PortableError, match="one thread; --torch-threads is 2"):
        clean_env.setattr(sys, "modules", {k: v for k, v in sys.modules.items() if k not in ("numba", "torch")})
        portable.check(torch_threads=2)


@pytest.mark.parametrize("capability", ["AVX2", "AVX512"])
def test_every_library_that_chose_its_kernels_for_the_host_is_named_on_either_host(clean_env, capability):
    """As on an AVX2 host (torch picks AVX2 by itself: only numba and numpy are named) and on an AVX-512 host (torch
    is named too), whatever this host is: torch and numba stand-ins in sys.modules, numpy's features as found."""
    from types import SimpleNamespace

    fake_torch = SimpleNamespace(backends=SimpleNamespace(cpu=SimpleNamespace(get_cpu_capability=lambda: capability)))
    fake_numba = SimpleNamespace(config=SimpleNamespace(CPU_NAME="", CPU_FEATURES=""))
    clean_env.setattr(sys, "modules", {**sys.modules, "torch": fake_torch, "numba": fake_numba})
    problems = portable.library_problems()
    assert any("numba compiles for the host CPU" in p for p in problems)
    assert any(p.startswith("torch's CPU capability is AVX512") for p in problems) == (capability == "AVX512")
    assert any(p.startswith("numpy dispatches to") for p in problems) == _numpy_avx512_on()
    fake_numba.config = SimpleNamespace(CPU_NAME=PORTABLE_ENV["NUMBA_CPU_NAME"],
                                        CPU_FEATURES=PORTABLE_ENV["NUMBA_CPU_FEATURES"])
    assert not any("numba" in p for p in portable.library_problems())


def test_a_session_runs_torch_deterministic_on_one_thread_and_restores_both(clean_env):
    import torch

    clean_env.setattr(portable, "check", lambda torch_threads=1: None)
    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    with portable.pinned(True):
        assert torch.get_num_threads() == 1 and torch.are_deterministic_algorithms_enabled()
        assert portable.record()["on"] is True
    assert (torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()) == (threads, deterministic)
    assert portable.record() == {"on": False, "env_complete": False}
    with portable.pinned(False):
        assert torch.are_deterministic_algorithms_enabled() == deterministic


@pytest.mark.slow
def test_the_environment_variable_alone_restarts_a_command_portable(clean_env, tmp_path):
    """TRAFFICSMOOTH_PORTABLE=1 and nothing else: the command restarts itself with every pinned value and runs."""
    import subprocess

    clean_env.setenv(portable.PORTABLE_VAR, "1")
    done = subprocess.run([sys.executable, "-m", "trafficsmooth.evaluate", "--eval-index", "6", "--controller", "fs",
                           "--json", "--steps", "300", "--vehicles", "30"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-1500:]
    assert '"system_mpg"' in done.stdout.splitlines()[-1]


def test_a_model_or_checkpoint_of_the_other_mode_neither_stands_for_nor_continues_this_run(clean_env, tmp_path):
    """A finished model made in portable mode is not "up to date" for a default run (and the reverse); a checkpoint
    of the other mode is not resumed. Records without the mode (every model before it) count as default mode."""
    import json
    from dataclasses import asdict

    from trafficsmooth.rl.sidecars import mode_differences
    from trafficsmooth.rl.train import OutputConflict, TrainSettings, _resumable_checkpoint

    assert mode_differences(None, portable=False) == [] and mode_differences("unknown", portable=False) == []
    assert mode_differences(True, portable=False) == ["portable mode (on there, off requested)"]
    assert mode_differences(False, portable=True) == ["portable mode (off there, on requested)"]
    assert mode_differences(None) == []  # this process is not portable: as a default run
    settings = TrainSettings(iterations=4)
    ckpt = tmp_path / "checkpoints" / "iter_00002.zip"
    ckpt.parent.mkdir(parents=True)
    ckpt.write_bytes(b"")
    meta = {"iteration": 2, "timesteps": 18000, "wall_s": 1.0, "parameters": asdict(settings)}
    ckpt.with_suffix(".json").write_text(json.dumps({**meta, "portable": True}))
    with pytest.raises(OutputConflict, match=r"settings differ: portable mode \(on there, off requested\)"):
        _resumable_checkpoint(settings, tmp_path, resume=True, overwrite=False)
    ckpt.with_suffix(".json").write_text(json.dumps(meta))  # written before the mode was recorded: default
    assert _resumable_checkpoint(settings, tmp_path, resume=True, overwrite=False)[1] == 2


def test_the_committed_default_model_is_still_up_to_date_for_a_default_run(clean_env):
    """Its sidecar predates the mode (no platform.portable): a default run takes it as it is, a portable one not."""
    from trafficsmooth.common.outputs import REPO_ROOT
    from trafficsmooth.rl.sidecars import model_differences, read_sidecar
    from trafficsmooth.rl.train import TrainSettings

    folder = REPO_ROOT / "models" / "planner_seed0"
    if not read_sidecar(folder / "model.zip"):
        pytest.skip("the committed default model is missing")
    settings = TrainSettings(**read_sidecar(folder / "model.zip")["parameters"])
    assert model_differences(settings, folder) == []
    clean_env.setenv(portable.PORTABLE_VAR, "1")
    assert model_differences(settings, folder) == ["portable mode (off there, on requested)"]
