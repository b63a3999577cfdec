"""The CI switch TRAFFICSMOOTH_REQUIRE_ALL (tests/require_all.py): a skip for a missing part fails under it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SAMPLE = '''
import pytest

def test_runs():
    pass

def test_needs_a_part():
    pytest.skip("SUMO is not installed")

def test_about_the_run():
    pytest.skip("this process was started portable")
'''


def _run(tmp_path, switch: str | None) -> subprocess.CompletedProcess:
    (tmp_path / "test_sample.py").write_text(SAMPLE)
    env = {k: v for k, v in os.environ.items() if k != "TRAFFICSMOOTH_REQUIRE_ALL"}
    if switch is not None:
        env["TRAFFICSMOOTH_REQUIRE_ALL"] = switch
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "tests.require_all", "-p", "no:cacheprovider",
                           "--rootdir", str(tmp_path), str(tmp_path / "test_sample.py")],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)


def test_without_the_switch_a_missing_part_is_a_skip_said_in_the_last_lines(tmp_path):
    done = _run(tmp_path, None)
    assert done.returncode == 0, done.stdout
    lines = done.stdout.strip().splitlines()
    assert "1 passed, 2 skipped" in lines[-1]
    assert any(line.startswith("2 tests skipped, for: SUMO is not installed; this process was started portable")
               for line in lines[-4:]), lines[-4:]


def test_with_the_switch_a_missing_part_fails_naming_it(tmp_path):
    done = _run(tmp_path, "1")
    assert done.returncode == 1, done.stdout
    assert "TRAFFICSMOOTH_REQUIRE_ALL=1: a required part is missing, so this test cannot run: SUMO is not installed" \
        in done.stdout
    assert "1 failed, 1 passed, 1 skipped" in done.stdout.strip().splitlines()[-1]  # the portable skip stays one
