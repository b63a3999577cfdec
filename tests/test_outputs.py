"""Outputs: figures written twice are the same bytes (no embedded dates); writes are atomic."""

import hashlib
import json
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pytest

from trafficsmooth.common.outputs import save_figure, save_table


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_figure_written_twice_is_byte_identical(tmp_path):
    digests = []
    for i in range(2):
        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, 1])
        ax.set_xlabel("Time (s)")
        save_figure(fig, tmp_path / f"f{i}")
        plt.close(fig)
        digests.append({ext: _digest(tmp_path / f"f{i}.{ext}") for ext in ("png", "pdf")})
        time.sleep(1.1)  # a PDF CreationDate has one-second resolution
    assert digests[0] == digests[1]


def test_a_figure_saved_outside_any_style_embeds_truetype_fonts(tmp_path):
    """matplotlib's default PDF font type (3) is read when saving; save_figure sets 42 whatever the caller's
    rcParams."""
    import matplotlib as mpl

    with mpl.rc_context({"pdf.fonttype": 3}):  # matplotlib's default, whatever a matplotlibrc says
        fig, ax = plt.subplots()
        ax.set_title("Speed (m/s)")
        save_figure(fig, tmp_path / "f")
        plt.close(fig)
        assert plt.rcParams["pdf.fonttype"] == 3  # restored after the save
    pdf = (tmp_path / "f.pdf").read_bytes()
    assert b"/Subtype /Type3" not in pdf and b"/FontFile2" in pdf


def test_a_failed_write_leaves_nothing(tmp_path):
    class Broken:
        def to_csv(self, *args, **kwargs):
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        save_table(Broken(), tmp_path / "t")
    assert list(tmp_path.iterdir()) == []


def test_a_stale_temporary_file_of_a_killed_writer_is_removed(tmp_path):
    from trafficsmooth.common.outputs import write_text

    stale = tmp_path / ".t.csv.abc123.tmp.csv"
    stale.write_text("half")
    other = tmp_path / ".u.csv.abc123.tmp.csv"
    other.write_text("another target's")
    write_text(tmp_path / "t.csv", "whole\n")
    assert not stale.exists() and other.exists() and (tmp_path / "t.csv").read_text() == "whole\n"


def _complete(path) -> bool:
    """Whether an output file is whole: parseable JSON / CSV, PNG ending in IEND, PDF ending in %%EOF."""
    import json

    import pandas as pd

    data = path.read_bytes()
    if path.suffix == ".json":
        json.loads(data)
    elif path.suffix == ".csv":
        pd.read_csv(path)
    elif path.suffix == ".png":
        return data.startswith(b"\x89PNG") and data[-12:].find(b"IEND") >= 0
    elif path.suffix == ".pdf":
        return data.rstrip().endswith(b"%%EOF")
    return len(data) > 0


