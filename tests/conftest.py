import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("I24_DATA", str(REPO.parent / "shared" / "data" / "i24"))
os.environ.setdefault("OMP_NUM_THREADS", "1")
# numpy's dispatch stops at AVX2, as under every make command (Makefile): the committed outputs the spot checks compare
# with are the AVX2 kernels' (must be set before numpy loads; a plain pytest loads it after this file)
os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", "X86_V4 AVX512_ICL AVX512_SPR")


@pytest.fixture
def write_csv(tmp_path):
    """Write a small trajectory.csv from a header line and rows; return its path."""

    def _write(header: str, rows: list[str], name: str = "trajectory.csv") -> Path:
        path = tmp_path / name
        path.write_text("\n".join([header, *rows]) + ("\n" if rows or header else ""))
        return path

    return _write


from tests.require_all import pytest_runtest_makereport, pytest_terminal_summary  # noqa: E402, F401  (hooks)
