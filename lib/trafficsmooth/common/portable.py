"""Portable mode: the same kernels, so the same bits, on every x86-64 CPU with AVX2 and FMA.

numpy, torch, MKL, oneDNN, OpenBLAS and numba each choose their kernels at run time from the CPU they find, and
kernels of different instruction sets (AVX2, AVX-512) round differently in the last bits, which a training
amplifies. Portable mode (``--portable`` of ``python -m trafficsmooth.train``, or ``TRAFFICSMOOTH_PORTABLE=1``)
pins every such choice to the AVX2 level (:data:`PORTABLE_ENV`), runs on one thread and turns on torch's
deterministic algorithms. Those libraries read their settings when they load, before any of this package's code
runs, so the command line restarts itself with them set (:func:`reexec_if_requested`), and a run asked to be
portable that finds one missing stops (:func:`check`: :class:`PortableError`, an ``error:`` line, exit 2).

What each setting does (found with ``scripts/kernel_probe.py``; the README's "Reproducing a model" says what was
measured where):

- ``ATEN_CPU_CAPABILITY=avx2``: torch's own vectorised kernels (tanh, the distributions' arithmetic) are its
  AVX2 ones, also on a CPU with AVX-512 (where torch would pick ``AVX512``).
- ``MKL_CBWR=COMPATIBLE``: MKL, torch's BLAS (the networks' matrix products), runs the one code branch Intel
  documents to give the same results on Intel and non-Intel CPUs; ``MKL_CBWR=AVX2`` falls back to MKL's
  automatic dispatch on non-Intel CPUs.
- ``ONEDNN_MAX_CPU_ISA=AVX2``: oneDNN (torch's mkldnn) uses no AVX-512 kernel.
- ``NPY_DISABLE_CPU_FEATURES``: numpy's run-time dispatch stops at ``X86_V3`` (AVX2, FMA3), the AVX-512 targets
  (``X86_V4``, ``AVX512_ICL``, ``AVX512_SPR``, with their SVML ``pow``, ``exp``...) switched off.
- ``OPENBLAS_CORETYPE=Haswell``: numpy's OpenBLAS uses its Haswell (AVX2) kernels, not its SkylakeX ones.
- ``NUMBA_CPU_NAME=x86-64-v3`` and ``NUMBA_CPU_FEATURES``: the training kernel (:mod:`trafficsmooth.rl.fast`) is
  compiled for the x86-64-v3 level (AVX2, FMA, BMI2...). The features must be given too: with the CPU name alone
  numba still passes the host's features (AVX-512 included) to LLVM. numba's on-disk cache keys each compiled
  kernel by its target (CPU name and features), so the portable and the native builds live side by side in the
  same cache.
- one thread everywhere (``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``,
  ``NUMBA_NUM_THREADS``; the training's ``torch_threads`` must be 1).

This module imports none of those libraries: it only reads the environment and, once they are loaded, asks them
what they chose.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator, Sequence
from typing import Any

PORTABLE_VAR = "TRAFFICSMOOTH_PORTABLE"
"""Set to 1 (true, yes, on) to ask for portable mode without the ``--portable`` flag."""
PORTABLE_FLAG = "--portable"

X86_64_V3_FEATURES = ("+64bit,+avx,+avx2,+bmi,+bmi2,+cmov,+crc32,+cx16,+cx8,+f16c,+fma,+fxsr,+lzcnt,+mmx,+movbe,"
                      "+popcnt,+sahf,+sse,+sse2,+sse3,+sse4.1,+sse4.2,+ssse3,+xsave")
"""LLVM's features of the x86-64-v3 level, written out (an empty ``NUMBA_CPU_FEATURES`` would do the same for
numba, but an empty variable is easily lost on the way)."""

PORTABLE_ENV: dict[str, str] = {
    "ATEN_CPU_CAPABILITY": "avx2",
    "MKL_CBWR": "COMPATIBLE",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Haswell",
    "NUMBA_CPU_NAME": "x86-64-v3",
    "NUMBA_CPU_FEATURES": X86_64_V3_FEATURES,
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}
"""The environment of a portable run: each variable must hold exactly this value when Python starts."""

TORCH_CAPABILITY = "AVX2"
"""What ``torch.backends.cpu.get_cpu_capability()`` must say in a portable run."""

_active = False
"""Whether :func:`session` is running (a portable run inside this process)."""


class PortableError(ValueError):
    """A run asked to be portable whose environment or libraries are not pinned (a ValueError: the command line
    prints it as one ``error:`` line and exits with status 2)."""


def _truthy(text: str | None) -> bool:
    return (text or "").strip().lower() in ("1", "true", "yes", "on")


def requested(args: Sequence[str] = ()) -> bool:
    """Whether portable mode is asked for: ``--portable`` among ``args`` (before a ``--``) or
    ``TRAFFICSMOOTH_PORTABLE`` set to 1, true, yes or on."""
    options = list(args)[:list(args).index("--")] if "--" in args else list(args)
    return PORTABLE_FLAG in options or _truthy(os.environ.get(PORTABLE_VAR))


def missing(environ: dict[str, str] | None = None) -> list[str]:
    """The variables of :data:`PORTABLE_ENV` that ``environ`` (default ``os.environ``) lacks or holds another value
    of, each as ``NAME=wanted (value there)``."""
    env = os.environ if environ is None else environ
    return [f"{k}={v} ({'unset' if k not in env else repr(env[k])})" for k, v in PORTABLE_ENV.items()
            if env.get(k) != v]


def cpu_problem() -> str | None:
    """Why this CPU cannot run the portable kernels (no x86-64, no AVX2 or FMA), or None."""
    import platform

    from . import cpu as cpu_info

    if platform.machine().lower() not in ("x86_64", "amd64"):
        return f"portable mode pins x86-64 kernels (AVX2); this machine is {platform.machine() or 'unknown'}"
    cpu = cpu_info.cpu_model()
    if cpu.get("avx2") is False or cpu.get("fma") is False:
        return f"portable mode needs a CPU with AVX2 and FMA; {cpu.get('model', 'this CPU')} lacks them"
    return None


def reexec_if_requested(args: Sequence[str]) -> None:
    """Restart this process's command with :data:`PORTABLE_ENV` (and ``TRAFFICSMOOTH_PORTABLE=1``) set if
    portable mode is ``requested(args)`` and a variable is missing; return otherwise. Call it only where ``args``
    are this process's own command line (``sys.orig_argv`` is what runs again). A CPU that cannot run the
    portable kernels raises :class:`PortableError` instead."""
    if not requested(args) or not missing():
        return
    problem = cpu_problem()
    if problem:
        raise PortableError(problem)
    env = {**os.environ, **PORTABLE_ENV, PORTABLE_VAR: "1"}
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], env)


def check(torch_threads: int = 1) -> None:
    """Raise :class:`PortableError` unless this process runs portable kernels: every :data:`PORTABLE_ENV` value set
    (they must have been there when the libraries loaded), an AVX2 x86-64 CPU, ``torch_threads`` 1, and the
    libraries already loaded reporting the pinned choice (torch's CPU capability, numba's target, numpy's
    disabled AVX-512 targets)."""
    problems = missing()
    if problems:
        raise PortableError(f"portable mode ({PORTABLE_FLAG} or {PORTABLE_VAR}=1) needs, before Python starts: "
                            + ", ".join(problems) + f"; run the command line with {PORTABLE_FLAG} (it sets them "
                            "and restarts itself) or `make train PORTABLE=1`")
    problem = cpu_problem()
    if problem:
        raise PortableError(problem)
    if torch_threads != 1:
        raise PortableError(f"portable mode runs torch on one thread; --torch-threads is {torch_threads}")
    problems = library_problems()
    if problems:
        raise PortableError("portable mode: " + "; ".join(problems))


def library_problems() -> list[str]:
    """What the libraries already loaded in this process chose that portable mode does not allow, one line each (an
    empty list where every loaded one reports the pinned choice): torch's CPU capability, numba's target, numpy's
    AVX-512 targets. Each is checked on its own, so a process that loaded several too early hears of all of them;
    which appear depends on the host (torch picks ``AVX2`` by itself on a CPU without AVX-512)."""
    problems = []
    torch = sys.modules.get("torch")
    if torch is not None and torch.backends.cpu.get_cpu_capability() != TORCH_CAPABILITY:
        problems.append(f"torch's CPU capability is {torch.backends.cpu.get_cpu_capability()}, not "
                        f"{TORCH_CAPABILITY} (ATEN_CPU_CAPABILITY was set after torch loaded?)")
    numba = sys.modules.get("numba")
    if numba is not None and (numba.config.CPU_NAME, numba.config.CPU_FEATURES) != (
            PORTABLE_ENV["NUMBA_CPU_NAME"], PORTABLE_ENV["NUMBA_CPU_FEATURES"]):
        problems.append(f"numba compiles for {numba.config.CPU_NAME or 'the host CPU'}, not "
                        f"{PORTABLE_ENV['NUMBA_CPU_NAME']} (NUMBA_CPU_NAME was set after numba loaded?)")
    try:
        from numpy._core._multiarray_umath import __cpu_features__
    except ImportError:  # pragma: no cover - numpy's private module moved: the environment check stands
        return problems
    on = [f for f in PORTABLE_ENV["NPY_DISABLE_CPU_FEATURES"].split() if __cpu_features__.get(f)]
    if on:
        problems.append(f"numpy dispatches to {', '.join(on)} (NPY_DISABLE_CPU_FEATURES was set after numpy "
                        "loaded?)")
    return problems


@contextlib.contextmanager
def session(torch_threads: int = 1) -> Iterator[None]:
    """A portable run: :func:`check`, then torch on one thread with deterministic algorithms (both restored
    afterwards); :func:`record` says ``on`` meanwhile."""
    global _active
    check(torch_threads)
    import torch

    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    _active, was_active = True, _active
    try:
        yield
    finally:
        _active = was_active
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)


def pinned(enabled: bool, torch_threads: int = 1) -> contextlib.AbstractContextManager:
    """:func:`session` if ``enabled`` (its :func:`check` done at once, before the caller starts any work), else a
    context that changes nothing."""
    if not enabled:
        return contextlib.nullcontext()
    check(torch_threads)
    return session(torch_threads)


def record() -> dict[str, Any]:
    """The sidecar's ``platform.portable``: whether this run is portable (``on``) and whether the environment holds
    every pinned value (``env_complete``; the values themselves are in ``platform.kernel_env``)."""
    return {"on": _active or requested(), "env_complete": not missing()}
