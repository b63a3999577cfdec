"""Outputs: figures written twice are the same bytes (no embedded dates); writes are atomic."""

import hashlib
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from trafficsmooth.outputs import save_figure, save_table  # noqa: E402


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


def test_a_failed_write_leaves_nothing(tmp_path):
    class Broken:
        def to_csv(self, *args, **kwargs):
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        save_table(Broken(), tmp_path / "t")
    assert list(tmp_path.iterdir()) == []