@pytest.mark.slow
@pytest.mark.parametrize("kill_after_s", [6.0, 11.0])
def test_a_notebook_run_killed_anywhere_leaves_whole_files_and_a_rerun_completes(tmp_path, kill_after_s):
    """SIGKILL a smoke run of a notebook (its papermill and kernel), then run it again: every file present
    after the kill is whole, and after the rerun every output is there, whole, with no temporary file."""
    import os
    import signal
    import subprocess
    import sys

    from trafficsmooth.common.paths import REPO_ROOT

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "papermill", "--cwd", str(REPO_ROOT / "notebooks"), "--no-progress-bar", "-k",
           "python3", str(REPO_ROOT / "notebooks" / "classic_controllers.ipynb"), str(tmp_path / "run.ipynb"),
           "-p", "smoke", "True", "-p", "out_dir", str(out), "-p", "models_dir", str(tmp_path / "models")]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    time.sleep(kill_after_s)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    visible = [f for f in out.rglob("*") if f.is_file() and not f.name.startswith(".")] if out.exists() else []
    assert all(_complete(f) for f in visible), [f.name for f in visible if not _complete(f)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    expected = [f"classic_controllers{s}.{e}" for s, exts in (("", ("png", "pdf", "json", "csv", "md")),
                                                              ("_summary", ("csv", "md", "json")),
                                                              ("_runs", ("csv", "md", "json"))) for e in exts]
    assert all(_complete(out / f) for f in expected)
    assert not [f.name for f in out.rglob(".*.tmp*")], "temporary files left behind"


def test_records_name_the_platform_the_float_results_depend_on():
    import platform

    from trafficsmooth.common.outputs import provenance

    info = provenance({"a": 1})["platform"]
    assert info["python"] == platform.python_version() and info["machine"] == platform.machine()
    simd = info["numpy_simd"]
    assert isinstance(simd, list) and simd, "numpy's SIMD levels were not found"
    if platform.machine() == "x86_64":
        assert simd[0].startswith("X86_") or simd[0].startswith("SSE")


def test_write_json_if_changed_leaves_a_file_with_the_same_content_alone(tmp_path):
    import os

    from trafficsmooth.common.outputs import write_json_if_changed

    path = tmp_path / "coefficients.json"
    assert write_json_if_changed(path, {"c": [1.0, 2.0], "provenance": {"git_commit": "a"}})  # missing: written
    os.utime(path, (1_000_000, 1_000_000))
    before = path.read_bytes()
    # only the provenance differs: left alone, bytes and time stamp
    assert not write_json_if_changed(path, {"c": [1.0, 2.0], "provenance": {"git_commit": "b"}})
    assert path.read_bytes() == before and path.stat().st_mtime == 1_000_000
    # a coefficient differs in its last digit: written
    assert write_json_if_changed(path, {"c": [1.0, 2.0000000000000004], "provenance": {"git_commit": "b"}})
    assert '"git_commit": "b"' in path.read_text()
    # NaN (a bootstrap interval without draws) equals NaN
    assert write_json_if_changed(path, {"ci": [float("nan"), 1.0]})
    assert not write_json_if_changed(path, {"ci": [float("nan"), 1.0], "provenance": {"git_commit": "c"}})
    # a key added, or a file that is not JSON: written
    assert write_json_if_changed(path, {"c": [1.0, 2.0000000000000004], "n": 1, "provenance": {}})
    path.write_text("{not json")
    assert write_json_if_changed(path, {"c": [1.0]}) and json.loads(path.read_text()) == {"c": [1.0]}


def test_records_name_the_cpu_and_the_kernels_libraries_chose(monkeypatch):
    """Vendor, model, AVX2/FMA/AVX-512, the BLAS of numpy and torch, torch's CPU capability and threads, numba's
    target CPU, and the environment variables that pick kernels (issue 25's list)."""
    import torch  # noqa: F401 - loaded, so its kernels are recorded

    from trafficsmooth.common.outputs import platform_info

    monkeypatch.setenv("MKL_CBWR", "AVX2")
    info = platform_info()
    assert set(info["cpu"]) >= {"vendor", "model"} and info["numpy_blas"] != "unknown"
    assert isinstance(info["torch_cpu_capability"], str) and info["torch_cpu_capability"]
    assert isinstance(info["torch_threads"], int) and info["torch_threads"] >= 1
    assert info["kernel_env"]["MKL_CBWR"] == "AVX2"


def test_records_name_torchs_mkl_and_onednn_numbas_target_and_the_portable_mode(monkeypatch):
    """The versions of MKL and oneDNN inside torch, its deterministic flag, numba's target CPU and features (the
    host's unless NUMBA_CPU_FEATURES was given) and threads, and whether the run is portable."""
    import numba
    import torch

    from trafficsmooth.common.outputs import platform_info
    from trafficsmooth.common.portable import PORTABLE_ENV

    monkeypatch.delenv("TRAFFICSMOOTH_PORTABLE", raising=False)
    info = platform_info()
    assert "Math Kernel Library" in info["torch_mkl"] and info["torch_onednn"].startswith("Intel(R) MKL-DNN v")
    assert info["torch_deterministic"] == torch.are_deterministic_algorithms_enabled()
    assert info["numba_threads"] == numba.config.NUMBA_NUM_THREADS
    if numba.config.CPU_FEATURES is None:
        assert info["numba_cpu_features"].startswith("host: ")
    assert info["portable"]["on"] is False
    for name, value in PORTABLE_ENV.items():
        monkeypatch.setenv(name, value)
    monkeypatch.setenv("TRAFFICSMOOTH_PORTABLE", "1")
    info = platform_info()
    assert info["portable"] == {"on": True, "env_complete": True}
    assert {k: info["kernel_env"][k] for k in PORTABLE_ENV} == PORTABLE_ENV


def test_a_library_that_cannot_say_what_it_chose_is_recorded_as_unknown(monkeypatch):
    """A record never stops a run: torch's config or capability raising gives "unknown"."""
    import torch

    from trafficsmooth.common.outputs import platform_info

    def broken():
        raise RuntimeError("no")

    monkeypatch.setattr(torch.backends.cpu, "get_cpu_capability", broken)
    monkeypatch.setattr(torch.__config__, "show", broken)
    info = platform_info()
    assert info["torch_cpu_capability"] == "unknown" and info["torch_mkl"] == "unknown"
    assert info["torch_blas"] == "unknown"


def test_the_cpu_model_is_read_from_cpuinfo(tmp_path):
    from trafficsmooth.common.outputs import cpu_model

    (tmp_path / "cpuinfo").write_text("processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Xeon X\n"
                                      "flags\t\t: fpu sse2 avx2 fma avx512f\n\nprocessor\t: 1\nvendor_id\t: other\n")
    assert cpu_model(tmp_path / "cpuinfo") == {"vendor": "GenuineIntel", "model": "Xeon X", "avx2": True,
                                               "fma": True, "avx512f": True,
                                               "simd_flags": ["avx2", "avx512f", "fma", "sse2"]}
    assert cpu_model(tmp_path / "none")["vendor"] == "unknown"
