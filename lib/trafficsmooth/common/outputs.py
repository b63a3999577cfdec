"""Writing outputs atomically, each with a record of what made it.

Every file is written to a temporary name in the same folder and renamed into place, so that an
interrupted run never leaves a half-written output. :func:`provenance` gathers what goes in the sidecar:
parameters, seed, git commit, package versions and the checksums of the data used.
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import platform
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Mapping
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import portable
from .cpu import SIMD_FLAG_PREFIXES, cpu_model
from .paths import DEFAULT_DATA_ROOT, REPO_ROOT

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

TRACKED_PACKAGES = ("numpy", "pandas", "torch", "stable_baselines3", "gymnasium", "matplotlib", "trafficsmooth")


def blocking_file(folder: str | os.PathLike) -> Path | None:
    """The file (anything but a folder) at ``folder`` or at one of its parents, which keeps ``folder`` from being
    created; None if there is none. Checks without creating anything."""
    folder = Path(folder)
    return next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()), None)


def make_folder(folder: str | os.PathLike, context: str = "cannot create the folder") -> Path:
    """Create ``folder`` and its parents (nothing if it exists). A file where a folder must be is a
    NotADirectoryError naming that file, after ``context`` (instead of "[Errno 17] File exists")."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise NotADirectoryError(f"{context}: {blocking_file(folder) or folder} is a file, not a folder") from None
    return folder


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it to ``path`` if the block succeeds. Temporary files
    of ``path`` left by a killed writer are removed first."""
    path = Path(path)
    make_folder(path.parent, f"cannot write {path}")
    for stale in path.parent.glob(f".{glob.escape(path.name)}.*.tmp{glob.escape(path.suffix)}"):
        stale.unlink(missing_ok=True)  # left by a writer killed before its rename
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o644)
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_text(path: str | os.PathLike, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def json_text(obj: Any) -> str:
    """``obj`` as the JSON text every record is written in (sorted keys, indented, arrays and paths as lists
    and strings)."""
    return json.dumps(obj, indent=2, sort_keys=True, default=_jsonable) + "\n"


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    return write_text(path, json_text(obj))


def write_json_if_changed(path: str | os.PathLike, obj: Any, ignore: tuple[str, ...] = ("provenance",)) -> bool:
    """Write ``obj`` as :func:`write_json` does unless ``path`` already holds the same document apart from the
    top-level keys ``ignore``; True if written. A file left alone keeps its bytes and time stamp, so make does
    not redo what depends on it, and records that name its checksum stay true."""
    path = Path(path)

    def canonical(doc: Any) -> str:  # strings, so that NaN equals NaN
        kept = {k: v for k, v in doc.items() if k not in ignore} if isinstance(doc, dict) else doc
        return json.dumps(kept, sort_keys=True, default=_jsonable)

    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        old = None
    if old is not None and canonical(old) == canonical(json.loads(json.dumps(obj, default=_jsonable))):
        return False
    write_json(path, obj)
    return True


def _jsonable(obj: Any) -> Any:
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "__dataclass_fields__"):
        from dataclasses import asdict

        return asdict(obj)
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


SOURCE_PATHS = ("lib", "notebooks", "scripts", "grids", "data", "environment.lock", "pyproject.toml", "Makefile",
                "notebooks.mk")
"""What a result is computed from: a change there (not in figures/ or models/, which the runs write) marks
the commit ``-dirty`` in the provenance."""
GENERATED_SOURCES = ("data/lane_change_calibrated.json",)
"""Files under :data:`SOURCE_PATHS` that a notebook writes (the calibrated lane-change coefficients): rewriting
them does not mark the commit dirty; every record names them by checksum instead
(:func:`trafficsmooth.notebook.records.input_checksums`)."""


def git_commit() -> str:
    """The repository's HEAD commit, with ``-dirty`` when a source file (:data:`SOURCE_PATHS`) differs from
    it; generated outputs (figures/, models/, :data:`GENERATED_SOURCES`) do not count. ``unknown`` outside git."""
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True,
                             check=True).stdout.strip()
        excluded = [f":(exclude){p}" for p in GENERATED_SOURCES]
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", *SOURCE_PATHS,
                                *excluded], cwd=REPO_ROOT, capture_output=True, text=True, check=True).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def package_versions() -> dict[str, str]:
    versions = {}
    for name in TRACKED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "absent"
    return versions


KERNEL_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS", "MKL_CBWR",
              "ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA", "NPY_DISABLE_CPU_FEATURES", "NUMBA_CPU_NAME",
              "NUMBA_CPU_FEATURES", "OPENBLAS_CORETYPE", "TRAFFICSMOOTH_FAST", "TRAFFICSMOOTH_PORTABLE")
"""Environment variables that choose thread counts or the kernels numpy, torch, MKL, OpenBLAS and numba run, and
the portable mode (:mod:`trafficsmooth.common.portable`) that sets them."""

def platform_info() -> dict[str, Any]:
    """The machine's part in a result: Python, the CPU (vendor, model, whether it has AVX2, FMA and AVX-512, its
    vector instruction sets), the SIMD levels numpy dispatches to, the BLAS behind numpy and torch (and torch's
    MKL and oneDNN versions), torch's CPU capability, threads and deterministic mode, the CPU and features numba
    compiles for and its threads, whether the run is portable (:func:`trafficsmooth.common.portable.record`),
    and the environment variables that choose kernels or threads (:data:`KERNEL_ENV`). Vectorised math differs in
    the last bits between kernels (e.g. AVX2 and AVX-512), which can flip a discrete count such as a throughput
    line crossing: outputs are bit-identical only where the kernels are the same. Never raises: what cannot be
    read is ``"unknown"``."""
    info: dict[str, Any] = {"python": platform.python_version(), "machine": platform.machine()}
    try:
        from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__, __cpu_features__

        info["numpy_simd"] = list(__cpu_baseline__) + [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    except ImportError:  # numpy's private module moved: record what is known
        info["numpy_simd"] = "unknown"
    info["cpu"] = cpu_model()
    info.update(_library_kernels())
    info["portable"] = _never_fails(portable.record)
    info["kernel_env"] = {k: os.environ[k] for k in KERNEL_ENV if k in os.environ}
    return info


def _never_fails(read: Any) -> Any:
    """``read()``, or ``"unknown"`` if it raises (a record must never stop a run)."""
    try:
        return read()
    except Exception:
        return "unknown"


def _library_kernels() -> dict[str, Any]:
    """numpy's BLAS; torch's and numba's kernel choices where this process loaded them ("not loaded" otherwise):
    a library this process never loaded ran none of its kernels."""
    import numpy as np

    out: dict[str, Any] = {}
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        out["numpy_blas"] = f"{blas.get('name')} {blas.get('version')}"
    except Exception:  # a numpy without (or with another layout of) its build record
        out["numpy_blas"] = "unknown"
    torch = sys.modules.get("torch")
    out.update(_torch_kernels(torch) if torch is not None else {"torch": "not loaded"})
    numba = sys.modules.get("numba")
    out.update(_numba_target(numba) if numba is not None else {"numba": "not loaded"})
    return out


def _torch_kernels(torch: Any) -> dict[str, Any]:
    """torch's BLAS, the MKL and oneDNN versions it was built with (from ``torch.__config__.show()``), its CPU
    capability (the ATen kernels it dispatches to), its intra- and inter-op threads and whether deterministic
    algorithms are on; "unknown" for what cannot be read."""
    config = _never_fails(torch.__config__.show)
    config = config if isinstance(config, str) else ""
    found = [part.split("=", 1)[1] for part in config.replace(",", " ").split() if part.startswith("BLAS_INFO=")]
    lines = [line.strip(" -") for line in config.splitlines()]
    mkl = [line for line in lines if "Math Kernel Library" in line]
    onednn = [line for line in lines if "MKL-DNN" in line or "oneDNN" in line]
    return {"torch_blas": found[0] if found else "unknown",
            "torch_mkl": mkl[0] if mkl else "unknown",
            "torch_onednn": onednn[0].split(" (Git Hash")[0] if onednn else "unknown",
            "torch_cpu_capability": _never_fails(torch.backends.cpu.get_cpu_capability),
            "torch_threads": _never_fails(torch.get_num_threads),
            "torch_interop_threads": _never_fails(torch.get_num_interop_threads),
            "torch_deterministic": _never_fails(torch.are_deterministic_algorithms_enabled)}


def _numba_target(numba: Any) -> dict[str, Any]:
    """The CPU numba compiles for (``NUMBA_CPU_NAME`` or the host's), the vector features of its target
    (``NUMBA_CPU_FEATURES`` as given, else the host's enabled ones: numba passes the host's features even with
    ``NUMBA_CPU_NAME`` set, unless that is ``generic``) and its thread count."""

    def target() -> dict[str, Any]:
        import llvmlite.binding as llvm

        features = numba.config.CPU_FEATURES
        if features is None:
            enabled = [f[1:] for f in llvm.get_host_cpu_features().flatten().split(",") if f.startswith("+")]
            features = "host: " + ",".join(sorted(f for f in enabled if f.startswith(SIMD_FLAG_PREFIXES)))
        return {"numba_cpu_name": numba.config.CPU_NAME or llvm.get_host_cpu_name(), "numba_cpu_features": features,
                "numba_threads": numba.config.NUMBA_NUM_THREADS}

    found = _never_fails(target)
    return found if isinstance(found, dict) else {"numba_cpu_name": "unknown"}


def portable_path(path: str | os.PathLike, data_root: str | os.PathLike | None = None) -> str:
    """``path`` relative to the repository (or as ``<data>/...`` under the I-24 data folder: ``data_root``,
    ``$I24_DATA`` or the default one) when inside it."""

    p = Path(path).resolve()
    roots = [(REPO_ROOT.resolve(), "")]
    data = [str(data_root)] if data_root is not None else []
    data += [os.environ["I24_DATA"]] if os.environ.get("I24_DATA") else []
    roots += [(Path(r).resolve(), "<data>/") for r in [*data, str(DEFAULT_DATA_ROOT)]]
    for root, prefix in roots:
        if p == root or root in p.parents:
            rel = p.relative_to(root).as_posix()
            return (prefix + rel) if rel != "." else (prefix.rstrip("/") or ".")
    return str(path)


def _portable(v: Any, data_root: str | os.PathLike | None = None) -> Any:
    if isinstance(v, Path) or (isinstance(v, str) and os.path.isabs(v)):
        return portable_path(v, data_root)
    if isinstance(v, dict):
        return {k: _portable(x, data_root) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_portable(x, data_root) for x in v]
    return v


def provenance(parameters: Mapping[str, Any], data_checksums: Mapping[str, str] | None = None,
               seed: int | None = None, data_root: str | os.PathLike | None = None) -> dict[str, Any]:
    """The record written next to an output: parameters, seed, data checksums, commit, versions, time. Paths
    in the parameters become relative to the repository or to the data folder (``data_root`` when given)."""
    return {
        "parameters": _portable(dict(parameters), data_root),
        "seed": seed,
        "data_sha256": dict(data_checksums or {}),
        "git_commit": git_commit(),
        "packages": package_versions(),
        "platform": platform_info(),
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }


_FIXED_METADATA = {"pdf": {"CreationDate": None, "ModDate": None}, "svg": {"Date": None}}
"""Metadata that would embed the time of writing, removed so that a rerun writes the same bytes."""
_EMBEDDED_FONTS: dict[RcKeyType, Any] = {"pdf.fonttype": 42, "ps.fonttype": 42}
"""TrueType fonts in PDF and PS (matplotlib's default, Type 3, is refused by IEEE's PDF checks); read at save
time, so set here rather than only in the style a figure was drawn in."""


def save_figure(fig, stem: str | os.PathLike, record: Mapping[str, Any] | None = None,
                formats: tuple[str, ...] = ("png", "pdf"), dpi: int = 200) -> list[Path]:
    """Save a matplotlib figure as ``stem.png`` and ``stem.pdf`` (atomically, fonts embedded as TrueType), and
    ``stem.json`` if ``record``."""
    import matplotlib as mpl

    stem = Path(stem)
    written = []
    for ext in formats:
        target = stem.with_suffix(f".{ext}")
        with atomic_path(target) as tmp, mpl.rc_context(_EMBEDDED_FONTS):
            fig.savefig(tmp, format=ext, dpi=dpi, bbox_inches="tight", metadata=_FIXED_METADATA.get(ext))
        written.append(target)
    if record is not None:
        written.append(write_json(stem.with_suffix(".json"), record))
    return written


def save_table(frame, stem: str | os.PathLike, record: Mapping[str, Any] | None = None,
               float_format: str = "%.4g") -> list[Path]:
    """Save a pandas DataFrame as ``stem.csv`` and ``stem.md`` (atomically), and ``stem.json`` if ``record``."""
    stem = Path(stem)
    csv, md = stem.with_suffix(".csv"), stem.with_suffix(".md")
    with atomic_path(csv) as tmp:
        frame.to_csv(tmp, index=False, float_format=float_format)
    write_text(md, frame.to_markdown(index=False) + "\n" if _has_tabulate() else _markdown(frame))
    out = [csv, md]
    if record is not None:
        out.append(write_json(stem.with_suffix(".json"), record))
    return out


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
    except ImportError:
        return False
    return True


def _markdown(frame) -> str:
    cols = [str(c) for c in frame.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in row) + " |")
    return "\n".join(lines) + "\n"
